//! Reconstruction from evidence (§13): the posterior of a study's inputs and outputs given
//! likelihood factors of its outputs, by sequential Monte Carlo with likelihood tempering in
//! the latent standard-normal space z.
//!
//! * Every random quantity of a sample is a coordinate of z ~ N(0, I): the study's normals as
//!   they are, its uniforms as Φ(z), then the evidence's own latent inputs (run-out distances
//!   and drag factors, the crush profiles and stiffness of a crush-energy item) the same way,
//!   through a second [`Sampler`]. The prior density of z is the standard normal, so every
//!   weight is a likelihood ratio.
//! * [`Smc`] holds the particles in islands (independent particle systems of equal size
//!   that share only the tempering schedule and the proposal's covariance): each island's
//!   normalizing-constant estimate and posterior estimates give the Monte Carlo errors.
//! * A stage: choose the next temperature β by bisection on the ESS of the incremental
//!   weights ([`Smc::next_beta`]), reweight ([`Smc::reweight`]), resample systematically
//!   within each island ([`Smc::resample`]), and move each particle with random-walk
//!   Metropolis steps in z whose proposal covariance is the particle cloud's
//!   ([`Smc::moves`]).
//!
//! Reproducibility: each tile of particles draws from a generator keyed by (seed, call,
//! tile), and every reduction runs per island in particle order, then in island order, so a
//! run gives the same bits for any thread count or split of the tiles over calls.
//!
//! * [`evidence`]: the items and their likelihood factors;
//! * [`problem`]: [`Problem`] (the prior's study, the evidence inputs and items) and the
//!   particle record;
//! * [`sweep`]: Metropolis sweeps ([`Sweep`], [`Mover`]);
//! * [`smc`]: the tempered system [`Smc`]; [`temper`]: its schedule (stages, sweeps, budget);
//!   [`state`]: its bytes;
//! * [`proposal`]: defensive Gaussian-mixture proposals fitted to a particle cloud;
//! * [`weighted`]: the weighted engine (proposals from the prior or a fitted mixture, folded
//!   into weighted statistics).
//!
//! Dependencies point down: `state` → `smc` → (`sweep`, `temper`, `proposal`) and
//! `weighted` → (`problem` → `evidence`, `proposal`); `temper` and `proposal` import none of
//! them.

pub mod evidence;
pub mod problem;
pub mod proposal;
pub mod smc;
pub mod state;
pub mod sweep;
pub mod temper;
pub mod weighted;

#[cfg(test)]
mod tests;

pub use evidence::ITEM_SLOTS;
pub use evidence::{Column, Item};
pub use problem::{Problem, RecordLayout};
pub use proposal::Mixture;
pub use smc::{ess_of_log, log_sum_exp, Smc};
pub use sweep::{Mover, Sweep};
pub use temper::Schedule;
