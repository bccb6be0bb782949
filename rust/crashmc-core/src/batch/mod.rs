//! Parallel batch drivers: run a per-sample kernel over columns of inputs with rayon.
//!
//! Inputs are [`Col`]umns (one constant or one value per sample), outputs are
//! structure-of-arrays `Vec<f64>` plus a `u8` status per sample. Samples are independent, so
//! results are bit-identical for any thread count and chunking. Kernels with a lane form
//! (see [`crate::simd::lanes`]) run [`crate::simd::lanes::LANES`] samples per step, compiled for the CPU's vector
//! instruction set ([`crate::simd::isa`]) and chosen at run time, with the same bits on every
//! set.
//!
//! * [`driver`]: the drivers ([`run`], [`run_into`], [`run_range_into_non_temporal`], the
//!   per-ISA and serial forms);
//! * [`pool`]: rayon pools by size ([`install`]).
//!
//! Dependencies point down: the drivers run [`crate::kernel::Kernel`]s and know no model.

pub mod driver;
pub mod pool;

pub use driver::{
    non_temporal, run, run_into, run_isa, run_isa_into, run_range_into, run_range_into_non_temporal, run_serial_into, stored, CHUNK,
    NON_TEMPORAL_BYTES,
};
pub use pool::{current_threads, install, PoolError};
