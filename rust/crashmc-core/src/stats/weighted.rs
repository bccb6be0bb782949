//! Mergeable statistics of weighted samples: what the weighted engine
//! ([`crate::infer::weighted`]) folds its proposals into.
//!
//! A sample's weight is quantized once, to a whole multiple of 2^-[`WEIGHT_BITS`] of the
//! reference likelihood ([`quantize`]), and that quantized weight is the sample's weight in
//! every statistic, so they agree with one another. Per column: histograms of summed weights
//! (integers: u64 bins that take at most [`FLUSH_SAMPLES`] samples' weights, flushed into u128
//! totals, so the per-sample scatter is a 64-bit add and a short run's statistics stay small),
//! sums of w (x - c) and w (x - c)² about a shift c (f64 lane sums within a block, in a fixed
//! order, added exactly at its end), min and max of the positively weighted values; over all samples the weight total, Σ w² (exact) and the largest weight.
//! Every part merges exactly, so any partition of the blocks into calls, threads or machines
//! gives the same bits.

use super::accum::{bin_slot, count_status_codes, hist_quantile};
use super::exact::ExactSum;
use crate::kernel::status::Status;
use crate::simd::fastmath::exp_clamped;
use crate::simd::lanes::LANES;
use crate::simd::{isa, with_isa, Isa};
use crate::stats::codec::{DecodeError, Reader, Writer};
use crate::stats::StatsError;

const MAGIC: &[u8; 8] = b"CMCWAC01";

/// Fractional bits of a quantized weight: weights below 2^-33 of the reference round to 0.
pub const WEIGHT_BITS: i32 = 32;
/// 2^-WEIGHT_BITS: a quantized weight times this is the weight.
pub const WEIGHT_UNIT: f64 = 1.0 / (1u64 << WEIGHT_BITS) as f64;
/// The largest quantized weight, 2^42 - 1 (a weight of 1024 times the reference, e^6.9):
/// [`FLUSH_SAMPLES`] of them fit a u64 bin. Larger weights are clamped and counted
/// ([`WeightedAccumulator::saturated`]).
pub const QUANTIZED_MAX: u64 = (1 << 42) - 1;
/// Samples whose weights a u64 bin takes before it is flushed into the u128 totals.
pub const FLUSH_SAMPLES: u64 = 1 << 22;
const TWO_52: f64 = (1u64 << 52) as f64;

/// The quantized weight of log weight `log_w`: exp(log_w) / 2^-WEIGHT_BITS rounded to an
/// integer (ties to even, exact as QUANTIZED_MAX < 2^52; 0 for log_w = -inf or NaN), as an
/// integer and as an f64 weight
/// (times [`WEIGHT_UNIT`]), and whether it was clamped at [`QUANTIZED_MAX`]. Branch-free, the
/// same bits on every instruction set.
#[inline(always)]
pub fn quantize(log_w: f64) -> (u64, f64, bool) {
    let ok = log_w > f64::NEG_INFINITY;
    let w = exp_clamped(log_w) * (1u64 << WEIGHT_BITS) as f64;
    let clamped = ok & !(w < QUANTIZED_MAX as f64);
    let w = if clamped { QUANTIZED_MAX as f64 } else { w };
    let t = if ok { w + TWO_52 } else { TWO_52 }; // rounds w to an integer, exactly below 2^52
    let q = t.to_bits() - TWO_52.to_bits();
    (q, (t - TWO_52) * WEIGHT_UNIT, clamped)
}

/// [`quantize`] of every `log_l[i] - reference` into `wq` and `wf`; the number clamped.
pub fn quantize_all(log_l: &[f64], reference: f64, wq: &mut [u64], wf: &mut [f64]) -> u64 {
    with_isa!(isa(); log_l: &[f64] = log_l, reference: f64 = reference, wq: &mut [u64] = wq, wf: &mut [f64] = wf; u64 => {
        let mut clamped = 0u64;
        for ((l, q), f) in log_l.iter().zip(wq.iter_mut()).zip(wf.iter_mut()) {
            let (a, b, c) = quantize(l - reference);
            (*q, *f) = (a, b);
            clamped += u64::from(c);
        }
        clamped
    })
}

/// One column's weighted statistics.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightedColumn {
    sum1: ExactSum,
    sum2: ExactSum,
    /// min and max over the finite values of positive weight
    pub min: f64,
    pub max: f64,
    /// summed quantized weights below the range, in its bins, above it (as the counts of
    /// [`super::accum::OutputStats`]) since the last flush
    pending: Vec<u64>,
    /// the flushed sums (empty until the first flush)
    flushed: Vec<u128>,
}

impl WeightedColumn {
    fn new(bins: usize) -> Self {
        WeightedColumn {
            sum1: ExactSum::default(),
            sum2: ExactSum::default(),
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            pending: vec![0; bins + 2],
            flushed: Vec::new(),
        }
    }

    /// Summed quantized weights of slot `i` (under, bins, over).
    pub fn slot(&self, i: usize) -> u128 {
        u128::from(self.pending[i]) + self.flushed.get(i).copied().unwrap_or(0)
    }

    /// Summed quantized weights per slot (under, bins, over).
    pub fn slots(&self) -> Vec<u128> {
        (0..self.pending.len()).map(|i| self.slot(i)).collect()
    }

    /// The column's weight: Σ of the quantized weights of its finite values.
    pub fn total(&self) -> u128 {
        self.pending.iter().map(|&p| u128::from(p)).sum::<u128>() + self.flushed.iter().sum::<u128>()
    }

    /// Summed quantized weights per histogram bin.
    pub fn hist(&self) -> Vec<u128> {
        (1..self.pending.len() - 1).map(|i| self.slot(i)).collect()
    }

    fn flush(&mut self) {
        if self.flushed.is_empty() {
            self.flushed = vec![0; self.pending.len()];
        }
        for (f, p) in self.flushed.iter_mut().zip(self.pending.iter_mut()) {
            *f += u128::from(*p);
            *p = 0;
        }
    }
}

/// Statistics of a weighted run.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightedAccumulator {
    /// samples drawn
    pub n: u64,
    pub status_counts: [u64; Status::ALL.len()],
    /// Σ of every sample's quantized weight
    pub total: u128,
    /// samples of positive weight
    pub positive: u64,
    /// the largest quantized weight
    pub largest: u64,
    /// samples whose weight was clamped at [`QUANTIZED_MAX`]
    pub saturated: u64,
    /// samples whose weights the columns' u64 bins hold (at most [`FLUSH_SAMPLES`])
    pending_samples: u64,
    /// Σ w² (w in units of the reference)
    sum_w2: ExactSum,
    pub columns: Vec<WeightedColumn>,
    pub shifts: Vec<f64>,
    pub ranges: Vec<(f64, f64)>,
    pub bins: usize,
    scale: Vec<f64>,
}

/// Partial sums of weights lane by lane: Σ w², Σ wq, positive weights, the largest.
type WeightLanes = ([f64; LANES], [u64; LANES], [u64; LANES], [f64; LANES]);

/// A block's partial sums, lane by lane (value `i` of a tile in lane `i mod LANES`), folded
/// exactly at [`WeightedAccumulator::end_block`].
#[derive(Clone, Debug)]
pub struct WeightedBlockSums {
    w2: [f64; LANES],
    cols: Vec<Lanes>,
}

#[derive(Clone, Copy, Debug)]
struct Lanes {
    s1: [f64; LANES],
    s2: [f64; LANES],
    min: [f64; LANES],
    max: [f64; LANES],
}

impl Lanes {
    const EMPTY: Lanes = Lanes { s1: [0.0; LANES], s2: [0.0; LANES], min: [f64::INFINITY; LANES], max: [f64::NEG_INFINITY; LANES] };
}

impl WeightedBlockSums {
    pub fn new(k: usize) -> Self {
        WeightedBlockSums { w2: [0.0; LANES], cols: vec![Lanes::EMPTY; k] }
    }
}

/// What [`WeightedAccumulator::push_column`] updates, in locals for the loop.
struct Fold<'a> {
    shift: f64,
    lo: f64,
    scale: f64,
    bins: f64,
    lanes: Lanes,
    weights: &'a mut [u64],
}

impl Fold<'_> {
    #[inline(always)]
    fn push_all(&mut self, values: &[f64], wq: &[u64], wf: &[f64]) {
        let (shift, lo, scale, bins) = (self.shift, self.lo, self.scale, self.bins);
        let Lanes { mut s1, mut s2, mut min, mut max } = self.lanes;
        let weights = &mut *self.weights;
        let skipped = weights.len();
        let n = values.len().min(wq.len()).min(wf.len());
        let (vs, v_tail) = values[..n].as_chunks::<LANES>();
        let (qs, q_tail) = wq[..n].as_chunks::<LANES>();
        let (fs, f_tail) = wf[..n].as_chunks::<LANES>();
        let (mut v_pad, mut q_pad, mut f_pad) = ([0.0; LANES], [0u64; LANES], [0.0; LANES]);
        v_pad[..v_tail.len()].copy_from_slice(v_tail);
        q_pad[..q_tail.len()].copy_from_slice(q_tail);
        f_pad[..f_tail.len()].copy_from_slice(f_tail);
        // As the forward engine's fold: the slots of SPAN groups are computed in vector lanes
        // and stored, then the weights are added from memory in a second loop (a scatter).
        const SPAN: usize = 16;
        let mut slot_buf = [[0usize; LANES]; SPAN];
        let groups = n.div_ceil(LANES);
        for first in (0..groups).step_by(SPAN) {
            let span = SPAN.min(groups - first);
            for (s, slot) in slot_buf[..span].iter_mut().enumerate() {
                let g = first + s;
                let (v, f) = if g < vs.len() { (&vs[g], &fs[g]) } else { (&v_pad, &f_pad) };
                for l in 0..LANES {
                    let x = v[l];
                    // (a float test: wf > 0 exactly where wq > 0, and it stays in vector lanes)
                    let ok = (f[l] > 0.0) & x.is_finite();
                    let d = if ok { x - shift } else { 0.0 };
                    let wd = f[l] * d;
                    s1[l] += wd;
                    s2[l] += wd * d;
                    min[l] = if ok & (x < min[l]) { x } else { min[l] };
                    max[l] = if ok & (x > max[l]) { x } else { max[l] };
                    // computed for every lane, then selected: a select stays in vector lanes,
                    // a call in one arm of the `if` became a branch per value
                    let b = bin_slot(x, lo, scale, bins);
                    slot[l] = if ok { b } else { skipped };
                }
            }
            for (s, slot) in slot_buf[..span].iter().enumerate() {
                let g = first + s;
                let q = if g < qs.len() { &qs[g] } else { &q_pad };
                for l in 0..LANES {
                    if let Some(c) = weights.get_mut(slot[l]) {
                        *c += q[l];
                    }
                }
            }
        }
        self.lanes = Lanes { s1, s2, min, max };
    }
}

impl WeightedAccumulator {
    pub fn new(shifts: Vec<f64>, ranges: Vec<(f64, f64)>, bins: usize) -> Self {
        let columns = (0..shifts.len()).map(|_| WeightedColumn::new(bins)).collect();
        let scale = ranges.iter().map(|(lo, hi)| bins as f64 / (hi - lo)).collect();
        WeightedAccumulator {
            n: 0,
            status_counts: [0; Status::ALL.len()],
            total: 0,
            positive: 0,
            largest: 0,
            saturated: 0,
            pending_samples: 0,
            sum_w2: ExactSum::default(),
            columns,
            shifts,
            ranges,
            bins,
            scale,
        }
    }

    /// Counts the samples' status codes (as [`super::Accumulator::count_statuses`]).
    pub fn count_statuses(&mut self, status: &[u8]) {
        count_status_codes(&mut self.status_counts, status)
    }

    /// Adds the samples' quantized weights `wq` (and `wf`, the same as f64 weights) to the
    /// totals; `saturated` of them were clamped. In lanes (a lane's Σ wq fits a u64 for up to
    /// [`FLUSH_SAMPLES`] samples of at most 2^42), the largest as an f64 (exact below 2^53).
    /// Called for each tile (at most [`FLUSH_SAMPLES`] samples) before its columns are pushed:
    /// it flushes the bins when they would otherwise take more than [`FLUSH_SAMPLES`] samples'
    /// weights.
    pub fn push_weights(&mut self, wq: &[u64], wf: &[f64], saturated: u64, sums: &mut WeightedBlockSums) {
        assert!(wq.len() as u64 <= FLUSH_SAMPLES, "push_weights takes at most FLUSH_SAMPLES samples a call");
        if self.pending_samples + wq.len() as u64 > FLUSH_SAMPLES {
            self.flush();
        }
        self.pending_samples += wq.len() as u64;
        let (w2, total, positive, largest) = with_isa!(isa(); wq: &[u64] = wq, wf: &[f64] = wf, w2: [f64; LANES] = sums.w2; WeightLanes => {
            let mut w2 = w2;
            let (mut total, mut positive, mut largest) = ([0u64; LANES], [0u64; LANES], [0.0f64; LANES]);
            let (qs, q_tail) = wq.as_chunks::<LANES>();
            let (fs, f_tail) = wf.as_chunks::<LANES>();
            for (q, f) in qs.iter().zip(fs) {
                for l in 0..LANES {
                    total[l] += q[l];
                    positive[l] += u64::from(q[l] > 0);
                    largest[l] = if f[l] > largest[l] { f[l] } else { largest[l] };
                    w2[l] += f[l] * f[l];
                }
            }
            for (l, (q, f)) in q_tail.iter().zip(f_tail).enumerate() {
                total[l] += q;
                positive[l] += u64::from(*q > 0);
                largest[l] = if *f > largest[l] { *f } else { largest[l] };
                w2[l] += f * f;
            }
            (w2, total, positive, largest)
        });
        sums.w2 = w2;
        self.total += total.iter().map(|&t| u128::from(t)).sum::<u128>();
        self.positive += positive.iter().sum::<u64>();
        let big = largest.iter().copied().fold(0.0, f64::max);
        self.largest = self.largest.max((big / WEIGHT_UNIT) as u64);
        self.saturated += saturated;
    }

    /// Adds column `k`'s `values` with weights `wq` (quantized) and `wf` (as f64): a value
    /// counts where its weight is positive and it is finite. The same bits on every
    /// instruction set.
    pub fn push_column(&mut self, k: usize, values: &[f64], wq: &[u64], wf: &[f64], sums: &mut WeightedBlockSums) {
        self.push_column_isa(isa(), k, values, wq, wf, sums)
    }

    fn push_column_isa(&mut self, isa: Isa, k: usize, values: &[f64], wq: &[u64], wf: &[f64], sums: &mut WeightedBlockSums) {
        let isa = if isa.supported() { isa } else { Isa::Baseline };
        let mut f = Fold {
            shift: self.shifts[k],
            lo: self.ranges[k].0,
            scale: self.scale[k],
            bins: self.bins as f64,
            lanes: sums.cols[k],
            weights: &mut self.columns[k].pending,
        };
        with_isa!(isa; f: &mut Fold = &mut f, values: &[f64] = values, wq: &[u64] = wq, wf: &[f64] = wf => {
            f.push_all(values, wq, wf)
        });
        sums.cols[k] = f.lanes;
    }

    /// Folds a block's partial sums into the accumulator (exactly) and clears them.
    pub fn end_block(&mut self, sums: &mut WeightedBlockSums) {
        for w in sums.w2 {
            self.sum_w2.add(w);
        }
        sums.w2 = [0.0; LANES];
        for (c, lanes) in self.columns.iter_mut().zip(sums.cols.iter_mut()) {
            for (s1, s2) in lanes.s1.iter().zip(&lanes.s2) {
                c.sum1.add(*s1);
                c.sum2.add(*s2);
            }
            c.min = lanes.min.into_iter().fold(c.min, f64::min);
            c.max = lanes.max.into_iter().fold(c.max, f64::max);
            *lanes = Lanes::EMPTY;
        }
    }

    /// Adds another accumulator of the same run (exact: the order of merges is irrelevant).
    pub fn merge(&mut self, other: &WeightedAccumulator) -> Result<(), StatsError> {
        if self.shifts != other.shifts || self.ranges != other.ranges || self.bins != other.bins {
            return Err(StatsError::Mismatch);
        }
        if self.n.checked_add(other.n).is_none() {
            return Err(StatsError::Overflow);
        }
        self.n += other.n;
        for (a, b) in self.status_counts.iter_mut().zip(other.status_counts) {
            *a += b;
        }
        self.total += other.total;
        self.positive += other.positive;
        self.largest = self.largest.max(other.largest);
        self.saturated += other.saturated;
        self.sum_w2.merge(&other.sum_w2);
        // the other's pending weights join ours while the bins can take them; its flushed
        // sums join our flushed ones
        let pending_fits = self.pending_samples + other.pending_samples <= FLUSH_SAMPLES;
        if !pending_fits {
            self.flush();
        }
        self.pending_samples += if pending_fits { other.pending_samples } else { 0 };
        for (a, b) in self.columns.iter_mut().zip(&other.columns) {
            a.sum1.merge(&b.sum1);
            a.sum2.merge(&b.sum2);
            a.min = a.min.min(b.min);
            a.max = a.max.max(b.max);
            if !b.flushed.is_empty() || !pending_fits {
                if a.flushed.is_empty() {
                    a.flushed = vec![0; a.pending.len()];
                }
                for (x, y) in a.flushed.iter_mut().zip(&b.flushed) {
                    *x += y;
                }
            }
            if pending_fits {
                for (x, y) in a.pending.iter_mut().zip(&b.pending) {
                    *x += y;
                }
            } else {
                for (x, y) in a.flushed.iter_mut().zip(&b.pending) {
                    *x += u128::from(*y);
                }
            }
        }
        Ok(())
    }

    /// Moves every column's pending weights into its u128 sums.
    fn flush(&mut self) {
        for c in &mut self.columns {
            c.flush();
        }
        self.pending_samples = 0;
    }

    /// Σ w over all samples, in units of the reference likelihood.
    pub fn weight_sum(&self) -> f64 {
        self.total as f64 * WEIGHT_UNIT
    }

    /// Σ w² over all samples.
    pub fn weight_sum_sq(&self) -> f64 {
        self.sum_w2.value()
    }

    /// Kish's effective sample size (Σ w)² / Σ w².
    pub fn ess(&self) -> f64 {
        let (s, s2) = (self.weight_sum(), self.weight_sum_sq());
        if s2 > 0.0 {
            s * s / s2
        } else {
            0.0
        }
    }

    /// Weighted mean of column `k` (NaN without weight).
    pub fn mean(&self, k: usize) -> f64 {
        let c = &self.columns[k];
        let w = c.total() as f64 * WEIGHT_UNIT;
        if w > 0.0 {
            self.shifts[k] + c.sum1.value() / w
        } else {
            f64::NAN
        }
    }

    /// Weighted standard deviation of column `k` (the posterior's, not a sample estimate).
    pub fn std(&self, k: usize) -> f64 {
        let c = &self.columns[k];
        let w = c.total() as f64 * WEIGHT_UNIT;
        if !(w > 0.0) {
            return f64::NAN;
        }
        let m = c.sum1.value() / w;
        (c.sum2.value() / w - m * m).max(0.0).sqrt()
    }

    /// Weighted quantile q of column `k` from its histogram, as [`super::Accumulator::quantile`]
    /// (linear within a bin, clamped to [min, max], NaN outside the range).
    pub fn quantile(&self, k: usize, q: f64) -> f64 {
        let c = &self.columns[k];
        hist_quantile(c.pending.len(), |i| c.slot(i) as f64, self.ranges[k], c.min, c.max, q)
    }

    /// Weighted fraction of column `k` below `x`: whole bins, and the bin holding x in
    /// proportion (NaN when x is within the range's under- or overflow and they hold weight).
    pub fn cdf(&self, k: usize, x: f64) -> f64 {
        let c = &self.columns[k];
        let total = c.total() as f64;
        if !(total > 0.0) || x.is_nan() {
            return f64::NAN;
        }
        if x < c.min {
            return 0.0;
        }
        if x >= c.max {
            return 1.0;
        }
        let (lo, hi) = self.ranges[k];
        let (under, over) = (c.slot(0) as f64, c.slot(self.bins + 1) as f64);
        if (x < lo && under > 0.0) || (x >= hi && over > 0.0) {
            return f64::NAN;
        }
        let pos = ((x - lo) * self.scale[k]).clamp(0.0, self.bins as f64);
        let b = (pos.floor() as usize).min(self.bins - 1);
        let below: f64 = (0..=b).map(|i| c.slot(i) as f64).sum::<f64>();
        (below + (pos - b as f64) * c.slot(b + 1) as f64) / total
    }

    /// The invariants of every accumulator built by [`Self::new`] and the pushes; a decoded
    /// one must keep them.
    fn consistent(&self) -> bool {
        let ranges_ok = self.ranges.iter().all(|&(lo, hi)| lo.is_finite() && hi.is_finite() && lo < hi);
        let status_ok = self.status_counts.iter().try_fold(0u64, |a, &c| a.checked_add(c)) == Some(self.n);
        let weights_ok = self.positive <= self.n
            && self.saturated <= self.positive
            && u128::from(self.largest) <= self.total
            && self.largest <= QUANTIZED_MAX
            && self.total <= u128::from(self.positive) * u128::from(QUANTIZED_MAX);
        let columns_ok = self.columns.iter().all(|c| {
            let t = c.slots().iter().try_fold(0u128, |a, &w| a.checked_add(w));
            t.is_some_and(|t| t <= self.total && (t == 0 || c.min <= c.max))
        });
        ranges_ok && status_ok && weights_ok && columns_ok && self.shifts.iter().all(|s| s.is_finite())
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer::new(MAGIC);
        for v in [self.n, self.bins as u64, self.columns.len() as u64, self.positive, self.largest, self.saturated] {
            w.word(v);
        }
        w.wide(self.total);
        w.words(&self.status_counts);
        self.sum_w2.to_bytes(&mut w);
        for (k, c) in self.columns.iter().enumerate() {
            w.floats(&[self.shifts[k], self.ranges[k].0, self.ranges[k].1, c.min, c.max]);
            c.sum1.to_bytes(&mut w);
            c.sum2.to_bytes(&mut w);
            w.wides(&c.slots());
        }
        w.0
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<WeightedAccumulator, StatsError> {
        Self::decode(bytes).map_err(|_| StatsError::Unreadable)
    }

    fn decode(bytes: &[u8]) -> Result<WeightedAccumulator, DecodeError> {
        let mut r = Reader::new(bytes, MAGIC)?;
        let (n, bins, k) = (r.word()?, r.count(1 << 24)?, r.count(1 << 12)?);
        let (positive, largest, saturated) = (r.word()?, r.word()?, r.word()?);
        if bins == 0 {
            return Err(DecodeError::Damaged);
        }
        let per_column = 8 * (5 + 2 * ExactSum::LIMBS) + 16 * (bins + 2);
        if r.remaining() != 16 + 8 * Status::ALL.len() + 8 * ExactSum::LIMBS + k * per_column {
            return Err(DecodeError::Damaged);
        }
        let mut acc = WeightedAccumulator::new(vec![0.0; k], vec![(0.0, 1.0); k], bins);
        (acc.n, acc.positive, acc.largest, acc.saturated) = (n, positive, largest, saturated);
        acc.total = r.wide()?;
        r.words_into(&mut acc.status_counts)?;
        acc.sum_w2 = ExactSum::from_bytes(&mut r)?;
        for i in 0..k {
            acc.shifts[i] = r.float()?;
            acc.ranges[i] = (r.float()?, r.float()?);
            let c = &mut acc.columns[i];
            c.min = r.float()?;
            c.max = r.float()?;
            c.sum1 = ExactSum::from_bytes(&mut r)?;
            c.sum2 = ExactSum::from_bytes(&mut r)?;
            c.flushed = vec![0; bins + 2];
            for x in c.flushed.iter_mut() {
                *x = r.wide()?;
            }
        }
        r.finish()?;
        if !acc.consistent() {
            return Err(DecodeError::Damaged);
        }
        acc.scale = acc.ranges.iter().map(|(lo, hi)| bins as f64 / (hi - lo)).collect();
        Ok(acc)
    }
}

#[cfg(test)]
#[path = "weighted_tests.rs"]
mod tests;
