//! The energy method driven from two measured crush profiles (MODEL.md §4 + §6): each
//! vehicle's Campbell energy with its own force-angle correction, the crush centroids as the
//! contact points, then [`crate::energy::solve`] on the total energy.

use crate::batch::{self, Col, ProfileCol};
use crate::crush::{self, Face};
use crate::energy::{self, Contact, EnergyInput, EnergyOutput, Trig};
use crate::status::{self, check, Invalid, Status};
use core::f64::consts::PI;

record! {
    /// Scalar inputs of one crash3 sample (the profiles are passed as slices beside it).
    pub struct Crash3Input {
        m1, m2, k1, k2,
        /// vehicle widths W_L, CG-to-front a and CG-to-rear b (m)
        width1, a1, b1, width2, a2, b2,
        /// Campbell stiffness of each vehicle: A (N/m), B (N/m²)
        A1, B1, A2, B2,
        /// force direction on vehicle 1 and vehicle 2's heading (rad)
        theta_e, theta,
        e, omega1, omega2,
    }
}

record! {
    /// Crush results of one crash3 sample; the energy-method results follow them.
    pub struct Crash3Crush {
        /// each vehicle's crush energy with its force-angle correction, and their sum (J)
        energy1, energy2, energy,
        /// contact points (crush centroids) in each body frame (m)
        x1, y1, x2, y2,
        /// force angle relative to each face's normal (rad)
        alpha1, alpha2,
    }
}

/// Number of crash3 output columns: the crush fields, then the energy-method fields.
pub const OUTPUT_LEN: usize = Crash3Crush::LEN + EnergyOutput::LEN;

/// Output column names of crash3, in order.
pub fn output_names() -> impl Iterator<Item = &'static str> {
    Crash3Crush::NAMES.into_iter().chain(EnergyOutput::NAMES)
}

/// The two crush profiles of a sample and the faces they lie on.
#[derive(Clone, Copy, Debug)]
pub struct Profiles<'a> {
    pub depths1: &'a [f64],
    pub positions1: &'a [f64],
    pub face1: Face,
    pub depths2: &'a [f64],
    pub positions2: &'a [f64],
    pub face2: Face,
}

/// Wraps an angle to (-π, π].
#[inline(always)]
fn wrap_angle(a: f64) -> f64 {
    // The common case (|a| < 3π) needs no fmod.
    let w = if a.abs() < 3.0 * PI {
        let mut w = a;
        if w > PI {
            w -= 2.0 * PI;
        }
        if w > PI {
            w -= 2.0 * PI;
        }
        if w <= -PI {
            w += 2.0 * PI;
        }
        if w <= -PI {
            w += 2.0 * PI;
        }
        w
    } else {
        (a + PI).rem_euclid(2.0 * PI) - PI
    };
    if w == -PI { PI } else { w }
}

/// Branch-light test that every scalar rule of [`validate`] holds (profiles are checked by
/// their own fast path). Measured with callgrind: ~170 fewer instructions per sample than the
/// short-circuit walk alone.
#[inline(always)]
fn scalars_obviously_valid(inp: &Crash3Input) -> bool {
    let mut finite = true;
    for v in inp.to_array() {
        finite &= v.is_finite();
    }
    let positive = [inp.m1, inp.m2, inp.k1, inp.k2, inp.width1, inp.a1, inp.b1, inp.width2, inp.a2, inp.b2, inp.B1, inp.B2];
    let mut ok = finite & (inp.e >= 0.0) & (inp.e < 1.0);
    for v in positive {
        ok &= v > 0.0;
    }
    ok
}

/// Checks the crush-specific inputs (the energy method checks the rest).
pub fn validate(inp: &Crash3Input, prof: &Profiles) -> Result<(), Invalid> {
    if scalars_obviously_valid(inp) {
        crush::validate_profile("depths1", "positions1", prof.depths1, prof.positions1)?;
        return crush::validate_profile("depths2", "positions2", prof.depths2, prof.positions2);
    }
    for (arg, v) in [
        ("width1", inp.width1), ("a1", inp.a1), ("b1", inp.b1),
        ("width2", inp.width2), ("a2", inp.a2), ("b2", inp.b2),
    ] {
        check::positive(arg, v)?;
    }
    crush::validate_stiffness("A1", "B1", inp.A1, inp.B1)?;
    crush::validate_stiffness("A2", "B2", inp.A2, inp.B2)?;
    crush::validate_profile("depths1", "positions1", prof.depths1, prof.positions1)?;
    crush::validate_profile("depths2", "positions2", prof.depths2, prof.positions2)?;
    check::finite("theta_e", inp.theta_e)?;
    check::finite("theta", inp.theta)?;
    energy::validate(&energy_input(inp, 0.0, 0.0, 0.0, 0.0, 0.0), Contact::Pinned)
}

#[inline(always)]
fn energy_input(inp: &Crash3Input, energy: f64, x1: f64, y1: f64, x2: f64, y2: f64) -> EnergyInput {
    EnergyInput {
        m1: inp.m1,
        m2: inp.m2,
        k1: inp.k1,
        k2: inp.k2,
        x1,
        y1,
        x2,
        y2,
        theta: inp.theta,
        energy,
        theta_e: inp.theta_e,
        e: inp.e,
        separation_vx: 0.0,
        separation_vy: 0.0,
        omega1: inp.omega1,
        omega2: inp.omega2,
    }
}

/// Solves one sample, with the §10 overflow guard. Output columns: [`Crash3Crush`] then
/// [`EnergyOutput`].
#[inline]
pub fn solve(inp: &Crash3Input, prof: &Profiles) -> ([f64; OUTPUT_LEN], Status) {
    let (out, status) = solve_unguarded(inp, prof);
    status::overflow_guard(out, status)
}

/// Solves one sample. Output columns: [`Crash3Crush`] then [`EnergyOutput`].
#[inline]
fn solve_unguarded(inp: &Crash3Input, prof: &Profiles) -> ([f64; OUTPUT_LEN], Status) {
    let mut out = [f64::NAN; OUTPUT_LEN];
    if validate(inp, prof).is_err() {
        return (out, Status::InvalidInput);
    }
    // Vehicle 2's force comes from theta_2 = theta_e + π - theta in its own frame (§4).
    let theta_2 = inp.theta_e + PI - inp.theta;
    let alpha1 = wrap_angle(inp.theta_e - prof.face1.normal_angle());
    let alpha2 = wrap_angle(theta_2 - prof.face2.normal_angle());
    // One pair of sin_cos serves the energy method and both crush corrections:
    // sin θ2 = -sin(θe - θ), cos θ2 = -cos(θe - θ).
    let trig = Trig::new(inp.theta, inp.theta_e);
    let (sin_2, cos_2) = (-(trig.se * trig.ct - trig.ce * trig.st), -(trig.ce * trig.ct + trig.se * trig.st));
    // One pass per profile serves both the centroid and the Campbell energy.
    let (int1, int2) = (crush::integrals(prof.depths1, prof.positions1), crush::integrals(prof.depths2, prof.positions2));
    let (c1, c2) = (int1.centroid(), int2.centroid());
    let (x1, y1) = prof.face1.to_body(c1.w, c1.c, inp.width1, inp.a1, inp.b1);
    let (x2, y2) = prof.face2.to_body(c2.w, c2.c, inp.width2, inp.a2, inp.b2);
    let factors = (
        crush::direction_factor_from_cos(prof.face1.cos_alpha(trig.se, trig.ce)),
        crush::direction_factor_from_cos(prof.face2.cos_alpha(sin_2, cos_2)),
    );
    let e0_1 = int1.campbell_energy(inp.A1, inp.B1);
    let e0_2 = int2.campbell_energy(inp.A2, inp.B2);
    // A face parallel to the force has no defined energy; the other vehicle's still has.
    let energy1 = factors.0.map_or(f64::NAN, |f| e0_1 * f);
    let energy2 = factors.1.map_or(f64::NAN, |f| e0_2 * f);
    let crush_out = Crash3Crush { energy1, energy2, energy: energy1 + energy2, x1, y1, x2, y2, alpha1, alpha2 };
    out[..Crash3Crush::LEN].copy_from_slice(&crush_out.to_array());
    if !(c1.area > 0.0 && c2.area > 0.0) {
        return (out, Status::ZeroCrushArea);
    }
    if factors.0.is_none() || factors.1.is_none() {
        return (out, Status::ForceParallelToFace);
    }
    // `validate` above has checked every input of the energy method.
    let (eo, status) = energy::solve_valid(&energy_input(inp, energy1 + energy2, x1, y1, x2, y2), Contact::Pinned, &trig);
    out[Crash3Crush::LEN..].copy_from_slice(&eo.to_array());
    (out, status)
}

/// Profile columns of a crash3 batch.
#[derive(Clone, Copy, Debug)]
pub struct ProfileCols<'a> {
    pub depths1: ProfileCol<'a>,
    pub positions1: ProfileCol<'a>,
    pub face1: Face,
    pub depths2: ProfileCol<'a>,
    pub positions2: ProfileCol<'a>,
    pub face2: Face,
}

impl<'a> ProfileCols<'a> {
    #[inline(always)]
    pub fn at(&self, i: usize) -> Profiles<'a> {
        Profiles {
            depths1: self.depths1.at(i),
            positions1: self.positions1.at(i),
            face1: self.face1,
            depths2: self.depths2.at(i),
            positions2: self.positions2.at(i),
            face2: self.face2,
        }
    }
}

/// The batch kernel: sample `i` of the input columns and profile columns, solved by [`solve`].
pub fn kernel<'a>(cols: &'a [Col<'a>; Crash3Input::LEN], prof: &'a ProfileCols<'a>) -> impl Fn(usize) -> ([f64; OUTPUT_LEN], Status) + Sync + 'a {
    move |i| solve(&Crash3Input::from_array(&batch::row(cols, i)), &prof.at(i))
}
