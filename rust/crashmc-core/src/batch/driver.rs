//! The drivers: run a [`Kernel`] over every sample, in parallel chunks on the current rayon
//! pool or on the calling thread, into new or caller-owned output columns.

use crate::kernel::{BatchOutput, Group, Kernel};
use crate::simd::isa::{isa, Isa};
use crate::simd::lanes::{F64x8, M64x8, Real, LANES};
use rayon::prelude::*;

/// Samples per parallel task: large enough to amortize scheduling, small enough to balance.
pub const CHUNK: usize = 4096;

/// Samples computed per tile before the tile is written out column by column.
const TILE: usize = 64;

/// Runs `kernel` for every sample `i < n` and gathers the results column-wise into newly
/// allocated vectors. See [`run_into`].
pub fn run<const O: usize, K: Kernel<O>>(n: usize, kernel: K) -> BatchOutput<O> {
    run_isa(isa(), n, kernel)
}

/// Runs `kernel` for every sample `i < status.len()`: see [`run_range_into`] with `start` 0.
pub fn run_into<const O: usize, K: Kernel<O>>(columns: [&mut [f64]; O], status: &mut [u8], kernel: K) {
    run_range_into(0, columns, status, &kernel)
}

/// Runs `kernel` for samples `start .. start + status.len()`, in parallel chunks of [`CHUNK`]
/// on the current rayon pool (see [`install`]), writing output column `k` of sample
/// `start + j` to `columns[k][j]`. Every element of every output slice is written, so the
/// caller may pass recycled memory (the Python binding passes numpy buffers). An empty
/// column is an output the caller does not want: it is computed (the others need it) but
/// never stored, which saves its memory traffic.
///
/// Outputs that outgrow the caches ([`non_temporal`]) are written with non-temporal stores where
/// their columns are 64-byte aligned.
///
/// # Panics
/// If a column is neither empty nor of length `status.len()`.
pub fn run_range_into<const O: usize, K: Kernel<O>>(start: usize, columns: [&mut [f64]; O], status: &mut [u8], kernel: &K) {
    let nt = non_temporal(status.len(), stored(&columns));
    run_range_into_non_temporal(start, columns, status, kernel, nt)
}

/// [`run_range_into`] with the kind of stores chosen by the caller: a caller that runs a large
/// batch in slices passes [`non_temporal`] of the whole batch.
pub fn run_range_into_non_temporal<const O: usize, K: Kernel<O>>(
    start: usize,
    columns: [&mut [f64]; O],
    status: &mut [u8],
    kernel: &K,
    non_temporal_stores: bool,
) {
    run_range_into_isa(isa(), start, columns, status, kernel, non_temporal_stores)
}

/// Whether a batch of `n` samples with `stored` output columns is written with non-temporal
/// stores: from [`NON_TEMPORAL_BYTES`] of outputs.
pub fn non_temporal(n: usize, stored: usize) -> bool {
    stored.saturating_mul(n).saturating_mul(size_of::<f64>()) >= NON_TEMPORAL_BYTES
}

/// Number of output columns that are stored (not empty).
pub fn stored<const O: usize>(columns: &[&mut [f64]; O]) -> usize {
    columns.iter().filter(|c| !c.is_empty()).count()
}

/// [`run`] with the lane kernels compiled for `isa` (which must be [`Isa::supported`], or
/// the baseline is used): for tests and benchmarks that compare instruction sets.
pub fn run_isa<const O: usize, K: Kernel<O>>(isa: Isa, n: usize, kernel: K) -> BatchOutput<O> {
    let mut columns: [Vec<f64>; O] = core::array::from_fn(|_| vec![0.0; n]);
    let mut status = vec![0u8; n];
    run_isa_into(isa, columns.each_mut().map(|c| c.as_mut_slice()), &mut status, &kernel);
    BatchOutput { columns, status }
}

/// [`run_into`] with the lane kernels compiled for `isa` (see [`run_isa`]).
pub fn run_isa_into<const O: usize, K: Kernel<O>>(isa: Isa, columns: [&mut [f64]; O], status: &mut [u8], kernel: &K) {
    let nt = non_temporal(status.len(), stored(&columns));
    run_range_into_isa(isa, 0, columns, status, kernel, nt)
}

/// [`run_into`] on the calling thread only, for callers that parallelize at a coarser grain
/// (the Monte Carlo engine solves its tiles of samples with it).
pub fn run_serial_into<const O: usize, K: Kernel<O>>(columns: [&mut [f64]; O], status: &mut [u8], kernel: &K) {
    check_columns(&columns, status.len());
    let mut cols = columns;
    fill(isa(), kernel, 0, &mut cols, status, false)
}

fn check_columns<const O: usize>(columns: &[&mut [f64]; O], n: usize) {
    assert!(columns.iter().all(|c| c.len() == n || c.is_empty()), "output columns must have one value per sample, or none");
}

/// Solves samples `first .. first + st.len()` into `cols` on this thread: lane groups for a
/// kernel that has them, tiles of one-sample calls otherwise. With `non_temporal_stores`, lane groups go
/// to 64-byte-aligned columns with non-temporal stores (see [`NON_TEMPORAL_BYTES`]).
fn fill<const O: usize, K: Kernel<O>>(
    isa: Isa,
    kernel: &K,
    first: usize,
    cols: &mut [&mut [f64]; O],
    st: &mut [u8],
    non_temporal_stores: bool,
) {
    if K::LANES {
        let non_temporal_stores =
            non_temporal_stores && cols.iter().filter(|c| !c.is_empty()).all(|c| (c.as_ptr() as usize).is_multiple_of(64));
        fill_lanes(isa, kernel, first, cols, st, non_temporal_stores)
    } else {
        fill_tiles(kernel, first, cols, st)
    }
}

fn run_range_into_isa<const O: usize, K: Kernel<O>>(
    isa: Isa,
    start: usize,
    columns: [&mut [f64]; O],
    status: &mut [u8],
    kernel: &K,
    non_temporal_stores: bool,
) {
    let isa = if isa.supported() { isa } else { Isa::Baseline };
    let n = status.len();
    check_columns(&columns, n);
    if n <= CHUNK {
        let mut cols = columns;
        fill(isa, kernel, start, &mut cols, status, non_temporal_stores);
    } else {
        let mut col_chunks = columns.map(|c| c.chunks_mut(CHUNK));
        let tasks: Vec<([&mut [f64]; O], &mut [u8])> =
            status.chunks_mut(CHUNK).map(|st| (col_chunks.each_mut().map(|it| it.next().unwrap_or_default()), st)).collect();
        tasks
            .into_par_iter()
            .enumerate()
            .for_each(|(c, (mut cols, st))| fill(isa, kernel, start + c * CHUNK, &mut cols, st, non_temporal_stores));
    }
}

/// Output bytes of a batch from which its lane groups are written with non-temporal stores:
/// such outputs outgrow the caches, where a plain store that misses first reads the line it
/// writes. Measured with `bench_batch.py --sizes 1e7` (`out=`, 2 threads): crash3 15.4 -> 23.4
/// and energy 26.3 -> 44.7 M samples/s, in alternating runs. Smaller batches (and the Monte
/// Carlo tiles, reread at once) store as usual, leaving their results in cache.
pub const NON_TEMPORAL_BYTES: usize = 32 << 20;

/// One-sample kernels: compute a tile of samples into a stack buffer, then write it out column
/// by column: O contiguous bursts instead of O interleaved store streams, which the hardware
/// prefetchers cannot follow once O exceeds a dozen or so.
fn fill_tiles<const O: usize, K: Kernel<O>>(kernel: &K, first: usize, cols: &mut [&mut [f64]; O], st: &mut [u8]) {
    let mut tile = [[0.0f64; O]; TILE];
    let len = st.len();
    let mut t0 = 0;
    while t0 < len {
        let m = TILE.min(len - t0);
        for (j, row) in tile[..m].iter_mut().enumerate() {
            let (vals, code) = kernel.sample(first + t0 + j);
            *row = vals;
            st[t0 + j] = code as u8;
        }
        for (k, col) in cols.iter_mut().enumerate().filter(|(_, c)| !c.is_empty()) {
            for (dst, row) in col[t0..t0 + m].iter_mut().zip(&tile[..m]) {
                *dst = row[k];
            }
        }
        t0 += m;
    }
}

/// Lane kernels: groups of [`LANES`] samples, compiled for the [`isa`] of this CPU.
fn fill_lanes<const O: usize, K: Kernel<O>>(
    isa: Isa,
    kernel: &K,
    first: usize,
    cols: &mut [&mut [f64]; O],
    st: &mut [u8],
    non_temporal_stores: bool,
) {
    match isa {
        // SAFETY: the callers pass only `supported()` sets.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { fill_lanes_avx512(kernel, first, cols, st, non_temporal_stores) },
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { fill_lanes_avx2(kernel, first, cols, st, non_temporal_stores) },
        _ => fill_lanes_generic(kernel, first, cols, st, non_temporal_stores),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,avx")]
unsafe fn fill_lanes_avx512<const O: usize, K: Kernel<O>>(
    kernel: &K,
    first: usize,
    cols: &mut [&mut [f64]; O],
    st: &mut [u8],
    non_temporal_stores: bool,
) {
    fill_lanes_generic(kernel, first, cols, st, non_temporal_stores)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx")]
unsafe fn fill_lanes_avx2<const O: usize, K: Kernel<O>>(
    kernel: &K,
    first: usize,
    cols: &mut [&mut [f64]; O],
    st: &mut [u8],
    non_temporal_stores: bool,
) {
    fill_lanes_generic(kernel, first, cols, st, non_temporal_stores)
}

#[inline(always)]
fn fill_lanes_generic<const O: usize, K: Kernel<O>>(
    kernel: &K,
    first: usize,
    cols: &mut [&mut [f64]; O],
    st: &mut [u8],
    non_temporal_stores: bool,
) {
    let len = st.len();
    let mut j = 0;
    let mut g = Group { out: [F64x8::splat(0.0); O], done: M64x8::splat(false), status: [0; LANES] };
    // The stored columns as set bits, visited in order: a Monte Carlo tile stores 14 of
    // crash3's 37, and testing every column for emptiness per group cost more than the stores.
    const { assert!(O <= 64, "a kernel has at most 64 output columns (one bit each)") };
    let stored = cols.iter().enumerate().filter(|(_, c)| !c.is_empty()).fold(0u64, |m, (k, _)| m | 1 << k);
    while j + LANES <= len {
        kernel.group(first + j, &mut g);
        if F64x8::all(g.done) {
            let mut m = stored;
            while m != 0 {
                let k = m.trailing_zeros() as usize;
                if non_temporal_stores {
                    g.out[k].store_non_temporal(&mut cols[k][j..]);
                } else {
                    g.out[k].store(&mut cols[k][j..]);
                }
                m &= m - 1;
            }
            st[j..j + LANES].copy_from_slice(&g.status);
        } else {
            for l in 0..LANES {
                if g.done.get(l) {
                    for (col, v) in cols.iter_mut().zip(&g.out).filter(|(c, _)| !c.is_empty()) {
                        col[j + l] = v.0[l];
                    }
                    st[j + l] = g.status[l];
                } else {
                    write_sample(kernel, first + j + l, cols, st, j + l);
                }
            }
        }
        j += LANES;
    }
    for r in j..len {
        write_sample(kernel, first + r, cols, st, r);
    }
    if non_temporal_stores {
        crate::simd::lanes::non_temporal_fence();
    }
}

#[inline(always)]
fn write_sample<const O: usize, K: Kernel<O>>(kernel: &K, i: usize, cols: &mut [&mut [f64]; O], st: &mut [u8], at: usize) {
    let (v, s) = kernel.sample(i);
    for (col, x) in cols.iter_mut().zip(v).filter(|(c, _)| !c.is_empty()) {
        col[at] = x;
    }
    st[at] = s as u8;
}
