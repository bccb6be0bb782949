//! The weighted engine (§13, docs/reconstruction.md): importance sampling whose proposals are
//! the forward engine's own ([`Proposals::Prior`], for evidence weak enough that the prior's
//! draws carry it) or a mixture fitted to the posterior ([`Proposals::Fitted`]).
//!
//! With the prior's proposals, block `b` of a weighted run with seed `s` draws the study's
//! samples exactly as block `b` of the forward engine (`mc.run` with seed `s` and the same
//! block size), tile by tile; the evidence inputs come from a second stream keyed by (s, b).
//! With a fitted mixture q, block b's latent vectors z come from a stream keyed by (s, b) and
//! weigh L(z) N(z; 0, I) / q(z). Each proposal's weight relative to the largest among the
//! first `keep` proposals is quantized ([`crate::stats::weighted::quantize`]), and
//! the tracked columns fold into a [`WeightedAccumulator`]: memory is one accumulator per
//! worker, whatever n. The first `keep` proposals are also kept whole, a weighted sample for
//! what the statistics do not cover (other quantities, joint draws, the evidence checks).
//!
//! Reproducibility: every block's draws depend on (seed, block) only and the accumulators
//! merge exactly, so a run gives the same bits for any thread count, split into calls or
//! engine.

use core::ops::Range;

use rayon::prelude::*;

use crate::infer::evidence::Buffers;
use crate::infer::evidence::Item;
use crate::infer::problem::Problem;
use crate::infer::proposal::{Mixture, ProposalWork};
use crate::mc::prior::draw_tile;
use crate::mc::rng::{splitmix64, LaneRng};
use crate::mc::run::per_worker;
use crate::mc::study::pilot_range;
use crate::mc::{Blocks, StudyError, TILE};
use crate::stats::weighted::{quantize_all, WeightedAccumulator, WeightedBlockSums};

/// Salt of the evidence inputs' stream (distinct from every study block's).
const AUX_STREAM: u64 = 0xA0C5_5EED_0000_0001;
/// Salt of a fitted proposal's stream.
const FITTED_STREAM: u64 = 0xF17E_D5EE_D000_0002;
/// With a fitted proposal, the histogram ranges span the kept proposals whose weight is at
/// least e^-23 (10⁻¹⁰) of the reference: the posterior, not the defensive prior draws.
const FITTED_SPAN_LOG: f64 = 23.0;

/// Where a weighted run's proposals come from.
#[derive(Clone, Debug)]
pub enum Proposals {
    /// the forward engine's samples (weights: the likelihood)
    Prior,
    /// a defensive mixture in the latent space (weights: L N(z; 0, I) / q(z))
    Fitted(Mixture),
}

/// A validated weighted run: the problem, the record columns it follows, its size, and
/// what its first `keep` proposals fixed (the reference likelihood, histogram ranges, shifts).
#[derive(Clone, Debug)]
pub struct WeightedRun {
    pub problem: Problem,
    /// the run's seed, proposals and blocks (block b draws the prior's samples as block b of
    /// a forward study with the same seed and block size)
    blocks: Blocks,
    /// the output columns a tile solve writes: those the followed columns and the items read
    stored: Vec<bool>,
    /// record columns ([`Problem::record_len`] layout: inputs, outputs, evidence inputs)
    /// followed: those asked for that vary over the kept proposals
    pub columns: Vec<usize>,
    pub proposals: Proposals,
    /// log weight of the reference: the largest among the kept proposals (0 when none is
    /// finite)
    pub ll_ref: f64,
    /// raw records of the first `keep` proposals, and their log weights
    kept: Vec<f64>,
    kept_lw: Vec<f64>,
    shifts: Vec<f64>,
    ranges: Vec<(f64, f64)>,
    bins: usize,
}

/// Per-thread buffers of a run's blocks.
pub struct WeightedScratch {
    b: TileWork,
    sums: WeightedBlockSums,
    wq: Vec<u64>,
    wf: Vec<f64>,
}

/// A tile's buffers: the evaluation's, a fitted proposal's, the latent draws and log weights.
pub struct TileWork {
    b: Buffers,
    q: Option<ProposalWork>,
    z: Vec<f64>,
    lr: Vec<f64>,
    lw: Vec<f64>,
}

impl WeightedRun {
    /// `n` proposals of `problem` with `seed` in blocks of `block_size`, following those of
    /// record columns `columns` that vary, in histograms of `bins`; the first `keep` (at most
    /// n) are kept whole and fix the reference likelihood, the followed columns and the
    /// histogram ranges. A fitted proposal must have the problem's latent dimension.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        problem: Problem,
        columns: Vec<usize>,
        seed: u64,
        n: u64,
        block_size: usize,
        bins: usize,
        keep: usize,
        proposals: Proposals,
    ) -> Result<WeightedRun, StudyError> {
        if let Proposals::Fitted(q) = &proposals {
            if q.dim() != problem.dim() {
                return Err(StudyError::option("proposal", format!("has {} dimensions; the problem has {}", q.dim(), problem.dim())));
            }
        }
        let width = problem.ll_at();
        if let Some(c) = columns.iter().find(|&&c| c >= width) {
            return Err(StudyError::option("columns", format!("column {c} is not an input, output or evidence input")));
        }
        let blocks = Blocks::new(seed, n, block_size)?;
        if bins == 0 || bins > 1 << 24 {
            return Err(StudyError::option("bins", "must be in [1, 2^24]"));
        }
        if n == 0 || keep == 0 || keep as u64 > n {
            return Err(StudyError::option("keep", "must be in [1, n] with n >= 1"));
        }
        // the blocks store only the outputs the columns and the items read
        let layout = problem.layout();
        let read = (0..layout.n_outputs).filter(|&k| columns.contains(&layout.output(k)));
        let stored = problem.prior.stored(read.chain(problem.items.iter().flat_map(Item::outputs)));
        let mut s = WeightedRun {
            problem,
            blocks,
            stored,
            columns,
            proposals,
            ll_ref: 0.0,
            kept: Vec::new(),
            kept_lw: Vec::new(),
            shifts: Vec::new(),
            ranges: Vec::new(),
            bins,
        };
        (s.kept, s.kept_lw) = s.first_records(keep);
        let layout = s.problem.layout();
        let (r, status) = (layout.width(), layout.status());
        // columns constant over the kept proposals are constants of the prior: not followed
        let varies = |c: usize| {
            let mut values = s.kept.chunks_exact(r).map(|row| row[c]).filter(|x| x.is_finite());
            values.next().is_some_and(|first| values.any(|x| x != first))
        };
        s.columns.retain(|&c| varies(c));
        let max_lw = s.kept_lw.iter().copied().filter(|l| l.is_finite()).fold(f64::NEG_INFINITY, f64::max);
        s.ll_ref = if max_lw.is_finite() { max_lw } else { 0.0 };
        // ranges and shifts from the values of the admitted kept proposals (with a fitted
        // proposal, those of non-negligible weight)
        let floor = match s.proposals {
            Proposals::Prior => f64::NEG_INFINITY,
            Proposals::Fitted(_) => s.ll_ref - FITTED_SPAN_LOG,
        };
        let admitted = |(row, lw): &(&[f64], &f64)| {
            s.problem.accept.get(row[status] as usize).copied().unwrap_or(false) && (floor == f64::NEG_INFINITY || **lw >= floor)
        };
        let spans: Vec<(f64, f64)> = s
            .columns
            .iter()
            .map(|&c| {
                s.kept
                    .chunks_exact(r)
                    .zip(&s.kept_lw)
                    .filter(admitted)
                    .map(|(row, _)| row[c])
                    .filter(|x| x.is_finite())
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)))
            })
            .collect();
        s.ranges = spans.iter().map(|&(lo, hi)| pilot_range(lo, hi)).collect();
        s.shifts = spans.iter().map(|&(lo, hi)| if lo <= hi { 0.5 * (lo + hi) } else { 0.0 }).collect();
        Ok(s)
    }

    pub fn n(&self) -> u64 {
        self.blocks.n
    }

    pub fn n_blocks(&self) -> u64 {
        self.blocks.n_blocks()
    }

    pub fn empty(&self) -> WeightedAccumulator {
        WeightedAccumulator::new(self.shifts.clone(), self.ranges.clone(), self.bins)
    }

    /// Raw records ([`Problem::record_len`] each) of the first `keep` proposals.
    pub fn kept(&self) -> &[f64] {
        &self.kept
    }

    /// Log weights of the first `keep` proposals: log L, less ln q(z) / N(z; 0, I) with a
    /// fitted proposal.
    pub fn kept_log_weights(&self) -> &[f64] {
        &self.kept_lw
    }

    fn tile_work(&self) -> TileWork {
        let d = self.problem.dim();
        let q = match &self.proposals {
            Proposals::Prior => None,
            Proposals::Fitted(q) => Some(q.work()),
        };
        TileWork { b: self.problem.buffers(), q, z: vec![0.0; d * TILE], lr: vec![0.0; TILE], lw: vec![0.0; TILE] }
    }

    fn scratch(&self) -> WeightedScratch {
        WeightedScratch { b: self.tile_work(), sums: WeightedBlockSums::new(self.columns.len()), wq: vec![0; TILE], wf: vec![0.0; TILE] }
    }

    /// Draws, solves and evaluates block `b` a tile at a time, handing each tile (its first
    /// `m` proposals in `buf`, their log weights) to `f`: the one place a run's proposals
    /// come from. With `all` false only the outputs the run reads are stored (the records
    /// need all).
    fn tiles(&self, b: u64, work: &mut TileWork, all: bool, mut f: impl FnMut(&Buffers, &[f64], usize)) {
        let seed = self.blocks.seed;
        let len = self.blocks.block_len(b);
        let stored = (!all).then_some(&self.stored[..]);
        let mut start = 0;
        match &self.proposals {
            Proposals::Prior => {
                let mut rng = self.blocks.stream(b);
                let mut aux_rng = LaneRng::new(splitmix64(splitmix64(splitmix64(splitmix64(seed) ^ b) ^ AUX_STREAM)));
                let buf = &mut work.b;
                while start < len {
                    let m = TILE.min(len - start);
                    self.problem.prior.sample_tile(&mut rng, &mut buf.sc);
                    draw_tile(&self.problem.aux, &mut aux_rng, &mut buf.az, &mut buf.au, &mut buf.aux);
                    self.problem.prior.solve_tile(m, &mut buf.sc, |k| stored.is_none_or(|s| s[k]));
                    self.problem.evaluate_items(m, buf, all);
                    f(buf, &buf.ll, m);
                    start += m;
                }
            }
            Proposals::Fitted(q) => {
                let mut rng = LaneRng::new(splitmix64(splitmix64(splitmix64(splitmix64(seed) ^ b) ^ FITTED_STREAM)));
                let TileWork { b: buf, q: qw, z, lr, lw } = work;
                let qw = qw.as_mut().expect("a fitted run's tiles have its proposal's buffers");
                while start < len {
                    let m = TILE.min(len - start);
                    q.draw_tile(&mut rng, qw, z, lr);
                    self.problem.set_latent(buf, |c, i| z[c * TILE + i]);
                    self.problem.solve_latent(m, buf, stored, all);
                    for ((w, l), r) in lw.iter_mut().zip(&buf.ll).zip(lr.iter()).take(m) {
                        *w = l + r;
                    }
                    f(buf, lw, m);
                    start += m;
                }
            }
        }
    }

    /// Raw records and log weights of the first `k` proposals (blocks in parallel).
    fn first_records(&self, k: usize) -> (Vec<f64>, Vec<f64>) {
        let (r, bs) = (self.problem.record_len(), self.blocks.block_size);
        let mut out = vec![f64::NAN; k * r];
        let mut lws = vec![f64::NEG_INFINITY; k];
        out.par_chunks_mut(bs * r).zip(lws.par_chunks_mut(bs)).enumerate().for_each_init(
            || self.tile_work(),
            |work, (b, (chunk, lwc))| {
                let mut done = 0;
                self.tiles(b as u64, work, true, |buf, lw, m| {
                    let m = m.min(chunk.len() / r - done);
                    for i in 0..m {
                        self.problem.write_record(buf, i, &mut chunk[(done + i) * r..(done + i + 1) * r]);
                        lwc[done + i] = lw[i];
                    }
                    done += m;
                });
            },
        );
        (out, lws)
    }

    /// Values of record column `c` of the first `m` proposals of the evaluated tile.
    fn column<'a>(&self, buf: &'a Buffers, c: usize, m: usize) -> &'a [f64] {
        let (ni, no) = (self.problem.n_inputs(), self.problem.n_outputs());
        let (data, k) = if c < ni {
            (&buf.sc.tile.inputs[..], c)
        } else if c < ni + no {
            (&buf.sc.outputs[..], c - ni)
        } else {
            (&buf.aux.inputs[..], c - ni - no)
        };
        &data[k * TILE..k * TILE + m]
    }

    fn run_block(&self, b: u64, acc: &mut WeightedAccumulator, sc: &mut WeightedScratch) {
        let WeightedScratch { b: buf, sums, wq, wf } = sc;
        self.tiles(b, buf, false, |buf, lw, m| {
            acc.count_statuses(&buf.sc.status[..m]);
            let saturated = quantize_all(&lw[..m], self.ll_ref, &mut wq[..m], &mut wf[..m]);
            acc.push_weights(&wq[..m], &wf[..m], saturated, sums);
            for (k, &c) in self.columns.iter().enumerate() {
                acc.push_column(k, self.column(buf, c, m), &wq[..m], &wf[..m], sums);
            }
        });
        acc.n += self.blocks.block_len(b) as u64;
        acc.end_block(sums);
    }

    /// The run's blocks in calls from `splits[k]` to `splits[k + 1]`, merged, on `threads`
    /// threads: what any split over calls and threads must give bit for bit.
    #[cfg(test)]
    pub(crate) fn run_in_calls(&self, threads: usize, splits: &[u64]) -> WeightedAccumulator {
        crate::batch::install(Some(threads), || {
            let mut acc = self.empty();
            for w in splits.windows(2) {
                acc.merge(&self.run(w[0]..w[1])).unwrap();
            }
            acc
        })
        .unwrap()
    }

    /// Runs blocks `blocks` (clipped to the run) on the current rayon pool.
    pub fn run(&self, blocks: Range<u64>) -> WeightedAccumulator {
        let blocks = blocks.start.min(self.n_blocks())..blocks.end.min(self.n_blocks());
        per_worker(
            blocks,
            || (self.empty(), self.scratch()),
            |b, acc, sc| self.run_block(b, acc, sc),
            |acc, a| {
                let _ = acc.merge(a); // same run, so merge cannot fail
            },
        )
        .unwrap_or_else(|| self.empty())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::infer::tests::problem;
    use crate::infer::{Column, Item};
    use crate::kernel::status::Status;
    use crate::mc::Accumulator;
    use crate::mc::Study;
    use crate::physics::momentum::{MomentumInput, MomentumOutput};
    use crate::stats::weighted::quantize;

    fn weighted_run(p: Problem, columns: Vec<usize>, n: u64, keep: usize) -> WeightedRun {
        WeightedRun::new(p, columns, 7, n, 1000, 512, keep, Proposals::Prior).unwrap()
    }

    /// The proposals are the forward engine's samples: the kept records' inputs and outputs
    /// are those of the study's first samples with the same seed and block size, bit for bit.
    #[test]
    fn the_proposals_are_the_forward_engines_samples() {
        let p = problem(6.5, 0.5, true);
        let s = weighted_run(p.clone(), vec![], 5000, 2500);
        let study = Study::new(p.prior.clone(), Blocks::new(7, 5000, 1000).unwrap(), vec![], p.accept, p.accept, 512).unwrap();
        let forward = study.samples(2500);
        let (r, ni, no) = (p.record_len(), p.n_inputs(), p.n_outputs());
        for (j, row) in s.kept().chunks_exact(r).enumerate() {
            for (k, (x, col)) in row[..ni].iter().zip(&forward.inputs).enumerate() {
                assert_eq!(x.to_bits(), col[j].to_bits(), "input {k} of sample {j}");
            }
            for (k, (x, col)) in row[ni..ni + no].iter().zip(&forward.outputs).enumerate() {
                assert_eq!(x.to_bits(), col[j].to_bits(), "output {k} of sample {j}");
            }
            assert_eq!(row[p.ll_at() + 1], f64::from(forward.status[j]));
        }
    }

    /// The weights and statistics of the blocks (which store only the outputs they read) are
    /// those of the kept records (which store all): with every proposal kept, the weight total
    /// is the records' exactly, and the weighted mean theirs to rounding.
    #[test]
    fn the_blocks_weigh_as_the_records_do() {
        let p = problem(6.5, 0.5, true);
        let (ni, r, at) = (p.n_inputs(), p.record_len(), p.ll_at());
        let dv1 = ni + MomentumOutput::NAMES.iter().position(|x| *x == "delta_v1").unwrap();
        let s = weighted_run(p, vec![dv1], 6000, 6000);
        let acc = s.run(0..s.n_blocks());
        let rows: Vec<&[f64]> = s.kept().chunks_exact(r).collect();
        let w: Vec<(u64, f64)> = rows.iter().map(|row| quantize(row[at] - s.ll_ref)).map(|(q, f, _)| (q, f)).collect();
        assert_eq!(acc.total, w.iter().map(|&(q, _)| u128::from(q)).sum::<u128>());
        assert!(acc.positive > 100 && acc.positive < 6000, "{} proposals of positive weight", acc.positive);
        let sw: f64 = w.iter().map(|x| x.1).sum();
        let mean = rows.iter().zip(&w).map(|(row, x)| x.1 * row[dv1]).sum::<f64>() / sw;
        assert!((acc.mean(0) - mean).abs() < 1e-12 * mean.abs(), "{} against {mean}", acc.mean(0));
    }

    /// Any split of the blocks over calls and any thread count gives the same bits; with
    /// evidence that every admitted sample meets, the weighted statistics are the forward
    /// engine's (counts as weights), within rounding of the different shifts.
    #[test]
    fn runs_merge_exactly_and_uniform_weights_give_the_forward_statistics() {
        let mut p = problem(6.5, 0.5, false);
        let dv1 = MomentumOutput::NAMES.iter().position(|x| *x == "delta_v1").unwrap();
        let v1 = MomentumInput::NAMES.iter().position(|x| *x == "v1").unwrap();
        p.items = vec![Item::Bounds { col: Column::Input(v1), lo: -1e9, hi: 1e9 }];
        let ni = p.n_inputs();
        let s = weighted_run(p.clone(), vec![v1, ni + dv1], 20_000, 3000);
        let run = |threads: usize, splits: &[u64]| s.run_in_calls(threads, splits);
        let whole = run(1, &[0, 20]);
        assert_eq!(whole.to_bytes(), run(2, &[0, 20]).to_bytes());
        assert_eq!(whole.to_bytes(), run(2, &[0, 3, 4, 11, 20]).to_bytes());
        let study = Study::new(p.prior.clone(), Blocks::new(7, 20_000, 1000).unwrap(), vec![dv1], p.accept, p.accept, 512).unwrap();
        let fwd: Accumulator = study.run(0..20);
        assert_eq!(whole.n, 20_000);
        let ok = fwd.status_counts[Status::Ok as usize];
        assert_eq!(whole.positive, ok);
        assert_eq!(whole.total, u128::from(ok) << crate::stats::weighted::WEIGHT_BITS);
        assert!((whole.mean(1) - fwd.mean(0)).abs() < 1e-12 * fwd.mean(0).abs());
        let n = fwd.outputs[0].count as f64;
        let sd = fwd.std(0) * ((n - 1.0) / n).sqrt(); // the weighted std is the population one
        assert!((whole.std(1) - sd).abs() < 1e-10 * sd);
        assert!((whole.ess() - ok as f64).abs() < 1e-9 * ok as f64);
    }
}
