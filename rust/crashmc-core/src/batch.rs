//! Parallel batch drivers: run a per-sample kernel over columns of inputs with rayon.
//!
//! Inputs are [`Col`]umns (one constant or one value per sample), outputs are
//! structure-of-arrays `Vec<f64>` plus a `u8` status per sample. Samples are independent, so
//! results are bit-identical for any thread count and chunking. Kernels with a lane form
//! (see [`crate::lanes`]) run [`LANES`] samples per step, compiled for the CPU's vector
//! instruction set ([`isa`]) and chosen at run time, with the same bits on every set.

use crate::lanes::{F64x8, M64x8, Real, LANES};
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

    /// Samples `i .. i + LANES` as one lane group.
    #[inline(always)]
    pub fn lanes(&self, i: usize) -> F64x8 {
        if self.mask == 0 { F64x8::splat(self.data[0]) } else { F64x8::load(&self.data[i..]) }
    }
}

/// Reads every column of a fixed-size set at samples `i .. i + LANES`.
#[inline(always)]
pub fn row_lanes<const N: usize>(cols: &[Col; N], i: usize) -> [F64x8; N] {
    let mut r = [F64x8::splat(0.0); N];
    for k in 0..N {
        r[k] = cols[k].lanes(i);
    }
    r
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

/// What the crash3 kernel reads of a column of crush profiles: the number of points, point
/// `j` of a lane group, and one sample's whole profile.
pub trait ProfileColumn: Sync {
    /// Points per profile.
    fn width(&self) -> usize;
    /// Point `j` of the profiles of samples `i .. i + LANES`.
    fn lanes(&self, i: usize, j: usize) -> F64x8;
    /// `f` of sample `i`'s profile.
    fn with_row<R>(&self, i: usize, f: impl FnOnce(&[f64]) -> R) -> R;
}

impl ProfileColumn for ProfileCol<'_> {
    fn width(&self) -> usize {
        match *self {
            ProfileCol::Const(p) => p.len(),
            ProfileCol::Rows { width, .. } => width,
        }
    }

    #[inline(always)]
    fn lanes(&self, i: usize, j: usize) -> F64x8 {
        match *self {
            ProfileCol::Const(p) => F64x8::splat(p[j]),
            ProfileCol::Rows { data, width } => {
                let mut r = [0.0; LANES];
                for (l, v) in r.iter_mut().enumerate() {
                    *v = data[(i + l) * width + j];
                }
                F64x8(r)
            }
        }
    }

    #[inline(always)]
    fn with_row<R>(&self, i: usize, f: impl FnOnce(&[f64]) -> R) -> R {
        f(self.at(i))
    }
}

/// A column of crush profiles stored point-major, as the Monte Carlo tiles hold them: point
/// `j` of sample `i` at `data[j * stride + i]`, so a lane group's point is one vector load
/// (row-major rows need a strided gather). Or one profile for all samples.
#[derive(Clone, Copy, Debug)]
pub enum PointCol<'a> {
    Const(&'a [f64]),
    Points { data: &'a [f64], width: usize, stride: usize },
}

impl ProfileColumn for PointCol<'_> {
    fn width(&self) -> usize {
        match *self {
            PointCol::Const(p) => p.len(),
            PointCol::Points { width, .. } => width,
        }
    }

    #[inline(always)]
    fn lanes(&self, i: usize, j: usize) -> F64x8 {
        match *self {
            PointCol::Const(p) => F64x8::splat(p[j]),
            PointCol::Points { data, stride, .. } => F64x8::load(&data[j * stride + i..]),
        }
    }

    /// Gathers the row (a scalar fallback, rare): on the stack up to 16 points.
    fn with_row<R>(&self, i: usize, f: impl FnOnce(&[f64]) -> R) -> R {
        match *self {
            PointCol::Const(p) => f(p),
            PointCol::Points { data, width, stride } => {
                let point = |j: usize| data[j * stride + i];
                let mut small = [0.0; 16];
                if width <= small.len() {
                    for (j, v) in small[..width].iter_mut().enumerate() {
                        *v = point(j);
                    }
                    f(&small[..width])
                } else {
                    f(&(0..width).map(point).collect::<Vec<_>>())
                }
            }
        }
    }
}

/// Structure-of-arrays batch output.
#[derive(Debug)]
pub struct BatchOutput<const O: usize> {
    pub columns: [Vec<f64>; O],
    pub status: Vec<u8>,
}

/// One lane group's results: lanes in `done` carry their final outputs and status; the
/// driver recomputes the others (invalid, flagged or overflowing samples) with
/// [`Kernel::sample`], so every sample's answer is the scalar answer.
#[derive(Clone, Copy, Debug)]
pub struct Group<const O: usize> {
    pub out: [F64x8; O],
    pub done: M64x8,
    pub status: [u8; LANES],
}

/// A per-sample kernel: `sample(i)` solves sample `i`. A kernel that also solves
/// [`LANES`] consecutive samples at once sets `LANES = true` and implements `group`; every
/// closure `Fn(usize) -> ([f64; O], Status)` is a one-sample kernel.
pub trait Kernel<const O: usize>: Sync {
    /// Whether [`Kernel::group`] is the fast path.
    const LANES: bool = false;

    fn sample(&self, i: usize) -> ([f64; O], Status);

    /// Samples `i .. i + LANES`, written into `g` (the driver's one group, reused: a group
    /// returned by value was moved with a `memcpy` call of `O` × 64 bytes per group). The
    /// default runs [`Kernel::sample`] lane by lane.
    #[inline(always)]
    fn group(&self, i: usize, g: &mut Group<O>) {
        for l in 0..LANES {
            let (v, s) = self.sample(i + l);
            for (o, x) in g.out.iter_mut().zip(v) {
                o.0[l] = x;
            }
            g.status[l] = s as u8;
        }
        g.done = M64x8::splat(true);
    }
}

impl<const O: usize, F> Kernel<O> for F
where
    F: Fn(usize) -> ([f64; O], Status) + Sync,
{
    #[inline(always)]
    fn sample(&self, i: usize) -> ([f64; O], Status) {
        self(i)
    }
}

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
/// Outputs that outgrow the caches ([`streams`]) are written with non-temporal stores where
/// their columns are 64-byte aligned.
///
/// # Panics
/// If a column is neither empty nor of length `status.len()`.
pub fn run_range_into<const O: usize, K: Kernel<O>>(start: usize, columns: [&mut [f64]; O], status: &mut [u8], kernel: &K) {
    let stream = streams(status.len(), stored(&columns));
    run_range_into_streamed(start, columns, status, kernel, stream)
}

/// [`run_range_into`] with the kind of stores chosen by the caller: a caller that runs a large
/// batch in slices passes [`streams`] of the whole batch.
pub fn run_range_into_streamed<const O: usize, K: Kernel<O>>(start: usize, columns: [&mut [f64]; O], status: &mut [u8], kernel: &K, stream: bool) {
    run_range_into_isa(isa(), start, columns, status, kernel, stream)
}

/// Whether a batch of `n` samples with `stored` output columns is written with non-temporal
/// stores: from [`STREAM_BYTES`] of outputs.
pub fn streams(n: usize, stored: usize) -> bool {
    stored.saturating_mul(n).saturating_mul(size_of::<f64>()) >= STREAM_BYTES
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
    let stream = streams(status.len(), stored(&columns));
    run_range_into_isa(isa, 0, columns, status, kernel, stream)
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
/// kernel that has them, tiles of one-sample calls otherwise. With `stream`, lane groups go
/// to 64-byte-aligned columns with non-temporal stores (see [`STREAM_BYTES`]).
fn fill<const O: usize, K: Kernel<O>>(isa: Isa, kernel: &K, first: usize, cols: &mut [&mut [f64]; O], st: &mut [u8], stream: bool) {
    if K::LANES {
        let stream = stream && cols.iter().filter(|c| !c.is_empty()).all(|c| (c.as_ptr() as usize).is_multiple_of(64));
        fill_lanes(isa, kernel, first, cols, st, stream)
    } else {
        fill_tiles(kernel, first, cols, st)
    }
}

fn run_range_into_isa<const O: usize, K: Kernel<O>>(isa: Isa, start: usize, columns: [&mut [f64]; O], status: &mut [u8], kernel: &K, stream: bool) {
    let isa = if isa.supported() { isa } else { Isa::Baseline };
    let n = status.len();
    check_columns(&columns, n);
    if n <= CHUNK {
        let mut cols = columns;
        fill(isa, kernel, start, &mut cols, status, stream);
    } else {
        let mut col_chunks = columns.map(|c| c.chunks_mut(CHUNK));
        let tasks: Vec<([&mut [f64]; O], &mut [u8])> = status
            .chunks_mut(CHUNK)
            .map(|st| (col_chunks.each_mut().map(|it| it.next().unwrap_or_default()), st))
            .collect();
        tasks.into_par_iter().enumerate().for_each(|(c, (mut cols, st))| fill(isa, kernel, start + c * CHUNK, &mut cols, st, stream));
    }
}

/// Output bytes of a batch from which its lane groups are written with non-temporal stores:
/// such outputs outgrow the caches, where a plain store that misses first reads the line it
/// writes. Measured with `bench_batch.py --sizes 1e7` (`out=`, 2 threads): crash3 15.4 -> 23.4
/// and energy 26.3 -> 44.7 M samples/s, in alternating runs. Smaller batches (and the Monte
/// Carlo tiles, reread at once) store as usual, leaving their results in cache.
pub const STREAM_BYTES: usize = 32 << 20;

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

/// The instruction sets the lane kernels are compiled for; each gives the same bits.
/// `Isa::ALL` lists them best first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// AVX-512 F/DQ/VL: a lane group is one zmm register.
    Avx512,
    /// AVX2: two ymm registers.
    Avx2,
    /// The x86-64 baseline (SSE2), or any other architecture.
    Baseline,
}

impl Isa {
    pub const ALL: [Isa; 3] = [Isa::Avx512, Isa::Avx2, Isa::Baseline];

    pub const fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2 => "avx2",
            Isa::Baseline => "baseline",
        }
    }

    /// Whether this CPU runs it.
    pub fn supported(self) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512dq") && is_x86_feature_detected!("avx512vl"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => is_x86_feature_detected!("avx2"),
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx512 | Isa::Avx2 => false,
            Isa::Baseline => true,
        }
    }
}

/// The instruction set the lane kernels use: the best this CPU has, or the one the
/// `CRASHMC_ISA` environment variable names (`avx512`, `avx2`, `baseline`) if this CPU has it.
/// Read once per process.
pub fn isa() -> Isa {
    static ISA: OnceLock<Isa> = OnceLock::new();
    *ISA.get_or_init(|| {
        let wanted = std::env::var("CRASHMC_ISA").ok();
        Isa::ALL
            .into_iter()
            .filter(|i| wanted.as_deref().is_none_or(|w| w == i.name()))
            .find(|i| i.supported())
            .unwrap_or(Isa::Baseline)
    })
}

/// Runs a block compiled for the instruction set `$isa` (one this CPU supports): the block
/// becomes the body of three functions, two with `#[target_feature]` for AVX-512 and AVX2 and
/// one plain, so that its lane loops (inlined into it) vectorize for the set that runs.
/// Closures do not take on target features, hence a macro; its functions cannot use the
/// caller's generics (the generic lane driver below spells its three functions out).
///
/// ```text
/// with_isa!(isa; rng: &mut LaneRng = rng, out: &mut [f64] = out => { fill(rng, out) })
/// ```
macro_rules! with_isa {
    ($isa:expr; $($arg:ident: $ty:ty = $val:expr),+ => $body:block) => {{
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,avx")]
        unsafe fn avx512($($arg: $ty),*) $body
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,avx")]
        unsafe fn avx2($($arg: $ty),*) $body
        #[inline(always)]
        fn baseline($($arg: $ty),*) $body
        match $isa {
            // SAFETY: the caller passes an instruction set this CPU supports.
            #[cfg(target_arch = "x86_64")]
            $crate::batch::Isa::Avx512 => unsafe { avx512($($val),*) },
            #[cfg(target_arch = "x86_64")]
            $crate::batch::Isa::Avx2 => unsafe { avx2($($val),*) },
            _ => baseline($($val),*),
        }
    }};
}
pub(crate) use with_isa;

/// Lane kernels: groups of [`LANES`] samples, compiled for the [`isa`] of this CPU.
fn fill_lanes<const O: usize, K: Kernel<O>>(isa: Isa, kernel: &K, first: usize, cols: &mut [&mut [f64]; O], st: &mut [u8], stream: bool) {
    match isa {
        // SAFETY: the callers pass only `supported()` sets.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { fill_lanes_avx512(kernel, first, cols, st, stream) },
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { fill_lanes_avx2(kernel, first, cols, st, stream) },
        _ => fill_lanes_generic(kernel, first, cols, st, stream),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,avx")]
unsafe fn fill_lanes_avx512<const O: usize, K: Kernel<O>>(kernel: &K, first: usize, cols: &mut [&mut [f64]; O], st: &mut [u8], stream: bool) {
    fill_lanes_generic(kernel, first, cols, st, stream)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx")]
unsafe fn fill_lanes_avx2<const O: usize, K: Kernel<O>>(kernel: &K, first: usize, cols: &mut [&mut [f64]; O], st: &mut [u8], stream: bool) {
    fill_lanes_generic(kernel, first, cols, st, stream)
}

#[inline(always)]
fn fill_lanes_generic<const O: usize, K: Kernel<O>>(kernel: &K, first: usize, cols: &mut [&mut [f64]; O], st: &mut [u8], stream: bool) {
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
                if stream {
                    g.out[k].stream(&mut cols[k][j..]);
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
    if stream {
        crate::lanes::stream_fence();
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

/// Runs `f` on a rayon pool of `threads` threads (`None` or 0: the global pool, which has one
/// thread per core unless RAYON_NUM_THREADS says otherwise). Pools are built once per size.
pub fn install<R: Send>(threads: Option<usize>, f: impl FnOnce() -> R + Send) -> Result<R, String> {
    match threads {
        // The current pool (the global one, outside any pool) when it has that many threads:
        // handing `f` to another pool's thread and waiting for it costs about 30 µs, as much
        // as a 1000-sample batch (measured from Python: 74 against 43 µs a call).
        None | Some(0) => Ok(f()),
        Some(t) if t == rayon::current_num_threads() => Ok(f()),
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
