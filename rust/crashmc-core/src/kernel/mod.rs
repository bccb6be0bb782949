//! The kernel trait: what a per-sample (or lane-group) solver offers the drivers, and the
//! input columns it reads ([`columns`]) and the status code it returns per sample ([`status`],
//! docs/model.md §10). The physics depends on this module only; the drivers
//! in [`crate::batch`] and the engines above run what it describes.

use crate::simd::lanes::{F64x8, M64x8, LANES};
use status::Status;

pub mod columns;
pub mod status;
pub use columns::{row, row_lanes, Col, PointCol, ProfileCol, ProfileColumn};

/// Structure-of-arrays batch output.
#[derive(Debug)]
pub struct BatchOutput<const O: usize> {
    pub columns: [Vec<f64>; O],
    pub status: Vec<u8>,
}

/// One lane group's results: lanes in `done` carry their final outputs and status; the
/// driver recomputes the others (invalid, flagged or overflowing samples) with
/// [`Kernel::sample`], so every sample's answer is the scalar answer.
#[derive(Clone, Copy, Debug)]
pub struct Group<const O: usize> {
    pub out: [F64x8; O],
    pub done: M64x8,
    pub status: [u8; LANES],
}

/// A per-sample kernel: `sample(i)` solves sample `i`. A kernel that also solves
/// [`LANES`] consecutive samples at once sets `LANES = true` and implements `group`; every
/// closure `Fn(usize) -> ([f64; O], Status)` is a one-sample kernel.
pub trait Kernel<const O: usize>: Sync {
    /// Whether [`Kernel::group`] is the fast path.
    const LANES: bool = false;

    fn sample(&self, i: usize) -> ([f64; O], Status);

    /// Samples `i .. i + LANES`, written into `g` (the driver's one group, reused: a group
    /// returned by value was moved with a `memcpy` call of `O` × 64 bytes per group). The
    /// default runs [`Kernel::sample`] lane by lane.
    #[inline(always)]
    fn group(&self, i: usize, g: &mut Group<O>) {
        for l in 0..LANES {
            let (v, s) = self.sample(i + l);
            for (o, x) in g.out.iter_mut().zip(v) {
                o.0[l] = x;
            }
            g.status[l] = s as u8;
        }
        g.done = M64x8::splat(true);
    }
}

impl<const O: usize, F> Kernel<O> for F
where
    F: Fn(usize) -> ([f64; O], Status) + Sync,
{
    #[inline(always)]
    fn sample(&self, i: usize) -> ([f64; O], Status) {
        self(i)
    }
}
