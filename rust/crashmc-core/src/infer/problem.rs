//! A reconstruction problem: the prior, the evidence's own inputs and items, and the particle
//! record they are evaluated into ([`RecordLayout`]).

use rayon::prelude::*;

use crate::infer::evidence::{Buffers, Dims, Evidence, Item, ITEM_SLOTS};
use crate::mc::dist::phi;
use crate::mc::{Prior, Sampler, StudyError, MAX_IN, TILE};
use crate::Status;

/// Where each value of a particle record lives: inputs, outputs, evidence inputs, log L, the
/// status, then [`ITEM_SLOTS`] per item (log L_k, two check values, three derived values).
/// The one description of the record: the binding exports it, and Python reads every offset
/// from it by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecordLayout {
    pub n_inputs: usize,
    pub n_outputs: usize,
    pub n_aux: usize,
    pub n_items: usize,
}

impl RecordLayout {
    /// Check values per item (predictive CDF values, or an indicator for bounds).
    pub const CHECKS: usize = 2;
    /// Derived values per item (e.g. a run-out's speed, model speed and direction).
    pub const DERIVED: usize = 3;

    /// Values per record.
    pub fn width(&self) -> usize {
        self.log_likelihood() + 2 + ITEM_SLOTS * self.n_items
    }
    pub fn input(&self, k: usize) -> usize {
        k
    }
    pub fn output(&self, k: usize) -> usize {
        self.n_inputs + k
    }
    pub fn aux(&self, k: usize) -> usize {
        self.n_inputs + self.n_outputs + k
    }
    /// log L of all items.
    pub fn log_likelihood(&self) -> usize {
        self.n_inputs + self.n_outputs + self.n_aux
    }
    /// The sample's status code.
    pub fn status(&self) -> usize {
        self.log_likelihood() + 1
    }
    /// log L_k of item `k`.
    pub fn item_log_likelihood(&self, k: usize) -> usize {
        self.log_likelihood() + 2 + k * ITEM_SLOTS
    }
    /// Check value `j` (< [`Self::CHECKS`]) of item `k`.
    pub fn item_check(&self, k: usize, j: usize) -> usize {
        debug_assert!(j < Self::CHECKS);
        self.item_log_likelihood(k) + 1 + j
    }
    /// Derived value `j` (< [`Self::DERIVED`]) of item `k`.
    pub fn item_derived(&self, k: usize, j: usize) -> usize {
        debug_assert!(j < Self::DERIVED);
        self.item_log_likelihood(k) + 1 + Self::CHECKS + j
    }
}

/// A reconstruction problem: the prior (model and input distributions), the evidence's own
/// inputs, the items, and the statuses whose samples the posterior admits.
#[derive(Clone, Debug)]
pub struct Problem {
    pub prior: Prior,
    pub aux: Sampler,
    pub items: Vec<Item>,
    pub accept: [bool; Status::ALL.len()],
    n_inputs: usize,
    n_outputs: usize,
}

impl Problem {
    /// Checks every item's columns against the model and the evidence inputs, and its
    /// parameters; errors name the item (`evidence[k]`) and the rule.
    pub fn new(prior: Prior, aux: Sampler, items: Vec<Item>, accept: [bool; Status::ALL.len()]) -> Result<Problem, StudyError> {
        let (n_inputs, n_outputs) = (prior.model.input_names().len(), prior.model.output_names().len());
        let (n_aux, n_profiles) = (aux.scalars.len(), aux.profiles.len());
        if n_aux > MAX_IN {
            return Err(StudyError::option(
                "evidence",
                format!("has {n_aux} evidence inputs; at most {MAX_IN} (a run-out has 2, a crush-energy item 4)"),
            ));
        }
        let dims = Dims { n_inputs, n_outputs, n_aux, n_profiles };
        for (k, item) in items.iter().enumerate() {
            item.check(k, dims)?;
        }
        Ok(Problem { prior, aux, items, accept, n_inputs, n_outputs })
    }

    /// Latent coordinates of a particle: the study's normals, its uniforms, the evidence
    /// inputs' normals and uniforms.
    pub fn dim(&self) -> usize {
        let s = &self.prior.sampler;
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

    /// The particle record's layout.
    pub fn layout(&self) -> RecordLayout {
        RecordLayout { n_inputs: self.n_inputs, n_outputs: self.n_outputs, n_aux: self.n_aux(), n_items: self.items.len() }
    }

    /// Values per particle record ([`RecordLayout::width`]).
    pub fn record_len(&self) -> usize {
        self.layout().width()
    }

    /// Offset of log L in a record ([`RecordLayout::log_likelihood`]).
    pub fn ll_at(&self) -> usize {
        self.layout().log_likelihood()
    }
}

impl Problem {
    /// The items' evaluation ([`Evidence`]).
    pub(crate) fn evidence(&self) -> Evidence<'_> {
        Evidence { items: &self.items, accept: &self.accept, aux: &self.aux }
    }

    /// Each of the first `m` samples' log L and item slots ([`Evidence::evaluate_items`]).
    pub(crate) fn evaluate_items(&self, m: usize, b: &mut Buffers, derived: bool) {
        self.evidence().evaluate_items(m, b, derived)
    }

    pub(crate) fn buffers(&self) -> Buffers {
        let (az, au) = self.aux.latent_buffers();
        Buffers {
            sc: self.prior.scratch(0),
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
    pub(crate) fn evaluate_tile(&self, z: &[f64], m: usize, b: &mut Buffers) {
        let d = self.dim();
        // lanes past m: z = 0 (the median)
        self.set_latent(b, |c, i| if i < m { z[i * d + c] } else { 0.0 });
        self.solve_latent(m, b, None, true);
    }

    /// Sets a tile's latent columns from `z(c, i)` (coordinate c of lane i): the study's
    /// normals, its uniforms as Φ(z), the evidence inputs' normals and uniforms.
    pub(crate) fn set_latent(&self, b: &mut Buffers, z: impl Fn(usize, usize) -> f64) {
        let s = &self.prior.sampler;
        let (nz, nu, anz, anu) = (s.normals(), s.uniforms(), self.aux.normals(), self.aux.uniforms());
        let col = |buf: &mut [f64], c: usize, off: usize, uniform: bool| {
            let out = &mut buf[c * TILE..(c + 1) * TILE];
            for (i, x) in out.iter_mut().enumerate() {
                let v = z(off, i);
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
    }

    /// Maps a tile's latent columns to inputs, solves its first `m` samples (the outputs
    /// `stored` picks, all for None) and evaluates the items (their derived values when
    /// `derived`).
    pub(crate) fn solve_latent(&self, m: usize, b: &mut Buffers, stored: Option<&[bool]>, derived: bool) {
        self.prior.sampler.fill(&b.sc.z, &b.sc.u, &mut b.sc.tile);
        self.prior.solve_tile(m, &mut b.sc, |k| stored.is_none_or(|s| s[k]));
        self.aux.fill(&b.az, &b.au, &mut b.aux);
        self.evaluate_items(m, b, derived);
    }

    /// Writes particle `i` of the evaluated tile in `b` as a record.
    pub(crate) fn write_record(&self, b: &Buffers, i: usize, row: &mut [f64]) {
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
        let (r, layout) = (self.record_len(), self.layout());
        let which: Vec<[bool; 2]> = self.items.iter().map(Item::residual_slots).collect();
        rec.par_chunks_mut(r).for_each(|row| {
            for (k, w) in which.iter().enumerate() {
                for (j, &residual) in w.iter().enumerate() {
                    if residual {
                        let c = layout.item_check(k, j);
                        row[c] = phi(-row[c]);
                    }
                }
            }
        });
    }
}
