//! Crush energy and contact point from a measured crush profile (docs/model.md §6).
//!
//! A profile is `n ≥ 2` depths `C_j ≥ 0` at strictly increasing positions `w_j` along the damaged
//! face, linear between points. All routines work on slices of any length.

use crate::kernel::status::{self, check, Invalid, Status};
use crate::kernel::{self, Col, ProfileCol};
use crate::simd::fastmath;
use crate::simd::lanes::Real;

/// |cos α| below this makes the 1 + tan² α correction explode: flagged, not computed (§6).
pub const COS_ALPHA_MIN: f64 = 1e-6;

/// A force angle beyond 45° from a face's normal is outside the range CRASH3 applies the
/// tan² α correction to (the correction then more than doubles the energy): flagged (§6).
pub const ALPHA_WARN: f64 = core::f64::consts::FRAC_PI_4;

/// A damaged face; widths run clockwise around the vehicle seen from above (§6).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Face {
    Front,
    Right,
    Rear,
    Left,
}

impl Face {
    pub const ALL: [Face; 4] = [Face::Front, Face::Right, Face::Rear, Face::Left];

    /// "front", "right", "rear" or "left".
    pub const fn name(self) -> &'static str {
        match self {
            Face::Front => "front",
            Face::Right => "right",
            Face::Rear => "rear",
            Face::Left => "left",
        }
    }

    /// Parses "front" / "right" / "rear" / "left".
    pub fn parse(s: &str) -> Option<Face> {
        Face::ALL.into_iter().find(|f| f.name() == s)
    }

    /// Direction the face's normal force comes from, CCW from the vehicle's heading (rad).
    pub const fn normal_angle(self) -> f64 {
        use core::f64::consts::{FRAC_PI_2, PI};
        match self {
            Face::Front => 0.0,
            Face::Right => -FRAC_PI_2,
            Face::Rear => PI,
            Face::Left => FRAC_PI_2,
        }
    }

    /// cos α for a force coming from angle θ (given as sin θ, cos θ) relative to this face's
    /// normal: the normals are multiples of 90°, so no trig call is needed.
    #[inline(always)]
    pub fn cos_alpha<T: Real>(self, sin: T, cos: T) -> T {
        match self {
            Face::Front => cos,
            Face::Right => -sin,
            Face::Rear => -cos,
            Face::Left => sin,
        }
    }

    /// Body-frame (x, y) of the face point at width coordinate `w` and depth `c` (§6), for a
    /// vehicle of width `width`, CG-to-front `a` and CG-to-rear `b`.
    #[inline(always)]
    pub fn to_body<T: Real>(self, w: T, c: T, width: T, a: T, b: T) -> (T, T) {
        let half = width * 0.5;
        match self {
            Face::Front => (-half + w, a - c),
            Face::Right => (half - c, a - w),
            Face::Rear => (half - w, -b + c),
            Face::Left => (-half + c, -b + w),
        }
    }
}

/// Checks a profile: same lengths, n ≥ 2, finite depths ≥ 0, strictly increasing positions.
pub fn validate_profile(depths_arg: &'static str, positions_arg: &'static str, depths: &[f64], positions: &[f64]) -> Result<(), Invalid> {
    if profile_obviously_valid(depths, positions) {
        return Ok(());
    }
    if depths.len() != positions.len() {
        return Err(Invalid { arg: depths_arg, rule: "must have as many points as the positions" });
    }
    if depths.len() < 2 {
        return Err(Invalid { arg: depths_arg, rule: "must have at least 2 points" });
    }
    for &c in depths {
        check::non_negative(depths_arg, c)?;
    }
    for &w in positions {
        check::finite(positions_arg, w)?;
    }
    if positions.windows(2).any(|p| !(p[1] > p[0])) {
        return Err(Invalid { arg: positions_arg, rule: "must be strictly increasing" });
    }
    Ok(())
}

/// Branch-light test of every [`validate_profile`] rule (the detailed walk names the
/// broken one only when this fails).
#[inline(always)]
fn profile_obviously_valid(depths: &[f64], positions: &[f64]) -> bool {
    if depths.len() != positions.len() || depths.len() < 2 {
        return false;
    }
    let mut ok = true;
    for &c in depths {
        ok &= (0.0..f64::INFINITY).contains(&c);
    }
    for w in positions.windows(2) {
        ok &= (w[1] > w[0]) & w[0].is_finite() & w[1].is_finite();
    }
    ok
}

/// Checks the stiffness pair of §6: A finite, B > 0.
pub fn validate_stiffness(a_arg: &'static str, b_arg: &'static str, a: f64, b: f64) -> Result<(), Invalid> {
    check::finite(a_arg, a)?;
    check::positive(b_arg, b)
}

/// The integrals of a piecewise-linear profile that §6 needs, in one pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Integrals<T = f64> {
    /// ∫ c dw = Σ Δa_j (m²)
    pub area: T,
    /// ∫ c²/2 dw = Σ (C_j² + C_j C_{j+1} + C_{j+1}²) Δw_j / 6 (m³); also the depth moment
    /// whose ratio to the area is the centroid depth P_c
    pub half_square: T,
    /// Σ Δw_j (m)
    pub width: T,
    /// ∫ w c dw = Σ wp_j Δa_j (m³)
    pub moment_w: T,
}

/// One pass over the strips. ∫ c²/2 dw = Σ (C_j² + C_j C_{j+1} + C_{j+1}²) Δw_j / 6, and
/// wp_j Δa_j = ½ (C_j + C_{j+1}) Δw_j w_j + Δw_j² (C_j + 2 C_{j+1}) / 6 (the §6 strip centroid
/// times its area, with the division cancelled, so zero-area strips give 0 by themselves).
#[inline]
pub fn integrals(depths: &[f64], positions: &[f64]) -> Integrals {
    integrals_of(&(depths, positions))
}

/// The points of a profile: one sample's (depths, positions) slices, or the profiles of a
/// lane group point by point ([`crate::physics::crash3`]).
pub trait Points<T> {
    /// number of points
    fn count(&self) -> usize;
    /// (C_j, w_j)
    fn point(&self, j: usize) -> (T, T);
}

impl Points<f64> for (&[f64], &[f64]) {
    #[inline(always)]
    fn count(&self) -> usize {
        self.0.len()
    }
    #[inline(always)]
    fn point(&self, j: usize) -> (f64, f64) {
        (self.0[j], self.1[j])
    }
}

/// [`integrals`] of any [`Points`], visiting each point once, in order.
#[inline(always)]
pub fn integrals_of<T: Real>(p: &impl Points<T>) -> Integrals<T> {
    let zero = T::zero();
    // `moment_w` = Σ Δa_j w_j + `tri` / 6: the sixths applied once, after the loop (perf
    // put a divide per strip at about a tenth of the crash3 lane kernel).
    let (mut area, mut second, mut width, mut moment_w, mut tri) = (zero, zero, zero, zero, zero);
    if p.count() == 0 {
        return Integrals { area, half_square: second, width, moment_w };
    }
    let (mut c0, mut w0) = p.point(0);
    for j in 1..p.count() {
        let (c1, w1) = p.point(j);
        let dw = w1 - w0;
        let da = (c0 + c1) * 0.5 * dw;
        area += da;
        second += (c0 * c0 + c0 * c1 + c1 * c1) * dw;
        width += dw;
        moment_w += da * w0;
        tri += dw * dw * (c0 + c1 * 2.0);
        (c0, w0) = (c1, w1);
    }
    const SIXTH: f64 = 1.0 / 6.0;
    Integrals { area, half_square: second * SIXTH, width, moment_w: moment_w + tri * SIXTH }
}

impl<T: Real> Integrals<T> {
    /// Campbell crush energy E_0 = ∫ (A c + B c²/2 + G) dw with G = A²/(2B) (§6).
    #[inline]
    pub fn campbell_energy(&self, a: T, b: T) -> T {
        a * self.area + b * self.half_square + a * a / (b * 2.0) * self.width
    }

    /// Centroid of the crush area; NaN coordinates for zero area (§6).
    #[inline]
    pub fn centroid(&self) -> Centroid<T> {
        let some = self.area.gt(T::zero());
        let nan = T::splat(f64::NAN);
        // Two divides, not a shared 1/area: a subnormal area (depths of 1e-309 m, found by
        // hypothesis) has no finite reciprocal, though both ratios are finite.
        Centroid {
            w: T::select(some, self.moment_w / self.area, nan),
            c: T::select(some, self.half_square / self.area, nan),
            area: self.area,
        }
    }
}

/// Campbell crush energy E_0 = ∫ (A c + B c²/2 + G) dw with G = A²/(2B), exact for the
/// piecewise-linear profile (§6). Inputs must have passed [`validate_profile`].
#[inline]
pub fn campbell_energy(depths: &[f64], positions: &[f64], a: f64, b: f64) -> f64 {
    integrals(depths, positions).campbell_energy(a, b)
}

/// Force-direction factor 1 + tan² α = 1 / cos² α (§6), or `None` when |cos α| is below
/// [`COS_ALPHA_MIN`] (force parallel to the face).
#[inline]
pub fn direction_factor(alpha: f64) -> Option<f64> {
    direction_factor_from_cos(fastmath::sin_cos(alpha).1)
}

/// [`direction_factor`] from cos α.
#[inline(always)]
pub fn direction_factor_from_cos(c: f64) -> Option<f64> {
    let (f, defined) = direction_factor_lanes(c);
    if defined {
        Some(f)
    } else {
        None
    }
}

/// [`direction_factor_from_cos`] as (1/cos² α, whether it is defined), for lane groups.
#[inline(always)]
pub fn direction_factor_lanes<T: Real>(c: T) -> (T, T::Mask) {
    ((c * c).rdiv(1.0), c.abs().ge(T::splat(COS_ALPHA_MIN)))
}

/// Centroid of the crush area (§6).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Centroid<T = f64> {
    /// width coordinate P_w (m)
    pub w: T,
    /// depth coordinate P_c (m)
    pub c: T,
    /// crush area Σ Δa_j (m²)
    pub area: T,
}

/// Centroid of the crush area; `w` and `c` are NaN when the area is zero (§6).
#[inline]
pub fn centroid(depths: &[f64], positions: &[f64]) -> Centroid {
    integrals(depths, positions).centroid()
}

/// Checks the inputs of a standalone [`energy_sample`] (the [`energy_kernel`] batch).
pub fn validate_energy(depths: &[f64], positions: &[f64], a: f64, b: f64, alpha: f64) -> Result<(), Invalid> {
    validate_profile("depths", "positions", depths, positions)?;
    validate_stiffness("A", "B", a, b)?;
    check::finite("alpha", alpha)
}

/// [`energy_sample_unguarded`] with the §10 overflow guard.
#[inline]
pub fn energy_sample(depths: &[f64], positions: &[f64], a: f64, b: f64, alpha: f64) -> ([f64; 1], Status) {
    let (out, status) = energy_sample_unguarded(depths, positions, a, b, alpha);
    status::overflow_guard(out, status)
}

/// Crush energy E = E_0 (1 + tan² α) of one profile (§6). Columns: `[energy]`.
#[inline]
fn energy_sample_unguarded(depths: &[f64], positions: &[f64], a: f64, b: f64, alpha: f64) -> ([f64; 1], Status) {
    if validate_energy(depths, positions, a, b, alpha).is_err() {
        return ([f64::NAN], Status::InvalidInput);
    }
    match direction_factor(alpha) {
        Some(f) => ([campbell_energy(depths, positions, a, b) * f], Status::Ok),
        None => ([f64::NAN], Status::ForceParallelToFace),
    }
}

/// [`centroid_sample_unguarded`] with the §10 overflow guard.
#[inline]
pub fn centroid_sample(depths: &[f64], positions: &[f64]) -> ([f64; 3], Status) {
    let (out, status) = centroid_sample_unguarded(depths, positions);
    status::overflow_guard(out, status)
}

/// Centroid of one profile (§6). Columns: `[w, c, area]`.
#[inline]
fn centroid_sample_unguarded(depths: &[f64], positions: &[f64]) -> ([f64; 3], Status) {
    if validate_profile("depths", "positions", depths, positions).is_err() {
        return ([f64::NAN; 3], Status::InvalidInput);
    }
    let c = centroid(depths, positions);
    let status = if c.area > 0.0 { Status::Ok } else { Status::ZeroCrushArea };
    ([c.w, c.c, c.area], status)
}

/// Checks the vehicle dimensions of a [`contact_point_sample`].
pub fn validate_dimensions(width: f64, a: f64, b: f64) -> Result<(), Invalid> {
    check::positive("width", width)?;
    check::positive("a", a)?;
    check::positive("b", b)
}

/// [`contact_point_sample_unguarded`] with the §10 overflow guard.
#[inline]
pub fn contact_point_sample(depths: &[f64], positions: &[f64], face: Face, width: f64, a: f64, b: f64) -> ([f64; 2], Status) {
    let (out, status) = contact_point_sample_unguarded(depths, positions, face, width, a, b);
    status::overflow_guard(out, status)
}

/// Body-frame contact point (crush centroid) of one profile on `face` (§6). Columns: `[x, y]`.
#[inline]
fn contact_point_sample_unguarded(depths: &[f64], positions: &[f64], face: Face, width: f64, a: f64, b: f64) -> ([f64; 2], Status) {
    if validate_dimensions(width, a, b).is_err() {
        return ([f64::NAN; 2], Status::InvalidInput);
    }
    let ([w, c, _], status) = centroid_sample(depths, positions);
    let (x, y) = face.to_body(w, c, width, a, b);
    ([x, y], status)
}

/// Batch kernel of [`energy_sample`]; `cols` = [A, B, alpha].
pub fn energy_kernel<'a>(
    depths: ProfileCol<'a>,
    positions: ProfileCol<'a>,
    cols: &'a [Col<'a>; 3],
) -> impl Fn(usize) -> ([f64; 1], Status) + Sync + 'a {
    move |i| {
        let [a, b, alpha] = kernel::row(cols, i);
        energy_sample(depths.at(i), positions.at(i), a, b, alpha)
    }
}

/// Batch kernel of [`centroid_sample`].
pub fn centroid_kernel<'a>(depths: ProfileCol<'a>, positions: ProfileCol<'a>) -> impl Fn(usize) -> ([f64; 3], Status) + Sync + 'a {
    move |i| centroid_sample(depths.at(i), positions.at(i))
}

/// Batch kernel of [`contact_point_sample`]; `cols` = [width, a, b].
pub fn contact_point_kernel<'a>(
    depths: ProfileCol<'a>,
    positions: ProfileCol<'a>,
    face: Face,
    cols: &'a [Col<'a>; 3],
) -> impl Fn(usize) -> ([f64; 2], Status) + Sync + 'a {
    move |i| {
        let [width, a, b] = kernel::row(cols, i);
        contact_point_sample(depths.at(i), positions.at(i), face, width, a, b)
    }
}
