//! Studies: a model with distributions on its inputs, validated, with the statistics' shifts
//! and histogram ranges fixed (the nominal solve and the pilot); and how a tile of samples is
//! drawn and solved. Running blocks and designs is in [`super::run`].

use super::dist::Dist;
use super::error::StudyError;
use super::rng::{normals_into, splitmix64, uniforms_generic, LaneRng};
use super::sampling::{Sampler, Tile, TILE};
use super::spec::{bes, Model, PairSpec, ProfileSpec, MAX_IN, MAX_OUT};
use crate::batch;
use crate::kernel::status::Status;
use crate::kernel::{Col, Kernel, PointCol};
use crate::physics::crash3::{self, Crash3Input, ProfileCols, Profiles};
use crate::physics::energy::{self, EnergyInput, EnergyOutput};
use crate::physics::momentum::{self, MomentumInput, MomentumOutput};
use crate::simd::lanes::LaneBuf;
use crate::simd::{isa, with_isa};
use crate::stats::accum::{Accumulator, BlockSums};

/// A Monte Carlo study: everything that fixes its result, seed and sample count included.
#[derive(Clone, Debug)]
pub struct Study {
    pub model: Model,
    /// the sampled inputs: distributions, pairs, profiles, and the map from draws to inputs
    pub sampler: Sampler,
    /// indices into [`Model::output_names`] of the tracked outputs
    pub tracked: Vec<usize>,
    /// statuses whose samples enter the statistics
    pub accept: [bool; Status::ALL.len()],
    /// statuses whose samples enter the statistics of the outputs that depend on the
    /// recovered speeds ([`energy::SPEED_OUTPUTS`]): by default `accept` without
    /// ILL_CONDITIONED, whose speeds the evidence does not determine (§4)
    pub accept_speeds: [bool; Status::ALL.len()],
    /// per tracked output, whether it is one of [`energy::SPEED_OUTPUTS`]
    pub(super) speed_tracked: Vec<bool>,
    pub seed: u64,
    pub n: u64,
    pub block_size: usize,
    pub bins: usize,
    pub(super) shifts: Vec<f64>,
    pub(super) ranges: Vec<(f64, f64)>,
    /// output columns the statistics need stored: the tracked ones, and for crash3 the crush
    /// energies the barrier equivalent speeds are computed from
    stored: Vec<bool>,
    /// block 0's statistics, from the pilot's own solves (so a run does not solve it again)
    pub(super) block0: Option<Accumulator>,
}

/// The pilot keeps block 0's tracked outputs for [`Study::run`] up to this many values
/// (16 MiB); a larger block is solved again instead.
pub(super) const PILOT_KEEP_MAX: usize = 1 << 21;

/// Reusable per-thread buffers.
pub struct Scratch {
    pub(super) sums: BlockSums,
    /// a tile's inputs and profiles
    pub tile: Tile,
    /// a tile's outputs, output-major (`TILE` values each)
    pub outputs: LaneBuf,
    pub status: [u8; TILE],
    /// the tile's latent draws: [`TILE`] standard normals (uniforms) per column, one column
    /// per draw of a sample in [`Sampler::fill`]'s order
    pub z: LaneBuf,
    pub u: LaneBuf,
}

/// Block 0 as the pilot solved it: statuses, and per tile the tracked outputs output-major.
struct Pilot {
    status: Vec<u8>,
    outputs: Vec<f64>,
}

/// Draws a whole tile of `sampler`'s inputs from `rng`: all its normals into `z`, then all its
/// uniforms into `u`, mapped to inputs by [`Sampler::fill`].
pub(crate) fn draw_tile(sampler: &Sampler, rng: &mut LaneRng, z: &mut LaneBuf, u: &mut LaneBuf, tile: &mut Tile) {
    let isa = isa();
    normals_into(isa, rng, z);
    with_isa!(isa; sampler: &Sampler = sampler, rng: &mut LaneRng = rng, z: &LaneBuf = z, u: &mut LaneBuf = u, tile: &mut Tile = tile => {
        // this body is compiled for the ISA: the fill inlines into it
        uniforms_generic(rng, u);
        sampler.fill(z, u, tile)
    })
}

/// A histogram range from a pilot's [min, max]: widened by half its span on either side.
pub(crate) fn pilot_range(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo <= hi) {
        return (-1.0, 1.0); // no pilot value: any range will do
    }
    let span = hi - lo;
    let pad = if span > 0.0 { 0.5 * span } else { 1e-6 * lo.abs().max(1e-300) };
    (lo - pad, hi + pad)
}

impl Study {
    /// Validates the study, then fixes the statistics' shifts (the nominal solve) and
    /// histogram ranges (a pilot over block 0, widened by half its span on each side); the
    /// pilot's solves also give block 0's statistics, which [`Self::run`] merges.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        model: Model,
        scalars: Vec<Dist>,
        pairs: Vec<PairSpec>,
        profiles: Vec<ProfileSpec>,
        tracked: Vec<usize>,
        accept: [bool; Status::ALL.len()],
        accept_speeds: [bool; Status::ALL.len()],
        seed: u64,
        n: u64,
        block_size: usize,
        bins: usize,
    ) -> Result<Study, StudyError> {
        let sampler = Sampler::new(model.input_names(), model.profile_names(), scalars, pairs, profiles)?;
        let names_out = model.output_names();
        let n_out = names_out.len();
        if tracked.iter().any(|&k| k >= n_out) {
            return Err(StudyError::option("outputs", "tracked output index out of range"));
        }
        if block_size == 0 {
            return Err(StudyError::option("block_size", "must be > 0"));
        }
        if bins == 0 || bins > 1 << 24 {
            return Err(StudyError::option("bins", "must be in [1, 2^24]"));
        }
        let mut stored = vec![false; n_out];
        for &k in &tracked {
            stored[k] = true;
        }
        if let Model::Crash3 { .. } = model {
            (stored[0], stored[1]) = (true, true); // energy1, energy2
        }
        let speed_tracked = tracked.iter().map(|&k| energy::SPEED_OUTPUTS.contains(&names_out[k])).collect();
        let mut study = Study {
            stored,
            speed_tracked,
            accept_speeds,
            model,
            sampler,
            tracked,
            accept,
            seed,
            n,
            block_size,
            bins,
            shifts: Vec::new(),
            ranges: Vec::new(),
            block0: None,
        };
        study.shifts = study.nominal();
        let (ranges, pilot) = study.pilot();
        study.ranges = ranges;
        study.block0 = pilot.map(|p| study.block0_from(&p));
        Ok(study)
    }

    /// Stores `outputs` too (indices into [`Model::output_names`]) when a tile is solved with
    /// `all` false, beside those the statistics read.
    pub(crate) fn store_outputs(&mut self, outputs: impl IntoIterator<Item = usize>) {
        for k in outputs {
            if let Some(s) = self.stored.get_mut(k) {
                *s = true;
            }
        }
    }

    /// The crush profiles' specs (crash3), in [`crate::mc::spec::PROFILE_NAMES`] order.
    pub fn profiles(&self) -> &[ProfileSpec] {
        &self.sampler.profiles
    }

    /// (group, part) of each coordinate of a design ([`Sampler::dimensions`]).
    pub fn dimensions(&self) -> Vec<(String, String)> {
        self.sampler.dimensions(self.model.input_names(), self.model.profile_names())
    }

    pub fn n_blocks(&self) -> u64 {
        self.n.div_ceil(self.block_size as u64)
    }

    pub(crate) fn block_len(&self, b: u64) -> usize {
        let start = b * self.block_size as u64;
        (self.n.saturating_sub(start)).min(self.block_size as u64) as usize
    }

    /// The random stream of block `b`: a function of (seed, b) only.
    pub fn block_stream(&self, b: u64) -> LaneRng {
        LaneRng::new(splitmix64(splitmix64(self.seed) ^ b))
    }

    pub fn scratch(&self) -> Scratch {
        let (z, u) = self.sampler.latent_buffers();
        Scratch {
            sums: BlockSums::new(self.tracked.len()),
            tile: self.sampler.tile(),
            outputs: LaneBuf::filled(f64::NAN, MAX_OUT * TILE),
            status: [0; TILE],
            z,
            u,
        }
    }

    /// Draws a whole tile from the block's stream: all its normals, then all its uniforms,
    /// mapped to inputs by [`Sampler::fill`].
    pub(crate) fn sample_tile(&self, rng: &mut LaneRng, sc: &mut Scratch) {
        draw_tile(&self.sampler, rng, &mut sc.z, &mut sc.u, &mut sc.tile)
    }

    /// Maps up to [`TILE`] rows of a design into the tile's inputs ([`Sampler::map_uniforms`]).
    pub(super) fn design_tile(&self, design: &[f64], sc: &mut Scratch) {
        with_isa!(isa(); sampler: &Sampler = &self.sampler, design: &[f64] = design, sc: &mut Scratch = sc => {
            sampler.map_uniforms(design, &mut sc.z, &mut sc.u, &mut sc.tile)
        })
    }

    /// Draws and solves block `b` a tile at a time, handing each tile (its first `m` samples
    /// in `sc`) to `f`: the one place where a block's samples come from, so the run, the pilot
    /// and the kept samples see the same draws.
    /// With `all_outputs` false only the tracked outputs are stored (the others are solved
    /// but not written).
    pub(super) fn run_tiles(&self, b: u64, sc: &mut Scratch, all_outputs: bool, mut f: impl FnMut(&Scratch, usize)) {
        let mut rng = self.block_stream(b);
        let len = self.block_len(b);
        let mut start = 0;
        while start < len {
            let m = TILE.min(len - start);
            self.sample_tile(&mut rng, sc);
            self.solve_tile(m, sc, all_outputs);
            f(sc, m);
            start += m;
        }
    }

    /// Input columns of the first `m` samples of a tile. Constants too are full columns
    /// (filled by [`Sampler::tile`]): one kind of column, so the lane kernels load every input
    /// the same way, with no branch per column on its kind.
    fn tile_columns<'a, const N: usize>(&'a self, inputs: &'a [f64], m: usize) -> [Col<'a>; N] {
        core::array::from_fn(|k| Col::per_sample(&inputs[k * TILE..k * TILE + m]))
    }

    /// Solves the first `m` samples of a tile into `sc.outputs` and `sc.status` (what
    /// [`Self::solve`] gives sample by sample, bit for bit): every output column, or with
    /// `all` false only those the statistics read.
    pub fn solve_tile(&self, m: usize, sc: &mut Scratch, all: bool) {
        let stored = |k: usize| all || self.stored.get(k).copied().unwrap_or(false);
        fn run<const O: usize, K: Kernel<O>>(kernel: K, m: usize, outputs: &mut [f64], status: &mut [u8], stored: impl Fn(usize) -> bool) {
            let mut it = outputs.chunks_exact_mut(TILE).enumerate();
            // An empty column is skipped by the driver.
            let cols: [&mut [f64]; O] =
                core::array::from_fn(|_| it.next().map_or(&mut [][..], |(k, c)| if stored(k) { &mut c[..m] } else { &mut [][..] }));
            batch::run_serial_into(cols, &mut status[..m], &kernel);
        }
        let (inputs, outputs, status) = (&sc.tile.inputs, &mut sc.outputs, &mut sc.status);
        match self.model {
            Model::Momentum(mode) => {
                let cols = self.tile_columns::<{ MomentumInput::LEN }>(inputs, m);
                run(momentum::kernel(&cols, mode), m, outputs, status, stored);
            }
            Model::Energy(contact) => {
                let cols = self.tile_columns::<{ EnergyInput::LEN }>(inputs, m);
                run(energy::kernel(&cols, contact), m, outputs, status, stored);
            }
            Model::Crash3 { face1, face2 } => {
                let cols = self.tile_columns::<{ Crash3Input::LEN }>(inputs, m);
                let p = &sc.tile.profiles;
                let specs = &self.sampler.profiles;
                let prof_col = |k: usize| {
                    let width = specs[k].mean.len();
                    if specs[k].is_const() {
                        PointCol::Const(&p[k])
                    } else {
                        PointCol::Points { data: &p[k], width, stride: TILE }
                    }
                };
                let prof = ProfileCols {
                    depths1: prof_col(0),
                    positions1: prof_col(1),
                    face1,
                    depths2: prof_col(2),
                    positions2: prof_col(3),
                    face2,
                };
                run(crash3::kernel(&cols, &prof), m, outputs, status, stored);
                // barrier equivalent speeds from each vehicle's own crush energy, as `solve`:
                // energy1, energy2 are the first outputs, m1, m2 the first inputs
                let (e, speeds) = outputs.split_at_mut(crash3::OUTPUT_LEN * TILE);
                // in vector lanes (a divide and a square root each; baseline code ran them two
                // at a time, 4.5% of a study in `perf`)
                with_isa!(isa(); e: &[f64] = e, inputs: &[f64] = inputs, speeds: &mut [f64] = speeds, m: usize = m => {
                    for v in 0..2 {
                        let (energy, mass) = (&e[v * TILE..v * TILE + m], &inputs[v * TILE..v * TILE + m]);
                        for ((b, &e), &m) in speeds[v * TILE..].iter_mut().zip(energy).zip(mass) {
                            *b = bes(e, m);
                        }
                    }
                });
            }
        }
    }

    /// Solves one sample into `out` (all output columns of the model).
    #[inline]
    fn solve(&self, row: &[f64; MAX_IN], profiles: &[Vec<f64>], out: &mut [f64; MAX_OUT]) -> Status {
        match self.model {
            Model::Momentum(mode) => {
                let mut a = [0.0; MomentumInput::LEN];
                a.copy_from_slice(&row[..MomentumInput::LEN]);
                let (o, s) = momentum::solve(&MomentumInput::from_array(&a), mode);
                out[..MomentumOutput::LEN].copy_from_slice(&o.to_array());
                s
            }
            Model::Energy(contact) => {
                let mut a = [0.0; EnergyInput::LEN];
                a.copy_from_slice(&row[..EnergyInput::LEN]);
                let (o, s) = energy::solve(&EnergyInput::from_array(&a), contact);
                out[..EnergyOutput::LEN].copy_from_slice(&o.to_array());
                s
            }
            Model::Crash3 { face1, face2 } => {
                let inp = Crash3Input::from_array(row);
                let prof = Profiles {
                    depths1: &profiles[0],
                    positions1: &profiles[1],
                    face1,
                    depths2: &profiles[2],
                    positions2: &profiles[3],
                    face2,
                };
                let (o, s) = crash3::solve(&inp, &prof);
                out[..crash3::OUTPUT_LEN].copy_from_slice(&o);
                // barrier equivalent speeds from each vehicle's own crush energy
                out[crash3::OUTPUT_LEN] = bes(o[0], inp.m1);
                out[crash3::OUTPUT_LEN + 1] = bes(o[1], inp.m2);
                s
            }
        }
    }

    /// The nominal solve (every input at its centre) gives each tracked output's shift.
    fn nominal(&self) -> Vec<f64> {
        let (row, profiles) = self.sampler.nominal();
        let mut out = [f64::NAN; MAX_OUT];
        self.solve(&row, &profiles, &mut out);
        self.tracked.iter().map(|&k| if out[k].is_finite() { out[k] } else { 0.0 }).collect()
    }

    /// Solves block 0 for the histogram ranges: each tracked output's pilot [min, max] widened
    /// by half its span on either side. Also returns block 0's statuses and tracked outputs
    /// (output-major, tile by tile), when they are small enough to keep.
    fn pilot(&self) -> (Vec<(f64, f64)>, Option<Pilot>) {
        let k = self.tracked.len();
        let (mut lo, mut hi) = (vec![f64::INFINITY; k], vec![f64::NEG_INFINITY; k]);
        let len = self.block_len(0);
        let keep = len.saturating_mul(k.max(1)) <= PILOT_KEEP_MAX;
        let mut kept = Pilot { status: Vec::new(), outputs: Vec::new() };
        if keep {
            kept.status.reserve(len);
            kept.outputs.reserve(len * k);
        }
        let mut sc = self.scratch();
        self.run_tiles(0, &mut sc, false, |sc, m| {
            for j in (0..m).filter(|&j| self.accept[sc.status[j] as usize]) {
                for (c, &t) in self.tracked.iter().enumerate() {
                    if !self.accepts(c, sc.status[j]) {
                        continue;
                    }
                    let v = sc.outputs[t * TILE + j];
                    if v.is_finite() {
                        lo[c] = lo[c].min(v);
                        hi[c] = hi[c].max(v);
                    }
                }
            }
            if keep {
                kept.status.extend_from_slice(&sc.status[..m]);
                for &t in &self.tracked {
                    kept.outputs.extend_from_slice(&sc.outputs[t * TILE..t * TILE + m]);
                }
            }
        });
        let ranges = (0..k).map(|j| pilot_range(lo[j], hi[j])).collect();
        (ranges, keep.then_some(kept))
    }

    /// Block 0's statistics from the pilot's solves: the tiles folded as [`Self::run_block`]
    /// folds them, so the same bits.
    fn block0_from(&self, pilot: &Pilot) -> Accumulator {
        let mut acc = self.empty_accumulator();
        let mut sums = BlockSums::new(self.tracked.len());
        let k = self.tracked.len();
        let mut at = 0;
        for status in pilot.status.chunks(TILE) {
            let m = status.len();
            let outputs = &pilot.outputs[at * k..(at + m) * k];
            self.fold_tile(&mut acc, &mut sums, status, |c| &outputs[c * m..(c + 1) * m]);
            at += m;
        }
        acc.n += self.block_len(0) as u64;
        acc.end_block(&mut sums);
        acc
    }

    /// Whether tracked output `c` of a sample with status `code` enters the statistics.
    #[inline(always)]
    pub(super) fn accepts(&self, c: usize, code: u8) -> bool {
        let accept = if self.speed_tracked[c] { &self.accept_speeds } else { &self.accept };
        accept[code as usize]
    }

    /// Whether the speed outputs have an acceptance of their own.
    #[inline(always)]
    pub(super) fn speeds_gated(&self) -> bool {
        self.accept_speeds != self.accept && self.speed_tracked.contains(&true)
    }

    /// Whether each status is accepted, into `accepted` (as long as `status`, or shorter): a
    /// pass of byte compares per accepted code (a table lookup per sample does not vectorize).
    #[inline(always)]
    pub(super) fn accepted_into(&self, status: &[u8], accepted: &mut [bool]) {
        Self::accepted_by(&self.accept, status, accepted)
    }

    /// [`Self::accepted_into`] for the acceptance table `accept`.
    #[inline(always)]
    pub(super) fn accepted_by(accept: &[bool; Status::ALL.len()], status: &[u8], accepted: &mut [bool]) {
        accepted.fill(false);
        for code in (0..accept.len()).filter(|&c| accept[c]) {
            for (a, &s) in accepted.iter_mut().zip(status) {
                *a |= usize::from(s) == code;
            }
        }
    }

    /// Adds a tile's samples to `acc`: statuses counted, then each tracked output `c`
    /// (`output(c)`, one value per sample) for the accepted samples.
    #[inline(always)]
    pub(super) fn fold_tile<'a>(&self, acc: &mut Accumulator, sums: &mut BlockSums, status: &[u8], output: impl Fn(usize) -> &'a [f64]) {
        acc.count_statuses(status);
        let mut accepted = [false; TILE];
        self.accepted_into(status, &mut accepted);
        let mut speeds = [false; TILE];
        let gated = self.speeds_gated();
        if gated {
            Self::accepted_by(&self.accept_speeds, status, &mut speeds);
        }
        for c in 0..self.tracked.len() {
            let a = if gated && self.speed_tracked[c] { &speeds } else { &accepted };
            acc.push_tile(c, output(c), &a[..status.len()], sums);
        }
    }
}
