//! Stiffness coefficients A, B, G (docs/model.md §7).

use crate::kernel::status::{check, Invalid, Status};
use crate::kernel::{self, Col};

record! {
    /// Campbell stiffness coefficients: A (N/m), B (N/m²), G (N).
    pub struct Stiffness { a, b, g }
}

/// From a rigid-barrier line "impact speed = b0 + b1 · crush" for a vehicle of `mass` (kg)
/// and crush `width` (m): A = m b0 b1 / L, B = m b1² / L, G = m b0² / (2L) (§7).
#[inline]
pub fn from_barrier(mass: f64, b0: f64, b1: f64, width: f64) -> Result<Stiffness, Invalid> {
    check::positive("mass", mass)?;
    check::non_negative("b0", b0)?;
    check::positive("b1", b1)?;
    check::positive("width", width)?;
    let (a, b) = barrier_ab(mass, b0, b1, width);
    Ok(Stiffness { a, b, g: mass * b0 * b0 / (2.0 * width) })
}

/// (A, B) of [`from_barrier`], unchecked: also the Monte Carlo map of sampled (b0, b1).
#[inline(always)]
pub fn barrier_ab(mass: f64, b0: f64, b1: f64, width: f64) -> (f64, f64) {
    // m / L first: a constant of a Monte Carlo pair, so its one divide leaves the sample loop
    let per_width = mass / width;
    (per_width * b0 * b1, per_width * b1 * b1)
}

/// From the crash-energy line "sqrt(2E/L) = d0 + d1 c": A = d0 d1, B = d1², G = d0²/2 (§7).
#[inline]
pub fn from_energy_line(d0: f64, d1: f64) -> Result<Stiffness, Invalid> {
    check::non_negative("d0", d0)?;
    check::positive("d1", d1)?;
    let (a, b) = energy_line_ab(d0, d1);
    Ok(Stiffness { a, b, g: 0.5 * d0 * d0 })
}

/// (A, B) of [`from_energy_line`], unchecked: also the Monte Carlo map of sampled (d0, d1).
#[inline(always)]
pub fn energy_line_ab(d0: f64, d1: f64) -> (f64, f64) {
    (d0 * d1, d1 * d1)
}

#[inline(always)]
fn sample(r: Result<Stiffness, Invalid>) -> ([f64; 3], Status) {
    match r {
        Ok(s) => crate::kernel::status::overflow_guard(s.to_array(), Status::Ok),
        Err(_) => ([f64::NAN; 3], Status::InvalidInput),
    }
}

/// Batch kernel of [`from_barrier`]; `cols` = [mass, b0, b1, width]; outputs [A, B, G].
pub fn barrier_kernel<'a>(cols: &'a [Col<'a>; 4]) -> impl Fn(usize) -> ([f64; 3], Status) + Sync + 'a {
    move |i| {
        let [m, b0, b1, w] = kernel::row(cols, i);
        sample(from_barrier(m, b0, b1, w))
    }
}

/// Batch kernel of [`from_energy_line`]; `cols` = [d0, d1]; outputs [A, B, G].
pub fn energy_line_kernel<'a>(cols: &'a [Col<'a>; 2]) -> impl Fn(usize) -> ([f64; 3], Status) + Sync + 'a {
    move |i| {
        let [d0, d1] = kernel::row(cols, i);
        sample(from_energy_line(d0, d1))
    }
}
