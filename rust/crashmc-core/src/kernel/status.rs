//! Per-sample status codes and input-validation errors (docs/model.md §10).

use crate::simd::lanes::{F64x8, M64x8, LANES};

/// Outcome of one sample. Stored as `u8` in batch results.
///
/// `Ok` and `NegativeSpeed` carry a full result; `SingularHeading` keeps everything that does
/// not depend on the undetermined speeds (ΔV, yaw rates, closing speeds) and NaNs the rest;
/// every other status NaNs the physics outputs (a few inputs-only quantities such as the closing
/// velocity of the momentum method stay, since they are well defined).
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Status {
    /// A valid, physical result.
    Ok = 0,
    /// An input is non-finite or out of range; every output is NaN.
    InvalidInput = 1,
    /// The contact points separate along n (u_n ≥ 0): there is no impact (§3).
    SeparatingContact = 2,
    /// Kinematic restitution with this impulse ratio gives a pulling normal impulse (J_n ≤ 0)
    /// or creates energy (§3); outputs that depend on the impulse are NaN.
    NonPhysicalImpulse = 3,
    /// |sin theta| is tiny: pre-impact speeds are undetermined (§4); ΔV stays valid.
    SingularHeading = 4,
    /// A recovered pre-impact speed is negative (§10): flagged, values kept.
    NegativeSpeed = 5,
    /// A crush profile has zero area, so the contact point is undefined (§6).
    ZeroCrushArea = 6,
    /// The force is (nearly) parallel to a crushed face: the tan² α correction explodes (§6).
    ForceParallelToFace = 7,
    /// The recovered speeds amplify closing-velocity errors by more than
    /// [`crate::physics::energy::AMPLIFICATION_MAX`] (near-collinear headings, §4): values kept, speeds
    /// not to be trusted; ΔV stays valid.
    IllConditioned = 8,
    /// The force on a crushed face comes from inside the vehicle (|α| > 90° from the face's
    /// normal, §6): the profile is on the wrong face or theta_e is wrong; energy-method
    /// outputs are NaN.
    ForceFromInside = 9,
    /// A force angle beyond [`crate::physics::crush::ALPHA_WARN`] (45°) from a face's normal, where the
    /// tan² α correction is outside CRASH3's range (§6): values kept, flagged.
    SteepForceAngle = 10,
}

impl Status {
    /// Every status, in code order.
    pub const ALL: [Status; 11] = [
        Status::Ok,
        Status::InvalidInput,
        Status::SeparatingContact,
        Status::NonPhysicalImpulse,
        Status::SingularHeading,
        Status::NegativeSpeed,
        Status::ZeroCrushArea,
        Status::ForceParallelToFace,
        Status::IllConditioned,
        Status::ForceFromInside,
        Status::SteepForceAngle,
    ];

    /// Statuses whose samples carry a full result (§10): OK and the flags that keep every
    /// value (NEGATIVE_SPEED, ILL_CONDITIONED, STEEP_FORCE_ANGLE).
    #[inline(always)]
    pub const fn is_valid(self) -> bool {
        matches!(self, Status::Ok | Status::NegativeSpeed | Status::IllConditioned | Status::SteepForceAngle)
    }

    /// snake_case name, as exposed to Python.
    pub const fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::InvalidInput => "invalid_input",
            Status::SeparatingContact => "separating_contact",
            Status::NonPhysicalImpulse => "non_physical_impulse",
            Status::SingularHeading => "singular_heading",
            Status::NegativeSpeed => "negative_speed",
            Status::ZeroCrushArea => "zero_crush_area",
            Status::ForceParallelToFace => "force_parallel_to_face",
            Status::IllConditioned => "ill_conditioned",
            Status::ForceFromInside => "force_from_inside",
            Status::SteepForceAngle => "steep_force_angle",
        }
    }
}

/// The lane form of [`overflow_guard`]'s tests over a lane group's outputs: (the lanes whose
/// outputs are all finite, which a full result needs; the lanes with no infinite output,
/// which a flagged result needs).
#[inline(always)]
#[allow(clippy::eq_op)] // x - x is the point: 0 or NaN
pub fn overflow_masks(out: &[F64x8]) -> (M64x8, M64x8) {
    use crate::simd::lanes::Real;
    // x - x is +0 for finite x and NaN for ±inf and NaN, so running sums of it are NaN exactly
    // in the lanes with a non-finite output: two vector operations an output, on four
    // independent chains (a class test and two mask blends an output had been 10% of the
    // crash3 kernel's time in `perf`). Four outputs a step: written one output at a time, the
    // loop was vectorized across the outputs, with a gather per lane group.
    let (quads, rest) = out.as_chunks::<4>();
    let mut sums = [F64x8::splat(0.0); 4];
    for q in quads {
        sums = core::array::from_fn(|j| sums[j] + (q[j] - q[j]));
    }
    for (s, o) in sums.iter_mut().zip(rest) {
        *s += *o - *o;
    }
    let finite = !((sums[0] + sums[1]) + (sums[2] + sums[3])).is_nan();
    if F64x8::all(finite) {
        return (finite, finite);
    }
    // Some lane has a NaN or infinite output (a flagged or invalid sample): tell them apart.
    let no_inf = |o: &F64x8| o.is_finite() | o.is_nan();
    let mut ok = [F64x8::mask(true); 4];
    for q in quads {
        ok = core::array::from_fn(|j| ok[j] & no_inf(&q[j]));
    }
    for (k, o) in ok.iter_mut().zip(rest) {
        *k = *k & no_inf(o);
    }
    (finite, (ok[0] & ok[1]) & (ok[2] & ok[3]))
}

/// The status code of each lane of a group: that of the first rule whose mask holds in the
/// lane, else [`Status::Ok`]. Blends, not a branch per lane (0.5 % fewer instructions in
/// the Monte Carlo run than the branches).
#[inline(always)]
pub fn lane_codes(rules: &[(M64x8, Status)]) -> [u8; LANES] {
    let mut code = [Status::Ok as u64; LANES];
    for &(m, s) in rules.iter().rev() {
        for (c, &m) in code.iter_mut().zip(&m.0) {
            *c = (m & s as u64) | (!m & *c);
        }
    }
    code.map(|c| c as u8)
}

/// The rule an overflowed sample breaks, for scalar calls' errors (see [`overflow_guard`]).
pub const OVERFLOW_RULE: &str = "too large or too close to 0: a result overflows float64 arithmetic";

/// §10 overflow guard: finite inputs whose magnitudes overflow f64 arithmetic (1e300 m/s,
/// 1e-300 m radii) give ±inf or NaN results, which are not answers. Such a sample becomes
/// INVALID_INPUT with every output NaN. A flagged status may leave outputs NaN on purpose,
/// but never infinite.
#[inline(always)]
pub fn overflow_guard<const O: usize>(out: [f64; O], status: Status) -> ([f64; O], Status) {
    // Non-short-circuit folds: branch-free, so the check vectorizes.
    let bad = if status.is_valid() {
        out.iter().fold(false, |b, v| b | !v.is_finite())
    } else {
        // INVALID_INPUT means every output NaN, whichever step of a solve set it.
        status == Status::InvalidInput || out.iter().fold(false, |b, v| b | v.is_infinite())
    };
    if bad {
        ([f64::NAN; O], Status::InvalidInput)
    } else {
        (out, status)
    }
}

/// [`overflow_guard`] for outputs whose column `at` is NaN by design in full results (the
/// speed consistency without a known speed, §4): that NaN is not an overflow.
#[inline(always)]
pub fn overflow_guard_nan_at<const O: usize>(mut out: [f64; O], status: Status, at: usize) -> ([f64; O], Status) {
    let kept = out[at];
    if kept.is_nan() {
        out[at] = 0.0;
    }
    let (mut out, status) = overflow_guard(out, status);
    if status != Status::InvalidInput {
        out[at] = kept;
    }
    (out, status)
}

/// [`overflow_masks`] for lane groups whose output `at` is NaN by design in full results.
#[inline(always)]
pub fn overflow_masks_nan_at(out: &mut [F64x8], at: usize) -> (M64x8, M64x8) {
    use crate::simd::lanes::Real;
    let kept = out[at];
    out[at] = F64x8::select(kept.is_nan(), F64x8::splat(0.0), kept);
    let masks = overflow_masks(out);
    out[at] = kept;
    masks
}

/// Why an input is invalid: the argument's name and the rule it breaks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Invalid {
    pub arg: &'static str,
    pub rule: &'static str,
}

/// Validation helpers: each returns `Err(Invalid)` naming the argument.
pub(crate) mod check {
    use super::Invalid;

    #[inline(always)]
    pub fn finite(arg: &'static str, v: f64) -> Result<(), Invalid> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(Invalid { arg, rule: "must be finite" })
        }
    }

    #[inline(always)]
    pub fn positive(arg: &'static str, v: f64) -> Result<(), Invalid> {
        // `v > 0` is false for NaN; +inf is caught separately for a precise message.
        if !(v > 0.0) {
            Err(Invalid { arg, rule: "must be finite and > 0" })
        } else if v == f64::INFINITY {
            Err(Invalid { arg, rule: "must be finite" })
        } else {
            Ok(())
        }
    }

    /// The rules every impact method shares: masses and radii of gyration finite and > 0
    /// (m2 = +inf: a rigid barrier), contact point and heading finite (§10).
    #[allow(clippy::too_many_arguments)]
    pub fn vehicles_and_contact(m1: f64, m2: f64, k1: f64, k2: f64, x1: f64, y1: f64, x2: f64, y2: f64, theta: f64) -> Result<(), Invalid> {
        positive("m1", m1)?;
        if m2 != f64::INFINITY {
            positive("m2", m2)?;
        }
        positive("k1", k1)?;
        positive("k2", k2)?;
        for (arg, v) in [("x1", x1), ("y1", y1), ("x2", x2), ("y2", y2), ("theta", theta)] {
            finite(arg, v)?;
        }
        Ok(())
    }

    #[inline(always)]
    pub fn non_negative(arg: &'static str, v: f64) -> Result<(), Invalid> {
        finite(arg, v)?;
        if v >= 0.0 {
            Ok(())
        } else {
            Err(Invalid { arg, rule: "must be >= 0" })
        }
    }

    #[inline(always)]
    pub fn unit_closed(arg: &'static str, v: f64) -> Result<(), Invalid> {
        if (0.0..=1.0).contains(&v) {
            Ok(())
        } else {
            Err(Invalid { arg, rule: "must be in [0, 1]" })
        }
    }

    #[inline(always)]
    pub fn unit_half_open(arg: &'static str, v: f64) -> Result<(), Invalid> {
        if (0.0..1.0).contains(&v) {
            Ok(())
        } else {
            Err(Invalid { arg, rule: "must be in [0, 1) (e = 1 leaves no energy to dissipate)" })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `overflow_masks` against its definition, lane by lane: for every output count up to 40
    /// (whole steps of four and every remainder) and every position, one ±inf or NaN
    /// among finite values, in one lane, and a NaN beside an infinity.
    #[test]
    fn overflow_masks_are_the_lanewise_tests() {
        let expect = |out: &[F64x8], l: usize| (out.iter().all(|o| o.0[l].is_finite()), !out.iter().any(|o| o.0[l].is_infinite()));
        let check = |out: &[F64x8]| {
            let (finite, no_inf) = overflow_masks(out);
            for l in 0..LANES {
                assert_eq!((finite.0[l] != 0, no_inf.0[l] != 0), expect(out, l), "lane {l} of {out:?}");
                assert!(finite.0[l] == 0 || finite.0[l] == u64::MAX);
                assert!(no_inf.0[l] == 0 || no_inf.0[l] == u64::MAX);
            }
        };
        let finite_values = |n: usize| -> Vec<F64x8> {
            (0..n).map(|k| F64x8(core::array::from_fn(|l| [0.0, -0.0, 1e300, -5e-324, 3.5][(k + l) % 5] * (k + 1) as f64))).collect()
        };
        for n in 0..=40 {
            check(&finite_values(n));
            for at in 0..n {
                for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, -f64::NAN] {
                    let mut out = finite_values(n);
                    out[at].0[at % LANES] = bad;
                    check(&out);
                    // and a NaN elsewhere in the same lane
                    out[(at + 1) % n].0[at % LANES] = f64::NAN;
                    check(&out);
                }
            }
        }
    }
}
