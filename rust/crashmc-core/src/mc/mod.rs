//! The fused Monte Carlo engine: sampling, solving and reduction in one pass over blocks.
//!
//! * [`dist`]: input distributions and the normal CDF / quantile;
//! * [`spec`]: the model, the jointly sampled pairs with their §7 maps, the crush profiles;
//! * [`error`]: [`StudyError`], naming the input or option a refused study breaks;
//! * [`sampling`]: [`Sampler`], the one map from latent normals / uniforms to inputs (the
//!   random stream's draws and the designs of uniforms alike);
//! * [`prior`]: the prior, [`Prior`] (a model and its inputs' distributions: drawing and solving a tile),
//!   and [`Blocks`] (a run's split into blocks and their random streams);
//! * [`study`]: [`Study`], a prior run in blocks, validated, with its pilot;
//! * [`run`]: runs of blocks, designs of uniforms, raw samples;
//! * [`rng`]: the random-number generator (eight xoshiro256++ lanes, ziggurat normals).
//!
//! The statistics a run folds its samples into are in [`crate::stats`].
//!
//! Dependencies point down: `run` → `study` → `prior` → `sampling` → `spec` → `dist`.
//!
//! Reproducibility: block `b` draws from a generator seeded by `(seed, b)` only, and every
//! statistic merges exactly (integer histograms, exact sums, min/max), so the result of a
//! study is bit-identical for any thread count, any chunking into calls and any engine.

pub mod dist;
pub mod error;
pub mod prior;
pub mod rng;
pub mod run;
pub mod sampling;
pub mod spec;
pub mod study;
mod ziggurat_tables;

pub use crate::stats::Accumulator;
pub use dist::Dist;
pub use error::StudyError;
pub use prior::{Blocks, Prior, Scratch};
pub use run::{Samples, Solved};
pub use sampling::{Sampler, Tile, TILE};
pub use spec::{Model, PairMap, PairSpec, ProfileSpec, MAX_IN, MAX_OUT, PROFILE_NAMES};
pub use study::Study;
