//! Input columns the kernels read: scalar columns ([`Col`], one value or one per sample) and
//! crush-profile columns (row-major [`ProfileCol`], point-major [`PointCol`]).

use crate::simd::lanes::{F64x8, Real, LANES};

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
        if self.mask == 0 {
            F64x8::splat(self.data[0])
        } else {
            F64x8::load(&self.data[i..])
        }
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
        if rows == 1 {
            ProfileCol::Const(data)
        } else {
            ProfileCol::Rows { data, width }
        }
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
