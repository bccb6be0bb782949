//! Parallel batch drivers: run a per-sample kernel over columns of inputs with rayon.
//!
//! Inputs are [`Col`]umns (one constant or one value per sample), outputs are
//! structure-of-arrays `Vec<f64>` plus a `u8` status per sample. Samples are independent, so
//! results are bit-identical for any thread count and chunking.

use crate::status::Status;
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// Samples per parallel task: large enough to amortize scheduling, small enough to balance.
pub const CHUNK: usize = 4096;

/// Samples computed per tile before the tile is written out column by column.
const TILE: usize = 64;

/// One input column: one value for every sample (broadcast), or one value per sample.
///
/// Reading is `data[i & mask]` with mask 0 for a broadcast column: no branch on the kind of
/// column per sample, which the kernels' input rows otherwise pay for every column.
#[derive(Clone, Copy, Debug)]
pub struct Col<'a> {
    data: &'a [f64],
    mask: usize,
}

impl<'a> Col<'a> {
    /// Column from a slice of length 1 (broadcast) or n.
    pub fn new(values: &'a [f64]) -> Self {
        Col { data: values, mask: if values.len() == 1 { 0 } else { usize::MAX } }
    }

    /// One value per sample.
    pub fn per_sample(values: &'a [f64]) -> Self {
        Col { data: values, mask: usize::MAX }
    }

    /// The same value for every sample.
    pub fn broadcast(value: &'a f64) -> Self {
        Col { data: core::slice::from_ref(value), mask: 0 }
    }

    #[inline(always)]
    pub fn at(&self, i: usize) -> f64 {
        self.data[i & self.mask]
    }
}

/// Reads every column of a fixed-size set at sample `i`.
#[inline(always)]
pub fn row<const N: usize>(cols: &[Col; N], i: usize) -> [f64; N] {
    // A plain loop: `array::from_fn` was left un-inlined in the hot loop.
    let mut r = [0.0; N];
    for k in 0..N {
        r[k] = cols[k].at(i);
    }
    r
}

/// A column of crush profiles: one profile for all samples, or one row of `width` points per
/// sample in a row-major buffer.
#[derive(Clone, Copy, Debug)]
pub enum ProfileCol<'a> {
    Const(&'a [f64]),
    Rows { data: &'a [f64], width: usize },
}

impl<'a> ProfileCol<'a> {
    /// From a row-major (rows, width) buffer; one row broadcasts.
    pub fn new(data: &'a [f64], rows: usize, width: usize) -> Self {
        if rows == 1 { ProfileCol::Const(data) } else { ProfileCol::Rows { data, width } }
    }

    #[inline(always)]
    pub fn at(&self, i: usize) -> &'a [f64] {
        match *self {
            ProfileCol::Const(p) => p,
            ProfileCol::Rows { data, width } => &data[i * width..(i + 1) * width],
        }
    }
}

/// Structure-of-arrays batch output.
#[derive(Debug)]
pub struct BatchOutput<const O: usize> {
    pub columns: [Vec<f64>; O],
    pub status: Vec<u8>,
}

/// Runs `kernel(i)` for every sample `i < n` and gathers the results column-wise into newly
/// allocated vectors. See [`run_into`].
pub fn run<const O: usize, F>(n: usize, kernel: F) -> BatchOutput<O>
where
    F: Fn(usize) -> ([f64; O], Status) + Sync,
{
    let mut columns: [Vec<f64>; O] = core::array::from_fn(|_| vec![0.0; n]);
    let mut status = vec![0u8; n];
    run_into(columns.each_mut().map(|c| c.as_mut_slice()), &mut status, kernel);
    BatchOutput { columns, status }
}

/// Runs `kernel(i)` for every sample `i < status.len()`, in parallel chunks of [`CHUNK`] on
/// the current rayon pool (see [`install`]), writing output column `k` of sample `i` to
/// `columns[k][i]`. Every element of every output slice is written, so the caller may pass
/// uninitialized-then-zeroed or recycled memory (the Python binding passes numpy buffers).
///
/// # Panics
/// If a column's length differs from `status.len()`.
pub fn run_into<const O: usize, F>(columns: [&mut [f64]; O], status: &mut [u8], kernel: F)
where
    F: Fn(usize) -> ([f64; O], Status) + Sync,
{
    let n = status.len();
    assert!(columns.iter().all(|c| c.len() == n), "output columns must have one value per sample");
    // Compute a tile of samples into a stack buffer, then write it out column by column:
    // O contiguous bursts instead of O interleaved store streams, which the hardware
    // prefetchers cannot follow once O exceeds a dozen or so.
    let fill = |start: usize, cols: &mut [&mut [f64]; O], st: &mut [u8]| {
        let mut tile = [[0.0f64; O]; TILE];
        let len = st.len();
        let mut t0 = 0;
        while t0 < len {
            let m = TILE.min(len - t0);
            for (j, row) in tile[..m].iter_mut().enumerate() {
                let (vals, code) = kernel(start + t0 + j);
                *row = vals;
                st[t0 + j] = code as u8;
            }
            for (k, col) in cols.iter_mut().enumerate() {
                for (dst, row) in col[t0..t0 + m].iter_mut().zip(&tile[..m]) {
                    *dst = row[k];
                }
            }
            t0 += m;
        }
    };
    if n <= CHUNK {
        let mut cols = columns;
        fill(0, &mut cols, status);
    } else {
        let mut col_chunks = columns.map(|c| c.chunks_mut(CHUNK));
        let tasks: Vec<([&mut [f64]; O], &mut [u8])> = status
            .chunks_mut(CHUNK)
            .map(|st| (col_chunks.each_mut().map(|it| it.next().unwrap_or_default()), st))
            .collect();
        tasks.into_par_iter().enumerate().for_each(|(c, (mut cols, st))| fill(c * CHUNK, &mut cols, st));
    }
}

/// Runs `f` on a rayon pool of `threads` threads (`None` or 0: the global pool, which has one
/// thread per core unless RAYON_NUM_THREADS says otherwise). Pools are built once per size.
pub fn install<R: Send>(threads: Option<usize>, f: impl FnOnce() -> R + Send) -> Result<R, String> {
    match threads {
        None | Some(0) => Ok(f()),
        Some(t) => Ok(pool(t)?.install(f)),
    }
}

fn pool(threads: usize) -> Result<Arc<rayon::ThreadPool>, String> {
    static POOLS: OnceLock<Mutex<HashMap<usize, Arc<rayon::ThreadPool>>>> = OnceLock::new();
    let mut pools = POOLS.get_or_init(Default::default).lock().unwrap_or_else(|p| p.into_inner());
    if let Some(p) = pools.get(&threads) {
        return Ok(p.clone());
    }
    let p = Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("crashmc-{i}"))
            .build()
            .map_err(|e| format!("cannot start {threads} threads: {e}"))?,
    );
    pools.insert(threads, p.clone());
    Ok(p)
}

/// Number of threads `install(threads, ..)` would use.
pub fn current_threads(threads: Option<usize>) -> usize {
    match threads {
        None | Some(0) => rayon::current_num_threads(),
        Some(t) => t,
    }
}
