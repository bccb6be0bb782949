//! Brach's planar impulse-momentum method (docs/model.md §3): pre-impact motion, geometry,
//! restitution and an impulse ratio in; post-impact motion, ΔV, energy loss and PDOF out.

use crate::kernel::status::{self, check, Invalid, Status};
use crate::kernel::{self, Col, Group};
use crate::physics::geometry::{
    barrier, collision_matrix, cross, finite_mass, from_direction, kinetic_energy, point_velocity, rotate, solve2, InverseMasses, Vec2,
};
use crate::simd::fastmath::FastTrig;
use crate::simd::lanes::{F64x8, Real};
use num_traits::Zero;

/// Energy loss below `-ENERGY_RTOL * T_before` counts as energy created (§3); the slack
/// absorbs round-off for the energy-conserving limit e = 1, mu = 0.
pub const ENERGY_RTOL: f64 = 1e-12;

/// How the impulse ratio mu = J_t / J_n is given (§3). The value itself is the `ratio` column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RatioMode {
    /// `ratio` is f in [0, 1]: mu = f mu0 (f = 1: common velocity, no sliding).
    FractionOfCritical,
    /// `ratio` is an absolute signed mu.
    Absolute,
    /// `ratio` is the inter-vehicle friction limit mu_max ≥ 0: mu = mu0 clipped to ±mu_max.
    FrictionLimit,
}

impl RatioMode {
    /// The argument name of `ratio` in this mode (used in error messages).
    pub const fn arg(self) -> &'static str {
        match self {
            RatioMode::FractionOfCritical => "mu_frac",
            RatioMode::Absolute => "mu",
            RatioMode::FrictionLimit => "mu_max",
        }
    }
}

record! {
    /// Inputs of one momentum-method sample, SI, impact frame of §1.
    pub struct MomentumInput {
        /// masses (kg)
        m1, m2,
        /// yaw radii of gyration (m)
        k1, k2,
        /// contact point in each body frame (m)
        x1, y1, x2, y2,
        /// vehicle 2's heading, CCW from vehicle 1's (rad)
        theta,
        /// pre-impact speeds along the headings, signed (m/s)
        v1, v2,
        /// pre-impact yaw rates, CCW positive (rad/s)
        omega1, omega2,
        /// orientation of the n-t axes (rad): n = (sin, -cos)
        theta_n,
        /// restitution along n
        e,
        /// impulse ratio, read according to the call's [`RatioMode`]
        ratio,
    }
}

record! {
    /// Outputs of one momentum-method sample (§3), SI.
    pub struct MomentumOutput {
        v1x_after, v1y_after, v2x_after, v2y_after,
        omega1_after, omega2_after,
        /// |J| / m_i (m/s)
        delta_v1, delta_v2,
        /// T_before - T_after (J)
        energy_loss,
        /// atan2(J_y, J_x): direction of the impulse on vehicle 1 from +x (rad)
        pdof_x,
        /// critical impulse ratio (no sliding)
        mu0,
        /// closing speeds along the impulse line, -(Ĵ·u) (m/s)
        closing_speed_before, closing_speed_after,
        /// closing velocity u_before (m/s)
        closing_vx, closing_vy,
        /// separation velocity u_after (m/s)
        separation_vx, separation_vy,
        /// impulse on vehicle 1 (N s), impact frame and n-t components
        impulse_x, impulse_y, impulse_n, impulse_t,
    }
}

/// Checks one sample's inputs (§10).
pub fn validate(inp: &MomentumInput, mode: RatioMode) -> Result<(), Invalid> {
    check::vehicles_and_contact(inp.m1, inp.m2, inp.k1, inp.k2, inp.x1, inp.y1, inp.x2, inp.y2, inp.theta)?;
    for (arg, v) in [("v1", inp.v1), ("v2", inp.v2), ("omega1", inp.omega1), ("omega2", inp.omega2), ("theta_n", inp.theta_n), ("e", inp.e)]
    {
        check::finite(arg, v)?;
    }
    check::unit_closed("e", inp.e)?;
    if inp.m2 == f64::INFINITY && (inp.v2 != 0.0 || inp.omega2 != 0.0) {
        let arg = if inp.v2 != 0.0 { "v2" } else { "omega2" };
        return Err(Invalid { arg, rule: "must be 0 for a rigid barrier (m2 = inf): it does not move" });
    }
    match mode {
        RatioMode::FractionOfCritical => {
            check::finite("mu_frac", inp.ratio)?;
            check::unit_closed("mu_frac", inp.ratio)
        }
        RatioMode::Absolute => check::finite("mu", inp.ratio),
        // +inf is a legitimate "no friction limit".
        RatioMode::FrictionLimit => {
            if inp.ratio >= 0.0 {
                Ok(())
            } else {
                Err(Invalid { arg: "mu_max", rule: "must be >= 0 (inf allowed)" })
            }
        }
    }
}

/// Branch-light test that [`validate`] would pass: the hot path evaluates every rule with
/// non-short-circuit `&`, and only failing samples pay for the detailed walk.
#[inline(always)]
fn obviously_valid<T: Real>(inp: &MomentumInput<T>, mode: RatioMode) -> T::Mask {
    // every input but the ratio (checked by mode below) finite
    let finite = MomentumInput { ratio: T::zero(), m2: finite_mass(inp.m2), ..*inp }.all_finite();
    let (r, zero) = (inp.ratio, T::zero());
    // a rigid barrier (m2 = +inf) stands still
    let is_zero = |v: T| v.le(zero) & v.ge(zero);
    let still = !barrier(inp.m2) | (is_zero(inp.v2) & is_zero(inp.omega2));
    let ratio_ok = match mode {
        RatioMode::FractionOfCritical => r.ge(zero) & r.le(T::one()),
        RatioMode::Absolute => r.is_finite(),
        RatioMode::FrictionLimit => r.ge(zero),
    };
    finite & still & ratio_ok & inp.m1.gt(zero) & inp.m2.gt(zero) & inp.k1.gt(zero) & inp.k2.gt(zero) & inp.e.ge(zero) & inp.e.le(T::one())
}

/// Solves one sample (§3), with the §10 overflow guard. Never panics.
#[inline]
pub fn solve(inp: &MomentumInput, mode: RatioMode) -> (MomentumOutput, Status) {
    let (out, status) = solve_unguarded(inp, mode);
    out.checked(status)
}

/// The quantities the status rules of §3 read.
struct Verdict<T> {
    un: T,
    jn: T,
    loss: T,
    t_before: T,
    t_after: T,
}

impl<T: Real> Verdict<T> {
    /// Energies that overflow f64 (speeds of 1e154 m/s and up) decide nothing about physics:
    /// that is the §10 overflow guard's INVALID_INPUT, not a non-physical impulse.
    #[inline(always)]
    fn energies_finite(&self) -> T::Mask {
        self.t_before.is_finite() & self.t_after.is_finite()
    }

    /// A pushing impulse that creates no energy. Written `!(a & b)` by callers, which also
    /// rejects NaN (e.g. mu0 undefined when Jc ⟂ n).
    #[inline(always)]
    fn physical(&self) -> T::Mask {
        self.jn.gt(T::zero()) & self.loss.ge(self.t_before * -ENERGY_RTOL)
    }
}

/// Solves one sample (§2-§3). Never panics; see [`Status`] for what each flag keeps.
#[inline]
fn solve_unguarded(inp: &MomentumInput, mode: RatioMode) -> (MomentumOutput, Status) {
    if !obviously_valid(inp, mode) && validate(inp, mode).is_err() {
        return (MomentumOutput::nan(), Status::InvalidInput);
    }
    let (out, v) = physics(inp, mode);
    let kept = MomentumOutput { closing_vx: out.closing_vx, closing_vy: out.closing_vy, ..MomentumOutput::nan() };
    if !(v.un < 0.0) {
        return (kept, Status::SeparatingContact);
    }
    if !v.energies_finite() {
        return (MomentumOutput::nan(), Status::InvalidInput);
    }
    if !v.physical() {
        return (MomentumOutput { mu0: out.mu0, ..kept }, Status::NonPhysicalImpulse);
    }
    (out, Status::Ok)
}

/// The arithmetic of §2-§3 for one sample or one lane group, every output computed whatever
/// the sample's status; [`solve_unguarded`] and [`Kernel::group`] apply the status rules.
#[inline(always)]
fn physics<T: FastTrig>(inp: &MomentumInput<T>, mode: RatioMode) -> (MomentumOutput<T>, Verdict<T>) {
    let (i1, i2) = (inp.m1 * inp.k1 * inp.k1, inp.m2 * inp.k2 * inp.k2);
    let (st, ct) = inp.theta.sin_cos();
    let r1 = Vec2::new(inp.x1, inp.y1);
    let r2 = rotate(st, ct, &Vec2::new(inp.x2, inp.y2));
    let vel1 = Vec2::new(T::zero(), inp.v1);
    let vel2 = Vec2::new(-st, ct) * inp.v2;
    let u = point_velocity(&vel1, inp.omega1, &r1) - point_velocity(&vel2, inp.omega2, &r2);

    let (sn, cn) = inp.theta_n.sin_cos();
    let n = from_direction(sn, cn);
    let t = Vec2::new(cn, sn);
    let un = n.dot(&u);
    let ut = t.dot(&u);
    let inv = InverseMasses::new(inp.m1, inp.m2, i1, i2);
    let k = collision_matrix(&inv, &r1, &r2);
    let one_e = inp.e + 1.0;

    // Critical impulse: also stops tangential sliding, K Jc = -(1+e) u_n n - u_t t.
    // K is symmetric positive definite, so the 2x2 system has one solution.
    let jc = solve2(&k, &(n * (-one_e * un) - t * ut));
    let mu0 = t.dot(&jc) / n.dot(&jc);

    let mu = match mode {
        RatioMode::FractionOfCritical => inp.ratio * mu0,
        RatioMode::Absolute => inp.ratio,
        RatioMode::FrictionLimit => T::select(mu0.abs().le(inp.ratio), mu0, inp.ratio.copysign(mu0)),
    };
    let d = n + t * mu;
    let jn = -one_e * un / n.dot(&(k * d));
    let j = d * jn;

    let v1a = vel1 + j * inv.m1;
    let v2a = vel2 - j * inv.m2;
    let w1a = inp.omega1 + cross(&r1, &j) * inv.i1;
    let w2a = inp.omega2 - cross(&r2, &j) * inv.i2;
    let sep = u + k * j;
    // A rigid barrier holds no kinetic energy: it stands still before and after (its 1/m2 = 0).
    let wall = barrier(inp.m2);
    let ke2 = |v: &Vec2<T>, w: T| T::select(wall, T::zero(), kinetic_energy(inp.m2, i2, v, w));
    let t_before = kinetic_energy(inp.m1, i1, &vel1, inp.omega1) + ke2(&vel2, inp.omega2);
    let t_after = kinetic_energy(inp.m1, i1, &v1a, w1a) + ke2(&v2a, w2a);
    let loss = t_before - t_after;
    // J = J_n d with d = n + mu t and n ⟂ t unit vectors, so |J| = J_n |d|, |d| = sqrt(1 + mu²):
    // unlike j.norm(), this cannot underflow for tiny impulses (found by hypothesis).
    let d_norm = (mu * mu + 1.0).sqrt();
    let d_norm = T::select(d_norm.is_finite(), d_norm, mu.abs());
    let jmag = jn * d_norm;
    let jhat = d / d_norm;
    let out = MomentumOutput {
        v1x_after: v1a.x,
        v1y_after: v1a.y,
        v2x_after: v2a.x,
        v2y_after: v2a.y,
        omega1_after: w1a,
        omega2_after: w2a,
        delta_v1: jmag * inv.m1,
        delta_v2: jmag * inv.m2,
        energy_loss: loss,
        pdof_x: j.y.atan2(j.x),
        mu0,
        closing_speed_before: -jhat.dot(&u),
        closing_speed_after: -jhat.dot(&sep),
        closing_vx: u.x,
        closing_vy: u.y,
        separation_vx: sep.x,
        separation_vy: sep.y,
        impulse_x: j.x,
        impulse_y: j.y,
        impulse_n: jn,
        impulse_t: jn * mu,
    };
    (out, Verdict { un, jn, loss, t_before, t_after })
}

/// The batch kernel over input columns in [`MomentumInput::NAMES`] order: [`solve`] per
/// sample, and [`physics`] on lane groups whose samples all come out OK.
#[derive(Clone, Copy)]
pub struct Kernel<'a> {
    cols: &'a [Col<'a>; MomentumInput::LEN],
    mode: RatioMode,
}

impl kernel::Kernel<{ MomentumOutput::LEN }> for Kernel<'_> {
    const LANES: bool = true;

    #[inline(always)]
    fn sample(&self, i: usize) -> ([f64; MomentumOutput::LEN], Status) {
        let (o, s) = solve(&MomentumInput::from_array(&kernel::row(self.cols, i)), self.mode);
        (o.to_array(), s)
    }

    #[inline(always)]
    fn group(&self, i: usize, g: &mut Group<{ MomentumOutput::LEN }>) {
        let inp = MomentumInput::from_array(&kernel::row_lanes(self.cols, i));
        let (out, v) = physics::<F64x8>(&inp, self.mode);
        // The status rules of `solve_unguarded`, lane by lane. Invalid inputs and overflowed
        // energies are left to the scalar `solve` (they need its error walk).
        let valid = obviously_valid(&inp, self.mode) & v.energies_finite();
        let colliding = v.un.lt(F64x8::zero());
        let physical = v.physical();
        let ok = valid & colliding & physical;
        let separating = valid & !colliding;
        let non_physical = valid & colliding & !physical;
        let nan = F64x8::splat(f64::NAN);
        let keep = |m, x| F64x8::select(m, x, nan);
        let flagged = separating | non_physical;
        MomentumOutput {
            closing_vx: keep(ok | flagged, out.closing_vx),
            closing_vy: keep(ok | flagged, out.closing_vy),
            mu0: keep(ok | non_physical, out.mu0),
            ..out.map(|x| keep(ok, x))
        }
        .write_to(&mut g.out);
        // The overflow guard: OK lanes all finite, flagged lanes never infinite.
        let (finite, no_inf) = status::overflow_masks(&g.out);
        g.status = status::lane_codes(&[(separating, Status::SeparatingContact), (non_physical, Status::NonPhysicalImpulse)]);
        g.done = (ok & finite) | (flagged & no_inf);
    }
}

/// The batch kernel for `cols` in [`MomentumInput::NAMES`] order. Drive it with
/// [`crate::batch::run`] or [`crate::batch::run_into`].
pub fn kernel<'a>(cols: &'a [Col<'a>; MomentumInput::LEN], mode: RatioMode) -> Kernel<'a> {
    Kernel { cols, mode }
}
