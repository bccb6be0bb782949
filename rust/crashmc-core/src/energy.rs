//! The generalized CRASH3 energy method (MODEL.md §4): dissipated energy and force direction
//! in; ΔV, impulse and (given the approach angle) pre- and post-impact speeds out.

use crate::geometry::{collision_matrix, cross, from_direction, perp, rotate, Vec2};
use crate::fastmath;
use crate::batch::{self, Col};
use crate::status::{check, Invalid, Status};

/// |sin theta| below this leaves the pre-impact speeds undetermined (§4, §10).
pub const SIN_THETA_MIN: f64 = 1e-9;

/// Pinned joint with restitution e, or sideswipe with a given separation velocity (§4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Contact {
    /// u_after = e s_before f (no sliding); uses the `e` column.
    Pinned,
    /// u_after = (separation_vx, separation_vy) is given (sliding); `e` is not used.
    Sideswipe,
}

record! {
    /// Inputs of one energy-method sample, SI, impact frame of §1.
    pub struct EnergyInput {
        m1, m2, k1, k2, x1, y1, x2, y2,
        /// vehicle 2's heading, CCW from vehicle 1's (rad)
        theta,
        /// energy dissipated in crush (J)
        energy,
        /// direction the force on vehicle 1 comes from, CCW from its heading (rad)
        theta_e,
        /// restitution (pinned contact)
        e,
        /// separation velocity u_after (sideswipe contact, m/s)
        separation_vx, separation_vy,
        /// known pre-impact yaw rates (rad/s)
        omega1, omega2,
    }
}

record! {
    /// Outputs of one energy-method sample (§4), SI.
    pub struct EnergyOutput {
        /// recovered pre-impact speeds along the headings (m/s)
        v1, v2,
        v1x_after, v1y_after, v2x_after, v2y_after, omega1_after, omega2_after,
        /// CG velocity changes p / m_i (m/s)
        delta_v1, delta_v2,
        /// velocity changes of each vehicle's point P along the force, p / M_eq,i (m/s)
        delta_v1p, delta_v2p,
        /// rotational parts (1 - gamma_i) ΔV_iP (m/s)
        delta_v1_omega, delta_v2_omega,
        closing_speed_before, closing_speed_after,
        closing_vx, closing_vy, separation_vx, separation_vy,
        /// signed moment arms (m), gamma_i = k²/(k² + h²), M_eff (kg)
        h1, h2, gamma1, gamma2, m_eff,
        /// impulse magnitude p (N s)
        impulse,
        /// theta_e - 90° (rad)
        pdof_x,
        /// the dissipated energy (J), echoed for side-by-side comparison with §3
        energy_loss,
    }
}

/// Checks one sample's inputs (§10).
pub fn validate(inp: &EnergyInput, contact: Contact) -> Result<(), Invalid> {
    check::vehicles_and_contact(inp.m1, inp.m2, inp.k1, inp.k2, inp.x1, inp.y1, inp.x2, inp.y2, inp.theta)?;
    for (arg, v) in [("theta_e", inp.theta_e), ("omega1", inp.omega1), ("omega2", inp.omega2)] {
        check::finite(arg, v)?;
    }
    check::non_negative("energy", inp.energy)?;
    match contact {
        Contact::Pinned => check::unit_half_open("e", inp.e),
        Contact::Sideswipe => {
            check::finite("separation_vx", inp.separation_vx)?;
            check::finite("separation_vy", inp.separation_vy)
        }
    }
}

/// Branch-light test that [`validate`] would pass (see `momentum::obviously_valid`).
#[inline(always)]
fn obviously_valid(inp: &EnergyInput, contact: Contact) -> bool {
    let mut finite = true;
    for v in inp.to_array() {
        finite &= v.is_finite();
    }
    let e_ok = match contact {
        Contact::Pinned => (inp.e >= 0.0) & (inp.e < 1.0),
        Contact::Sideswipe => true,
    };
    finite & e_ok & (inp.m1 > 0.0) & (inp.m2 > 0.0) & (inp.k1 > 0.0) & (inp.k2 > 0.0) & (inp.energy >= 0.0)
}

/// sin and cos of the two angles of a sample, computed once and shared with callers that
/// need them too (crash3's force-angle corrections).
#[derive(Clone, Copy, Debug)]
pub struct Trig {
    /// sin theta, cos theta
    pub st: f64,
    pub ct: f64,
    /// sin theta_e, cos theta_e
    pub se: f64,
    pub ce: f64,
}

impl Trig {
    #[inline(always)]
    pub fn new(theta: f64, theta_e: f64) -> Self {
        let (st, ct) = fastmath::sin_cos(theta);
        let (se, ce) = fastmath::sin_cos(theta_e);
        Trig { st, ct, se, ce }
    }
}

/// Solves one sample (§4), with the §10 overflow guard. Never panics; see [`Status`] for what
/// each flag keeps.
#[inline]
pub fn solve(inp: &EnergyInput, contact: Contact) -> (EnergyOutput, Status) {
    if !obviously_valid(inp, contact) && validate(inp, contact).is_err() {
        return (EnergyOutput::nan(), Status::InvalidInput);
    }
    let (out, status) = solve_valid(inp, contact, &Trig::new(inp.theta, inp.theta_e));
    out.checked(status)
}

/// [`solve`] for inputs that passed [`validate`], with their angles' trig values precomputed.
/// Without the overflow guard: the caller guards its own outputs (crash3 guards its crush and
/// energy outputs in one pass).
#[inline]
pub fn solve_valid(inp: &EnergyInput, contact: Contact, trig: &Trig) -> (EnergyOutput, Status) {
    let (i1, i2) = (inp.m1 * inp.k1 * inp.k1, inp.m2 * inp.k2 * inp.k2);
    let Trig { st, ct, se, ce } = *trig;
    let f = from_direction(se, ce);
    let r1 = Vec2::new(inp.x1, inp.y1);
    let r2 = rotate(st, ct, &Vec2::new(inp.x2, inp.y2));

    let h1 = cross(&r1, &f);
    let h2 = -cross(&r2, &f);
    let gamma1 = inp.k1 * inp.k1 / (inp.k1 * inp.k1 + h1 * h1);
    let gamma2 = inp.k2 * inp.k2 / (inp.k2 * inp.k2 + h2 * h2);
    let (meq1, meq2) = (gamma1 * inp.m1, gamma2 * inp.m2);
    let m_eff = meq1 * meq2 / (meq1 + meq2);

    let (s_before, s_after, sep) = match contact {
        Contact::Pinned => {
            let s_before = (2.0 * inp.energy / (m_eff * (1.0 - inp.e * inp.e))).sqrt();
            (s_before, -inp.e * s_before, f * (inp.e * s_before))
        }
        Contact::Sideswipe => {
            let sep = Vec2::new(inp.separation_vx, inp.separation_vy);
            let s_after = -f.dot(&sep);
            ((2.0 * inp.energy / m_eff + s_after * s_after).sqrt(), s_after, sep)
        }
    };
    let p = m_eff * (s_before - s_after);
    let j = f * p;
    let k = collision_matrix(inp.m1, inp.m2, i1, i2, &r1, &r2);
    let u = sep - k * j;
    let dw1 = cross(&r1, &j) / i1;
    let dw2 = -cross(&r2, &j) / i2;

    let mut out = EnergyOutput {
        delta_v1: p / inp.m1,
        delta_v2: p / inp.m2,
        delta_v1p: p / meq1,
        delta_v2p: p / meq2,
        delta_v1_omega: (1.0 - gamma1) * p / meq1,
        delta_v2_omega: (1.0 - gamma2) * p / meq2,
        closing_speed_before: s_before,
        closing_speed_after: s_after,
        closing_vx: u.x,
        closing_vy: u.y,
        separation_vx: sep.x,
        separation_vy: sep.y,
        omega1_after: inp.omega1 + dw1,
        omega2_after: inp.omega2 + dw2,
        h1,
        h2,
        gamma1,
        gamma2,
        m_eff,
        impulse: p,
        pdof_x: inp.theta_e - core::f64::consts::FRAC_PI_2,
        energy_loss: inp.energy,
        ..EnergyOutput::nan()
    };
    if !(st.abs() >= SIN_THETA_MIN) {
        return (out, Status::SingularHeading);
    }
    // V1 - V2 = u_before - omega1 perp(r1) + omega2 perp(r2) = (v2 sin θ, v1 - v2 cos θ).
    let q = u - perp(&r1) * inp.omega1 + perp(&r2) * inp.omega2;
    let v2 = q.x / st;
    let v1 = q.y + v2 * ct;
    let v1a = Vec2::new(0.0, v1) + j / inp.m1;
    let v2a = Vec2::new(-st, ct) * v2 - j / inp.m2;
    out.v1 = v1;
    out.v2 = v2;
    out.v1x_after = v1a.x;
    out.v1y_after = v1a.y;
    out.v2x_after = v2a.x;
    out.v2y_after = v2a.y;
    let status = if v1 < 0.0 || v2 < 0.0 { Status::NegativeSpeed } else { Status::Ok };
    (out, status)
}

/// The batch kernel: sample `i` of input columns in [`EnergyInput::NAMES`] order, solved by
/// [`solve`]. Drive it with [`batch::run`] or [`batch::run_into`].
pub fn kernel<'a>(cols: &'a [Col<'a>; EnergyInput::LEN], contact: Contact) -> impl Fn(usize) -> ([f64; EnergyOutput::LEN], Status) + Sync + 'a {
    move |i| {
        let (o, s) = solve(&EnergyInput::from_array(&batch::row(cols, i)), contact);
        (o.to_array(), s)
    }
}
