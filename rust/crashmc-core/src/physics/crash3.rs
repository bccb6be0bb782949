//! The energy method driven from two measured crush profiles (docs/model.md §4 + §6): each
//! vehicle's Campbell energy with its own force-angle correction, the crush centroids as the
//! contact points, then [`crate::physics::energy::solve`] on the total energy.

use crate::kernel::status::{self, check, Invalid, Status};
use crate::kernel::{self, Col, Group, ProfileCol, ProfileColumn};
use crate::physics::crush::{self, Face, Integrals, Points};
use crate::physics::energy::{self, Contact, EnergyInput, EnergyOutput, Trig};
use crate::physics::geometry::{barrier, finite_mass};
use crate::simd::lanes::{F64x8, M64x8, Real};
use core::cell::Cell;
use core::f64::consts::PI;
use num_traits::Zero;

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
        /// a known pre-impact speed of one vehicle (m/s; NaN = unknown), as in
        /// [`EnergyInput`]
        known_v1, known_v2,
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
    let w = if wraps_small(a) { wrap_small(a) } else { (a + PI).rem_euclid(2.0 * PI) - PI };
    if w == -PI {
        PI
    } else {
        w
    }
}

/// |a| < 3π: [`wrap_small`] covers it.
#[inline(always)]
fn wraps_small<T: Real>(a: T) -> T::Mask {
    a.abs().lt(T::splat(3.0 * PI))
}

/// `a` in (-π, π] for |a| < 3π, by at most two turns either way.
#[inline(always)]
fn wrap_small<T: Real>(a: T) -> T {
    let (pi, turn) = (T::splat(PI), 2.0 * PI);
    let mut w = a;
    for _ in 0..2 {
        w = T::select(w.gt(pi), w - turn, w);
    }
    for _ in 0..2 {
        w = T::select(w.le(-pi), w + turn, w);
    }
    w
}

/// Branch-light test that every scalar rule of [`validate`] holds (profiles are checked by
/// their own fast path). Measured with callgrind: ~170 fewer instructions per sample than the
/// short-circuit walk alone.
#[inline(always)]
fn scalars_obviously_valid<T: Real>(inp: &Crash3Input<T>) -> T::Mask {
    let zero = T::zero();
    let finite = Crash3Input { known_v1: zero, known_v2: zero, m2: finite_mass(inp.m2), ..*inp }.all_finite();
    let (k1, k2) = (inp.known_v1, inp.known_v2);
    let known_ok = !(k1.is_finite() & k2.is_finite()) & (k1.is_finite() | k1.is_nan()) & (k2.is_finite() | k2.is_nan());
    // Straight-line: a loop over an array of lane groups vectorizes across the array.
    let p = |v: T| v.gt(T::zero());
    finite
        & known_ok
        & inp.e.ge(T::zero())
        & inp.e.lt(T::one())
        & p(inp.m1)
        & p(inp.m2)
        & p(inp.k1)
        & p(inp.k2)
        & p(inp.width1)
        & p(inp.a1)
        & p(inp.b1)
        & p(inp.width2)
        & p(inp.a2)
        & p(inp.b2)
        & p(inp.B1)
        & p(inp.B2)
}

/// Checks the crush-specific inputs (the energy method checks the rest).
pub fn validate(inp: &Crash3Input, prof: &Profiles) -> Result<(), Invalid> {
    if scalars_obviously_valid(inp) {
        crush::validate_profile("depths1", "positions1", prof.depths1, prof.positions1)?;
        return crush::validate_profile("depths2", "positions2", prof.depths2, prof.positions2);
    }
    for (arg, v) in [("width1", inp.width1), ("a1", inp.a1), ("b1", inp.b1), ("width2", inp.width2), ("a2", inp.a2), ("b2", inp.b2)] {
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
fn energy_input<T: Real>(inp: &Crash3Input<T>, energy: T, x1: T, y1: T, x2: T, y2: T) -> EnergyInput<T> {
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
        separation_vx: T::zero(),
        separation_vy: T::zero(),
        omega1: inp.omega1,
        omega2: inp.omega2,
        known_v1: inp.known_v1,
        known_v2: inp.known_v2,
    }
}

/// Solves one sample, with the §10 overflow guard. Output columns: [`Crash3Crush`] then
/// [`EnergyOutput`].
#[inline]
pub fn solve(inp: &Crash3Input, prof: &Profiles) -> ([f64; OUTPUT_LEN], Status) {
    let (out, status) = solve_unguarded(inp, prof);
    status::overflow_guard_nan_at(out, status, CONSISTENCY)
}

/// The column of the speed consistency (NaN by design without a known speed).
const CONSISTENCY: usize = Crash3Crush::LEN + energy::CONSISTENCY;

/// The status a sample's force angles give, if any: from inside a face (cos α < 0), or
/// steeper than [`crush::ALPHA_WARN`] on either face.
#[inline(always)]
fn force_angle_rules<T: Real>(cos1: T, cos2: T) -> (T::Mask, T::Mask) {
    let zero = T::zero();
    let inside = cos1.lt(zero) | cos2.lt(zero);
    let warn = T::splat(crush::ALPHA_WARN.cos());
    (inside, cos1.abs().lt(warn) | cos2.abs().lt(warn))
}

/// Solves one sample. Output columns: [`Crash3Crush`] then [`EnergyOutput`].
#[inline]
fn solve_unguarded(inp: &Crash3Input, prof: &Profiles) -> ([f64; OUTPUT_LEN], Status) {
    let mut out = [f64::NAN; OUTPUT_LEN];
    if validate(inp, prof).is_err() {
        return (out, Status::InvalidInput);
    }
    let trig = Trig::new(inp.theta, inp.theta_e);
    let (int1, int2) = (crush::integrals(prof.depths1, prof.positions1), crush::integrals(prof.depths2, prof.positions2));
    let (crush_out, [defined1, defined2], [cos1, cos2]) = crush_part(inp, prof.face1, prof.face2, &int1, &int2, &trig, wrap_angle);
    out[..Crash3Crush::LEN].copy_from_slice(&crush_out.to_array());
    if !(int1.area > 0.0 && (int2.area > 0.0 || barrier(inp.m2))) {
        return (out, Status::ZeroCrushArea);
    }
    if !(defined1 && defined2) {
        return (out, Status::ForceParallelToFace);
    }
    let (inside, steep) = force_angle_rules(cos1, cos2);
    if inside {
        return (out, Status::ForceFromInside);
    }
    // `validate` above has checked every input of the energy method.
    let c = &crush_out;
    let (eo, status) = energy::solve_valid(&energy_input(inp, c.energy, c.x1, c.y1, c.x2, c.y2), Contact::Pinned, &trig);
    out[Crash3Crush::LEN..].copy_from_slice(&eo.to_array());
    let status = if steep && matches!(status, Status::Ok | Status::NegativeSpeed) { Status::SteepForceAngle } else { status };
    (out, status)
}

/// The crush half of §4 + §6 for one sample or one lane group: energies, contact points and
/// force angles, and whether each face's direction factor is defined (NaN energy if not).
/// `wrap` brings the force angles into (-π, π].
#[inline(always)]
fn crush_part<T: Real>(
    inp: &Crash3Input<T>,
    face1: Face,
    face2: Face,
    int1: &Integrals<T>,
    int2: &Integrals<T>,
    trig: &Trig<T>,
    wrap: impl Fn(T) -> T,
) -> (Crash3Crush<T>, [T::Mask; 2], [T; 2]) {
    // Vehicle 2's force comes from theta_2 = theta_e + π - theta in its own frame (§4).
    let theta_2 = inp.theta_e + PI - inp.theta;
    let alpha1 = wrap(inp.theta_e - face1.normal_angle());
    let alpha2 = wrap(theta_2 - face2.normal_angle());
    // One pair of sin_cos serves the energy method and both crush corrections:
    // sin θ2 = -sin(θe - θ), cos θ2 = -cos(θe - θ).
    let (sin_2, cos_2) = (-(trig.se * trig.ct - trig.ce * trig.st), -(trig.ce * trig.ct + trig.se * trig.st));
    // One pass per profile serves both the centroid and the Campbell energy.
    let (c1, c2) = (int1.centroid(), int2.centroid());
    let (x1, y1) = face1.to_body(c1.w, c1.c, inp.width1, inp.a1, inp.b1);
    let (x2, y2) = face2.to_body(c2.w, c2.c, inp.width2, inp.a2, inp.b2);
    let (cos1, cos2) = (face1.cos_alpha(trig.se, trig.ce), face2.cos_alpha(sin_2, cos_2));
    let (f1, defined1) = crush::direction_factor_lanes(cos1);
    let (f2, defined2) = crush::direction_factor_lanes(cos2);
    // A face parallel to the force has no defined energy; the other vehicle's still has.
    let nan = T::splat(f64::NAN);
    // A rigid barrier (m2 = +inf) absorbs no crush energy, and where it is struck does not
    // matter (its yaw inertia is infinite): its profile is not used.
    let wall = barrier(inp.m2);
    let energy1 = T::select(defined1, int1.campbell_energy(inp.A1, inp.B1) * f1, nan);
    let energy2 = T::select(wall, T::zero(), T::select(defined2, int2.campbell_energy(inp.A2, inp.B2) * f2, nan));
    let (x2, y2) = (T::select(wall, T::zero(), x2), T::select(wall, T::zero(), y2));
    let (alpha2, cos2) = (T::select(wall, T::zero(), alpha2), T::select(wall, T::one(), cos2));
    (Crash3Crush { energy1, energy2, energy: energy1 + energy2, x1, y1, x2, y2, alpha1, alpha2 }, [defined1, defined2 | wall], [cos1, cos2])
}

/// Profile columns of a crash3 batch: row-major [`ProfileCol`]s, or any other
/// [`ProfileColumn`] (the Monte Carlo tiles' point-major [`batch::PointCol`]).
#[derive(Clone, Copy, Debug)]
pub struct ProfileCols<P> {
    pub depths1: P,
    pub positions1: P,
    pub face1: Face,
    pub depths2: P,
    pub positions2: P,
    pub face2: Face,
}

impl<'a> ProfileCols<ProfileCol<'a>> {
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

/// The batch kernel over the input columns in [`Crash3Input::NAMES`] order and the profile
/// columns: [`solve`] per sample, and [`crush_part`] + the energy method on lane groups.
#[derive(Clone, Copy)]
pub struct Kernel<'a, P> {
    cols: &'a [Col<'a>; Crash3Input::LEN],
    prof: &'a ProfileCols<P>,
}

impl<P: ProfileColumn> kernel::Kernel<OUTPUT_LEN> for Kernel<'_, P> {
    const LANES: bool = true;

    #[inline(always)]
    fn sample(&self, i: usize) -> ([f64; OUTPUT_LEN], Status) {
        let (inp, p) = (Crash3Input::from_array(&kernel::row(self.cols, i)), self.prof);
        p.depths1.with_row(i, |depths1| {
            p.positions1.with_row(i, |positions1| {
                p.depths2.with_row(i, |depths2| {
                    p.positions2.with_row(i, |positions2| {
                        solve(&inp, &Profiles { depths1, positions1, face1: p.face1, depths2, positions2, face2: p.face2 })
                    })
                })
            })
        })
    }

    #[inline(always)]
    fn group(&self, i: usize, g: &mut Group<OUTPUT_LEN>) {
        let p = self.prof;
        let inp = Crash3Input::from_array(&kernel::row_lanes(self.cols, i));
        let width = p.depths1.width();
        let (mut valid, same_width) =
            (scalars_obviously_valid(&inp), width >= 2 && [p.positions1.width(), p.depths2.width(), p.positions2.width()] == [width; 3]);
        if !same_width {
            valid = F64x8::mask(false); // every lane to `solve`, which names the rule broken
        }
        let n = if same_width { width } else { 0 };
        let (int1, valid) = LanePoints::integrals(&p.depths1, &p.positions1, i, n, valid);
        let (int2, valid) = LanePoints::integrals(&p.depths2, &p.positions2, i, n, valid);
        let trig = Trig::new(inp.theta, inp.theta_e);
        let theta_2 = inp.theta_e + PI - inp.theta;
        let valid = valid & wraps_small(inp.theta_e - p.face1.normal_angle()) & wraps_small(theta_2 - p.face2.normal_angle());
        let (crush_out, [defined1, defined2], [cos1, cos2]) = crush_part(&inp, p.face1, p.face2, &int1, &int2, &trig, wrap_small);
        let c = &crush_out;
        let (eo, cond) = energy::physics(&energy_input(&inp, c.energy, c.x1, c.y1, c.x2, c.y2), Contact::Pinned, &trig);
        let singular = cond.singular;
        let eo = energy::without_speeds(eo, singular);

        // The status rules of `solve_unguarded` and `energy::solve_valid`, lane by lane.
        let zero_area = !(int1.area.gt(F64x8::zero()) & (int2.area.gt(F64x8::zero()) | barrier(inp.m2)));
        let parallel = !zero_area & !(defined1 & defined2);
        let (inside, steep) = force_angle_rules(cos1, cos2);
        let inside = !zero_area & !parallel & inside;
        let solved = !zero_area & !parallel & !inside;
        let negative = eo.v1.lt(F64x8::zero()) | eo.v2.lt(F64x8::zero());
        let nan = F64x8::splat(f64::NAN);
        let (crush_cols, energy_cols) = g.out.split_at_mut(Crash3Crush::LEN);
        crush_out.write_to(crush_cols);
        eo.map(|e| F64x8::select(solved, e, nan)).write_to(energy_cols);
        // The overflow guard: full results all finite, flagged ones never infinite.
        let (finite, no_inf) = status::overflow_masks_nan_at(&mut g.out, CONSISTENCY);
        let full = solved & !singular;
        g.status = status::lane_codes(&[
            (zero_area, Status::ZeroCrushArea),
            (parallel, Status::ForceParallelToFace),
            (inside, Status::ForceFromInside),
            (singular, Status::SingularHeading),
            (cond.ill, Status::IllConditioned),
            (steep, Status::SteepForceAngle),
            (negative, Status::NegativeSpeed),
        ]);
        g.done = valid & ((full & finite) | (!full & no_inf));
    }
}

/// The profiles of the lane group at sample `i`, `n` points each. Visiting the points also
/// narrows `valid` to the lanes whose profile passes `crush::validate_profile` (depths in
/// [0, inf), positions finite and increasing), so the points are gathered once.
struct LanePoints<'a, P> {
    depths: &'a P,
    positions: &'a P,
    i: usize,
    n: usize,
    valid: Cell<M64x8>,
    previous: Cell<F64x8>,
}

impl<P: ProfileColumn> Points<F64x8> for LanePoints<'_, P> {
    #[inline(always)]
    fn count(&self) -> usize {
        self.n
    }
    #[inline(always)]
    fn point(&self, j: usize) -> (F64x8, F64x8) {
        let (c, w) = (self.depths.lanes(self.i, j), self.positions.lanes(self.i, j));
        // 0 <= c < inf as (c >= 0) & (c / 2 < inf), the same test: LLVM folds the plain pair into
        // a floating-point class test that it scalarizes, lane by lane in integer registers.
        let mut valid = self.valid.get() & c.ge(F64x8::zero()) & (c * 0.5).lt(F64x8::splat(f64::INFINITY)) & w.is_finite();
        if j > 0 {
            valid = valid & w.gt(self.previous.get());
        }
        self.valid.set(valid);
        self.previous.set(w);
        (c, w)
    }
}

impl<'a, P: ProfileColumn> LanePoints<'a, P> {
    /// The integrals, and `valid` narrowed to the lanes with valid profiles.
    #[inline(always)]
    fn integrals(depths: &'a P, positions: &'a P, i: usize, n: usize, valid: M64x8) -> (Integrals<F64x8>, M64x8) {
        let p = LanePoints { depths, positions, i, n, valid: Cell::new(valid), previous: Cell::new(F64x8::zero()) };
        let int = crush::integrals_of(&p);
        (int, p.valid.get())
    }
}

/// The batch kernel for `cols` in [`Crash3Input::NAMES`] order and the profile columns.
/// Drive it with [`crate::batch::run`] or [`crate::batch::run_into`].
pub fn kernel<'a, P: ProfileColumn>(cols: &'a [Col<'a>; Crash3Input::LEN], prof: &'a ProfileCols<P>) -> Kernel<'a, P> {
    Kernel { cols, prof }
}
