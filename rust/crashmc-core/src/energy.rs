//! The generalized CRASH3 energy method (MODEL.md §4): dissipated energy and force direction
//! in; ΔV, impulse and (given the approach angle) pre- and post-impact speeds out.

use crate::batch::{self, Col, Group};
use crate::geometry::{collision_matrix, cross, from_direction, perp, rotate, InverseMasses, Vec2};
use crate::lanes::{F64x8, Real};
use num_traits::Zero;
use crate::status::{self, check, Invalid, Status};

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
fn obviously_valid<T: Real>(inp: &EnergyInput<T>, contact: Contact) -> T::Mask {
    let finite = inp.all_finite();
    let zero = T::zero();
    let e_ok = match contact {
        Contact::Pinned => inp.e.ge(zero) & inp.e.lt(T::one()),
        Contact::Sideswipe => T::mask(true),
    };
    finite & e_ok & inp.m1.gt(zero) & inp.m2.gt(zero) & inp.k1.gt(zero) & inp.k2.gt(zero) & inp.energy.ge(zero)
}

/// sin and cos of the two angles of a sample, computed once and shared with callers that
/// need them too (crash3's force-angle corrections).
#[derive(Clone, Copy, Debug)]
pub struct Trig<T = f64> {
    /// sin theta, cos theta
    pub st: T,
    pub ct: T,
    /// sin theta_e, cos theta_e
    pub se: T,
    pub ce: T,
}

impl<T: Real> Trig<T> {
    #[inline(always)]
    pub fn new(theta: T, theta_e: T) -> Self {
        let (st, ct) = theta.sin_cos();
        let (se, ce) = theta_e.sin_cos();
        Trig { st, ct, se, ce }
    }

    /// |sin theta| is too small to recover the pre-impact speeds (§4, §10).
    #[inline(always)]
    pub(crate) fn singular(&self) -> T::Mask {
        !self.st.abs().ge(T::splat(SIN_THETA_MIN))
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
    let out = physics(inp, contact, trig);
    if trig.singular() {
        return (without_speeds(out, true), Status::SingularHeading);
    }
    let status = if out.v1 < 0.0 || out.v2 < 0.0 { Status::NegativeSpeed } else { Status::Ok };
    (out, status)
}

/// `out` with the outputs that need the pre-impact speeds set to NaN where `singular`.
#[inline(always)]
pub(crate) fn without_speeds<T: Real>(out: EnergyOutput<T>, singular: T::Mask) -> EnergyOutput<T> {
    let nan = T::splat(f64::NAN);
    let keep = |x| T::select(singular, nan, x);
    EnergyOutput {
        v1: keep(out.v1),
        v2: keep(out.v2),
        v1x_after: keep(out.v1x_after),
        v1y_after: keep(out.v1y_after),
        v2x_after: keep(out.v2x_after),
        v2y_after: keep(out.v2y_after),
        ..out
    }
}

/// The arithmetic of §4 for one sample or one lane group, every output computed (the
/// pre-impact speeds also where [`Trig::singular`] leaves them undetermined).
#[inline(always)]
pub(crate) fn physics<T: Real>(inp: &EnergyInput<T>, contact: Contact, trig: &Trig<T>) -> EnergyOutput<T> {
    let (i1, i2) = (inp.m1 * inp.k1 * inp.k1, inp.m2 * inp.k2 * inp.k2);
    let inv = InverseMasses::new(inp.m1, inp.m2, i1, i2);
    let Trig { st, ct, se, ce } = *trig;
    let f = from_direction(se, ce);
    let r1 = Vec2::new(inp.x1, inp.y1);
    let r2 = rotate(st, ct, &Vec2::new(inp.x2, inp.y2));

    let h1 = cross(&r1, &f);
    let h2 = -cross(&r2, &f);
    let gamma1 = inp.k1 * inp.k1 / (inp.k1 * inp.k1 + h1 * h1);
    let gamma2 = inp.k2 * inp.k2 / (inp.k2 * inp.k2 + h2 * h2);
    // 1/M_eq,i = 1/(gamma_i m_i) = 1/m_i + h_i²/I_i, and M_eff = 1/(1/M_eq,1 + 1/M_eq,2) (§4):
    // multiplies where the ratios would each cost a divide.
    let (inv_meq1, inv_meq2) = (inv.m1 + h1 * h1 * inv.i1, inv.m2 + h2 * h2 * inv.i2);
    let m_eff = (inv_meq1 + inv_meq2).rdiv(1.0);

    let (s_before, s_after, sep) = match contact {
        Contact::Pinned => {
            let s_before = (inp.energy * 2.0 / (m_eff * (inp.e * inp.e).rsub(1.0))).sqrt();
            (s_before, -inp.e * s_before, f * (inp.e * s_before))
        }
        Contact::Sideswipe => {
            let sep = Vec2::new(inp.separation_vx, inp.separation_vy);
            let s_after = -f.dot(&sep);
            ((inp.energy * 2.0 / m_eff + s_after * s_after).sqrt(), s_after, sep)
        }
    };
    let p = m_eff * (s_before - s_after);
    let j = f * p;
    let k = collision_matrix(&inv, &r1, &r2);
    let u = sep - k * j;
    let dw1 = cross(&r1, &j) * inv.i1;
    let dw2 = -cross(&r2, &j) * inv.i2;

    // V1 - V2 = u_before - omega1 perp(r1) + omega2 perp(r2) = (v2 sin θ, v1 - v2 cos θ).
    let q = u - perp(&r1) * inp.omega1 + perp(&r2) * inp.omega2;
    let v2 = q.x / st;
    let v1 = q.y + v2 * ct;
    let v1a = Vec2::new(T::zero(), v1) + j * inv.m1;
    let v2a = Vec2::new(-st, ct) * v2 - j * inv.m2;
    let (delta_v1p, delta_v2p) = (p * inv_meq1, p * inv_meq2);
    EnergyOutput {
        v1,
        v2,
        v1x_after: v1a.x,
        v1y_after: v1a.y,
        v2x_after: v2a.x,
        v2y_after: v2a.y,
        omega1_after: inp.omega1 + dw1,
        omega2_after: inp.omega2 + dw2,
        delta_v1: p * inv.m1,
        delta_v2: p * inv.m2,
        delta_v1p,
        delta_v2p,
        delta_v1_omega: gamma1.rsub(1.0) * delta_v1p,
        delta_v2_omega: gamma2.rsub(1.0) * delta_v2p,
        closing_speed_before: s_before,
        closing_speed_after: s_after,
        closing_vx: u.x,
        closing_vy: u.y,
        separation_vx: sep.x,
        separation_vy: sep.y,
        h1,
        h2,
        gamma1,
        gamma2,
        m_eff,
        impulse: p,
        pdof_x: inp.theta_e - core::f64::consts::FRAC_PI_2,
        energy_loss: inp.energy,
    }
}

/// The batch kernel over input columns in [`EnergyInput::NAMES`] order: [`solve`] per
/// sample, and [`physics`] on lane groups.
#[derive(Clone, Copy)]
pub struct Kernel<'a> {
    cols: &'a [Col<'a>; EnergyInput::LEN],
    contact: Contact,
}

impl batch::Kernel<{ EnergyOutput::LEN }> for Kernel<'_> {
    const LANES: bool = true;

    #[inline(always)]
    fn sample(&self, i: usize) -> ([f64; EnergyOutput::LEN], Status) {
        let (o, s) = solve(&EnergyInput::from_array(&batch::row(self.cols, i)), self.contact);
        (o.to_array(), s)
    }

    #[inline(always)]
    fn group(&self, i: usize, g: &mut Group<{ EnergyOutput::LEN }>) {
        let inp = EnergyInput::from_array(&batch::row_lanes(self.cols, i));
        let trig = Trig::new(inp.theta, inp.theta_e);
        // The status rules of `solve_valid`, lane by lane; invalid lanes go to `solve`.
        let valid = obviously_valid(&inp, self.contact);
        let singular = trig.singular();
        let out = without_speeds(physics(&inp, self.contact, &trig), singular);
        let negative = out.v1.lt(F64x8::zero()) | out.v2.lt(F64x8::zero());
        out.write_to(&mut g.out);
        // The overflow guard: full results all finite, singular ones never infinite.
        let (finite, no_inf) = status::overflow_masks(&g.out);
        g.status = status::lane_codes(&[(singular, Status::SingularHeading), (negative, Status::NegativeSpeed)]);
        g.done = valid & ((!singular & finite) | (singular & no_inf));
    }
}

/// The batch kernel for `cols` in [`EnergyInput::NAMES`] order. Drive it with [`batch::run`]
/// or [`batch::run_into`].
pub fn kernel<'a>(cols: &'a [Col<'a>; EnergyInput::LEN], contact: Contact) -> Kernel<'a> {
    Kernel { cols, contact }
}
