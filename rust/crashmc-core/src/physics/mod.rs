//! The impact-phase physics (docs/model.md §1–§8, §10), one sample or eight lanes at a time.
//!
//! * [`momentum`]: Brach's planar impulse-momentum method (§3);
//! * [`energy`]: the generalized CRASH3 energy method (§4);
//! * [`crush`]: Campbell crush energy and the crush centroid (§6);
//! * [`stiffness`]: A, B, G from barrier or energy lines (§7);
//! * [`crash3`]: the energy method driven from two crush profiles (§4 + §6);
//! * [`nondim`]: the non-dimensional model and energy partition (§8);
//! * [`geometry`]: frames, faces and the contact geometry.
//!
//! Each sample's status (§10) is [`crate::kernel::status`].
//!
//! Each model offers its kernel through [`crate::kernel::Kernel`]; nothing here knows the
//! drivers that run it.

/// Standard gravity g (m/s²), §1: the one value the core and, through the binding, Python use.
pub const G: f64 = 9.80665;

#[macro_use]
pub(crate) mod record;

pub mod crash3;
pub mod crush;
pub mod energy;
pub mod geometry;
pub mod momentum;
pub mod nondim;
pub mod stiffness;
