//! A tempered system's state as bytes, so that a checkpoint continues it bit for bit.

use crate::infer::smc::Smc;

/// The first bytes of [`Smc::state_bytes`]; the number changes with the state's layout or the
/// engine's random streams.
pub(crate) const STATE_MAGIC: &[u8] = b"CRASHMC-INFER-STATE-1\n";

impl Smc {
    /// The system's state (particles, records, weights, temperature, log Z, counters, scale)
    /// as bytes: with the same problem, [`Self::restore`] continues it bit for bit.
    pub fn state_bytes(&self) -> Vec<u8> {
        let mut out = STATE_MAGIC.to_vec();
        let words = [
            self.particles as u64,
            self.islands as u64,
            self.seed,
            self.evals,
            self.calls,
            self.stages as u64,
            self.z.len() as u64,
            self.rec.len() as u64,
        ];
        words.iter().for_each(|w| out.extend_from_slice(&w.to_le_bytes()));
        for v in [self.beta, self.scale] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for xs in [&self.log_z, &self.logw, &self.z, &self.rec] {
            xs.iter().for_each(|v| out.extend_from_slice(&v.to_le_bytes()));
        }
        out
    }

    /// Restores a state written by [`Self::state_bytes`] of a system of the same size, seed
    /// and problem shape; anything else is refused.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), String> {
        let body = bytes.strip_prefix(STATE_MAGIC).ok_or("not a reconstruction state")?;
        let mut at = 0;
        let mut word = || -> Result<u64, String> {
            let b = body.get(at..at + 8).ok_or("truncated")?;
            at += 8;
            Ok(u64::from_le_bytes(b.try_into().map_err(|_| "truncated")?))
        };
        let (particles, islands, seed, evals, calls, stages, nz, nrec) =
            (word()?, word()?, word()?, word()?, word()?, word()?, word()?, word()?);
        let (beta, scale) = (f64::from_bits(word()?), f64::from_bits(word()?));
        if (particles, islands, seed, nz, nrec)
            != (self.particles as u64, self.islands as u64, self.seed, self.z.len() as u64, self.rec.len() as u64)
        {
            return Err("belongs to a different particle system".into());
        }
        let mut floats = |n: usize| -> Result<Vec<f64>, String> { (0..n).map(|_| word().map(f64::from_bits)).collect() };
        let (log_z, logw, z, rec) = (floats(self.islands)?, floats(self.particles)?, floats(self.z.len())?, floats(self.rec.len())?);
        if at != body.len() || !(0.0..=1.0).contains(&beta) {
            return Err("damaged".into());
        }
        (self.evals, self.calls, self.stages, self.beta, self.scale) = (evals, calls, stages as u32, beta, scale);
        (self.log_z, self.logw, self.z, self.rec) = (log_z, logw, z, rec);
        Ok(())
    }
}
