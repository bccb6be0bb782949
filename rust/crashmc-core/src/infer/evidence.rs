//! Evidence items (§13): what each kind of evidence reads, how it is checked, and its
//! likelihood factor, on a tile of samples (vector lanes where the arithmetic allows) and
//! sample by sample.
//!
//! A kind of evidence is a variant of [`Item`] with its rule in [`Item::check`], its check
//! slots in [`Item::residual_slots`] and its factor in `Evidence::evaluate_items` and
//! `Evidence::item`; the binding's constructor and the Python dataclass are the only other
//! places that know it (docs/contributing.md).

use crate::mc::{Sampler, Scratch, StudyError, Tile, TILE};
use crate::physics::crush::{self, Face};
use crate::physics::G;
use crate::simd::fastmath::FastTrig;
use crate::simd::lanes::{F64x8, LaneBuf, Real, LANES};
use crate::simd::{isa, with_isa};
use crate::Status;

/// Slots per evidence item in a particle's record: log L_k, two predictive CDF values
/// (NaN when unused), three derived values (NaN when unused). While the particles move, the
/// CDF slots hold the standardized residuals r they are Φ(−r) of (`Smc::records` applies
/// Φ): only the records handed out need them.
pub const ITEM_SLOTS: usize = 6;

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

/// The sizes an item's columns are checked against.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Dims {
    pub n_inputs: usize,
    pub n_outputs: usize,
    pub n_aux: usize,
    pub n_profiles: usize,
}

impl Item {
    /// Checks item `k`'s columns against the model's and the evidence inputs' sizes, and its
    /// parameters; errors name the item (`evidence[k]`) and the rule.
    pub(crate) fn check(&self, k: usize, dims: Dims) -> Result<(), StudyError> {
        let Dims { n_inputs, n_outputs, n_aux, n_profiles } = dims;
        let bad = |rule: String| Err(StudyError::option("evidence", format!("item {k}: {rule}")));
        let col_ok = |c: Column| match c {
            Column::Input(i) => i < n_inputs,
            Column::Output(i) => i < n_outputs,
            Column::Aux(i) => i < n_aux,
        };
        let positive = |x: f64| x.is_finite() && x > 0.0;
        match *self {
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
        Ok(())
    }

    /// Which of the item's two check slots hold a residual r, reported as Φ(−r) (the others
    /// an indicator or NaN).
    pub(crate) fn residual_slots(&self) -> [bool; 2] {
        match *self {
            Item::Observe { .. } | Item::CrushEnergy { .. } => [true, false],
            Item::Bounds { .. } => [false, false],
            Item::RunOut { direction, .. } => [true, direction.is_finite()],
        }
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

/// Per-thread buffers of an evaluation: the tile's draws, inputs and outputs, the evidence
/// inputs, and per particle log L and its items' slots ([`ITEM_SLOTS`] each; item-major
/// columns of [`TILE`]: slot j of item k at (k · ITEM_SLOTS + j) · TILE).
pub(crate) struct Buffers {
    pub(crate) sc: Scratch,
    pub(crate) aux: Tile,
    pub(crate) az: LaneBuf,
    pub(crate) au: LaneBuf,
    pub(crate) ll: Vec<f64>,
    pub(crate) slots: Vec<f64>,
    /// a crush profile's depths and positions for one particle
    pub(crate) points: (Vec<f64>, Vec<f64>),
}

/// What evaluating the items needs of a problem: its items, the statuses it admits and the
/// evidence inputs' sampler (a crush-energy item's profiles).
pub(crate) struct Evidence<'a> {
    pub(crate) items: &'a [Item],
    pub(crate) accept: &'a [bool; Status::ALL.len()],
    pub(crate) aux: &'a Sampler,
}

impl Evidence<'_> {
    /// Each of the first `m` samples' log L and item slots, from the drawn and solved tile in
    /// `b`: item by item over the tile, in vector lanes for the observations, bounds and
    /// run-outs (the same bits as sample by sample: the lane arithmetic equals the scalar).
    /// With `derived` false a run-out's derived values (s, speed, heading) are left unwritten
    /// and its heading is computed only for a direction: the weighted engine's blocks write no
    /// records.
    pub(crate) fn evaluate_items(&self, m: usize, b: &mut Buffers, derived: bool) {
        with_isa!(isa(); p: &Evidence<'_> = self, m: usize = m, b: &mut Buffers = b, derived: bool = derived => {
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

    /// (log L, residual or indicator 1, residual 2, derived values) of one item for sample
    /// `i` of the evaluated tile (`sc`, `aux`): how a crush-energy item is evaluated, and the
    /// sample-by-sample reference the tests hold the lane paths of the others to.
    pub(crate) fn item(
        &self,
        item: &Item,
        sc: &Scratch,
        aux: &Tile,
        i: usize,
        points: &mut (Vec<f64>, Vec<f64>),
    ) -> (f64, f64, f64, [f64; 3]) {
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
}
