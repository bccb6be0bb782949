//! Reconstruction from evidence (§13): the posterior of a study's inputs and outputs given
//! likelihood factors of its outputs, by sequential Monte Carlo with likelihood tempering in
//! the latent standard-normal space z.
//!
//! * Every random quantity of a sample is a coordinate of z ~ N(0, I): the study's normals as
//!   they are, its uniforms as Φ(z), then the evidence's own latent inputs (run-out distances
//!   and drag factors, the crush profiles and stiffness of a crush-energy item) the same way,
//!   through a second [`Sampler`]. The prior density of z is the standard normal, so every
//!   weight is a likelihood ratio.
//! * [`Smc`] holds the particles in islands (independent particle systems of equal size
//!   that share only the tempering schedule and the proposal's covariance): each island's
//!   normalizing-constant estimate and posterior estimates give the Monte Carlo errors.
//! * A stage: choose the next temperature β by bisection on the ESS of the incremental
//!   weights ([`Smc::next_beta`]), reweight ([`Smc::reweight`]), resample systematically
//!   within each island ([`Smc::resample`]), and move each particle with random-walk
//!   Metropolis steps in z whose proposal covariance is the particle cloud's
//!   ([`Smc::moves`]).
//!
//! Reproducibility: each tile of particles draws from a generator keyed by (seed, call,
//! tile), and every reduction runs per island in particle order, then in island order, so a
//! run gives the same bits for any thread count or split of the tiles over calls.

use std::sync::Mutex;

use rayon::prelude::*;

use crate::mc::dist::phi;
use crate::mc::rng::{fill_normals, fill_uniforms, splitmix64, LaneRng};
use crate::mc::study::Scratch;
use crate::mc::{Sampler, Study, StudyError, Tile, MAX_IN, TILE};
use crate::physics::crush::{self, Face};
use crate::simd::fastmath::FastTrig;
use crate::simd::lanes::{F64x8, LaneBuf, Real, LANES};
use crate::simd::{isa, with_isa};

pub mod weighted;
use crate::physics::status::Status;

/// g (m/s²), §1.
pub const G: f64 = 9.80665;

/// Slots per evidence item in a particle's record: log L_k, two predictive CDF values
/// (NaN when unused), three derived values (NaN when unused). While the particles move, the
/// CDF slots hold the standardized residuals r they are Φ(−r) of ([`Smc::records`] applies
/// Φ): only the records handed out need them.
pub const ITEM_SLOTS: usize = 6;

/// A sum over one island's (weights, latent rows) into an accumulator.
type IslandSum<'a> = dyn Fn(&[f64], &[f64], &mut [f64]) + Sync + 'a;

/// The first bytes of [`Smc::state_bytes`]; the number changes with the state's layout or the
/// engine's random streams.
const STATE_MAGIC: &[u8] = b"CRASHMC-INFER-STATE-1\n";

/// A value of a sample that evidence can refer to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Column {
    Input(usize),
    Output(usize),
    /// an evidence input (the auxiliary sampler's scalar `k`)
    Aux(usize),
}

/// One evidence item: a likelihood factor L_k of a sample (§13).
#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    /// L = exp(-½ ((y - value)/sd)²)
    Observe { col: Column, value: f64, sd: f64 },
    /// L = 1 inside [lo, hi], 0 outside
    Bounds { col: Column, lo: f64, hi: f64 },
    /// Run-out to rest of a vehicle: post-impact velocity (outputs `vx`, `vy`) against
    /// s (-sin φ, cos φ), s = sqrt(2 f g d), with d, f the evidence inputs `distance`, `drag`;
    /// `direction` NaN: speed only.
    RunOut { vx: usize, vy: usize, distance: usize, drag: usize, direction: f64, direction_sd: f64, speed_sd: f64 },
    /// The momentum method's energy loss against the crush energy of two profiles (§6) with
    /// stiffness (evidence inputs `a[i]`, `b[i]`) and the sample's own force direction
    /// θ_E = PDOF_x + 90°; relative model error `rel_sd`.
    CrushEnergy {
        energy_loss: usize,
        pdof: usize,
        theta: usize,
        faces: [Face; 2],
        a: [usize; 2],
        b: [usize; 2],
        profiles: [usize; 4],
        rel_sd: f64,
    },
}

impl Item {
    /// The model outputs the item reads.
    pub fn outputs(&self) -> Vec<usize> {
        match *self {
            Item::Observe { col: Column::Output(k), .. } | Item::Bounds { col: Column::Output(k), .. } => vec![k],
            Item::Observe { .. } | Item::Bounds { .. } => vec![],
            Item::RunOut { vx, vy, .. } => vec![vx, vy],
            Item::CrushEnergy { energy_loss, pdof, .. } => vec![energy_loss, pdof],
        }
    }
}

/// A reconstruction problem: the study (model and prior), the evidence's own inputs, the
/// items, and the statuses whose samples the posterior admits.
#[derive(Clone, Debug)]
pub struct Problem {
    pub study: Study,
    pub aux: Sampler,
    pub items: Vec<Item>,
    pub accept: [bool; Status::ALL.len()],
    n_inputs: usize,
    n_outputs: usize,
}

impl Problem {
    /// Checks every item's columns against the model and the evidence inputs, and its
    /// parameters; errors name the item (`evidence[k]`) and the rule.
    pub fn new(study: Study, aux: Sampler, items: Vec<Item>, accept: [bool; Status::ALL.len()]) -> Result<Problem, StudyError> {
        let (n_inputs, n_outputs) = (study.model.input_names().len(), study.model.output_names().len());
        let (n_aux, n_profiles) = (aux.scalars.len(), aux.profiles.len());
        if n_aux > MAX_IN {
            return Err(StudyError::option(
                "evidence",
                format!("has {n_aux} evidence inputs; at most {MAX_IN} (a run-out has 2, a crush-energy item 4)"),
            ));
        }
        for (k, item) in items.iter().enumerate() {
            let bad = |rule: String| Err(StudyError::option("evidence", format!("item {k}: {rule}")));
            let col_ok = |c: Column| match c {
                Column::Input(i) => i < n_inputs,
                Column::Output(i) => i < n_outputs,
                Column::Aux(i) => i < n_aux,
            };
            let positive = |x: f64| x.is_finite() && x > 0.0;
            match *item {
                Item::Observe { col, value, sd } => {
                    if !col_ok(col) {
                        return bad(format!("{col:?} is out of range"));
                    }
                    if !(value.is_finite() && positive(sd)) {
                        return bad("needs a finite value and a finite sd > 0".into());
                    }
                }
                Item::Bounds { col, lo, hi } => {
                    if !col_ok(col) {
                        return bad(format!("{col:?} is out of range"));
                    }
                    if !(lo < hi) {
                        return bad("needs lo < hi".into());
                    }
                }
                Item::RunOut { vx, vy, distance, drag, direction, direction_sd, speed_sd } => {
                    if vx >= n_outputs || vy >= n_outputs || distance >= n_aux || drag >= n_aux {
                        return bad("a velocity output or an evidence input is out of range".into());
                    }
                    if !positive(speed_sd) || (direction.is_finite() && !positive(direction_sd)) || direction.is_infinite() {
                        return bad("needs speed_sd > 0, and direction_sd > 0 with a direction".into());
                    }
                }
                Item::CrushEnergy { energy_loss, pdof, theta, a, b, profiles, rel_sd, .. } => {
                    if energy_loss >= n_outputs || pdof >= n_outputs || theta >= n_inputs {
                        return bad("an output or input is out of range".into());
                    }
                    if a.iter().chain(&b).any(|&i| i >= n_aux) || profiles.iter().any(|&p| p >= n_profiles) {
                        return bad("a stiffness input or a profile is out of range".into());
                    }
                    if !positive(rel_sd) {
                        return bad("needs rel_sd > 0".into());
                    }
                }
            }
        }
        Ok(Problem { study, aux, items, accept, n_inputs, n_outputs })
    }

    /// Latent coordinates of a particle: the study's normals, its uniforms, the evidence
    /// inputs' normals and uniforms.
    pub fn dim(&self) -> usize {
        let s = &self.study.sampler;
        s.normals() + s.uniforms() + self.aux.normals() + self.aux.uniforms()
    }

    pub fn n_inputs(&self) -> usize {
        self.n_inputs
    }

    pub fn n_outputs(&self) -> usize {
        self.n_outputs
    }

    pub fn n_aux(&self) -> usize {
        self.aux.scalars.len()
    }

    /// Values per particle record: inputs, outputs, evidence inputs, then log L, the status
    /// and [`ITEM_SLOTS`] per item.
    pub fn record_len(&self) -> usize {
        self.n_inputs + self.n_outputs + self.n_aux() + 2 + ITEM_SLOTS * self.items.len()
    }

    /// Offset of log L in a record.
    pub fn ll_at(&self) -> usize {
        self.n_inputs + self.n_outputs + self.n_aux()
    }

    /// Which of item `k`'s two CDF slots hold a residual for Φ (the others an indicator or
    /// NaN).
    fn residual_slots(&self, k: usize) -> [bool; 2] {
        match self.items[k] {
            Item::Observe { .. } | Item::CrushEnergy { .. } => [true, false],
            Item::Bounds { .. } => [false, false],
            Item::RunOut { direction, .. } => [true, direction.is_finite()],
        }
    }
}

/// Per-thread buffers of an evaluation: the tile's draws, inputs and outputs, the evidence
/// inputs, and per particle log L and its items' slots ([`ITEM_SLOTS`] each; item-major
/// columns of [`TILE`]: slot j of item k at (k · ITEM_SLOTS + j) · TILE).
struct Buffers {
    sc: Scratch,
    aux: Tile,
    az: LaneBuf,
    au: LaneBuf,
    ll: Vec<f64>,
    slots: Vec<f64>,
    /// a crush profile's depths and positions for one particle
    points: (Vec<f64>, Vec<f64>),
}

/// A move's buffers: the evaluation's, and the proposals, their normals and uniforms.
struct Work {
    b: Buffers,
    zp: Vec<f64>,
    eps: Vec<f64>,
    u: Vec<f64>,
}

/// Per-thread [`Work`] kept across calls: on this kind of machine freshly allocated pages
/// cost more than the evaluations that fill them. Indexed by the rayon thread; a clone
/// starts empty.
#[derive(Default)]
struct Pool(Vec<Mutex<Option<Work>>>);

impl Clone for Pool {
    fn clone(&self) -> Self {
        Pool::default()
    }
}

impl std::fmt::Debug for Pool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Pool({} threads)", self.0.len())
    }
}

impl Pool {
    /// Makes room for every thread of the current rayon pool.
    fn fit(&mut self) {
        let n = rayon::current_num_threads().max(1);
        while self.0.len() < n {
            self.0.push(Mutex::new(None));
        }
    }

    /// Runs `f` with this thread's work buffers.
    fn with<R>(&self, problem: &Problem, f: impl FnOnce(&mut Work) -> R) -> R {
        let k = rayon::current_thread_index().unwrap_or(0) % self.0.len().max(1);
        let mut slot = self.0[k].lock().unwrap_or_else(|e| e.into_inner());
        let d = problem.dim();
        let w = slot.get_or_insert_with(|| Work {
            b: problem.buffers(),
            zp: vec![0.0; TILE * d],
            eps: vec![0.0; TILE * d],
            u: vec![0.0; TILE],
        });
        f(w)
    }
}

/// An angle in (−π, π].
fn wrap(a: f64) -> f64 {
    use std::f64::consts::PI;
    if a > -PI && a <= PI {
        return a;
    }
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w == -PI {
        PI
    } else {
        w
    }
}

/// A run-out's terms for post-impact velocity (x, y), distance d and drag f, for one sample
/// or eight: (whether they are usable, log L, the speed residual, the direction residual
/// (0 without a direction), s, speed, heading (0 when neither a direction nor `heading` asks
/// for it)). The one source of the run-out factor (§13).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn runout_terms<T: FastTrig>(
    x: T,
    y: T,
    d: T,
    f: T,
    direction: f64,
    direction_sd: f64,
    speed_sd: f64,
    heading: bool,
    wrap: impl Fn(T) -> T,
) -> (T::Mask, T, T, T, T, T, T) {
    let ok = x.is_finite() & y.is_finite() & d.ge(T::zero()) & f.gt(T::zero());
    let s = (f * (2.0 * G) * d).sqrt();
    let speed = (x * x + y * y).sqrt();
    let rs = (speed - s) / speed_sd;
    let heading = if direction.is_finite() || heading { (-x).atan2(y) } else { T::zero() };
    let mut l = -(rs * rs) * 0.5;
    let mut r2 = T::zero();
    if direction.is_finite() {
        r2 = wrap(heading - direction) / direction_sd;
        l -= r2 * r2 * 0.5;
    }
    // NaN (inf - inf) counts as impossible, as does an unusable sample
    let l = T::select(ok & !l.is_nan(), l, T::splat(f64::NEG_INFINITY));
    (ok, l, rs, r2, s, speed, heading)
}

/// [`wrap`] lane by lane: the same bits (lanes already in (−π, π], nearly all, as they are).
#[inline(always)]
fn wrap_lanes(a: F64x8) -> F64x8 {
    use std::f64::consts::PI;
    let inside = a.gt(F64x8::splat(-PI)) & a.le(F64x8::splat(PI));
    if F64x8::all(inside) {
        return a;
    }
    a.patch(inside, |i| wrap(a.0[i]))
}

impl Problem {
    fn buffers(&self) -> Buffers {
        let (az, au) = self.aux.latent_buffers();
        Buffers {
            sc: self.study.scratch(),
            aux: self.aux.tile(),
            az,
            au,
            ll: vec![0.0; TILE],
            slots: vec![f64::NAN; TILE * ITEM_SLOTS * self.items.len()],
            points: (Vec::new(), Vec::new()),
        }
    }

    /// Evaluates `m` ≤ [`TILE`] particles, `z` row-major (`dim` a row): the tile's inputs and
    /// outputs, and each particle's log L and item slots, into `b`.
    fn evaluate_tile(&self, z: &[f64], m: usize, b: &mut Buffers) {
        let d = self.dim();
        let s = &self.study.sampler;
        let (nz, nu, anz, anu) = (s.normals(), s.uniforms(), self.aux.normals(), self.aux.uniforms());
        // transpose into the samplers' latent columns; lanes past m: z = 0 (the median)
        let col = |buf: &mut [f64], c: usize, off: usize, uniform: bool| {
            let out = &mut buf[c * TILE..(c + 1) * TILE];
            for (i, x) in out.iter_mut().enumerate() {
                let v = if i < m { z[i * d + off] } else { 0.0 };
                *x = if uniform { phi(v) } else { v };
            }
        };
        for c in 0..nz {
            col(&mut b.sc.z, c, c, false);
        }
        for c in 0..nu {
            col(&mut b.sc.u, c, nz + c, true);
        }
        for c in 0..anz {
            col(&mut b.az, c, nz + nu + c, false);
        }
        for c in 0..anu {
            col(&mut b.au, c, nz + nu + anz + c, true);
        }
        s.fill(&b.sc.z, &b.sc.u, &mut b.sc.tile);
        self.study.solve_tile(m, &mut b.sc, true);
        self.aux.fill(&b.az, &b.au, &mut b.aux);
        self.evaluate_items(m, b, true);
    }

    /// Each of the first `m` samples' log L and item slots, from the drawn and solved tile in
    /// `b`: item by item over the tile, in vector lanes for the observations, bounds and
    /// run-outs (the same bits as sample by sample: the lane arithmetic equals the scalar).
    /// With `derived` false a run-out's derived values (s, speed, heading) are left unwritten
    /// and its heading is computed only for a direction: the weighted engine's blocks write no
    /// records.
    fn evaluate_items(&self, m: usize, b: &mut Buffers, derived: bool) {
        with_isa!(isa(); p: &Problem = self, m: usize = m, b: &mut Buffers = b, derived: bool = derived => {
            p.evaluate_items_body(m, b, derived)
        })
    }

    #[inline(always)]
    fn evaluate_items_body(&self, m: usize, b: &mut Buffers, derived: bool) {
        let Buffers { sc, aux, ll, slots, points, .. } = b;
        for (l, &st) in ll[..m].iter_mut().zip(&sc.status[..m]) {
            *l = if self.accept[st as usize] { 0.0 } else { f64::NEG_INFINITY };
        }
        for (k, item) in self.items.iter().enumerate() {
            // slot j of item k for the tile's samples: TILE values from (k · ITEM_SLOTS + j) · TILE
            let base = k * ITEM_SLOTS * TILE;
            let (sc, aux): (&Scratch, &Tile) = (sc, aux);
            let column = |c: Column| -> &[f64] {
                match c {
                    Column::Input(k) => &sc.tile.inputs[k * TILE..(k + 1) * TILE],
                    Column::Output(k) => &sc.outputs[k * TILE..(k + 1) * TILE],
                    Column::Aux(k) => &aux.inputs[k * TILE..(k + 1) * TILE],
                }
            };
            let slot = &mut slots[base..base + ITEM_SLOTS * TILE];
            match *item {
                Item::Observe { col, value, sd } => {
                    let y = column(col);
                    let (own, rest) = slot.split_at_mut(TILE);
                    for i in 0..m {
                        let r = (y[i] - value) / sd;
                        let ok = y[i].is_finite();
                        let l = if ok && !r.is_nan() { -0.5 * r * r } else { f64::NEG_INFINITY };
                        (own[i], rest[i]) = (l, if ok { r } else { f64::NAN });
                        ll[i] += l;
                    }
                }
                Item::Bounds { col, lo, hi } => {
                    let y = column(col);
                    let (own, rest) = slot.split_at_mut(TILE);
                    for i in 0..m {
                        let l = if y[i] >= lo && y[i] <= hi { 0.0 } else { f64::NEG_INFINITY };
                        (own[i], rest[i]) = (l, f64::from(u8::from(y[i] <= hi)));
                        ll[i] += l;
                    }
                }
                Item::RunOut { vx, vy, distance, drag, direction, direction_sd, speed_sd } => {
                    let (vx, vy) = (column(Column::Output(vx)), column(Column::Output(vy)));
                    let (d, f) = (column(Column::Aux(distance)), column(Column::Aux(drag)));
                    for g in 0..m.div_ceil(LANES) {
                        let at = g * LANES..(g + 1) * LANES;
                        let (x, y) = (F64x8::load(&vx[at.clone()]), F64x8::load(&vy[at.clone()]));
                        let (d, f) = (F64x8::load(&d[at.clone()]), F64x8::load(&f[at.clone()]));
                        let (ok, l, rs, r2, s, speed, heading) =
                            runout_terms(x, y, d, f, direction, direction_sd, speed_sd, derived, wrap_lanes);
                        let none = F64x8::splat(f64::NAN);
                        l.store(&mut slot[at.start..]);
                        F64x8::select(ok, rs, none).store(&mut slot[TILE + at.start..]);
                        if direction.is_finite() {
                            F64x8::select(ok, r2, none).store(&mut slot[2 * TILE + at.start..]);
                        }
                        if derived {
                            F64x8::select(ok, s, none).store(&mut slot[3 * TILE + at.start..]);
                            F64x8::select(ok, speed, none).store(&mut slot[4 * TILE + at.start..]);
                            F64x8::select(ok, heading, none).store(&mut slot[5 * TILE + at.start..]);
                        }
                    }
                    for i in 0..m {
                        ll[i] += slot[i];
                    }
                }
                Item::CrushEnergy { .. } => {
                    for i in 0..m {
                        let (l, r1, r2, x) = self.item(item, sc, aux, i, points);
                        for (j, v) in [l, r1, r2, x[0], x[1], x[2]].into_iter().enumerate() {
                            slot[j * TILE + i] = v;
                        }
                        ll[i] += if l.is_nan() { f64::NEG_INFINITY } else { l };
                    }
                }
            }
        }
    }

    /// Writes particle `i` of the evaluated tile in `b` as a record.
    fn write_record(&self, b: &Buffers, i: usize, row: &mut [f64]) {
        let (ni, no, na) = (self.n_inputs, self.n_outputs, self.n_aux());
        for (k, x) in row[..ni].iter_mut().enumerate() {
            *x = b.sc.tile.inputs[k * TILE + i];
        }
        for (k, x) in row[ni..ni + no].iter_mut().enumerate() {
            *x = b.sc.outputs[k * TILE + i];
        }
        for (k, x) in row[ni + no..ni + no + na].iter_mut().enumerate() {
            *x = b.aux.inputs[k * TILE + i];
        }
        let at = ni + no + na;
        row[at] = b.ll[i];
        row[at + 1] = f64::from(b.sc.status[i]);
        let w = ITEM_SLOTS * self.items.len();
        for (j, x) in row[at + 2..at + 2 + w].iter_mut().enumerate() {
            *x = b.slots[j * TILE + i];
        }
    }

    /// (log L, residual or indicator 1, residual 2, derived values) of one item for sample
    /// `i` of the evaluated tile (`sc`, `aux`): how a crush-energy item is evaluated, and the
    /// sample-by-sample reference the tests hold the lane paths of the others to.
    fn item(&self, item: &Item, sc: &Scratch, aux: &Tile, i: usize, points: &mut (Vec<f64>, Vec<f64>)) -> (f64, f64, f64, [f64; 3]) {
        let value = |c: Column| match c {
            Column::Input(k) => sc.tile.inputs[k * TILE + i],
            Column::Output(k) => sc.outputs[k * TILE + i],
            Column::Aux(k) => aux.inputs[k * TILE + i],
        };
        let output = |k: usize| sc.outputs[k * TILE + i];
        const NAN3: [f64; 3] = [f64::NAN; 3];
        const NONE: (f64, f64, f64, [f64; 3]) = (f64::NEG_INFINITY, f64::NAN, f64::NAN, NAN3);
        match *item {
            Item::Observe { col, value: obs, sd } => {
                let y = value(col);
                if !y.is_finite() {
                    return NONE;
                }
                let r = (y - obs) / sd;
                (-0.5 * r * r, r, f64::NAN, NAN3)
            }
            Item::Bounds { col, lo, hi } => {
                let y = value(col);
                let inside = y >= lo && y <= hi;
                (if inside { 0.0 } else { f64::NEG_INFINITY }, f64::from(u8::from(y <= hi)), f64::NAN, NAN3)
            }
            Item::RunOut { vx, vy, distance, drag, direction, direction_sd, speed_sd } => {
                let (x, y) = (output(vx), output(vy));
                let (d, f) = (aux.inputs[distance * TILE + i], aux.inputs[drag * TILE + i]);
                let (ok, l, rs, r2, s, speed, heading) = runout_terms(x, y, d, f, direction, direction_sd, speed_sd, true, wrap);
                if !ok {
                    return NONE;
                }
                (l, rs, if direction.is_finite() { r2 } else { f64::NAN }, [s, speed, heading])
            }
            Item::CrushEnergy { energy_loss, pdof, theta, faces, a, b, profiles, rel_sd } => {
                let (loss, pdof, theta) = (output(energy_loss), output(pdof), sc.tile.inputs[theta * TILE + i]);
                if !(loss.is_finite() && pdof.is_finite()) {
                    return NONE;
                }
                let theta_e = pdof + std::f64::consts::FRAC_PI_2;
                let alpha =
                    [wrap(theta_e - faces[0].normal_angle()), wrap(theta_e + std::f64::consts::PI - theta - faces[1].normal_angle())];
                let mut e = [0.0; 2];
                for v in 0..2 {
                    let gather = |p: usize, out: &mut Vec<f64>| {
                        let (spec, buf) = (&self.aux.profiles[p], &aux.profiles[p]);
                        out.clear();
                        if spec.is_const() {
                            out.extend_from_slice(buf);
                        } else {
                            out.extend((0..spec.mean.len()).map(|j| buf[j * TILE + i]));
                        }
                    };
                    gather(profiles[2 * v], &mut points.0);
                    gather(profiles[2 * v + 1], &mut points.1);
                    let (ab, bb) = (aux.inputs[a[v] * TILE + i], aux.inputs[b[v] * TILE + i]);
                    let ([ev], st) = crush::energy_sample(&points.0, &points.1, ab, bb, alpha[v]);
                    if st != Status::Ok || !ev.is_finite() {
                        return NONE;
                    }
                    e[v] = ev;
                }
                let total = e[0] + e[1];
                let sd = rel_sd * total;
                if !(sd > 0.0) {
                    return NONE;
                }
                let r = (loss - total) / sd;
                (-0.5 * r * r, r, f64::NAN, [total, e[0], e[1]])
            }
        }
    }

    /// Evaluates particles `z` (row-major) into `rec` on the current rayon pool, a tile per
    /// task.
    pub fn evaluate(&self, z: &[f64], rec: &mut [f64]) {
        let (d, r) = (self.dim(), self.record_len());
        let n = rec.len() / r;
        debug_assert_eq!(z.len(), n * d);
        rec.par_chunks_mut(TILE * r).enumerate().for_each_init(
            || self.buffers(),
            |b, (t, chunk)| {
                let m = chunk.len() / r;
                let zt = if d == 0 { &[][..] } else { &z[t * TILE * d..(t * TILE + m) * d] };
                self.evaluate_tile(zt, m, b);
                for (i, row) in chunk.chunks_exact_mut(r).enumerate() {
                    self.write_record(b, i, row);
                }
            },
        );
    }

    /// `rec` with Φ(−r) in place of each residual r ([`ITEM_SLOTS`]).
    pub fn finish_records(&self, rec: &mut [f64]) {
        let (r, at) = (self.record_len(), self.ll_at());
        let which: Vec<[bool; 2]> = (0..self.items.len()).map(|k| self.residual_slots(k)).collect();
        rec.par_chunks_mut(r).for_each(|row| {
            for (k, w) in which.iter().enumerate() {
                let slot = at + 2 + k * ITEM_SLOTS;
                for j in 0..2 {
                    if w[j] {
                        row[slot + 1 + j] = phi(-row[slot + 1 + j]);
                    }
                }
            }
        });
    }
}

/// One Metropolis sweep's parameters (all a tile's moves depend on, beside its particles).
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// keys the tiles' random streams: tile t draws from splitmix64(key ^ t)
    pub key: u64,
    pub beta: f64,
    pub scale: f64,
    /// lower Cholesky factor of the proposal covariance, row-major d × d
    pub chol: Vec<f64>,
}

impl Problem {
    /// One random-walk Metropolis step on π_β(z) ∝ N(z; 0, I) L(z)^β of each particle in `z`
    /// and `rec` (whole tiles, the first being tile `first_tile` of the particle system),
    /// proposals z' = z + scale · L ε; tiles in parallel. Each tile's draws depend only on
    /// (key, its index), so any split of the tiles over calls, threads or machines gives the
    /// same bits. Returns the number of accepted proposals.
    fn sweep_tiles(&self, sweep: &Sweep, first_tile: usize, z: &mut [f64], rec: &mut [f64], pool: &Pool) -> usize {
        let (d, r, at) = (self.dim(), self.record_len(), self.ll_at());
        if d == 0 {
            return 0;
        }
        let Sweep { key, beta, scale, ref chol } = *sweep;
        let accepted: Vec<usize> = z
            .par_chunks_mut(TILE * d)
            .zip(rec.par_chunks_mut(TILE * r))
            .enumerate()
            .map(|(t, (zt, rt))| {
                pool.with(self, |w| {
                    let Work { b, zp, eps, u } = w;
                    let m = rt.len() / r;
                    let mut rng = LaneRng::new(splitmix64(key ^ (first_tile + t) as u64));
                    fill_normals(&mut rng, eps);
                    fill_uniforms(&mut rng, u);
                    for ((zo, zn), e) in zt.chunks_exact(d).zip(zp.chunks_exact_mut(d)).zip(eps.chunks_exact(d)) {
                        for (a, (x, lrow)) in zn.iter_mut().zip(chol.chunks_exact(d)).enumerate() {
                            let s: f64 = lrow[..=a].iter().zip(&e[..=a]).map(|(p, q)| p * q).sum();
                            *x = zo[a] + scale * s;
                        }
                    }
                    self.evaluate_tile(&zp[..m * d], m, b);
                    let mut acc = 0;
                    for i in 0..m {
                        let (zo, zn) = (&mut zt[i * d..(i + 1) * d], &zp[i * d..(i + 1) * d]);
                        let prior = 0.5 * zo.iter().zip(zn).map(|(o, n)| (o - n) * (o + n)).sum::<f64>();
                        let (llo, lln) = (rt[i * r + at], b.ll[i]);
                        let log_ratio = prior + if lln == f64::NEG_INFINITY { f64::NEG_INFINITY } else { beta * (lln - llo) };
                        if log_ratio >= 0.0 || u[i].ln() < log_ratio {
                            zo.copy_from_slice(zn);
                            self.write_record(b, i, &mut rt[i * r..(i + 1) * r]);
                            acc += 1;
                        }
                    }
                    acc
                })
            })
            .collect();
        accepted.iter().sum()
    }
}

/// A [`Problem`] with its own per-thread buffers: a worker's side of a distributed sweep.
#[derive(Clone, Debug)]
pub struct Mover {
    pub problem: Problem,
    pool: Pool,
}

impl Mover {
    pub fn new(problem: Problem) -> Mover {
        Mover { problem, pool: Pool::default() }
    }

    /// [`Problem::sweep_tiles`] on particles `z`, `rec` starting at tile `first_tile`, on the
    /// current rayon pool. `z` and `rec` must hold whole tiles but for the system's last; a
    /// sweep of another dimension or with β outside [0, 1] or a scale that is not positive is
    /// refused.
    pub fn sweep(&mut self, sweep: &Sweep, first_tile: usize, z: &mut [f64], rec: &mut [f64]) -> Result<usize, String> {
        let (d, r) = (self.problem.dim(), self.problem.record_len());
        if sweep.chol.len() != d * d || !sweep.chol.iter().all(|v| v.is_finite()) {
            return Err(format!("the sweep's Cholesky factor must hold {d} x {d} finite values"));
        }
        if !((0.0..=1.0).contains(&sweep.beta) && sweep.scale.is_finite() && sweep.scale > 0.0) {
            return Err("the sweep needs beta in [0, 1] and a finite scale > 0".into());
        }
        if d == 0 || !z.len().is_multiple_of(d) || !rec.len().is_multiple_of(r) || z.len() / d != rec.len() / r {
            return Err("z and rec must hold the same particles".into());
        }
        self.pool.fit();
        Ok(self.problem.sweep_tiles(sweep, first_tile, z, rec, &self.pool))
    }
}

/// log Σ exp(x) (−∞ for no finite term).
pub fn log_sum_exp(x: impl Iterator<Item = f64> + Clone) -> f64 {
    let mx = x.clone().fold(f64::NEG_INFINITY, f64::max);
    if mx == f64::NEG_INFINITY {
        return mx;
    }
    mx + x.map(|v| (v - mx).exp()).sum::<f64>().ln()
}

/// A tempered particle system (§13, docs/reconstruction.md).
#[derive(Clone, Debug)]
pub struct Smc {
    pub problem: Problem,
    pub particles: usize,
    pub islands: usize,
    pub seed: u64,
    /// latent coordinates, row-major
    pub z: Vec<f64>,
    /// records ([`Problem::record_len`] a row)
    pub rec: Vec<f64>,
    /// log weights, normalized within each island (log Σ_island exp = 0)
    pub logw: Vec<f64>,
    pub beta: f64,
    /// per island, log of its estimate of Z_β
    pub log_z: Vec<f64>,
    /// model evaluations so far
    pub evals: u64,
    /// calls that drew random numbers (keys the streams)
    calls: u64,
    /// random-walk scale (a multiple of the cloud's covariance Cholesky factor)
    pub scale: f64,
    pub stages: u32,
    /// buffers kept across calls: per-thread work, and the resampling's targets
    pool: Pool,
    spare_z: Vec<f64>,
    spare_rec: Vec<f64>,
}

impl Smc {
    /// Draws `particles` (a multiple of `islands`) from the prior and evaluates them.
    pub fn new(problem: Problem, particles: usize, islands: usize, seed: u64) -> Result<Smc, String> {
        if islands == 0 || particles == 0 || !particles.is_multiple_of(islands) {
            return Err(format!("particles ({particles}) must be a positive multiple of islands ({islands})"));
        }
        let d = problem.dim();
        let r = problem.record_len();
        let mut smc = Smc {
            particles,
            islands,
            seed,
            z: vec![0.0; particles * d],
            rec: vec![f64::NAN; particles * r],
            logw: vec![-((particles / islands) as f64).ln(); particles],
            beta: 0.0,
            log_z: vec![0.0; islands],
            evals: 0,
            calls: 0,
            scale: 2.38 / (d.max(1) as f64).sqrt(),
            stages: 0,
            problem,
            pool: Pool::default(),
            spare_z: Vec::new(),
            spare_rec: Vec::new(),
        };
        let key = smc.next_key();
        smc.z.par_chunks_mut(TILE * d.max(1)).enumerate().for_each(|(t, zt)| {
            let mut rng = LaneRng::new(splitmix64(key ^ t as u64));
            let mut buf = vec![0.0; (zt.len()).div_ceil(8) * 8];
            fill_normals(&mut rng, &mut buf);
            zt.copy_from_slice(&buf[..zt.len()]);
        });
        let (z, mut rec) = (std::mem::take(&mut smc.z), std::mem::take(&mut smc.rec));
        smc.problem.evaluate(&z, &mut rec);
        (smc.z, smc.rec) = (z, rec);
        smc.evals += particles as u64;
        // β = 0: the prior restricted to admitted samples with a finite likelihood
        let at = smc.problem.ll_at();
        let finite: Vec<f64> =
            (0..particles).map(|i| if smc.rec[i * r + at] > f64::NEG_INFINITY { 0.0 } else { f64::NEG_INFINITY }).collect();
        smc.apply_increment(&finite);
        Ok(smc)
    }

    fn next_key(&mut self) -> u64 {
        self.calls += 1;
        splitmix64(splitmix64(self.seed) ^ splitmix64(self.calls.wrapping_mul(0x9E37_79B9_7F4A_7C15)))
    }

    fn island_len(&self) -> usize {
        self.particles / self.islands
    }

    /// Log-likelihood (all items) of particle `i`.
    pub fn ll(&self, i: usize) -> f64 {
        self.rec[i * self.problem.record_len() + self.problem.ll_at()]
    }

    /// Adds log incremental weights `inc` to the weights, normalizes each island and adds
    /// each island's log mean increment to its log Z (islands in parallel, each summed in
    /// particle order).
    fn apply_increment(&mut self, inc: &[f64]) {
        let n = self.island_len();
        let lses: Vec<f64> = self
            .logw
            .par_chunks_mut(n)
            .zip(inc.par_chunks(n))
            .map(|(lw, inc)| {
                lw.iter_mut().zip(inc).for_each(|(w, i)| *w += i);
                let lse = log_sum_exp(lw.iter().copied());
                lw.iter_mut().for_each(|w| *w = if lse.is_finite() { *w - lse } else { f64::NEG_INFINITY });
                lse
            })
            .collect();
        self.log_z.iter_mut().zip(lses).for_each(|(z, l)| *z += l);
    }

    /// The particles' records with each residual slot turned into its predictive CDF value
    /// ([`ITEM_SLOTS`]).
    pub fn records(&self) -> Vec<f64> {
        let mut rec = self.rec.clone();
        self.problem.finish_records(&mut rec);
        rec
    }

    /// Mean over islands of ESS / island size of the weights after tempering to `beta`.
    pub fn ess_fraction_at(&self, beta: f64) -> f64 {
        let ll: Vec<f64> = (0..self.particles).map(|i| self.ll(i)).collect();
        self.ess_fraction_with(&ll, beta)
    }

    /// [`Self::ess_fraction_at`] with the log-likelihoods `ll` given: islands in parallel,
    /// summed in island order (the same bits for any thread count).
    fn ess_fraction_with(&self, ll: &[f64], beta: f64) -> f64 {
        let n = self.island_len();
        let db = beta - self.beta;
        let fractions: Vec<f64> = (0..self.islands)
            .into_par_iter()
            .map(|g| {
                let range = g * n..(g + 1) * n;
                let lw = |i: usize| self.logw[i] + if db > 0.0 { db * ll[i] } else { 0.0 };
                let mx = range.clone().map(lw).fold(f64::NEG_INFINITY, f64::max);
                if mx == f64::NEG_INFINITY {
                    return 0.0;
                }
                let (s, s2) = range.map(|i| (lw(i) - mx).exp()).fold((0.0, 0.0), |(a, b), w| (a + w, b + w * w));
                s * s / s2 / n as f64
            })
            .collect();
        fractions.iter().sum::<f64>() / self.islands as f64
    }

    /// The largest β in (current β, 1] whose incremental weights keep [`Self::ess_fraction_at`]
    /// at `target`: bisection until the bracket is within 0.1 % of the step (at most 50
    /// halvings); 1 if it keeps it at β = 1.
    pub fn next_beta(&self, target: f64) -> f64 {
        let ll: Vec<f64> = (0..self.particles).map(|i| self.ll(i)).collect();
        if self.ess_fraction_with(&ll, 1.0) >= target {
            return 1.0;
        }
        let (mut lo, mut hi) = (self.beta, 1.0);
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            if self.ess_fraction_with(&ll, mid) >= target {
                lo = mid;
            } else {
                hi = mid;
            }
            if lo > self.beta && hi - lo <= 1e-3 * (lo - self.beta) {
                break;
            }
        }
        // at least a tiny step, so tempering always advances
        lo.max(self.beta + 1e-12 * (1.0 - self.beta)).min(1.0)
    }

    /// Tempers to `beta`: weights × L^(β - β_old), log Z updated.
    pub fn reweight(&mut self, beta: f64) {
        let db = beta - self.beta;
        let inc: Vec<f64> = (0..self.particles).map(|i| if db > 0.0 { db * self.ll(i) } else { 0.0 }).collect();
        self.apply_increment(&inc);
        self.beta = beta;
        self.stages += 1;
    }

    /// Systematic resampling within each island (one uniform per island); weights equal after.
    pub fn resample(&mut self) {
        let n = self.island_len();
        let key = self.next_key();
        let mut rng = LaneRng::new(key);
        let mut u = vec![0.0; self.islands.div_ceil(8) * 8];
        fill_uniforms(&mut rng, &mut u);
        let logw = &self.logw;
        // the source of each particle, islands in parallel
        let sources: Vec<Vec<usize>> = (0..self.islands)
            .into_par_iter()
            .map(|g| {
                let base = g * n;
                let w: Vec<f64> = logw[base..base + n].iter().map(|v| v.exp()).collect();
                let (mut cum, mut j) = (0.0, 0);
                (0..n)
                    .map(|k| {
                        let target = (k as f64 + u[g]) / n as f64;
                        while j < n - 1 && cum + w[j] < target {
                            cum += w[j];
                            j += 1;
                        }
                        // skip zero-weight particles at the end of the cumulative sum (where
                        // rounding leaves it short of the last targets), forwards, then back
                        // to the last particle with weight
                        while j < n - 1 && logw[base + j] == f64::NEG_INFINITY {
                            j += 1;
                        }
                        let mut i = j;
                        while i > 0 && logw[base + i] == f64::NEG_INFINITY {
                            i -= 1;
                        }
                        base + i
                    })
                    .collect()
            })
            .collect();
        let src: Vec<usize> = sources.concat();
        fn gather(from: &[f64], to: &mut Vec<f64>, width: usize, src: &[usize]) {
            to.resize(from.len(), 0.0);
            if width > 0 {
                to.par_chunks_mut(width).zip(src).for_each(|(row, &i)| row.copy_from_slice(&from[i * width..(i + 1) * width]));
            }
        }
        let (d, r) = (self.problem.dim(), self.problem.record_len());
        gather(&self.z, &mut self.spare_z, d, &src);
        gather(&self.rec, &mut self.spare_rec, r, &src);
        std::mem::swap(&mut self.z, &mut self.spare_z);
        std::mem::swap(&mut self.rec, &mut self.spare_rec);
        let lw = -(n as f64).ln();
        self.logw.iter_mut().for_each(|w| *w = lw);
    }

    /// Lower Cholesky factor of the weighted covariance of the particles' z (with a small
    /// ridge), row-major d × d. The sums run per island in parallel, then in island order.
    pub fn cloud_cholesky(&self) -> Vec<f64> {
        let (d, n) = (self.problem.dim(), self.island_len());
        let w: Vec<f64> = self.weights();
        let islands = |f: &IslandSum<'_>, len: usize| -> Vec<f64> {
            let parts: Vec<Vec<f64>> = (0..self.islands)
                .into_par_iter()
                .map(|g| {
                    let mut acc = vec![0.0; len];
                    f(&w[g * n..(g + 1) * n], &self.z[g * n * d..(g + 1) * n * d], &mut acc);
                    acc
                })
                .collect();
            parts.iter().fold(vec![0.0; len], |mut t, p| {
                t.iter_mut().zip(p).for_each(|(a, b)| *a += b);
                t
            })
        };
        let mean = islands(
            &|w, z, m| {
                for (wi, zi) in w.iter().zip(z.chunks_exact(d)) {
                    m.iter_mut().zip(zi).for_each(|(m, v)| *m += wi * v);
                }
            },
            d,
        );
        let mut cov = islands(
            &|w, z, cov| {
                for (&wi, zi) in w.iter().zip(z.chunks_exact(d)) {
                    if wi == 0.0 {
                        continue;
                    }
                    for a in 0..d {
                        let da = zi[a] - mean[a];
                        for b in 0..=a {
                            cov[a * d + b] += wi * da * (zi[b] - mean[b]);
                        }
                    }
                }
            },
            d * d,
        );
        for a in 0..d {
            cov[a * d + a] += 1e-10 + 1e-6 * cov[a * d + a];
        }
        // Cholesky (lower)
        let mut l = vec![0.0; d * d];
        for a in 0..d {
            for b in 0..=a {
                let mut s = cov[a * d + b];
                for k in 0..b {
                    s -= l[a * d + k] * l[b * d + k];
                }
                if a == b {
                    l[a * d + a] = s.max(1e-300).sqrt();
                } else {
                    l[a * d + b] = s / l[b * d + b];
                }
            }
        }
        l
    }

    /// Normalized weights over all particles: island weights ∝ Z_island.
    pub fn weights(&self) -> Vec<f64> {
        let n = self.island_len();
        let lse = log_sum_exp(self.log_z.iter().copied());
        let mut w = vec![0.0; self.particles];
        for g in 0..self.islands {
            let wg = if lse.is_finite() { (self.log_z[g] - lse).exp() } else { 1.0 / self.islands as f64 };
            for (wi, lw) in w[g * n..(g + 1) * n].iter_mut().zip(&self.logw[g * n..(g + 1) * n]) {
                *wi = wg * lw.exp();
            }
        }
        w
    }

    /// `k` random-walk Metropolis sweeps of every particle at the current β
    /// ([`Self::begin_sweep`], [`Problem::sweep_tiles`], [`Self::end_sweep`]). Returns the
    /// mean acceptance rate.
    pub fn moves(&mut self, k: usize) -> f64 {
        if self.problem.dim() == 0 || k == 0 {
            return 0.0;
        }
        let mut total = 0.0;
        for _ in 0..k {
            let sweep = self.begin_sweep();
            self.pool.fit();
            let accepted = self.problem.sweep_tiles(&sweep, 0, &mut self.z, &mut self.rec, &self.pool);
            total += self.end_sweep(accepted);
        }
        total / k as f64
    }

    /// The next sweep's parameters: its random-stream key, β, the scale and the cloud's
    /// Cholesky factor.
    pub fn begin_sweep(&mut self) -> Sweep {
        Sweep { key: self.next_key(), beta: self.beta, scale: self.scale, chol: self.cloud_cholesky() }
    }

    /// Books a sweep of all particles that accepted `accepted` proposals, and adapts the scale
    /// towards an acceptance rate of about 0.25 (× exp(1.5 (rate − 0.25)), in [0.5, 2]).
    /// Returns the acceptance rate.
    pub fn end_sweep(&mut self, accepted: usize) -> f64 {
        self.evals += self.particles as u64;
        let rate = accepted as f64 / self.particles as f64;
        self.scale *= (rate - 0.25).mul_add(1.5, 0.0).exp().clamp(0.5, 2.0);
        rate
    }

    /// The system's state (particles, records, weights, temperature, log Z, counters, scale)
    /// as bytes: with the same problem, [`Self::restore`] continues it bit for bit.
    pub fn state_bytes(&self) -> Vec<u8> {
        let mut out = STATE_MAGIC.to_vec();
        let words = [
            self.particles as u64,
            self.islands as u64,
            self.seed,
            self.evals,
            self.calls,
            self.stages as u64,
            self.z.len() as u64,
            self.rec.len() as u64,
        ];
        words.iter().for_each(|w| out.extend_from_slice(&w.to_le_bytes()));
        for v in [self.beta, self.scale] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for xs in [&self.log_z, &self.logw, &self.z, &self.rec] {
            xs.iter().for_each(|v| out.extend_from_slice(&v.to_le_bytes()));
        }
        out
    }

    /// Restores a state written by [`Self::state_bytes`] of a system of the same size, seed
    /// and problem shape; anything else is refused.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), String> {
        let body = bytes.strip_prefix(STATE_MAGIC).ok_or("not a reconstruction state")?;
        let mut at = 0;
        let mut word = || -> Result<u64, String> {
            let b = body.get(at..at + 8).ok_or("truncated")?;
            at += 8;
            Ok(u64::from_le_bytes(b.try_into().map_err(|_| "truncated")?))
        };
        let (particles, islands, seed, evals, calls, stages, nz, nrec) =
            (word()?, word()?, word()?, word()?, word()?, word()?, word()?, word()?);
        let (beta, scale) = (f64::from_bits(word()?), f64::from_bits(word()?));
        if (particles, islands, seed, nz, nrec)
            != (self.particles as u64, self.islands as u64, self.seed, self.z.len() as u64, self.rec.len() as u64)
        {
            return Err("belongs to a different particle system".into());
        }
        let mut floats = |n: usize| -> Result<Vec<f64>, String> { (0..n).map(|_| word().map(f64::from_bits)).collect() };
        let (log_z, logw, z, rec) = (floats(self.islands)?, floats(self.particles)?, floats(self.z.len())?, floats(self.rec.len())?);
        if at != body.len() || !(0.0..=1.0).contains(&beta) {
            return Err("damaged".into());
        }
        (self.evals, self.calls, self.stages, self.beta, self.scale) = (evals, calls, stages as u32, beta, scale);
        (self.log_z, self.logw, self.z, self.rec) = (log_z, logw, z, rec);
        Ok(())
    }

    /// ESS (Σw)²/Σw² of the combined weights.
    pub fn ess(&self) -> f64 {
        let w = self.weights();
        let (s, s2) = w.iter().fold((0.0, 0.0), |(a, b), &v| (a + v, b + v * v));
        if s2 > 0.0 {
            s * s / s2
        } else {
            0.0
        }
    }
}

/// ESS of weights given as logs.
pub fn ess_of_log(lw: &[f64]) -> f64 {
    let mx = lw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if mx == f64::NEG_INFINITY {
        return 0.0;
    }
    let (s, s2) = lw.iter().fold((0.0, 0.0), |(a, b), &v| {
        let w = (v - mx).exp();
        (a + w, b + w * w)
    });
    s * s / s2
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mc::{Dist, Model};
    use crate::physics::momentum::{MomentumInput, MomentumOutput, RatioMode};

    /// Momentum with v1 ~ N(13, 3), v2 ~ N(11, 3), vehicle 2's run-out distance and drag
    /// uncertain; ΔV_1 observed as `dv1` ± `sd`, vehicle 2's run-out when `runout`.
    pub(crate) fn problem(dv1: f64, sd: f64, runout: bool) -> Problem {
        let model = Model::Momentum(RatioMode::FractionOfCritical);
        let scalars = MomentumInput::NAMES
            .iter()
            .map(|&name| match name {
                "m1" => Dist::Const(1500.0),
                "m2" => Dist::Const(1400.0),
                "k1" => Dist::Const(1.3),
                "k2" => Dist::Const(1.25),
                "x1" => Dist::Const(0.3),
                "y1" | "y2" => Dist::Const(1.9),
                "x2" => Dist::Const(-0.2),
                "theta" => Dist::Const(-2.4),
                "theta_n" => Dist::Const(0.3),
                "e" => Dist::Const(0.1),
                "ratio" => Dist::Const(1.0),
                "v1" => Dist::Normal { mean: 13.0, sd: 3.0 },
                "v2" => Dist::Normal { mean: 11.0, sd: 3.0 },
                _ => Dist::Const(0.0),
            })
            .collect();
        let mut ok = [false; Status::ALL.len()];
        ok[Status::Ok as usize] = true;
        let study = Study::new(model, scalars, vec![], vec![], vec![], ok, ok, 0, 1, 1, 16).unwrap();
        let nrm = |mean: f64, sd: f64| Dist::Normal { mean, sd };
        let aux = Sampler::new(&["distance", "drag"], &[], vec![nrm(3.4, 0.3), nrm(0.7, 0.05)], vec![], vec![]).unwrap();
        let out = |n: &str| MomentumOutput::NAMES.iter().position(|x| *x == n).unwrap();
        let mut items = vec![Item::Observe { col: Column::Output(out("delta_v1")), value: dv1, sd }];
        if runout {
            let (vx, vy) = (out("v2x_after"), out("v2y_after"));
            items.push(Item::RunOut { vx, vy, distance: 0, drag: 1, direction: -0.6, direction_sd: 0.1, speed_sd: 0.5 });
        }
        Problem::new(study, aux, items, ok).unwrap()
    }

    fn tempered(threads: usize) -> Smc {
        crate::batch::install(Some(threads), || {
            let mut smc = Smc::new(problem(6.5, 0.25, true), 2048, 8, 3).unwrap();
            while smc.beta < 1.0 {
                let beta = smc.next_beta(0.5);
                smc.reweight(beta);
                if beta < 1.0 {
                    smc.resample();
                    smc.moves(3);
                }
            }
            smc
        })
        .unwrap()
    }

    /// The lane paths of the observations, bounds and run-outs (with and without a direction,
    /// derived values written or not) give the bits of [`Problem::item`] sample by sample,
    /// with unusable samples (non-finite outputs, a negative distance, zero or infinite drag
    /// with zero distance) among them.
    #[test]
    fn lane_evaluation_is_the_sample_by_sample_evaluation() {
        let mut p = problem(6.5, 0.5, true);
        let out = |n: &str| MomentumOutput::NAMES.iter().position(|x| *x == n).unwrap();
        let v1 = MomentumInput::NAMES.iter().position(|x| *x == "v1").unwrap();
        let (vx, vy) = (out("v2x_after"), out("v2y_after"));
        p.items.extend([
            Item::Observe { col: Column::Input(v1), value: 14.0, sd: 2.0 },
            Item::Bounds { col: Column::Output(out("delta_v2")), lo: 3.0, hi: 9.0 },
            Item::RunOut { vx, vy, distance: 0, drag: 1, direction: f64::NAN, direction_sd: f64::NAN, speed_sd: 0.7 },
            Item::RunOut { vx, vy, distance: 0, drag: 1, direction: 3.1, direction_sd: 0.2, speed_sd: 0.4 },
        ]);
        let (d, m) = (p.dim(), 203); // a ragged tile
        let mut rng = LaneRng::new(5);
        let mut z = vec![0.0; (m * d).div_ceil(8) * 8];
        fill_normals(&mut rng, &mut z);
        let mut b = p.buffers();
        p.evaluate_tile(&z[..m * d], m, &mut b);
        // unusable samples: non-finite outputs and evidence inputs out of their domain
        let (ddv1, ddv2) = (out("delta_v1"), out("delta_v2"));
        for (i, (k, v)) in [(ddv1, f64::NAN), (vx, f64::INFINITY), (vy, f64::NAN), (ddv2, f64::NAN)].into_iter().enumerate() {
            b.sc.outputs[k * TILE + 3 * i] = v;
        }
        b.aux.inputs[20] = -1.0; // distance
        b.aux.inputs[TILE + 21] = 0.0; // drag
        (b.aux.inputs[22], b.aux.inputs[TILE + 22]) = (0.0, f64::INFINITY); // inf · 0
        for derived in [true, false] {
            b.slots.fill(f64::NAN);
            p.evaluate_items(m, &mut b, derived);
            for i in 0..m {
                let mut total = if p.accept[b.sc.status[i] as usize] { 0.0 } else { f64::NEG_INFINITY };
                for (k, item) in p.items.iter().enumerate() {
                    let (l, r1, r2, x) = p.item(item, &b.sc, &b.aux, i, &mut (Vec::new(), Vec::new()));
                    let got: Vec<u64> = (0..ITEM_SLOTS).map(|j| b.slots[(k * ITEM_SLOTS + j) * TILE + i].to_bits()).collect();
                    let want = [l, r1, r2, x[0], x[1], x[2]];
                    let used = if derived || !matches!(item, Item::RunOut { .. }) { 6 } else { 3 };
                    let want: Vec<u64> =
                        want.iter().enumerate().map(|(j, v)| if j < used { *v } else { f64::NAN }).map(f64::to_bits).collect();
                    assert_eq!(got, want, "item {k}, sample {i}, derived {derived}");
                    total += if l.is_nan() { f64::NEG_INFINITY } else { l };
                }
                assert_eq!(b.ll[i].to_bits(), total.to_bits(), "log L of sample {i}");
            }
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_bits_on_any_thread_count() {
        let (a, b) = (tempered(1), tempered(2));
        assert!(a.stages > 1);
        assert_eq!(a.state_bytes(), b.state_bytes());
    }

    #[test]
    fn a_sweep_split_over_calls_at_tile_boundaries_changes_no_bit() {
        let mut whole = Smc::new(problem(6.5, 0.25, true), 1024, 4, 5).unwrap();
        whole.reweight(0.3);
        let mut split = whole.clone();
        whole.moves(1);
        let sweep = split.begin_sweep();
        let (d, r) = (split.problem.dim(), split.problem.record_len());
        let mut mover = Mover::new(split.problem.clone());
        let at = 3 * TILE; // tiles 0-2 in one call, 3 in another
        let (z0, z1) = split.z.split_at_mut(at * d);
        let (r0, r1) = split.rec.split_at_mut(at * r);
        let accepted = mover.sweep(&sweep, 0, z0, r0).unwrap() + mover.sweep(&sweep, 3, z1, r1).unwrap();
        split.end_sweep(accepted);
        assert_eq!(whole.state_bytes(), split.state_bytes());
    }

    #[test]
    fn a_restored_state_continues_bit_for_bit() {
        let mut a = Smc::new(problem(6.5, 0.25, false), 512, 4, 9).unwrap();
        a.reweight(0.2);
        a.resample();
        a.moves(1);
        let saved = a.state_bytes();
        a.moves(2);
        let mut b = Smc::new(problem(6.5, 0.25, false), 512, 4, 9).unwrap();
        b.restore(&saved).unwrap();
        b.moves(2);
        assert_eq!(a.state_bytes(), b.state_bytes());
        // another system's state, a damaged one, and a temperature outside [0, 1] are refused
        let mut other = Smc::new(problem(6.5, 0.25, false), 256, 4, 9).unwrap();
        assert!(other.restore(&saved).is_err());
        assert!(b.restore(&saved[..saved.len() - 1]).is_err());
        let mut bad = saved.clone();
        let beta_at = STATE_MAGIC.len() + 8 * 8;
        bad[beta_at..beta_at + 8].copy_from_slice(&2.0f64.to_le_bytes());
        assert!(b.restore(&bad).is_err());
    }

    #[test]
    fn log_evidence_of_an_observed_input_matches_the_closed_form() {
        // v1 ~ N(13, 3) observed as 20 ± 0.5: Z = s/sqrt(3² + s²) exp(-½ (13 - 20)²/(3² + s²))
        let mut p = problem(0.0, 1.0, false);
        let v1 = MomentumInput::NAMES.iter().position(|x| *x == "v1").unwrap();
        p.items = vec![Item::Observe { col: Column::Input(v1), value: 20.0, sd: 0.5 }];
        let mut smc = Smc::new(p, 8192, 16, 2).unwrap();
        while smc.beta < 1.0 {
            let beta = smc.next_beta(0.5);
            smc.reweight(beta);
            if beta < 1.0 {
                smc.resample();
                smc.moves(5);
            }
        }
        let s2: f64 = 9.0 + 0.25;
        let exact = (0.5 / s2.sqrt()).ln() - 0.5 * 49.0 / s2;
        let z: Vec<f64> = smc.log_z.clone();
        let mean = log_sum_exp(z.iter().copied()) - (z.len() as f64).ln();
        let sd = (z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (z.len() - 1) as f64).sqrt() / (z.len() as f64).sqrt();
        assert!((mean - exact).abs() < 4.0 * sd + 0.02, "log Z {mean} ± {sd}, exact {exact}");
    }
}
