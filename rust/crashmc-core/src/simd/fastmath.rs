//! Inlinable, branch-light `sin_cos`, `atan2` and `ln` for the per-sample kernels.
//!
//! glibc's `sincos` and `atan2` are accurate but opaque calls (about 115 and 110 instructions
//! per call here, a quarter of the momentum kernel). These are the fdlibm/musl kernels (the
//! same minimax polynomials, < 1 ulp on the reduced range) with a three-part Cody-Waite
//! reduction by π/2, inlined into the kernels. Arguments outside |x| < 2^20 · π/2, and
//! non-finite ones, go to the system library, so every input has a correctly behaved answer.
//!
//! Accuracy (checked against libm in this module's tests over 10^6 arguments): `sin_cos`
//! within 2 ulp, or 2^-52 absolute next to the zeros of sin and cos (where the reduced argument
//! keeps only its own rounding); `atan2` within 2 ulp. Every caller in the core uses these functions, so scalar,
//! batch and Monte Carlo paths still agree bit for bit.

// The constants are kept exactly as fdlibm prints them, digits beyond f64 included.
#![allow(clippy::excessive_precision)]

use crate::simd::lanes::{F64x8, Real};
use core::f64::consts::{FRAC_2_PI, FRAC_PI_2, FRAC_PI_4, PI};

// π/2 in three parts of 33 significant bits each (fdlibm's pio2_1, pio2_2, pio2_3): k·part
// is exact for |k| < 2^20, so the reduction loses nothing but the last rounding.
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
const PIO2_3: f64 = 2.022_266_248_711_166_455_80e-21;
const PIO2_3T: f64 = 8.478_427_660_368_899_569_97e-32;
/// Adding and subtracting 1.5·2^52 rounds to the nearest integer (ties to even).
pub(crate) const TO_INT: f64 = 6_755_399_441_055_744.0;
/// Largest |x| reduced here.
const REDUCE_MAX: f64 = 1_647_099.0; // < 2^20 · π/2

/// ln x for finite x > 0, subnormals included: musl's `log` (`libm::log`, bit for bit), its
/// branches turned into selects so that a loop of it vectorizes (the truncated normal's Φ⁻¹
/// tails, [`crate::mc::dist::phi_inv_in_place`]). Zero, negative and non-finite arguments
/// give garbage, which the callers mask.
#[inline(always)]
pub fn ln_positive(x: f64) -> f64 {
    const LN2_HI: f64 = 6.93147180369123816490e-01;
    const LN2_LO: f64 = 1.90821492927058770002e-10;
    const LG1: f64 = 6.666666666666735130e-01;
    const LG2: f64 = 3.999999999940941908e-01;
    const LG3: f64 = 2.857142874366239149e-01;
    const LG4: f64 = 2.222219843214978396e-01;
    const LG5: f64 = 1.818357216161805012e-01;
    const LG6: f64 = 1.531383769920937332e-01;
    const LG7: f64 = 1.479819860511658591e-01;
    // a subnormal is scaled up by 2^54 first
    let subnormal = x < f64::MIN_POSITIVE;
    let x = if subnormal { x * f64::from_bits(0x4350_0000_0000_0000) } else { x };
    // x = 2^k (1 + f) with 1 + f in [√2/2, √2)
    let ui = x.to_bits();
    let hx = ((ui >> 32) as u32).wrapping_add(0x3ff0_0000 - 0x3fe6_a09e);
    let k = (hx >> 20) as i32 - 0x3ff - if subnormal { 54 } else { 0 };
    let hx = (hx & 0x000f_ffff) + 0x3fe6_a09e;
    let f = f64::from_bits(((hx as u64) << 32) | (ui & 0xffff_ffff)) - 1.0;
    let hfsq = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let r = t2 + t1;
    let dk = k as f64;
    s * (hfsq + r) + dk * LN2_LO - hfsq + f + dk * LN2_HI
}

/// exp x for x in [-708, 709], clamped to that range outside it: fdlibm's `exp` (its
/// reduction x = k ln 2 + r and its rational approximation on |r| <= ln 2 / 2), branch-free so
/// that a loop of it vectorizes (the weighted engine's weights). A NaN gives garbage, which
/// the callers mask.
#[inline(always)]
pub fn exp_clamped(x: f64) -> f64 {
    const LN2_HI: f64 = 6.93147180369123816490e-01;
    const LN2_LO: f64 = 1.90821492927058770002e-10;
    const P1: f64 = 1.66666666666666019037e-01;
    const P2: f64 = -2.77777777770155933842e-03;
    const P3: f64 = 6.61375632143793436117e-05;
    const P4: f64 = -1.65339022054652515390e-06;
    const P5: f64 = 4.13813679705723846039e-08;
    let x = x.clamp(-708.0, 709.0);
    // k = round(x / ln 2), as an f64 and as an integer (k in [-1022, 1023])
    let t = x * core::f64::consts::LOG2_E + TO_INT;
    let kf = t - TO_INT;
    let k = (t.to_bits() as i64).wrapping_sub(TO_INT.to_bits() as i64);
    let hi = x - kf * LN2_HI;
    let lo = kf * LN2_LO;
    let r = hi - lo;
    let rr = r * r;
    let c = r - rr * (P1 + rr * (P2 + rr * (P3 + rr * (P4 + rr * P5))));
    let y = 1.0 + (r * c / (2.0 - c) - lo + hi);
    y * f64::from_bits(((k + 1023) as u64) << 52)
}

/// sin on |x| <= π/4 (fdlibm's __kernel_sin with no tail).
#[inline(always)]
pub(crate) fn kernel_sin<T: Real>(x: T) -> T {
    const S1: f64 = -1.666_666_666_666_663_243_48e-01;
    const S2: f64 = 8.333_333_333_322_489_461_24e-03;
    const S3: f64 = -1.984_126_982_985_794_931_34e-04;
    const S4: f64 = 2.755_731_370_707_006_767_89e-06;
    const S5: f64 = -2.505_076_025_340_686_341_95e-08;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    let z = x * x;
    let w = z * z;
    let r = (z * (z * S4 + S3) + S2) + z * w * (z * S6 + S5);
    x + z * x * (z * r + S1)
}

/// cos on |x| <= π/4 (fdlibm's __kernel_cos with no tail).
#[inline(always)]
pub(crate) fn kernel_cos<T: Real>(x: T) -> T {
    const C1: f64 = 4.166_666_666_666_660_190_37e-02;
    const C2: f64 = -1.388_888_888_887_410_957_49e-03;
    const C3: f64 = 2.480_158_728_947_672_941_78e-05;
    const C4: f64 = -2.755_731_435_139_066_330_35e-07;
    const C5: f64 = 2.087_572_321_298_174_827_90e-09;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    let z = x * x;
    let w = z * z;
    let r = z * (z * (z * C3 + C2) + C1) + w * w * (z * (z * C6 + C5) + C4);
    let hz = z * 0.5;
    let w = hz.rsub(1.0);
    w + ((w.rsub(1.0) - hz) + z * r)
}

/// Whether [`sin_cos_reduced`] covers `x`: finite and |x| < 2^20 · π/2.
#[inline(always)]
pub fn reducible<T: Real>(x: T) -> T::Mask {
    x.abs().lt(T::splat(REDUCE_MAX))
}

/// (sin x, cos x) by the three-part reduction, branch-free; exact for the [`reducible`] `x`.
#[inline(always)]
pub fn sin_cos_reduced<T: Real>(x: T) -> (T, T) {
    // t = 1.5·2^52 + k exactly, so the low bits of t's significand are k mod 4 (also for k < 0).
    let t = x * FRAC_2_PI + TO_INT;
    let kf = t - TO_INT;
    let r = (((x - kf * PIO2_1) - kf * PIO2_2) - kf * PIO2_3) - kf * PIO2_3T;
    let (s, c) = (kernel_sin(r), kernel_cos(r));
    // Quadrant k mod 4 = 0: (s, c), 1: (c, -s), 2: (-s, -c), 3: (-c, s).
    let (odd, high) = (t.bit(0), t.bit(1));
    let (sin, cos) = (T::select(odd, c, s), T::select(odd, s, c));
    let flip_cos = (odd & !high) | (high & !odd);
    (T::select(high, -sin, sin), T::select(flip_cos, -cos, cos))
}

/// (sin x, cos x).
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if !reducible(x) {
        return x.sin_cos(); // huge or non-finite: the system library
    }
    sin_cos_reduced(x)
}

/// atan(t) for 0 ≤ t ≤ 1 (fdlibm's atan on its first two reduction intervals), branch-free.
#[inline(always)]
fn atan_unit<T: Real>(t: T) -> T {
    const ATAN_HI: [f64; 2] = [4.636_476_090_008_060_935_15e-01, FRAC_PI_4];
    const ATAN_LO: [f64; 2] = [2.269_877_745_296_168_709_24e-17, 3.061_616_997_868_383_017_93e-17];
    const AT: [f64; 11] = [
        3.333_333_333_333_293_180_27e-01,
        -1.999_999_999_987_648_324_76e-01,
        1.428_571_427_250_346_637_11e-01,
        -1.111_111_040_546_235_578_80e-01,
        9.090_887_133_436_506_561_96e-02,
        -7.691_876_205_044_829_994_95e-02,
        6.661_073_137_387_531_206_69e-02,
        -5.833_570_133_790_573_486_45e-02,
        4.976_877_994_615_932_360_17e-02,
        -3.653_157_274_421_691_552_86e-02,
        1.628_582_011_536_578_236_23e-02,
    ];
    // t < 7/16: the polynomial directly; else atan(t) = atan(1/2) + atan((2t-1)/(2+t)) below
    // 11/16, or π/4 + atan((t-1)/(t+1)) up to 1.
    let direct = t.lt(T::splat(0.4375));
    let half = t.lt(T::splat(0.6875));
    let num = T::select(half, t * 2.0 - 1.0, t - 1.0);
    let den = T::select(half, t + 2.0, t + 1.0);
    let x = T::select(direct, t, num / den);
    let z = x * x;
    let w = z * z;
    let s1 = z * (w * (w * (w * (w * (w * AT[10] + AT[8]) + AT[6]) + AT[4]) + AT[2]) + AT[0]);
    let s2 = w * (w * (w * (w * (w * AT[9] + AT[7]) + AT[5]) + AT[3]) + AT[1]);
    let hi = T::select(half, T::splat(ATAN_HI[0]), T::splat(ATAN_HI[1]));
    let lo = T::select(half, T::splat(ATAN_LO[0]), T::splat(ATAN_LO[1]));
    T::select(direct, x - x * (s1 + s2), hi - ((x * (s1 + s2) - lo) - x))
}

/// Whether [`atan2_core`] covers (y, x): both nonzero and finite, ratio within 10^18 (beyond,
/// atan's tail matters and the library answers).
#[inline(always)]
pub fn atan2_in_core<T: Real>(y: T, x: T) -> T::Mask {
    let (ay, ax) = (y.abs(), x.abs());
    let max = T::splat(f64::MAX);
    ay.gt(T::zero()) & ax.gt(T::zero()) & ay.lt(max) & ax.lt(max) & ay.le(ax * 1.0e18) & ax.le(ay * 1.0e18)
}

/// atan2(y, x) for the arguments [`atan2_in_core`] accepts, branch-free.
#[inline(always)]
pub fn atan2_core<T: Real>(y: T, x: T) -> T {
    let (ay, ax) = (y.abs(), x.abs());
    let swap = ay.gt(ax);
    let a = atan_unit(T::select(swap, ax, ay) / T::select(swap, ay, ax));
    let a = T::select(swap, a.rsub(FRAC_PI_2), a);
    let a = T::select(x.lt(T::zero()), a.rsub(PI), a);
    T::select(y.lt(T::zero()), -a, a)
}

/// atan2(y, x) in (-π, π], as the system library defines it.
#[inline(always)]
pub fn atan2(y: f64, x: f64) -> f64 {
    if !atan2_in_core(y, x) {
        return y.atan2(x);
    }
    atan2_core(y, x)
}

/// sin, cos and atan2 for kernels generic over [`Real`]: one sample ([`sin_cos`], [`atan2`])
/// or a lane group (the lane forms, with the scalar functions for lanes outside their range),
/// the same bits either way.
pub trait FastTrig: Real {
    /// (sin x, cos x).
    fn sin_cos(self) -> (Self, Self);
    /// atan2(self, x).
    fn atan2(self, x: Self) -> Self;
}

impl FastTrig for f64 {
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        sin_cos(self)
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        atan2(self, x)
    }
}

impl FastTrig for F64x8 {
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = sin_cos_reduced(self);
        let ok = reducible(self);
        if Self::all(ok) {
            return (s, c);
        }
        // Huge or non-finite lanes: the scalar function's library answer.
        (s.patch(ok, |i| self.0[i].sin_cos().0), c.patch(ok, |i| self.0[i].sin_cos().1))
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        let a = atan2_core(self, x);
        let ok = atan2_in_core(self, x);
        if Self::all(ok) {
            return a;
        }
        a.patch(ok, |i| atan2(self.0[i], x.0[i]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::lanes::LANES;

    #[test]
    fn lanes_equal_scalar_math_bit_for_bit() {
        let mut st = 3u64;
        let special = [0.0, -0.0, 1e-310, -1e300, 1.0e7, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, 1.0, -1.0];
        for round in 0..20_000 {
            let mut x = [0.0; LANES];
            let mut y = [0.0; LANES];
            for i in 0..LANES {
                x[i] = (lcg(&mut st) * 2.0 - 1.0) * [1.0, 10.0, 1e3, 1e-3, 2e6][(round + i) % 5];
                y[i] = (lcg(&mut st) * 2.0 - 1.0) * [1.0, 1e-20, 1e20, 3.0][(round / 3 + i) % 4];
                if lcg(&mut st) < 0.05 {
                    x[i] = special[(round + i) % special.len()];
                }
                if lcg(&mut st) < 0.05 {
                    y[i] = special[(round * 7 + i) % special.len()];
                }
            }
            let (vx, vy) = (F64x8(x), F64x8(y));
            let (s, c) = vx.sin_cos();
            let a = vy.atan2(vx);
            let q = (vx * vy + 1.5).sqrt() / vy - vx.abs().copysign(vy);
            for i in 0..LANES {
                let (s0, c0) = FastTrig::sin_cos(x[i]);
                let a0 = FastTrig::atan2(y[i], x[i]);
                let q0 = (x[i] * y[i] + 1.5).sqrt() / y[i] - x[i].abs().copysign(y[i]);
                for (v, w) in [(s.0[i], s0), (c.0[i], c0), (a.0[i], a0), (q.0[i], q0)] {
                    assert_eq!(v.to_bits(), w.to_bits(), "lane {i}: x {} y {}", x[i], y[i]);
                }
            }
        }
    }

    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            return 0.0;
        }
        let scale = a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
        (a - b).abs() / (scale * f64::EPSILON)
    }

    fn lcg(state: &mut u64) -> f64 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn sin_cos_is_within_two_ulp_of_libm() {
        let mut st = 7u64;
        let mut worst: f64 = 0.0;
        for i in 0..1_000_000 {
            let span = [4.0, 40.0, 1.0e3, 1.6e6][i % 4];
            let x = (lcg(&mut st) * 2.0 - 1.0) * span;
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            // Absolute error relative to 1 near the zeros of sin/cos (as libm's own bound).
            worst = worst.max(ulps(s, s0).min((s - s0).abs() / f64::EPSILON)).max(ulps(c, c0).min((c - c0).abs() / f64::EPSILON));
        }
        assert!(worst <= 2.0, "sin_cos off by {worst} ulp");
        for x in [0.0, -0.0, 1e-300, 5e-324, FRAC_PI_2, PI, -PI, 1.0e7, 1.0e300, f64::INFINITY, f64::NAN] {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            let close = |a: f64, b: f64| a == b || (a.is_nan() && b.is_nan()) || ulps(a, b) <= 2.0 || (a - b).abs() <= 2.0 * f64::EPSILON;
            assert!(close(s, s0) && close(c, c0), "{x}: ({s}, {c}) vs ({s0}, {c0})");
        }
    }

    #[test]
    fn ln_positive_is_libm_log_bit_for_bit() {
        let mut st = 13u64;
        let mut worst: f64 = 0.0;
        for i in 0..1_000_000 {
            // every binade, subnormals included, and values next to 1
            let e = (lcg(&mut st) * 2100.0) as i32 - 1075;
            let x = if i % 7 == 0 { 1.0 + (lcg(&mut st) - 0.5) * 1e-6 } else { (1.0 + lcg(&mut st)) * 2f64.powi(e) };
            if !(x > 0.0 && x.is_finite()) {
                continue;
            }
            assert_eq!(ln_positive(x).to_bits(), libm::log(x).to_bits(), "ln {x:e}");
            worst = worst.max(ulps(ln_positive(x), x.ln()));
        }
        assert!(worst <= 1.0, "ln off by {worst} ulp from the system's");
        for x in [5e-324, 1e-310, f64::MIN_POSITIVE, 0.5, 1.0, 1.0 - f64::EPSILON / 2.0, 1.0 + f64::EPSILON, 2.0, 0.075, 1e300, f64::MAX] {
            assert_eq!(ln_positive(x).to_bits(), libm::log(x).to_bits(), "ln {x:e}");
        }
    }

    #[test]
    fn atan2_is_within_two_ulp_of_libm() {
        let mut st = 11u64;
        let mut worst: f64 = 0.0;
        for i in 0..1_000_000 {
            let scale = [1.0, 1e-200, 1e200, 1e-5][i % 4];
            let y = (lcg(&mut st) * 2.0 - 1.0) * scale;
            let x = (lcg(&mut st) * 2.0 - 1.0) * [1.0, 1e3, 1e-3, 1e-25][(i / 4) % 4];
            worst = worst.max(ulps(atan2(y, x), y.atan2(x)));
        }
        assert!(worst <= 2.0, "atan2 off by {worst} ulp");
        for (y, x) in [
            (0.0, 1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (1.0, -1.0),
            (-1.0, -1.0),
            (f64::NAN, 1.0),
            (f64::INFINITY, f64::INFINITY),
            (1e-310, 1.0),
            (1.0, 1e300),
        ] {
            let (a, b) = (atan2(y, x), y.atan2(x));
            assert!(a == b || (a.is_nan() && b.is_nan()) || ulps(a, b) <= 2.0, "atan2({y}, {x}) = {a} vs {b}");
        }
    }
}
