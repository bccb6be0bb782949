//! Mergeable statistics of samples, exact for any split of the samples over threads and calls.
//!
//! * [`exact`]: an exact (fixed-point) summation accumulator;
//! * [`accum`]: streaming statistics of the forward engine (moments, min/max, fine histograms);
//! * [`weighted`]: the same for weighted samples (quantized weights, weighted histograms);
//! * [`codec`]: little-endian bytes of saved states, read without panicking.

pub mod accum;
pub mod codec;
pub mod exact;
pub mod weighted;

pub use accum::Accumulator;
