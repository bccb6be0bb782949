//! The Monte Carlo random stream: eight xoshiro256++ generators side by side, and the
//! standard-normal and uniform draws made from them eight lanes at a time.
//!
//! Why not `rand_distr`'s ziggurat on one generator (sessions 1–3): its rejection step, table
//! lookups and the one generator's serial state kept it scalar, and drawing was half of the
//! engine's time. Here every draw is a fixed sequence of integer and IEEE operations with no
//! rejection (Box–Muller: one 64-bit word per normal, one per uniform), so the lane loops
//! vectorize and give the same bits on every instruction set ([`Isa`]).
//!
//! Lane `l` of a stream keyed `key` is `Xoshiro256PlusPlus::seed_from_u64(splitmix64(key + l))`
//! of `rand_xoshiro` (the test below checks it against that crate).

use crate::batch::{isa, with_isa, Isa};
use crate::fastmath::{kernel_cos, kernel_sin};
use crate::lanes::{F64x8, LANES};

/// Normals come in pairs of lane groups (Box–Muller's cos and sin halves).
pub const NORMAL_CHUNK: usize = 2 * LANES;

/// The bits of 1.0: OR-ing 52 random bits into its significand gives [1, 2) exactly.
const ONE_BITS: u64 = 0x3FF0_0000_0000_0000;

/// SplitMix64's output function (Steele, Lea, Flood 2014).
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Eight xoshiro256++ states, word-major so that each step is four lane-wide operations.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LaneRng {
    s: [[u64; LANES]; 4],
}

impl LaneRng {
    /// Lane `l` seeded with `splitmix64(key + l)` through SplitMix64, as rand's
    /// `seed_from_u64` fills a xoshiro state.
    pub fn new(key: u64) -> LaneRng {
        let mut s = [[0; LANES]; 4];
        for l in 0..LANES {
            let mut x = splitmix64(key.wrapping_add(l as u64));
            for word in s.iter_mut() {
                word[l] = splitmix64(x);
                x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
            }
        }
        LaneRng { s }
    }

    /// One xoshiro256++ step of every lane.
    #[inline(always)]
    fn next(&mut self) -> [u64; LANES] {
        let [s0, s1, s2, s3] = &mut self.s;
        let mut r = [0; LANES];
        for l in 0..LANES {
            r[l] = s0[l].wrapping_add(s3[l]).rotate_left(23).wrapping_add(s0[l]);
            let t = s1[l] << 17;
            s2[l] ^= s0[l];
            s3[l] ^= s1[l];
            s1[l] ^= s2[l];
            s0[l] ^= s3[l];
            s2[l] ^= t;
            s3[l] = s3[l].rotate_left(45);
        }
        r
    }
}

/// 1 + k 2^-52 in [1, 2) from the top 52 bits of a word.
#[inline(always)]
fn one_to_two(bits: u64) -> f64 {
    f64::from_bits((bits >> 12) | ONE_BITS)
}

/// Natural logarithm of a positive normal `x` (musl's `log`, the fdlibm algorithm without its
/// special cases: < 1 ulp). Only +, -, ×, ÷ and bit operations, so lanes vectorize it.
#[inline(always)]
// fdlibm's constants, digits as printed.
#[allow(clippy::excessive_precision)]
fn ln_normal(x: f64) -> f64 {
    const LN2_HI: f64 = 6.93147180369123816490e-01;
    const LN2_LO: f64 = 1.90821492927058770002e-10;
    const LG1: f64 = 6.666666666666735130e-01;
    const LG2: f64 = 3.999999999940941908e-01;
    const LG3: f64 = 2.857142874366239149e-01;
    const LG4: f64 = 2.222219843214978396e-01;
    const LG5: f64 = 1.818357216161805012e-01;
    const LG6: f64 = 1.531383769920937332e-01;
    const LG7: f64 = 1.479819860511658591e-01;
    // Scale into [sqrt(2)/2, sqrt(2)): k from the exponent of x·(2/sqrt(2))'s high word.
    let ix = x.to_bits();
    let hx = ((ix >> 32) as u32).wrapping_add(0x3ff0_0000 - 0x3fe6_a09e);
    let k = (hx >> 20) as i32 - 0x3ff;
    let hx = (hx & 0x000f_ffff) + 0x3fe6_a09e;
    let f = f64::from_bits(((hx as u64) << 32) | (ix & 0xffff_ffff)) - 1.0;
    let hfsq = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let dk = k as f64;
    s * (hfsq + (t2 + t1)) + dk * LN2_LO - hfsq + f + dk * LN2_HI
}

/// [`fill_normals`]'s body, for callers already compiled for an instruction set (it inlines
/// into them instead of dispatching again).
#[inline(always)]
pub(crate) fn normals_generic(rng: &mut LaneRng, out: &mut [f64]) {
    // A local copy keeps the 32 state words in registers for the loop.
    let mut r = rng.clone();
    for chunk in out.chunks_exact_mut(NORMAL_CHUNK) {
        let (a, b) = (r.next(), r.next());
        let (mut radius, mut offset, mut quadrant) = ([0.0; LANES], [0.0; LANES], [0u64; LANES]);
        for l in 0..LANES {
            // u in (0, 1] (never 0, so the log is finite: |z| < 8.6)
            let u = 2.0 - one_to_two(a[l]);
            radius[l] = (-2.0 * ln_normal(u)).sqrt();
            // The angle q π/2 + t, uniform on a turn: the quadrant q from the top two bits,
            // t in [-π/4, π/4) from the next 52, so that sin and cos need no reduction.
            quadrant[l] = b[l] >> 62;
            offset[l] = (one_to_two(b[l] << 2) - 1.5) * core::f64::consts::FRAC_PI_2;
        }
        let t = F64x8(offset);
        let (s, c) = (kernel_sin(t), kernel_cos(t));
        let (lo, hi) = chunk.split_at_mut(LANES);
        for l in 0..LANES {
            // (cos, sin) of q π/2 + t: q = 0 (c, s), 1 (-s, c), 2 (-c, -s), 3 (s, -c)
            let (odd, high) = (quadrant[l] & 1, quadrant[l] >> 1);
            let (cos, sin) = if odd == 1 { (s.0[l], c.0[l]) } else { (c.0[l], s.0[l]) };
            let flip = |v: f64, m: u64| f64::from_bits(v.to_bits() ^ (m << 63));
            lo[l] = radius[l] * flip(cos, odd ^ high);
            hi[l] = radius[l] * flip(sin, high);
        }
    }
    *rng = r;
}

/// [`fill_uniforms`]'s body, as [`normals_generic`].
#[inline(always)]
pub(crate) fn uniforms_generic(rng: &mut LaneRng, out: &mut [f64]) {
    let mut r = rng.clone();
    for chunk in out.chunks_exact_mut(LANES) {
        let a = r.next();
        for l in 0..LANES {
            chunk[l] = one_to_two(a[l]) - 1.0;
        }
    }
    *rng = r;
}

/// Fills `out` with standard normals (Box–Muller), [`NORMAL_CHUNK`] at a time: value
/// `16 g + l` is lane `l`'s cosine half of its `g`-th pair, `16 g + 8 + l` its sine half. A
/// remainder shorter than a chunk is left untouched (callers size `out` in whole chunks).
pub fn fill_normals(rng: &mut LaneRng, out: &mut [f64]) {
    fill_normals_isa(isa(), rng, out)
}

/// [`fill_normals`] on a given instruction set (one this CPU lacks runs as the baseline);
/// every set gives the same bits.
pub fn fill_normals_isa(isa: Isa, rng: &mut LaneRng, out: &mut [f64]) {
    let isa = if isa.supported() { isa } else { Isa::Baseline };
    with_isa!(isa; rng: &mut LaneRng = rng, out: &mut [f64] = out => { normals_generic(rng, out) })
}

/// Fills `out` with uniforms on [0, 1) (52 random bits each), one word per value, [`LANES`]
/// at a time: value `8 g + l` is lane `l`'s `g`-th. A remainder shorter than [`LANES`] is
/// left untouched.
pub fn fill_uniforms(rng: &mut LaneRng, out: &mut [f64]) {
    fill_uniforms_isa(isa(), rng, out)
}

/// [`fill_uniforms`] on a given instruction set (as [`fill_normals_isa`]).
pub fn fill_uniforms_isa(isa: Isa, rng: &mut LaneRng, out: &mut [f64]) {
    let isa = if isa.supported() { isa } else { Isa::Baseline };
    with_isa!(isa; rng: &mut LaneRng = rng, out: &mut [f64] = out => { uniforms_generic(rng, out) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng as _, SeedableRng as _};
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn each_lane_is_rand_xoshiro_seeded_from_u64() {
        let key = 0xDEAD_BEEF_u64;
        let mut lanes = LaneRng::new(key);
        let mut refs: Vec<_> = (0..LANES as u64).map(|l| Xoshiro256PlusPlus::seed_from_u64(splitmix64(key + l))).collect();
        for _ in 0..100 {
            let words = lanes.next();
            for (w, r) in words.iter().zip(refs.iter_mut()) {
                assert_eq!(*w, r.next_u64());
            }
        }
    }

    #[test]
    fn ln_normal_within_one_ulp_of_libm() {
        let mut rng = LaneRng::new(3);
        let mut worst = 0.0_f64;
        for _ in 0..20_000 {
            for w in rng.next() {
                // (0, 1] as the sampler uses it, and a spread of other exponents
                for x in [2.0 - one_to_two(w), (one_to_two(w) - 0.5) * 2f64.powi((w % 200) as i32 - 100)] {
                    let (got, want) = (ln_normal(x), libm::log(x));
                    let ulp = f64::from_bits(want.abs().to_bits() + 1) - want.abs();
                    worst = worst.max((got - want).abs() / ulp);
                }
            }
        }
        assert_eq!(ln_normal(1.0), 0.0);
        assert!(worst <= 1.0, "worst error {worst} ulp");
    }

    #[test]
    fn every_isa_draws_the_same_bits() {
        let (mut z_ref, mut u_ref) = (vec![0.0; 4 * NORMAL_CHUNK], vec![0.0; 3 * LANES]);
        let mut rng = LaneRng::new(11);
        fill_normals_isa(Isa::Baseline, &mut rng, &mut z_ref);
        fill_uniforms_isa(Isa::Baseline, &mut rng, &mut u_ref);
        for isa in Isa::ALL.into_iter().filter(|i| i.supported()) {
            let (mut z, mut u) = (vec![0.0; z_ref.len()], vec![0.0; u_ref.len()]);
            let mut rng = LaneRng::new(11);
            fill_normals_isa(isa, &mut rng, &mut z);
            fill_uniforms_isa(isa, &mut rng, &mut u);
            assert_eq!(z.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), z_ref.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), "{isa:?}");
            assert_eq!(u.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), u_ref.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), "{isa:?}");
        }
    }

    /// Kolmogorov–Smirnov distance between the sample `x` and the distribution `cdf`.
    fn ks_distance(mut x: Vec<f64>, cdf: impl Fn(f64) -> f64) -> f64 {
        x.sort_by(f64::total_cmp);
        let n = x.len() as f64;
        x.iter().enumerate().map(|(i, &v)| {
            let f = cdf(v);
            (f - i as f64 / n).abs().max(((i + 1) as f64 / n - f).abs())
        }).fold(0.0, f64::max)
    }

    #[test]
    fn normals_are_standard_normal() {
        let n = 1 << 20;
        let mut z = vec![0.0; n];
        fill_normals(&mut LaneRng::new(7), &mut z);
        let mean = z.iter().sum::<f64>() / n as f64;
        let var = z.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64;
        let kurt = z.iter().map(|v| v.powi(4)).sum::<f64>() / n as f64;
        // 5 standard errors: se(mean) = 1/sqrt(n), se(var) = sqrt(2/n), se(m4) = sqrt(96/n)
        let sn = (n as f64).sqrt();
        assert!(mean.abs() < 5.0 / sn, "mean {mean}");
        assert!((var - 1.0).abs() < 5.0 * 2f64.sqrt() / sn, "var {var}");
        assert!((kurt - 3.0).abs() < 5.0 * 96f64.sqrt() / sn, "m4 {kurt}");
        // Kolmogorov–Smirnov at the 0.1% level: 1.95 / sqrt(n)
        let d = ks_distance(z.clone(), crate::mc::dist::phi);
        assert!(d < 1.95 / sn, "KS distance {d}");
        // the tails: P(|z| > 3) = 0.0026998
        let tail = z.iter().filter(|v| v.abs() > 3.0).count() as f64 / n as f64;
        assert!((tail - 0.0026998).abs() < 5.0 * (0.0027_f64 / n as f64).sqrt(), "tail {tail}");
        // the cosine and sine halves of a pair are uncorrelated, as are neighbouring lanes
        let pairs = |off: usize| z.chunks_exact(NORMAL_CHUNK).map(|c| c[1] * c[off]).sum::<f64>() / (n / NORMAL_CHUNK) as f64;
        for off in [2, 9] {
            assert!(pairs(off).abs() < 5.0 / ((n / NORMAL_CHUNK) as f64).sqrt(), "lane product {off}");
        }
    }

    #[test]
    fn uniforms_are_uniform() {
        let n = 1 << 20;
        let mut u = vec![0.0; n];
        fill_uniforms(&mut LaneRng::new(5), &mut u);
        assert!(u.iter().all(|v| (0.0..1.0).contains(v)));
        let d = ks_distance(u, |v| v);
        assert!(d < 1.95 / (n as f64).sqrt(), "KS distance {d}");
    }
}
