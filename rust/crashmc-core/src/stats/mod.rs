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

/// Why statistics could not be merged or read back.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StatsError {
    /// accumulators of different studies (or weighted runs) cannot be merged
    Mismatch,
    /// merged accumulators would count more than 2^64 samples
    Overflow,
    /// bytes that are no accumulator of this version (corrupt, or from another version)
    Unreadable,
}

impl std::fmt::Display for StatsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StatsError::Mismatch => "accumulators of different studies cannot be merged",
            StatsError::Overflow => "merged accumulators would count more than 2^64 samples",
            StatsError::Unreadable => "not a crashmc accumulator (corrupt or from another version)",
        })
    }
}

impl std::error::Error for StatsError {}
