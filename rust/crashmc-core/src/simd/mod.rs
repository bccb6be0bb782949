//! Vector lanes and the arithmetic the kernels are written in.
//!
//! * [`lanes`]: [`lanes::Real`] (arithmetic, comparisons, selection) for `f64` and eight-lane
//!   [`lanes::F64x8`];
//! * [`fastmath`]: sin, cos, atan2, exp and log, and [`fastmath::FastTrig`], their lane forms;
//! * [`isa`]: instruction-set dispatch ([`isa::Isa`], [`isa::isa`], `with_isa!`).
//!
//! Dependencies point down: `fastmath` → `lanes`; `isa` stands alone.

pub mod fastmath;
pub mod isa;
pub mod lanes;

pub(crate) use isa::with_isa;
pub use isa::{isa, Isa};
