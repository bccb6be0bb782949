//! Studies: a prior run in blocks, with the statistics' shifts and histogram ranges fixed (the
//! nominal solve and the pilot). Running blocks and designs is in [`super::run`]; drawing and
//! solving a tile is the prior's ([`super::prior`]).

use super::error::StudyError;
use super::prior::{Blocks, Prior, Scratch};
use super::rng::LaneRng;
use super::sampling::{Sampler, TILE};
use super::spec::{ProfileSpec, MAX_OUT};
use crate::kernel::status::Status;
use crate::physics::energy;
use crate::simd::{isa, with_isa};
use crate::stats::accum::{Accumulator, BlockSums};

/// A Monte Carlo study: everything that fixes its result, seed and sample count included.
#[derive(Clone, Debug)]
pub struct Study {
    /// the model and its inputs' distributions
    pub prior: Prior,
    /// the run's seed, samples and blocks
    pub blocks: Blocks,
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

/// Block 0 as the pilot solved it: statuses, and per tile the tracked outputs output-major.
struct Pilot {
    status: Vec<u8>,
    outputs: Vec<f64>,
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
    pub fn new(
        prior: Prior,
        blocks: Blocks,
        tracked: Vec<usize>,
        accept: [bool; Status::ALL.len()],
        accept_speeds: [bool; Status::ALL.len()],
        bins: usize,
    ) -> Result<Study, StudyError> {
        let names_out = prior.model.output_names();
        if tracked.iter().any(|&k| k >= names_out.len()) {
            return Err(StudyError::option("outputs", "tracked output index out of range"));
        }
        if bins == 0 || bins > 1 << 24 {
            return Err(StudyError::option("bins", "must be in [1, 2^24]"));
        }
        let stored = prior.stored(tracked.iter().copied());
        let speed_tracked = tracked.iter().map(|&k| energy::SPEED_OUTPUTS.contains(&names_out[k])).collect();
        let mut study = Study {
            stored,
            speed_tracked,
            accept_speeds,
            prior,
            blocks,
            tracked,
            accept,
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

    /// The crush profiles' specs (crash3), in [`crate::mc::spec::PROFILE_NAMES`] order.
    pub fn profiles(&self) -> &[ProfileSpec] {
        &self.prior.sampler.profiles
    }

    /// (group, part) of each coordinate of a design ([`Sampler::dimensions`]).
    pub fn dimensions(&self) -> Vec<(String, String)> {
        self.prior.sampler.dimensions(self.prior.model.input_names(), self.prior.model.profile_names())
    }

    pub fn n_blocks(&self) -> u64 {
        self.blocks.n_blocks()
    }

    pub(crate) fn block_len(&self, b: u64) -> usize {
        self.blocks.block_len(b)
    }

    pub fn scratch(&self) -> Scratch {
        self.prior.scratch(self.tracked.len())
    }

    /// Draws a whole tile from the block's stream ([`Prior::sample_tile`]).
    pub(crate) fn sample_tile(&self, rng: &mut LaneRng, sc: &mut Scratch) {
        self.prior.sample_tile(rng, sc)
    }

    /// Maps up to [`TILE`] rows of a design into the tile's inputs ([`Sampler::map_uniforms`]).
    pub(super) fn design_tile(&self, design: &[f64], sc: &mut Scratch) {
        with_isa!(isa(); sampler: &Sampler = &self.prior.sampler, design: &[f64] = design, sc: &mut Scratch = sc => {
            sampler.map_uniforms(design, &mut sc.z, &mut sc.u, &mut sc.tile)
        })
    }

    /// Draws and solves block `b` a tile at a time, handing each tile (its first `m` samples
    /// in `sc`) to `f`: the one place where a block's samples come from, so the run, the pilot
    /// and the kept samples see the same draws.
    /// With `all_outputs` false only the tracked outputs are stored (the others are solved
    /// but not written).
    pub(super) fn run_tiles(&self, b: u64, sc: &mut Scratch, all_outputs: bool, mut f: impl FnMut(&Scratch, usize)) {
        let mut rng = self.blocks.stream(b);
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

    /// Solves the first `m` samples of a tile into `sc.outputs` and `sc.status`: every output
    /// column, or with `all` false only those the statistics read ([`Prior::solve_tile`]).
    pub fn solve_tile(&self, m: usize, sc: &mut Scratch, all: bool) {
        let stored = &self.stored;
        self.prior.solve_tile(m, sc, |k| all || stored.get(k).copied().unwrap_or(false));
    }

    /// The nominal solve (every input at its centre) gives each tracked output's shift.
    fn nominal(&self) -> Vec<f64> {
        let (row, profiles) = self.prior.sampler.nominal();
        let mut out = [f64::NAN; MAX_OUT];
        self.prior.solve(&row, &profiles, &mut out);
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
