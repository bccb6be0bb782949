//! Mergeable streaming statistics of a study's outputs.
//!
//! Per output: the count of accepted finite values, exact sums of (x - c) and (x - c)² about a
//! fixed shift c (the nominal solve, so that a zero-variance study is exact), min and max, and
//! a fine fixed-range histogram with under/overflow counts. Every part merges exactly, so any
//! partition of the blocks into calls, threads or machines gives the same bits.

use super::exact::ExactSum;
use crate::kernel::status::Status;
use crate::simd::fastmath::TO_INT;
use crate::simd::lanes::LANES;
use crate::simd::{isa, with_isa, Isa};
use crate::stats::codec::{DecodeError, Reader, Writer};
use crate::stats::StatsError;

const MAGIC: &[u8; 8] = b"CMCACC01";

const SIGNIFICAND: u64 = (1 << 52) - 1;

fn checked_sum(mut it: impl Iterator<Item = u64>) -> Option<u64> {
    it.try_fold(0u64, |a, c| a.checked_add(c))
}

/// The slot of `x` in a histogram's counts (under, bins, over): floor(pos) + 1 with pos =
/// (x - lo) · scale clamped to [-1, bins], so 0 below the range and bins + 1 from its upper
/// end on. floor in lane arithmetic (a float-to-integer `as` is a saturating conversion,
/// scalar lane by lane): adding 1.5 · 2^52 to |p| <= 2^51 rounds it to the integer r in the
/// low significand bits, offset by 2^51; less one where it rounded up. (A NaN pos, 0 · inf on
/// a range so narrow that bins / (hi - lo) overflows, takes slot 1: bin 0, where x = lo
/// belongs.)
#[inline(always)]
pub(crate) fn bin_slot(x: f64, lo: f64, scale: f64, bins: f64) -> usize {
    let pos = (x - lo) * scale;
    let p = if pos < -1.0 {
        -1.0
    } else if pos > bins {
        bins
    } else {
        pos
    };
    let t = p + TO_INT;
    let up = u64::from(t - TO_INT > p);
    (t.to_bits() & SIGNIFICAND).wrapping_add(1).wrapping_sub(up).wrapping_sub(1 << 51) as usize
}

/// Quantile q in [0, 1] of a histogram of `slots` counts (under, bins, over; `count(i)` the
/// i-th) over `range`, interpolated linearly within a bin and clamped to the exact [min, max]:
/// the error is at most one bin width. NaN where the quantile falls outside the range.
pub(crate) fn hist_quantile(slots: usize, count: impl Fn(usize) -> f64, range: (f64, f64), min: f64, max: f64, q: f64) -> f64 {
    let total: f64 = (0..slots).map(&count).sum();
    if !(total > 0.0) || !(0.0..=1.0).contains(&q) {
        return f64::NAN;
    }
    if q == 0.0 {
        return min;
    }
    if q == 1.0 {
        return max;
    }
    let (under, over) = (count(0), count(slots - 1));
    let target = q * total;
    if target <= under || target > total - over {
        return f64::NAN;
    }
    let (lo, hi) = range;
    let bins = slots - 2;
    let width = (hi - lo) / bins as f64;
    let mut cum = under;
    for b in 0..bins {
        let c = count(b + 1);
        let next = cum + c;
        if next >= target && c > 0.0 {
            let x = lo + (b as f64 + (target - cum) / c) * width;
            return x.clamp(min, max);
        }
        cum = next;
    }
    max
}

/// Counts each sample's status code into `counts` (a code at or above [`Status::ALL`]'s
/// length is not counted; the engine makes none): a pass per code of byte compares, not an
/// increment per sample (a chain through one counter in memory, 2% of a study in `perf`).
pub(crate) fn count_status_codes(counts: &mut [u64; Status::ALL.len()], status: &[u8]) {
    // byte counters, so that a vector compare-and-add covers 16 to 64 samples; at most 255
    // samples a chunk, so they cannot wrap
    for chunk in status.chunks(255) {
        for (code, count) in counts.iter_mut().enumerate() {
            *count += u64::from(chunk.iter().fold(0u8, |n, &s| n + u8::from(usize::from(s) == code)));
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct OutputStats {
    pub count: u64,
    sum1: ExactSum,
    sum2: ExactSum,
    pub min: f64,
    pub max: f64,
    /// The counts below the histogram range, in its bins, and above it, side by side: every
    /// accepted value is one increment of one of them, with no test of which.
    counts: Vec<u64>,
}

impl OutputStats {
    /// The histogram's bin counts.
    pub fn hist(&self) -> &[u64] {
        &self.counts[1..self.counts.len() - 1]
    }

    /// Values below the histogram range.
    pub fn under(&self) -> u64 {
        self.counts[0]
    }

    /// Values above the histogram range, its upper end included.
    pub fn over(&self) -> u64 {
        self.counts[self.counts.len() - 1]
    }
}

/// Statistics of a set of blocks.
#[derive(Clone, Debug, PartialEq)]
pub struct Accumulator {
    /// samples drawn
    pub n: u64,
    /// samples per [`Status`] code
    pub status_counts: [u64; Status::ALL.len()],
    pub outputs: Vec<OutputStats>,
    /// shift c per output
    pub shifts: Vec<f64>,
    /// histogram range (lo, hi) per output
    pub ranges: Vec<(f64, f64)>,
    pub bins: usize,
    /// bins / (hi - lo) per output: a multiply per value instead of a divide
    scale: Vec<f64>,
}

/// Per-block partial statistics, folded into the accumulator once per block (cheap and, within
/// a block, in a fixed order). Each output keeps [`LANES`] partial sums, minima, maxima and
/// counts: value `i` of a [`Accumulator::push_tile`] call goes to lane `i mod LANES`, so the
/// loop runs in vector lanes and the bits depend on positions only, never on the instruction
/// set. (Folding the lanes' minima and maxima per call instead, a chain of NaN-aware scalar
/// compares, was 4% of a study in `perf`.)
#[derive(Clone, Debug, Default)]
pub struct BlockSums(Vec<LaneStats>);

/// One output's partial statistics in a block, lane by lane.
#[derive(Clone, Copy, Debug)]
struct LaneStats {
    s1: [f64; LANES],
    s2: [f64; LANES],
    min: [f64; LANES],
    max: [f64; LANES],
    count: [u64; LANES],
}

impl LaneStats {
    const EMPTY: LaneStats =
        LaneStats { s1: [0.0; LANES], s2: [0.0; LANES], min: [f64::INFINITY; LANES], max: [f64::NEG_INFINITY; LANES], count: [0; LANES] };
}

impl BlockSums {
    pub fn new(k: usize) -> Self {
        BlockSums(vec![LaneStats::EMPTY; k])
    }
}

/// The state [`Accumulator::push_tile`] updates.
struct Tally<'a> {
    shift: f64,
    lo: f64,
    scale: f64,
    bins: f64,
    lanes: LaneStats,
    /// [`OutputStats::counts`]
    counts: &'a mut [u64],
}

impl Tally<'_> {
    /// Value `i` in lane `i mod LANES`: the sums, count, min and max in lanes, with the slot
    /// of [`OutputStats::counts`] each value counts in; then, per span of groups, the
    /// increments (a scatter, so one by one; measured with `profile accum`: 18% less time than
    /// extracting each group's slots from its vector registers). The state lives in locals for
    /// the loop (as fields behind `&mut self`, every count's store would force them to memory).
    #[inline(always)]
    fn push_all(&mut self, values: &[f64], accepted: &[bool]) {
        let (shift, lo, scale, bins) = (self.shift, self.lo, self.scale, self.bins);
        let LaneStats { mut s1, mut s2, mut min, mut max, mut count } = self.lanes;
        let counts = &mut *self.counts;
        let n = values.len().min(accepted.len());
        // Whole groups are read as they lie (a per-lane bounds test in the loop had become
        // eight scalar loads and branches per group); the tail group is a padded copy with
        // skipped lanes, read through the same loop body.
        let (values, accepted) = (&values[..n], &accepted[..n]);
        let (vs, v_tail) = values.as_chunks::<LANES>();
        let (acs, a_tail) = accepted.as_chunks::<LANES>();
        let (mut v_pad, mut a_pad) = ([0.0; LANES], [false; LANES]);
        if !v_tail.is_empty() {
            // (a copy call per tile otherwise, for the whole tiles of Monte Carlo)
            v_pad[..v_tail.len()].copy_from_slice(v_tail);
            a_pad[..a_tail.len()].copy_from_slice(a_tail);
        }
        let groups = n.div_ceil(LANES);
        // A skipped value's slot is one past the counts: the counting loop's bounds test,
        // taken for accepted values only, skips it.
        let skipped = counts.len();
        // The slots of SPAN groups are stored, then counted from memory in a second loop: read
        // back with plain loads, not extracted lane by lane from vector registers.
        const SPAN: usize = 16;
        let mut slot_buf = [[0usize; LANES]; SPAN];
        for first in (0..groups).step_by(SPAN) {
            let span = SPAN.min(groups - first);
            for (s, slot) in slot_buf[..span].iter_mut().enumerate() {
                let g = first + s;
                let (v, a) = if g < vs.len() { (&vs[g], &acs[g]) } else { (&v_pad, &a_pad) };
                for l in 0..LANES {
                    let x = v[l];
                    let ok = a[l] & x.is_finite();
                    let d = if ok { x - shift } else { 0.0 };
                    s1[l] += d;
                    s2[l] += d * d;
                    count[l] += u64::from(ok);
                    // plain compares: x is finite where ok (f64::min's NaN rule costs a blend)
                    min[l] = if ok & (x < min[l]) { x } else { min[l] };
                    max[l] = if ok & (x > max[l]) { x } else { max[l] };
                    // computed for every lane, then selected: a select stays in vector lanes,
                    // a call in one arm of the `if` became a branch per value
                    let b = bin_slot(x, lo, scale, bins);
                    slot[l] = if ok { b } else { skipped };
                }
            }
            for slot in &slot_buf[..span] {
                for &k in slot {
                    if let Some(c) = counts.get_mut(k) {
                        *c += 1;
                    }
                }
            }
        }
        self.lanes = LaneStats { s1, s2, min, max, count };
    }
}

impl Accumulator {
    pub fn new(shifts: Vec<f64>, ranges: Vec<(f64, f64)>, bins: usize) -> Self {
        let outputs = (0..shifts.len())
            .map(|_| OutputStats {
                count: 0,
                sum1: ExactSum::default(),
                sum2: ExactSum::default(),
                min: f64::INFINITY,
                max: f64::NEG_INFINITY,
                counts: vec![0; bins + 2],
            })
            .collect();
        let scale = ranges.iter().map(|(lo, hi)| bins as f64 / (hi - lo)).collect();
        Accumulator { n: 0, status_counts: [0; Status::ALL.len()], outputs, shifts, ranges, bins, scale }
    }

    /// Counts each sample's status code ([`count_status_codes`]).
    pub fn count_statuses(&mut self, status: &[u8]) {
        count_status_codes(&mut self.status_counts, status)
    }

    /// Records every accepted finite value of `values` for output `k`: partial sums about
    /// the shift, count, min and max in `sums` (value `i` in lane `i mod LANES`; they reach
    /// the accumulator at [`Self::end_block`]), the histogram bin and under/overflow counts
    /// here. The same bits on every instruction set.
    pub fn push_tile(&mut self, k: usize, values: &[f64], accepted: &[bool], sums: &mut BlockSums) {
        self.push_tile_isa(isa(), k, values, accepted, sums)
    }

    /// [`Self::push_tile`] compiled for `isa` (one this CPU supports): for the tests that
    /// compare instruction sets.
    fn push_tile_isa(&mut self, isa: Isa, k: usize, values: &[f64], accepted: &[bool], sums: &mut BlockSums) {
        let isa = if isa.supported() { isa } else { Isa::Baseline };
        let o = &mut self.outputs[k];
        let mut t = Tally {
            shift: self.shifts[k],
            lo: self.ranges[k].0,
            scale: self.scale[k],
            bins: self.bins as f64,
            lanes: sums.0[k],
            counts: &mut o.counts,
        };
        with_isa!(isa; t: &mut Tally = &mut t, values: &[f64] = values, accepted: &[bool] = accepted => {
            t.push_all(values, accepted)
        });
        sums.0[k] = t.lanes;
    }

    /// Folds a block's partial statistics into the accumulator (sums exactly) and clears them.
    pub fn end_block(&mut self, sums: &mut BlockSums) {
        for (o, lanes) in self.outputs.iter_mut().zip(sums.0.iter_mut()) {
            for (s1, s2) in lanes.s1.iter().zip(&lanes.s2) {
                o.sum1.add(*s1);
                o.sum2.add(*s2);
            }
            o.min = lanes.min.into_iter().fold(o.min, f64::min);
            o.max = lanes.max.into_iter().fold(o.max, f64::max);
            o.count += lanes.count.iter().sum::<u64>();
            *lanes = LaneStats::EMPTY;
        }
    }

    /// Adds another accumulator of the same study (exact: the order of merges is irrelevant).
    pub fn merge(&mut self, other: &Accumulator) -> Result<(), StatsError> {
        if self.shifts != other.shifts || self.ranges != other.ranges || self.bins != other.bins {
            return Err(StatsError::Mismatch);
        }
        // Every count is at most n, so n not overflowing means no count does.
        if self.n.checked_add(other.n).is_none() {
            return Err(StatsError::Overflow);
        }
        self.n += other.n;
        for (a, b) in self.status_counts.iter_mut().zip(other.status_counts) {
            *a += b;
        }
        for (a, b) in self.outputs.iter_mut().zip(&other.outputs) {
            a.count += b.count;
            a.sum1.merge(&b.sum1);
            a.sum2.merge(&b.sum2);
            a.min = a.min.min(b.min);
            a.max = a.max.max(b.max);
            for (x, y) in a.counts.iter_mut().zip(&b.counts) {
                *x += y;
            }
        }
        Ok(())
    }

    /// Mean of output `k` (NaN without values).
    pub fn mean(&self, k: usize) -> f64 {
        let o = &self.outputs[k];
        if o.count == 0 {
            f64::NAN
        } else {
            self.shifts[k] + o.sum1.value() / o.count as f64
        }
    }

    /// Sample standard deviation of output `k` (NaN with fewer than two values).
    pub fn std(&self, k: usize) -> f64 {
        let o = &self.outputs[k];
        if o.count < 2 {
            return f64::NAN;
        }
        let n = o.count as f64;
        let (s1, s2) = (o.sum1.value(), o.sum2.value());
        ((s2 - s1 * s1 / n).max(0.0) / (n - 1.0)).sqrt()
    }

    /// Quantile q in [0, 1] of output `k` from the histogram, interpolated linearly within a
    /// bin and clamped to the exact [min, max]: the error is at most one bin width
    /// (range / bins). NaN where the quantile falls outside the histogram range.
    pub fn quantile(&self, k: usize, q: f64) -> f64 {
        let o = &self.outputs[k];
        hist_quantile(o.counts.len(), |i| o.counts[i] as f64, self.ranges[k], o.min, o.max, q)
    }

    /// The invariants every accumulator built by [`Self::new`] and [`Self::push`] keeps: finite
    /// increasing ranges, per-status counts summing to n, and per output a count of at most n
    /// made of its underflow, overflow and histogram counts. A decoded checkpoint must keep
    /// them, or its statistics (and later merges) would be garbage.
    fn consistent(&self, ranges: &[(f64, f64)]) -> bool {
        let ranges_ok = ranges.iter().all(|&(lo, hi)| lo.is_finite() && hi.is_finite() && lo < hi);
        let status_ok = checked_sum(self.status_counts.iter().copied()) == Some(self.n);
        let outputs_ok = self.outputs.iter().all(|o| {
            let binned = checked_sum(o.counts.iter().copied());
            binned == Some(o.count) && o.count <= self.n && (o.count == 0 || o.min <= o.max)
        });
        ranges_ok && status_ok && outputs_ok && self.shifts.iter().all(|s| s.is_finite())
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer::new(MAGIC);
        w.word(self.n).word(self.bins as u64).word(self.outputs.len() as u64);
        w.words(&self.status_counts);
        for (k, o) in self.outputs.iter().enumerate() {
            w.floats(&[self.shifts[k], self.ranges[k].0, self.ranges[k].1, o.min, o.max]);
            w.word(o.count).word(o.under()).word(o.over());
            o.sum1.to_bytes(&mut w);
            o.sum2.to_bytes(&mut w);
            w.words(o.hist());
        }
        w.0
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<Accumulator, StatsError> {
        Self::decode(bytes).map_err(|_| StatsError::Unreadable)
    }

    fn decode(bytes: &[u8]) -> Result<Accumulator, DecodeError> {
        let mut r = Reader::new(bytes, MAGIC)?;
        let (n, bins, k) = (r.word()?, r.count(1 << 24)?, r.count(1 << 12)?);
        if bins == 0 {
            return Err(DecodeError::Damaged);
        }
        // Check the length before allocating: a corrupt header must not ask for gigabytes.
        let per_output = 8 * (8 + 2 * ExactSum::LIMBS + bins);
        if r.remaining() != 8 * Status::ALL.len() + k * per_output {
            return Err(DecodeError::Damaged);
        }
        let mut acc = Accumulator::new(vec![0.0; k], vec![(0.0, 1.0); k], bins);
        acc.n = n;
        let mut ranges = vec![(0.0, 1.0); k];
        r.words_into(&mut acc.status_counts)?;
        for (i, range) in ranges.iter_mut().enumerate() {
            acc.shifts[i] = r.float()?;
            *range = (r.float()?, r.float()?);
            let o = &mut acc.outputs[i];
            o.min = r.float()?;
            o.max = r.float()?;
            o.count = r.word()?;
            let (under, over) = (r.word()?, r.word()?);
            o.sum1 = ExactSum::from_bytes(&mut r)?;
            o.sum2 = ExactSum::from_bytes(&mut r)?;
            let last = o.counts.len() - 1;
            (o.counts[0], o.counts[last]) = (under, over);
            r.words_into(&mut o.counts[1..last])?;
        }
        r.finish()?;
        if !acc.consistent(&ranges) {
            return Err(DecodeError::Damaged);
        }
        acc.scale = ranges.iter().map(|(lo, hi)| bins as f64 / (hi - lo)).collect();
        acc.ranges = ranges;
        Ok(acc)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bin of every value is floor((x - lo) · bins / (hi - lo)), exact at the bin edges,
    /// on every instruction set; out-of-range, rejected and non-finite values are counted
    /// where they belong.
    #[test]
    fn values_fall_in_the_floor_bin_edges_included() {
        let bins = 1 << 12;
        let (lo, hi) = (-3.0, 5.0);
        let width = (hi - lo) / bins as f64;
        let mut values = vec![lo, hi, -3.5, 5.5, f64::NAN, f64::INFINITY, 1e300, -1e300, 0.0, -0.0];
        let mut st = 7u64;
        for k in 0..5000 {
            // exact edges, values just either side of them, and random values
            let edge = lo + (k % bins) as f64 * width;
            values.extend([edge, edge.next_down(), edge.next_up()]);
            st = st.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            values.push(lo - 1.0 + 10.0 * (st >> 11) as f64 / (1u64 << 53) as f64);
        }
        let accepted: Vec<bool> = (0..values.len()).map(|i| i % 17 != 3).collect();
        let mut expected = vec![0u64; bins];
        let (mut under, mut over, mut count) = (0, 0, 0);
        for (&x, &a) in values.iter().zip(&accepted) {
            if !(a && x.is_finite()) {
                continue;
            }
            count += 1;
            let pos = (x - lo) * (bins as f64 / (hi - lo));
            match pos {
                p if p < 0.0 => under += 1,
                p if p >= bins as f64 => over += 1,
                p => expected[p.floor() as usize] += 1,
            }
        }
        // In calls of odd lengths, so that tails are padded too: shorter than one span of
        // bins counted together, and several spans and a part.
        for (isa, len) in crate::simd::Isa::ALL.into_iter().filter(|i| i.supported()).flat_map(|i| [(i, 125), (i, 517)]) {
            let mut acc = Accumulator::new(vec![0.0], vec![(lo, hi)], bins);
            let mut sums = BlockSums::new(1);
            for (v, a) in values.chunks(len).zip(accepted.chunks(len)) {
                acc.push_tile_isa(isa, 0, v, a, &mut sums);
            }
            acc.end_block(&mut sums);
            let o = &acc.outputs[0];
            assert_eq!((o.count, o.under(), o.over()), (count, under, over), "{isa:?}, calls of {len}");
            assert!(o.hist() == expected, "{isa:?}, calls of {len}: histograms differ");
        }
    }

    /// A range so narrow that bins / (hi - lo) is infinite: every accepted value is still
    /// counted once (x = lo in bin 0, where 0 · inf puts it), so the accumulator stays
    /// consistent and its checkpoint decodes.
    #[test]
    fn an_infinite_scale_still_counts_every_value_once() {
        let mut acc = Accumulator::new(vec![0.0], vec![(0.0, 1e-310)], 64);
        assert!(acc.scale[0].is_infinite());
        let mut sums = BlockSums::new(1);
        acc.push_tile(0, &[0.0, 5e-311, -1e-311, 0.0, 1.0], &[true; 5], &mut sums);
        acc.n = 5;
        acc.status_counts[Status::Ok as usize] = 5;
        acc.end_block(&mut sums);
        let o = &acc.outputs[0];
        assert_eq!((o.count, o.under(), o.over(), o.hist()[0]), (5, 1, 2, 2));
        assert!(acc.consistent(&acc.ranges));
        assert_eq!(Accumulator::from_bytes(&acc.to_bytes()).map(|a| a.to_bytes()), Ok(acc.to_bytes()));
    }
}
