//! The generalized CRASH3 energy method (docs/model.md §4): dissipated energy and force direction
//! in; ΔV, impulse and (given the approach angle) pre- and post-impact speeds out.

use crate::kernel::status::{self, check, Invalid, Status};
use crate::kernel::{self, Col, Group};
use crate::physics::geometry::{barrier, collision_matrix, cross, finite_mass, from_direction, perp, rotate, InverseMasses, Vec2};
use crate::simd::fastmath::FastTrig;
use crate::simd::lanes::{F64x8, Real};
use num_traits::Zero;

/// |sin theta| below this leaves the pre-impact speeds undetermined (§4, §10); with one known
/// speed, the same bound applies to the denominator of the other speed (§4).
pub const SIN_THETA_MIN: f64 = 1e-9;

/// Speeds whose [`EnergyOutput::speed_amplification`] exceeds this are flagged
/// [`Status::IllConditioned`] (§4): a closing-velocity error δu then moves a speed by more
/// than 5 |δu|. With both speeds unknown it is reached within 16.3° of collinear headings.
pub const AMPLIFICATION_MAX: f64 = 5.0;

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
        /// a known pre-impact speed of vehicle 1 or of vehicle 2 (m/s; NaN = unknown, at most
        /// one known): the other speed then follows from the closing speed along f (§4)
        known_v1, known_v2,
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
        /// |∂(v1, v2)/∂u_before|: how much an error in the closing velocity is amplified in the
        /// recovered speeds (§4); sqrt(1 + |cos θ|)/|sin θ| with both speeds unknown,
        /// 1/|cos(θ_E − θ)| with v1 known, 1/|cos θ_E| with v2 known
        speed_amplification,
        /// the known speed less the two-equation solution's (m/s), where both are determined
        /// (§4 consistency check); NaN without a known speed or at a singular heading
        speed_consistency,
    }
}

/// Checks one sample's inputs (§10).
pub fn validate(inp: &EnergyInput, contact: Contact) -> Result<(), Invalid> {
    check::vehicles_and_contact(inp.m1, inp.m2, inp.k1, inp.k2, inp.x1, inp.y1, inp.x2, inp.y2, inp.theta)?;
    for (arg, v) in [("theta_e", inp.theta_e), ("omega1", inp.omega1), ("omega2", inp.omega2)] {
        check::finite(arg, v)?;
    }
    check::non_negative("energy", inp.energy)?;
    for (arg, v) in [("known_v1", inp.known_v1), ("known_v2", inp.known_v2)] {
        if v.is_infinite() {
            return Err(Invalid { arg, rule: "must be finite (or NaN: unknown)" });
        }
    }
    if inp.known_v1.is_finite() && inp.known_v2.is_finite() {
        return Err(Invalid { arg: "known_v2", rule: "give at most one known speed (v1 or v2)" });
    }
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
    // The known speeds may be NaN (unknown): finite, or NaN, and not both known.
    let zero = T::zero();
    let finite = EnergyInput { known_v1: zero, known_v2: zero, m2: finite_mass(inp.m2), ..*inp }.all_finite();
    let (k1, k2) = (inp.known_v1, inp.known_v2);
    let known_ok = !(k1.is_finite() & k2.is_finite()) & (k1.is_finite() | k1.is_nan()) & (k2.is_finite() | k2.is_nan());
    let e_ok = match contact {
        Contact::Pinned => inp.e.ge(zero) & inp.e.lt(T::one()),
        Contact::Sideswipe => T::mask(true),
    };
    finite & known_ok & e_ok & inp.m1.gt(zero) & inp.m2.gt(zero) & inp.k1.gt(zero) & inp.k2.gt(zero) & inp.energy.ge(zero)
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

impl<T: FastTrig> Trig<T> {
    #[inline(always)]
    pub fn new(theta: T, theta_e: T) -> Self {
        let (st, ct) = theta.sin_cos();
        let (se, ce) = theta_e.sin_cos();
        Trig { st, ct, se, ce }
    }
}

/// How well a sample's pre-impact speeds are determined (§4): undetermined (`singular`), or
/// determined but amplifying closing-velocity errors beyond [`AMPLIFICATION_MAX`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct Conditioning<M> {
    pub singular: M,
    pub ill: M,
}

impl<T: Real> EnergyOutput<T> {
    /// The conditioning flags of this result's speeds.
    #[inline(always)]
    pub(crate) fn conditioning(&self, denominator: T) -> Conditioning<T::Mask> {
        let singular = !denominator.abs().ge(T::splat(SIN_THETA_MIN));
        Conditioning { singular, ill: !singular & self.speed_amplification.gt(T::splat(AMPLIFICATION_MAX)) }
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
    let (a, status) = status::overflow_guard_nan_at(out.to_array(), status, CONSISTENCY);
    (EnergyOutput::from_array(&a), status)
}

/// The outputs that depend on the recovered pre-impact speeds (§4): unreliable where the
/// status is ILL_CONDITIONED, NaN where it is SINGULAR_HEADING.
pub const SPEED_OUTPUTS: [&str; 7] = ["v1", "v2", "v1x_after", "v1y_after", "v2x_after", "v2y_after", "speed_consistency"];

/// The column of [`EnergyOutput::speed_consistency`], NaN by design without a known speed.
pub const CONSISTENCY: usize = EnergyOutput::LEN - 1;

/// [`solve`] for inputs that passed [`validate`], with their angles' trig values precomputed.
/// Without the overflow guard: the caller guards its own outputs (crash3 guards its crush and
/// energy outputs in one pass).
#[inline]
pub fn solve_valid(inp: &EnergyInput, contact: Contact, trig: &Trig) -> (EnergyOutput, Status) {
    let (out, cond) = physics(inp, contact, trig);
    if cond.singular {
        return (without_speeds(out, true), Status::SingularHeading);
    }
    let status = if cond.ill {
        Status::IllConditioned
    } else if out.v1 < 0.0 || out.v2 < 0.0 {
        Status::NegativeSpeed
    } else {
        Status::Ok
    };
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
        speed_amplification: keep(out.speed_amplification),
        ..out
    }
}

/// The arithmetic of §4 for one sample or one lane group, every output computed (the
/// pre-impact speeds also where the conditioning says they are undetermined), and the
/// speeds' conditioning.
#[inline(always)]
pub(crate) fn physics<T: Real>(inp: &EnergyInput<T>, contact: Contact, trig: &Trig<T>) -> (EnergyOutput<T>, Conditioning<T::Mask>) {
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

    // V1 - V2 = u_before - omega1 perp(r1) + omega2 perp(r2) = v1 (0, 1) - v2 d2 with vehicle
    // 2's heading d2 = (-sin θ, cos θ): two equations, v2 = q_x / sin θ, v1 = q_y + v2 cos θ.
    let q = u - perp(&r1) * inp.omega1 + perp(&r2) * inp.omega2;
    let v2_solved = q.x / st;
    let v1_solved = q.y + v2_solved * ct;
    // With one speed known, the f-component alone, f·q = v1 f_y - v2 f·d2, gives the other.
    let (fq, fd2) = (f.dot(&q), f.y * ct - f.x * st);
    let (known1, given2) = (inp.known_v1.is_finite(), inp.known_v2.is_finite());
    // A rigid barrier does not move: its speed is known to be 0 unless one is given.
    let still = barrier(inp.m2) & !known1 & !given2;
    let known2 = given2 | still;
    let known_v2 = T::select(still, T::zero(), inp.known_v2);
    let v1_from_v2 = (fq + known_v2 * fd2) / f.y;
    let v2_from_v1 = (inp.known_v1 * f.y - fq) / fd2;
    let v1 = T::select(known1, inp.known_v1, T::select(known2, v1_from_v2, v1_solved));
    let v2 = T::select(known1, v2_from_v1, T::select(known2, known_v2, v2_solved));
    // The spectral norm of ∂(v1, v2)/∂q, [[cos θ/sin θ, 1], [1/sin θ, 0]], is
    // sqrt(1 + |cos θ|)/|sin θ|; with a known speed, 1/|f·d2| or 1/|f_y|.
    let denominator = T::select(known1, fd2, T::select(known2, f.y, st));
    let amplification = T::select(known1 | known2, denominator.abs().rdiv(1.0), (ct.abs() + T::one()).sqrt() / st.abs());
    let two_equations = st.abs().ge(T::splat(SIN_THETA_MIN));
    let consistency = T::select(
        two_equations,
        T::select(known1, inp.known_v1 - v1_solved, T::select(known2, known_v2 - v2_solved, T::splat(f64::NAN))),
        T::splat(f64::NAN),
    );
    let v1a = Vec2::new(T::zero(), v1) + j * inv.m1;
    let v2a = Vec2::new(-st, ct) * v2 - j * inv.m2;
    let (delta_v1p, delta_v2p) = (p * inv_meq1, p * inv_meq2);
    let out = EnergyOutput {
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
        speed_amplification: amplification,
        speed_consistency: consistency,
    };
    let cond = out.conditioning(denominator);
    (out, cond)
}

/// The batch kernel over input columns in [`EnergyInput::NAMES`] order: [`solve`] per
/// sample, and [`physics`] on lane groups.
#[derive(Clone, Copy)]
pub struct Kernel<'a> {
    cols: &'a [Col<'a>; EnergyInput::LEN],
    contact: Contact,
}

impl kernel::Kernel<{ EnergyOutput::LEN }> for Kernel<'_> {
    const LANES: bool = true;

    #[inline(always)]
    fn sample(&self, i: usize) -> ([f64; EnergyOutput::LEN], Status) {
        let (o, s) = solve(&EnergyInput::from_array(&kernel::row(self.cols, i)), self.contact);
        (o.to_array(), s)
    }

    #[inline(always)]
    fn group(&self, i: usize, g: &mut Group<{ EnergyOutput::LEN }>) {
        let inp = EnergyInput::from_array(&kernel::row_lanes(self.cols, i));
        let trig = Trig::new(inp.theta, inp.theta_e);
        // The status rules of `solve_valid`, lane by lane; invalid lanes go to `solve`.
        let valid = obviously_valid(&inp, self.contact);
        let (out, cond) = physics(&inp, self.contact, &trig);
        let singular = cond.singular;
        let out = without_speeds(out, singular);
        let negative = out.v1.lt(F64x8::zero()) | out.v2.lt(F64x8::zero());
        out.write_to(&mut g.out);
        // The overflow guard: full results all finite, singular ones never infinite.
        let (finite, no_inf) = status::overflow_masks_nan_at(&mut g.out, CONSISTENCY);
        g.status = status::lane_codes(&[
            (singular, Status::SingularHeading),
            (cond.ill, Status::IllConditioned),
            (negative, Status::NegativeSpeed),
        ]);
        g.done = valid & ((!singular & finite) | (singular & no_inf));
    }
}

/// The batch kernel for `cols` in [`EnergyInput::NAMES`] order. Drive it with [`crate::batch::run`]
/// or [`crate::batch::run_into`].
pub fn kernel<'a>(cols: &'a [Col<'a>; EnergyInput::LEN], contact: Contact) -> Kernel<'a> {
    Kernel { cols, contact }
}
