//! A tempered system's state as bytes, so that a checkpoint continues it bit for bit.

use crate::infer::smc::Smc;
use crate::infer::temper::Schedule;
use crate::stats::codec::{DecodeError, Reader, Writer};

/// The first bytes of [`Smc::state_bytes`]; the number changes with the state's layout or the
/// engine's random streams.
pub(crate) const STATE_MAGIC: &[u8] = b"CRASHMC-INFER-STATE-2\n";

/// Why a state was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StateError {
    /// the bytes are not a state, or are truncated or damaged
    Unreadable(DecodeError),
    /// a state of a system of another size, seed or problem shape
    OtherSystem,
}

impl std::fmt::Display for StateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StateError::Unreadable(DecodeError::NotThisFormat) => f.write_str("is not a reconstruction state"),
            StateError::Unreadable(e) => write!(f, "is {e}"),
            StateError::OtherSystem => f.write_str("belongs to a different particle system"),
        }
    }
}

impl From<DecodeError> for StateError {
    fn from(e: DecodeError) -> Self {
        StateError::Unreadable(e)
    }
}

impl Smc {
    /// The system's state (particles, records, weights, temperature, log Z, counters, scale,
    /// the schedule) as bytes: with the same problem, [`Self::restore`] continues it bit for
    /// bit.
    pub fn state_bytes(&self) -> Vec<u8> {
        let mut w = Writer::new(STATE_MAGIC);
        for v in [self.particles as u64, self.islands as u64, self.seed, self.evals, self.calls, self.stages as u64] {
            w.word(v);
        }
        w.word(self.z.len() as u64).word(self.rec.len() as u64).float(self.beta).float(self.scale);
        for xs in [&self.log_z, &self.logw, &self.z, &self.rec] {
            w.floats(xs);
        }
        let s = &self.schedule;
        w.word(s.betas.len() as u64).floats(&s.betas).word(s.acceptance.len() as u64).floats(&s.acceptance);
        s.moves.iter().for_each(|&k| {
            w.word(k as u64);
        });
        w.word(u64::from(s.budget_exhausted));
        w.0
    }

    /// Restores a state written by [`Self::state_bytes`] of a system of the same size, seed
    /// and problem shape; anything else is refused.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), StateError> {
        let mut r = Reader::new(bytes, STATE_MAGIC)?;
        let (particles, islands, seed, evals, calls, stages) = (r.word()?, r.word()?, r.word()?, r.word()?, r.word()?, r.word()?);
        let (nz, nrec, beta, scale) = (r.word()?, r.word()?, r.float()?, r.float()?);
        if (particles, islands, seed, nz, nrec)
            != (self.particles as u64, self.islands as u64, self.seed, self.z.len() as u64, self.rec.len() as u64)
        {
            return Err(StateError::OtherSystem);
        }
        let (log_z, logw, z, rec) =
            (r.floats(self.islands)?, r.floats(self.particles)?, r.floats(self.z.len())?, r.floats(self.rec.len())?);
        let n_betas = r.count(1 << 20)?;
        let betas = r.floats(n_betas)?;
        let n_stages = r.count(1 << 20)?;
        let acceptance = r.floats(n_stages)?;
        let moves = (0..n_stages).map(|_| r.count(usize::MAX)).collect::<Result<Vec<_>, _>>()?;
        let budget_exhausted = r.count(1)? == 1;
        r.finish()?;
        let fraction = |x: &f64| (0.0..=1.0).contains(x);
        let consistent = fraction(&beta)
            // sweeps that accept nothing shrink the scale, down to 0 after enough of them
            && scale.is_finite()
            && scale >= 0.0
            && stages <= u64::from(u32::MAX)
            && betas.first() == Some(&0.0)
            && betas.windows(2).all(|w| w[0] <= w[1])
            && betas.iter().all(fraction)
            && betas.last().is_some_and(|&b| b <= beta)
            && acceptance.iter().all(fraction);
        if !consistent {
            return Err(DecodeError::Damaged.into());
        }
        (self.evals, self.calls, self.stages, self.beta, self.scale) = (evals, calls, stages as u32, beta, scale);
        (self.log_z, self.logw, self.z, self.rec) = (log_z, logw, z, rec);
        self.schedule = Schedule { betas, acceptance, moves, budget_exhausted };
        Ok(())
    }
}
