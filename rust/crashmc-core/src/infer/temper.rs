//! The tempering schedule (§13, docs/reconstruction.md): a stage chooses the next temperature
//! within the budget, reweights and resamples, and says how many Metropolis sweeps to make;
//! the sweeps run wherever the caller runs them (this machine or a cluster) and the stage is
//! booked with their acceptance rates. The whole state machine lives here; a driver only
//! runs sweeps between [`Smc::begin_stage`] and [`Smc::end_stage`], which lets it check for
//! Ctrl-C and save a checkpoint between calls.

use crate::infer::smc::Smc;

/// Target ESS fraction of each tempering step (of the incremental weights within an island).
pub const TARGET_ESS: f64 = 0.5;
/// Metropolis sweeps per stage: enough for the chain of each particle to forget its
/// duplicate's start (probability of never moving 0.1 at the last acceptance rate), in bounds.
pub const MIN_MOVES: usize = 3;
pub const MAX_MOVES: usize = 30;
/// The acceptance rate assumed before the first stage's sweeps.
const FIRST_ACCEPTANCE: f64 = 0.3;

/// The schedule so far: every temperature reached (from 0), each stage's mean acceptance and
/// sweeps, and whether the budget ran out before β = 1 (the last step then jumped to 1).
#[derive(Clone, Debug, PartialEq)]
pub struct Schedule {
    pub betas: Vec<f64>,
    pub acceptance: Vec<f64>,
    pub moves: Vec<usize>,
    pub budget_exhausted: bool,
}

impl Default for Schedule {
    fn default() -> Self {
        Schedule { betas: vec![0.0], acceptance: Vec::new(), moves: Vec::new(), budget_exhausted: false }
    }
}

impl Schedule {
    /// The last stage's mean acceptance rate.
    pub fn last_acceptance(&self) -> f64 {
        self.acceptance.last().copied().unwrap_or(FIRST_ACCEPTANCE)
    }
}

/// Sweeps for a stage after one whose mean acceptance rate was `acc`.
pub fn moves_after(acc: f64) -> usize {
    if acc >= 0.9 {
        MIN_MOVES
    } else if acc <= 0.0 {
        // no move accepted (every proposal invalid): as many sweeps as allowed
        MAX_MOVES
    } else {
        let k = (0.1f64.ln() / (1.0 - acc).max(1e-9).ln()).ceil();
        k.clamp(MIN_MOVES as f64, MAX_MOVES as f64) as usize
    }
}

impl Smc {
    /// Starts the next stage of a run of about `n` model evaluations: the next β (one that
    /// keeps [`TARGET_ESS`], or 1 when the budget cannot pay for the stage's sweeps), the
    /// reweighting, and below β = 1 the resampling. Returns the sweeps the stage makes (0 once
    /// β = 1: the system is then a posterior).
    pub fn begin_stage(&mut self, n: u64) -> usize {
        if self.beta >= 1.0 {
            return 0;
        }
        let mut beta = self.next_beta(TARGET_ESS);
        let mut k = moves_after(self.schedule.last_acceptance());
        let remaining = i128::from(n) - i128::from(self.evals);
        let per_sweep = self.particles as i128;
        if beta < 1.0 && remaining < k as i128 * per_sweep {
            let afford = remaining.div_euclid(per_sweep);
            if afford < 1 {
                beta = 1.0;
                self.schedule.budget_exhausted = true;
            } else {
                k = afford as usize;
            }
        }
        self.reweight(beta);
        self.schedule.betas.push(beta);
        if beta >= 1.0 {
            return 0;
        }
        self.resample();
        k
    }

    /// Books a stage whose sweeps had acceptance rates `rates` (in order).
    pub fn end_stage(&mut self, rates: &[f64]) {
        let acc = rates.iter().fold(0.0, |s, r| s + r) / rates.len().max(1) as f64;
        self.schedule.acceptance.push(acc);
        self.schedule.moves.push(rates.len());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_follow_the_acceptance_rate() {
        assert_eq!(moves_after(0.95), MIN_MOVES);
        assert_eq!(moves_after(0.0), MAX_MOVES);
        assert_eq!(moves_after(0.001), MAX_MOVES);
        // 1 - 0.5^k >= 0.9 from k = 4
        assert_eq!(moves_after(0.5), 4);
        assert_eq!(moves_after(0.3), 7);
    }
}
