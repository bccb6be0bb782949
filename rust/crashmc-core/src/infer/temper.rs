//! The tempering schedule (§13, docs/reconstruction.md): a stage chooses the next temperature
//! within the budget, reweights and resamples, and says how many Metropolis sweeps to make;
//! the sweeps run wherever the caller runs them (this machine or a cluster) and the stage is
//! booked with their acceptance rates. The rules are here and the system applies them
//! (`Smc::begin_stage`, `Smc::end_stage`); a driver only runs sweeps between the two, which
//! lets it check for Ctrl-C and save a checkpoint between calls. Also here: the predicted
//! rates that choose how the budget left at β = 1 is spent ([`predicted_rates`]).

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
    } else {
        let stay = (1.0 - acc).max(1e-9).ln();
        if acc <= 0.0 || stay == 0.0 {
            // no move accepted (every proposal invalid), or so few that 1 - acc rounds to 1:
            // as many sweeps as allowed
            return MAX_MOVES;
        }
        ((0.1f64.ln() / stay).ceil()).clamp(MIN_MOVES as f64, MAX_MOVES as f64) as usize
    }
}

/// One stage's plan: the temperature it reaches and the sweeps it makes, from the temperature
/// that keeps [`TARGET_ESS`] (`beta_ess`), the last stage's acceptance rate, and the budget
/// (`remaining` model evaluations, `per_sweep` a sweep): when the budget cannot pay for one
/// sweep below β = 1 the stage jumps to β = 1 (`exhausted`); when it pays for fewer sweeps
/// than the rate asks, it makes as many as it can.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stage {
    pub beta: f64,
    pub moves: usize,
    pub exhausted: bool,
}

pub fn plan_stage(beta_ess: f64, last_acceptance: f64, remaining: i128, per_sweep: i128) -> Stage {
    let mut stage = Stage { beta: beta_ess, moves: moves_after(last_acceptance), exhausted: false };
    if stage.beta < 1.0 && remaining < stage.moves as i128 * per_sweep {
        let afford = remaining.div_euclid(per_sweep.max(1));
        if afford < 1 {
            (stage.beta, stage.exhausted) = (1.0, true);
        } else {
            stage.moves = afford as usize;
        }
    }
    stage
}

/// Model evaluations per second of the three ways to spend the budget left at β = 1,
/// relative to the weighted engine on the prior's own draws: fitted proposals (a mixture's
/// draws and density, the latent map) and Metropolis sweeps of the tempered system (whole
/// records, the accept step, the kept draws' copies). Whole `infer.run` calls at n = 8·10⁶ on
/// bench_infer's tight-evidence problem measured 0.69 and 0.47 (docs/reconstruction.md,
/// `benches/bench_infer_scaling.py --speeds`).
pub const SPEED_PRIOR: f64 = 1.0;
pub const SPEED_FITTED: f64 = 0.7;
pub const SPEED_MOVES: f64 = 0.47;

/// The effective samples per evaluation of Metropolis sweeps in `dim` latent dimensions at
/// acceptance rate `acceptance`: 0.33 / dim at the optimal rate 0.234 of random-walk
/// Metropolis on a Gaussian target (Roberts, Gelman & Gilks 1997; integrated autocorrelation
/// time about 3 dim), in proportion to the rate below it.
pub fn moves_efficiency(dim: usize, acceptance: f64) -> f64 {
    0.33 / dim.max(1) as f64 * (acceptance / 0.234).clamp(0.0, 1.0)
}

/// Predicted effective samples per unit time of each way to spend the rest of the budget:
/// (prior proposals, fitted proposals, Metropolis sweeps), from the effective fraction of the
/// prior draw at β = 1, that of the fitted proposal's kept proposals (None before a fit) and
/// the sweeps' efficiency ([`moves_efficiency`]).
pub fn predicted_rates(prior_fraction: f64, fitted_fraction: Option<f64>, moves: f64) -> (f64, Option<f64>, f64) {
    (prior_fraction * SPEED_PRIOR, fitted_fraction.map(|f| f * SPEED_FITTED), moves * SPEED_MOVES)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_follow_the_acceptance_rate() {
        assert_eq!(moves_after(0.95), MIN_MOVES);
        assert_eq!(moves_after(0.0), MAX_MOVES);
        assert_eq!(moves_after(0.001), MAX_MOVES);
        assert_eq!(moves_after(1e-17), MAX_MOVES); // 1 - acc rounds to 1
                                                   // 1 - 0.5^k >= 0.9 from k = 4
        assert_eq!(moves_after(0.5), 4);
        assert_eq!(moves_after(0.3), 7);
    }

    #[test]
    fn a_stage_within_the_budget() {
        // the budget pays for all 7 sweeps, for 2 of them, or for none (then β jumps to 1)
        assert_eq!(plan_stage(0.4, 0.3, 7_000, 1000), Stage { beta: 0.4, moves: 7, exhausted: false });
        assert_eq!(plan_stage(0.4, 0.3, 2_500, 1000), Stage { beta: 0.4, moves: 2, exhausted: false });
        assert_eq!(plan_stage(0.4, 0.3, 999, 1000), Stage { beta: 1.0, moves: 7, exhausted: true });
        assert_eq!(plan_stage(0.4, 0.3, -5, 1000), Stage { beta: 1.0, moves: 7, exhausted: true });
        // β = 1 is reached whatever the budget
        assert_eq!(plan_stage(1.0, 0.3, 0, 1000), Stage { beta: 1.0, moves: 7, exhausted: false });
    }
}
