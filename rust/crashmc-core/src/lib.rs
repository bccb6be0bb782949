//! crashmc-core: the impact phase of planar two-vehicle collisions.
//!
//! A pyo3-free core implementing the contract in `docs/model.md`, in layers that depend only
//! on the layers below them:
//!
//! * [`simd`]: vector lanes, fast transcendental functions, instruction-set dispatch;
//! * [`kernel`]: the [`kernel::Kernel`] trait, the input columns kernels read and the
//!   per-sample [`Status`];
//! * [`physics`]: the models (momentum, energy, crush, stiffness, crash3, nondim), each a
//!   kernel;
//! * [`batch`]: rayon drivers that run any kernel over columns of samples;
//! * [`stats`]: exact mergeable statistics, unweighted and weighted;
//! * [`mc`]: the fused Monte Carlo engine (the prior, sampling, solving and reduction in one
//!   pass);
//! * [`infer`]: reconstruction from evidence (§13), tempered sequential Monte Carlo and the
//!   weighted engine;
//! * [`contract`]: the §10 output contract on arbitrary bytes, for fuzzing and its regressions.
//!
//! Everything is SI (kg, m, s, rad, N, J). Every kernel validates its own sample and returns a
//! [`Status`] rather than panicking, so a batch never aborts for one bad sample (§10).

// `!(x > 0.0)` is how the validators reject NaN along with the out-of-range values;
// clippy's suggested rewrites would silently let NaN through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod simd;

pub mod kernel;

#[macro_use]
pub mod physics;

pub mod batch;
pub mod contract;
pub mod infer;
pub mod mc;
pub mod stats;

pub use kernel::status::{Invalid, Status};
