//! The fused Monte Carlo engine: sampling, solving and reduction in one pass over blocks.
//!
//! * [`dist`]: input distributions and the normal CDF / quantile;
//! * [`exact`]: an exact (fixed-point) summation accumulator;
//! * [`accum`]: mergeable streaming statistics (moments, min/max, fine histograms);
//! * [`stream`]: the random stream (eight xoshiro256++ lanes, ziggurat normals);
//! * [`engine`]: studies (model + input distributions) run over ranges of blocks.
//!
//! Reproducibility: block `b` draws from a generator seeded by `(seed, b)` only, and every
//! statistic merges exactly (integer histograms, exact sums, min/max), so the result of a
//! study is bit-identical for any thread count, any chunking into calls and any engine.

pub mod accum;
pub mod dist;
pub mod engine;
pub mod exact;
pub mod stream;
mod ziggurat_tables;

pub use accum::Accumulator;
pub use dist::Dist;
pub use engine::{Model, PairMap, PairSpec, ProfileSpec, Study};
