//! One kernel source for one sample and for eight: the [`Real`] scalar trait.
//!
//! The physics kernels are written once, generic over `T: Real`. `f64` runs one sample (the
//! scalar calls, odd samples, remainders); [`F64x8`] runs eight samples in lockstep, one per
//! lane, and compiles to AVX-512 (or AVX2, or SSE2) vector instructions inside the batch
//! drivers' `#[target_feature]` functions. Every lane operation is the IEEE-754 operation the
//! scalar code performs (no fused multiply-add, no reassociation), and branches become
//! [`Real::select`]s of values both sides computed exactly as the scalar branch would, so a
//! lane's result is bit for bit the scalar result for the same sample. That is what keeps
//! batch = scalar and Monte Carlo results independent of the instruction set (§10).

use core::fmt::Debug;
use core::ops::{Add, AddAssign, BitAnd, BitOr, Div, DivAssign, Mul, MulAssign, Neg, Not, Sub, SubAssign};
use num_traits::{One, Zero};

/// Samples per lane group.
pub const LANES: usize = 8;

/// The arithmetic a kernel needs, on one sample (`f64`) or a lane group ([`F64x8`]).
pub trait Real:
    Copy
    + Debug
    + PartialEq
    + 'static
    + Zero
    + One
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + Mul<f64, Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// Per-lane truth value (`bool` for one sample).
    type Mask: Copy + BitAnd<Output = Self::Mask> + BitOr<Output = Self::Mask> + Not<Output = Self::Mask>;

    fn splat(v: f64) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    /// Magnitude of `self` with the sign of `sign` (f64::copysign).
    fn copysign(self, sign: Self) -> Self;
    fn lt(self, o: Self) -> Self::Mask;
    fn le(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
    fn ge(self, o: Self) -> Self::Mask;
    fn is_finite(self) -> Self::Mask;
    fn is_nan(self) -> Self::Mask;
    /// Whether bit `bit` of the IEEE representation is set.
    fn bit(self, bit: u32) -> Self::Mask;
    /// `a` where `m`, else `b`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    fn all(m: Self::Mask) -> bool;
    fn mask(v: bool) -> Self::Mask;

    /// `c - self` for a constant `c`.
    #[inline(always)]
    fn rsub(self, c: f64) -> Self {
        Self::splat(c) - self
    }
    /// `c / self` for a constant `c`.
    #[inline(always)]
    fn rdiv(self, c: f64) -> Self {
        Self::splat(c) / self
    }
}

impl Real for f64 {
    type Mask = bool;

    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        f64::copysign(self, sign)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn ge(self, o: Self) -> bool {
        self >= o
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    #[inline(always)]
    fn bit(self, bit: u32) -> bool {
        self.to_bits() >> bit & 1 == 1
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn all(m: bool) -> bool {
        m
    }
    #[inline(always)]
    fn mask(v: bool) -> bool {
        v
    }
}

/// Eight f64 lanes.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct F64x8(pub [f64; LANES]);

/// Eight lane truth values, all-ones or all-zeros words (the layout vector compares produce).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(C, align(64))]
pub struct M64x8(pub [u64; LANES]);

/// Lane-wise map; a plain loop, which LLVM turns into one vector instruction.
macro_rules! lanewise {
    ($ty:ident, |$i:ident| $e:expr) => {{
        let mut r = [Default::default(); LANES];
        for $i in 0..LANES {
            r[$i] = $e;
        }
        $ty(r)
    }};
}

macro_rules! binop {
    ($tr:ident, $f:ident, $atr:ident, $af:ident, $op:tt) => {
        impl $tr for F64x8 {
            type Output = F64x8;
            #[inline(always)]
            fn $f(self, o: F64x8) -> F64x8 {
                lanewise!(F64x8, |i| self.0[i] $op o.0[i])
            }
        }
        impl $tr<f64> for F64x8 {
            type Output = F64x8;
            #[inline(always)]
            fn $f(self, o: f64) -> F64x8 {
                lanewise!(F64x8, |i| self.0[i] $op o)
            }
        }
        impl $atr for F64x8 {
            #[inline(always)]
            fn $af(&mut self, o: F64x8) {
                *self = *self $op o;
            }
        }
    };
}
binop!(Add, add, AddAssign, add_assign, +);
binop!(Sub, sub, SubAssign, sub_assign, -);
binop!(Mul, mul, MulAssign, mul_assign, *);
binop!(Div, div, DivAssign, div_assign, /);

impl Neg for F64x8 {
    type Output = F64x8;
    #[inline(always)]
    fn neg(self) -> F64x8 {
        lanewise!(F64x8, |i| -self.0[i])
    }
}

impl Zero for F64x8 {
    #[inline(always)]
    fn zero() -> Self {
        F64x8([0.0; LANES])
    }
    #[inline(always)]
    fn is_zero(&self) -> bool {
        self.0.iter().all(|v| *v == 0.0)
    }
}

impl One for F64x8 {
    #[inline(always)]
    fn one() -> Self {
        F64x8([1.0; LANES])
    }
}

impl BitAnd for M64x8 {
    type Output = M64x8;
    #[inline(always)]
    fn bitand(self, o: M64x8) -> M64x8 {
        lanewise!(M64x8, |i| self.0[i] & o.0[i])
    }
}

impl BitOr for M64x8 {
    type Output = M64x8;
    #[inline(always)]
    fn bitor(self, o: M64x8) -> M64x8 {
        lanewise!(M64x8, |i| self.0[i] | o.0[i])
    }
}

impl Not for M64x8 {
    type Output = M64x8;
    #[inline(always)]
    fn not(self) -> M64x8 {
        lanewise!(M64x8, |i| !self.0[i])
    }
}

impl M64x8 {
    /// Every lane `v`.
    #[inline(always)]
    pub fn splat(v: bool) -> Self {
        M64x8([word(v); LANES])
    }

    /// Lane `i` is set.
    #[inline(always)]
    pub fn get(self, i: usize) -> bool {
        self.0[i] != 0
    }
}

#[inline(always)]
fn word(b: bool) -> u64 {
    (b as u64).wrapping_neg()
}

impl F64x8 {
    /// Lanes from eight consecutive values.
    #[inline(always)]
    pub fn load(s: &[f64]) -> Self {
        let mut r = [0.0; LANES];
        r.copy_from_slice(&s[..LANES]);
        F64x8(r)
    }

    /// Writes the lanes to eight consecutive values.
    #[inline(always)]
    pub fn store(self, s: &mut [f64]) {
        s[..LANES].copy_from_slice(&self.0);
    }

    /// Writes the lanes to eight consecutive values, 64-byte aligned, with non-temporal stores
    /// (a whole cache line, written without reading it first); [`non_temporal_fence`] orders them.
    #[inline(always)]
    pub fn store_non_temporal(self, s: &mut [f64]) {
        let s = &mut s[..LANES];
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `s` holds 8 values; `_mm_stream_pd` needs 16-byte alignment, which the
        // caller's 64 gives. SSE2 is part of x86-64.
        unsafe {
            use core::arch::x86_64::{_mm_loadu_pd, _mm_stream_pd};
            debug_assert!((s.as_ptr() as usize).is_multiple_of(64));
            for h in 0..LANES / 2 {
                _mm_stream_pd(s.as_mut_ptr().add(2 * h), _mm_loadu_pd(self.0.as_ptr().add(2 * h)));
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        s.copy_from_slice(&self.0);
    }

    /// The lanes of `self` where `m`, the lanes of `f` (a scalar per lane) elsewhere: patches
    /// the lanes a vector formula does not cover with the scalar code's answer.
    #[inline(always)]
    pub(crate) fn patch(self, m: M64x8, f: impl Fn(usize) -> f64) -> Self {
        let mut r = self;
        for i in 0..LANES {
            if !m.get(i) {
                r.0[i] = f(i);
            }
        }
        r
    }
}

/// Orders the non-temporal stores of [`F64x8::store_non_temporal`] before the stores that follow it (the
/// thread's hand-over of its results).
#[inline(always)]
pub fn non_temporal_fence() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE is part of x86-64.
    unsafe {
        core::arch::x86_64::_mm_sfence()
    }
}

/// `f64` values on whole 64-byte lines: a lane group at a multiple of [`LANES`] is one
/// cache line, where in a `Vec<f64>` (16-byte aligned) most groups straddle two and each of
/// their vector loads and stores costs two. The Monte Carlo tiles' buffers. (No derived
/// `PartialEq` or `Debug`: they would read the padding beyond `len`; compare the slices.)
#[derive(Clone)]
pub struct LaneBuf {
    lines: Vec<F64x8>,
    len: usize,
}

impl LaneBuf {
    /// `len` copies of `v`.
    pub fn filled(v: f64, len: usize) -> Self {
        LaneBuf { lines: vec![F64x8([v; LANES]); len.div_ceil(LANES)], len }
    }
}

impl From<&[f64]> for LaneBuf {
    fn from(values: &[f64]) -> Self {
        let mut b = LaneBuf::filled(0.0, values.len());
        b.copy_from_slice(values);
        b
    }
}

impl core::ops::Deref for LaneBuf {
    type Target = [f64];
    #[inline(always)]
    fn deref(&self) -> &[f64] {
        // SAFETY: F64x8 is `repr(C)` over [f64; LANES] (64 bytes, no padding), so the lines
        // are `LANES * lines.len() >= len` contiguous, initialized f64s.
        unsafe { core::slice::from_raw_parts(self.lines.as_ptr().cast::<f64>(), self.len) }
    }
}

impl core::ops::DerefMut for LaneBuf {
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut [f64] {
        // SAFETY: as in `deref`, through the unique borrow of the lines.
        unsafe { core::slice::from_raw_parts_mut(self.lines.as_mut_ptr().cast::<f64>(), self.len) }
    }
}

impl Real for F64x8 {
    type Mask = M64x8;

    #[inline(always)]
    fn splat(v: f64) -> Self {
        F64x8([v; LANES])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        lanewise!(F64x8, |i| self.0[i].sqrt())
    }
    #[inline(always)]
    fn abs(self) -> Self {
        lanewise!(F64x8, |i| self.0[i].abs())
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        lanewise!(F64x8, |i| self.0[i].copysign(sign.0[i]))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> M64x8 {
        lanewise!(M64x8, |i| word(self.0[i] < o.0[i]))
    }
    #[inline(always)]
    fn le(self, o: Self) -> M64x8 {
        lanewise!(M64x8, |i| word(self.0[i] <= o.0[i]))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> M64x8 {
        lanewise!(M64x8, |i| word(self.0[i] > o.0[i]))
    }
    #[inline(always)]
    fn ge(self, o: Self) -> M64x8 {
        lanewise!(M64x8, |i| word(self.0[i] >= o.0[i]))
    }
    #[inline(always)]
    fn is_finite(self) -> M64x8 {
        lanewise!(M64x8, |i| word(self.0[i].is_finite()))
    }
    #[inline(always)]
    fn is_nan(self) -> M64x8 {
        lanewise!(M64x8, |i| word(self.0[i].is_nan()))
    }
    #[inline(always)]
    fn bit(self, bit: u32) -> M64x8 {
        lanewise!(M64x8, |i| (self.0[i].to_bits() >> bit & 1).wrapping_neg())
    }
    #[inline(always)]
    fn select(m: M64x8, a: Self, b: Self) -> Self {
        // Bitwise blend: one vpternlogq/vblendv, no per-lane branch.
        lanewise!(F64x8, |i| f64::from_bits((a.0[i].to_bits() & m.0[i]) | (b.0[i].to_bits() & !m.0[i])))
    }
    #[inline(always)]
    fn all(m: M64x8) -> bool {
        m.0.iter().fold(u64::MAX, |a, w| a & w) != 0
    }
    #[inline(always)]
    fn mask(v: bool) -> M64x8 {
        M64x8::splat(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn select_and_masks() {
        let a = F64x8([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
        let m = a.gt(F64x8::splat(4.5));
        assert!(!F64x8::all(m) && !F64x8::all(!m));
        let s = F64x8::select(m, a, -a);
        assert_eq!(s.0, [-1.0, -2.0, -3.0, -4.0, 5.0, 6.0, 7.0, 8.0]);
        assert!(F64x8::all(!m | m) && F64x8::all(!(m & !m)));
        assert_eq!(F64x8::splat(-0.0).bit(63), F64x8::mask(true));
    }

    #[test]
    fn lane_buffers_are_whole_lines_of_their_values() {
        let values: Vec<f64> = (0..21).map(|i| i as f64 * 0.5).collect();
        for len in [0, 1, 7, 8, 9, 21] {
            let mut b = LaneBuf::from(&values[..len]);
            assert_eq!(&b[..], &values[..len]);
            assert!((b.as_ptr() as usize).is_multiple_of(64), "length {len}");
            b.iter_mut().for_each(|v| *v = -*v);
            assert_eq!(b.iter().map(|v| -v).collect::<Vec<_>>(), &values[..len]);
            assert_eq!(LaneBuf::filled(f64::NAN, len).iter().filter(|v| v.is_nan()).count(), len);
        }
    }
}
