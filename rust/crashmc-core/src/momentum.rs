//! Brach's planar impulse-momentum method (MODEL.md §3): pre-impact motion, geometry,
//! restitution and an impulse ratio in; post-impact motion, ΔV, energy loss and PDOF out.

use crate::geometry::{collision_matrix, cross, from_direction, kinetic_energy, point_velocity, rotate, Vec2};
use crate::fastmath;
use crate::batch::{self, Col};
use crate::status::{check, Invalid, Status};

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
    for (arg, v) in [
        ("v1", inp.v1), ("v2", inp.v2), ("omega1", inp.omega1), ("omega2", inp.omega2),
        ("theta_n", inp.theta_n), ("e", inp.e),
    ] {
        check::finite(arg, v)?;
    }
    check::unit_closed("e", inp.e)?;
    match mode {
        RatioMode::FractionOfCritical => {
            check::finite("mu_frac", inp.ratio)?;
            check::unit_closed("mu_frac", inp.ratio)
        }
        RatioMode::Absolute => check::finite("mu", inp.ratio),
        // +inf is a legitimate "no friction limit".
        RatioMode::FrictionLimit => {
            if inp.ratio >= 0.0 { Ok(()) } else { Err(Invalid { arg: "mu_max", rule: "must be >= 0 (inf allowed)" }) }
        }
    }
}

/// Branch-light test that [`validate`] would pass: the hot path evaluates every rule with
/// non-short-circuit `&`, and only failing samples pay for the detailed walk.
#[inline(always)]
fn obviously_valid(inp: &MomentumInput, mode: RatioMode) -> bool {
    let a = inp.to_array();
    let mut finite = true;
    for v in &a[..MomentumInput::LEN - 1] {
        finite &= v.is_finite();
    }
    let r = inp.ratio;
    let ratio_ok = match mode {
        RatioMode::FractionOfCritical => (r >= 0.0) & (r <= 1.0),
        RatioMode::Absolute => r.is_finite(),
        RatioMode::FrictionLimit => r >= 0.0,
    };
    finite & ratio_ok & (inp.m1 > 0.0) & (inp.m2 > 0.0) & (inp.k1 > 0.0) & (inp.k2 > 0.0) & (inp.e >= 0.0) & (inp.e <= 1.0)
}

/// Solves one sample (§3), with the §10 overflow guard. Never panics.
#[inline]
pub fn solve(inp: &MomentumInput, mode: RatioMode) -> (MomentumOutput, Status) {
    let (out, status) = solve_unguarded(inp, mode);
    out.checked(status)
}

/// Solves one sample (§2-§3). Never panics; see [`Status`] for what each flag keeps.
#[inline]
fn solve_unguarded(inp: &MomentumInput, mode: RatioMode) -> (MomentumOutput, Status) {
    if !obviously_valid(inp, mode) && validate(inp, mode).is_err() {
        return (MomentumOutput::nan(), Status::InvalidInput);
    }
    let mut out = MomentumOutput::nan();
    let (i1, i2) = (inp.m1 * inp.k1 * inp.k1, inp.m2 * inp.k2 * inp.k2);
    let (st, ct) = fastmath::sin_cos(inp.theta);
    let r1 = Vec2::new(inp.x1, inp.y1);
    let r2 = rotate(st, ct, &Vec2::new(inp.x2, inp.y2));
    let vel1 = Vec2::new(0.0, inp.v1);
    let vel2 = Vec2::new(-st, ct) * inp.v2;
    let u = point_velocity(&vel1, inp.omega1, &r1) - point_velocity(&vel2, inp.omega2, &r2);
    out.closing_vx = u.x;
    out.closing_vy = u.y;

    let (sn, cn) = fastmath::sin_cos(inp.theta_n);
    let n = from_direction(sn, cn);
    let t = Vec2::new(cn, sn);
    let un = n.dot(&u);
    if !(un < 0.0) {
        return (out, Status::SeparatingContact);
    }
    let ut = t.dot(&u);
    let k = collision_matrix(inp.m1, inp.m2, i1, i2, &r1, &r2);
    let one_e = 1.0 + inp.e;

    // Critical impulse: also stops tangential sliding, K Jc = -(1+e) u_n n - u_t t.
    // K is symmetric positive definite, so the closed-form 2x2 inverse exists.
    let k_inv = k.try_inverse().unwrap_or(nalgebra::Matrix2::from_element(f64::NAN));
    let jc = k_inv * (n * (-one_e * un) - t * ut);
    let mu0 = t.dot(&jc) / n.dot(&jc);
    out.mu0 = mu0;

    let mu = match mode {
        RatioMode::FractionOfCritical => inp.ratio * mu0,
        RatioMode::Absolute => inp.ratio,
        RatioMode::FrictionLimit => {
            if mu0.abs() <= inp.ratio { mu0 } else { inp.ratio.copysign(mu0) }
        }
    };
    let d = n + t * mu;
    let jn = -one_e * un / n.dot(&(k * d));
    let j = d * jn;

    let v1a = vel1 + j / inp.m1;
    let v2a = vel2 - j / inp.m2;
    let w1a = inp.omega1 + cross(&r1, &j) / i1;
    let w2a = inp.omega2 - cross(&r2, &j) / i2;
    let sep = u + k * j;
    let t_before = kinetic_energy(inp.m1, i1, &vel1, inp.omega1) + kinetic_energy(inp.m2, i2, &vel2, inp.omega2);
    let t_after = kinetic_energy(inp.m1, i1, &v1a, w1a) + kinetic_energy(inp.m2, i2, &v2a, w2a);
    let loss = t_before - t_after;
    // Energies that overflow f64 (speeds of 1e154 m/s and up) decide nothing about physics:
    // that is the §10 overflow guard's INVALID_INPUT, not a non-physical impulse.
    if !(t_before.is_finite() && t_after.is_finite()) {
        return (MomentumOutput::nan(), Status::InvalidInput);
    }
    // `!(a && b)` also rejects NaN (e.g. mu0 undefined when Jc ⟂ n).
    if !(jn > 0.0 && loss >= -ENERGY_RTOL * t_before) {
        return (out, Status::NonPhysicalImpulse);
    }
    // J = J_n d with d = n + mu t and n ⟂ t unit vectors, so |J| = J_n |d|, |d| = sqrt(1 + mu²):
    // unlike j.norm(), this cannot underflow for tiny impulses (found by hypothesis).
    let d_norm = match (1.0 + mu * mu).sqrt() {
        x if x.is_finite() => x,
        _ => mu.abs(),
    };
    let jmag = jn * d_norm;
    let jhat = d / d_norm;
    out.v1x_after = v1a.x;
    out.v1y_after = v1a.y;
    out.v2x_after = v2a.x;
    out.v2y_after = v2a.y;
    out.omega1_after = w1a;
    out.omega2_after = w2a;
    out.delta_v1 = jmag / inp.m1;
    out.delta_v2 = jmag / inp.m2;
    out.energy_loss = loss;
    out.pdof_x = fastmath::atan2(j.y, j.x);
    out.closing_speed_before = -jhat.dot(&u);
    out.closing_speed_after = -jhat.dot(&sep);
    out.separation_vx = sep.x;
    out.separation_vy = sep.y;
    out.impulse_x = j.x;
    out.impulse_y = j.y;
    out.impulse_n = jn;
    out.impulse_t = jn * mu;
    (out, Status::Ok)
}

/// The batch kernel: sample `i` of input columns in [`MomentumInput::NAMES`] order, solved by
/// [`solve`]. Drive it with [`batch::run`] or [`batch::run_into`].
pub fn kernel<'a>(cols: &'a [Col<'a>; MomentumInput::LEN], mode: RatioMode) -> impl Fn(usize) -> ([f64; MomentumOutput::LEN], Status) + Sync + 'a {
    move |i| {
        let (o, s) = solve(&MomentumInput::from_array(&batch::row(cols, i)), mode);
        (o.to_array(), s)
    }
}
