//! The Monte Carlo random stream: eight xoshiro256++ generators side by side, and the
//! standard-normal and uniform draws made from them eight lanes at a time.
//!
//! Normals are rand_distr's ziggurat algorithm (Marsaglia and Tsang) on 1024 layers (tables in
//! `ziggurat_tables.rs`), drawn in lanes: every lane makes its first try at once (one 16-byte
//! table load, one multiply, one compare), and the 0.43 % of tries that fail are finished lane
//! by lane from their own lane's generator, in a fixed order. One 64-bit word makes a normal
//! 99.57 % of the time. Box–Muller normals (a log, a square root, a sine and a cosine for
//! each pair) took a third of a crash3 study's time; with AVX-512 the ziggurat's cost
//! 1.3–1.7 ns a normal against Box–Muller's 2.5–2.9 in the same runs (`profile normals`).
//!
//! Every draw is a fixed sequence of integer and IEEE operations, the rare ones through
//! `libm`, so every instruction set ([`Isa`]) gives the same bits.
//!
//! Lane `l` of a stream keyed `key` is `Xoshiro256PlusPlus::seed_from_u64(splitmix64(key + l))`
//! of `rand_xoshiro` (the test below checks it against that crate).

use super::ziggurat_tables::{ZIG_LAYERS, ZIG_NORM_F, ZIG_NORM_R, ZIG_NORM_X};
use crate::simd::lanes::LANES;
use crate::simd::{isa, with_isa, Isa};

/// The bits of 1.0: OR-ing 52 random bits into its significand gives [1, 2) exactly.
const ONE_BITS: u64 = 0x3FF0_0000_0000_0000;
/// The bits of 2.0, for [2, 4).
const TWO_BITS: u64 = 0x4000_0000_0000_0000;

/// SplitMix64's output function (Steele, Lea, Flood 2014).
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One xoshiro256++ step of one generator's four state words (Blackman and Vigna).
#[inline(always)]
fn xoshiro_step(s0: &mut u64, s1: &mut u64, s2: &mut u64, s3: &mut u64) -> u64 {
    let r = s0.wrapping_add(*s3).rotate_left(23).wrapping_add(*s0);
    let t = *s1 << 17;
    *s2 ^= *s0;
    *s3 ^= *s1;
    *s1 ^= *s2;
    *s0 ^= *s3;
    *s2 ^= t;
    *s3 = s3.rotate_left(45);
    r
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
            r[l] = xoshiro_step(&mut s0[l], &mut s1[l], &mut s2[l], &mut s3[l]);
        }
        r
    }
}

/// 1 + k 2^-52 in [1, 2) from the top 52 bits of a word.
#[inline(always)]
fn one_to_two(bits: u64) -> f64 {
    f64::from_bits((bits >> 12) | ONE_BITS)
}

/// The layer of a word: its low 10 bits.
#[inline(always)]
fn zig_layer(bits: u64) -> usize {
    (bits & (ZIG_LAYERS as u64 - 1)) as usize
}

/// The ziggurat's first try of a 64-bit word: the layer `i` from the low 10 bits, `u` in
/// [-1, 1) from the top 52 (bits 10 and 11 are unused), `x = u X[i]`, accepted when
/// `|x| < X[i+1]` (rand_distr's `ziggurat`, with 1024 layers).
#[inline(always)]
fn zig_first(bits: u64) -> (f64, bool) {
    let i = zig_layer(bits);
    let x = zig_u(bits) * ZIG_NORM_X[i];
    (x, x.abs() < ZIG_NORM_X[i + 1])
}

/// Relative margin of [`wedge_accepts`]'s bounds: far above the roundings they must cover
/// (a few 1e-15), far below the bounds' own gap in most layers.
const WEDGE_MARGIN: f64 = 1e-12;

/// The wedge test of layer `i >= 1` at `x` (X[i+1] <= |x| < X[i]): `y < libm::exp(-x²/2)`,
/// mostly decided without the call. exp(-x²/2) is F[i+1] e^δ with δ = (X[i+1]² - x²)/2 <= 0,
/// and 1 + δ <= e^δ <= 1 + δ + δ²/2; `y` below the lower bound (less the margin) is accepted,
/// above the upper one rejected, and only `y` between them (0.15 % of the wedge tests in
/// `the_wedge_squeeze_decides_as_exp_does`) pays for the exp. The margin covers the
/// roundings of F, of δ and of exp itself, so every decision is the exp's own: the same draws
/// as the plain test, bit for bit.
#[inline(always)]
fn wedge_accepts(i: usize, x: f64, y: f64) -> bool {
    let (lo, hi) = wedge_bounds(i, x);
    if y < lo {
        return true;
    }
    if y >= hi {
        return false;
    }
    y < libm::exp(-x * x / 2.0)
}

/// [`wedge_accepts`]'s bounds on exp(-x²/2), margins included.
#[inline(always)]
fn wedge_bounds(i: usize, x: f64) -> (f64, f64) {
    let (x1, f1, a) = (ZIG_NORM_X[i + 1], ZIG_NORM_F[i + 1], x.abs());
    let d = (x1 - a) * (x1 + a) * 0.5;
    (f1 * (1.0 + d) * (1.0 - WEDGE_MARGIN), f1 * (1.0 + d + 0.5 * d * d) * (1.0 + WEDGE_MARGIN))
}

/// u = 2 + k 2^-51 - 3 in [-1, 1), exactly, from the top 52 bits.
#[inline(always)]
fn zig_u(bits: u64) -> f64 {
    f64::from_bits((bits >> 12) | TWO_BITS) - 3.0
}

impl LaneRng {
    /// One xoshiro256++ step of lane `l` alone (the ziggurat's rare re-draws).
    fn next_lane(&mut self, l: usize) -> u64 {
        let [s0, s1, s2, s3] = &mut self.s;
        xoshiro_step(&mut s0[l], &mut s1[l], &mut s2[l], &mut s3[l])
    }

    /// The rest of a ziggurat draw whose first word `bits` (lane `l`'s) failed the fast test:
    /// the wedge test against the density, the tail beyond R, and re-draws, all from lane
    /// `l` (rand_distr's `ziggurat` and `StandardNormal::zero_case`, with `libm`'s `exp` and
    /// `log` so that every platform gives the same bits).
    #[cold]
    fn normal_after_first(&mut self, l: usize, mut bits: u64) -> f64 {
        loop {
            let (x, accepted) = zig_first(bits);
            if accepted {
                return x;
            }
            let i = zig_layer(bits);
            if i == 0 {
                // x = u X[0] has u's sign: a rejected x is not 0
                return self.normal_tail(l, x);
            }
            let f = one_to_two(self.next_lane(l)) - 1.0;
            if wedge_accepts(i, x, ZIG_NORM_F[i + 1] + (ZIG_NORM_F[i] - ZIG_NORM_F[i + 1]) * f) {
                return x;
            }
            bits = self.next_lane(l);
        }
    }

    /// A normal beyond ±R (Marsaglia 1964), on the side of `side`'s sign.
    fn normal_tail(&mut self, l: usize, side: f64) -> f64 {
        loop {
            // logs of uniforms on (0, 1]: x <= 0, y <= 0
            let x = libm::log(2.0 - one_to_two(self.next_lane(l))) / ZIG_NORM_R;
            let y = libm::log(2.0 - one_to_two(self.next_lane(l)));
            if -2.0 * y >= x * x {
                return if side < 0.0 { x - ZIG_NORM_R } else { ZIG_NORM_R - x };
            }
        }
    }
}

/// Normals are drawn a batch of this many lane groups at a time: first every first try, then
/// the batch's rejected ones redone lane by lane, so the order of draws is fixed.
const BATCH: usize = 64;

/// The fast path of a batch, written portably: `out` gets `x` where the first try was
/// accepted and the word's bits where not, `redo[g]` the rejected lanes of group `g`.
#[inline(always)]
fn first_tries_generic(rng: &mut LaneRng, out: &mut [f64], redo: &mut [u8]) {
    // A local copy keeps the 32 state words in registers for the loop.
    let mut r = rng.clone();
    for (chunk, m) in out.chunks_exact_mut(LANES).zip(redo.iter_mut()) {
        let w = r.next();
        let mut mask = 0u8;
        for l in 0..LANES {
            let (x, ok) = zig_first(w[l]);
            chunk[l] = if ok { x } else { f64::from_bits(w[l]) };
            mask |= u8::from(!ok) << l;
        }
        *m = mask;
    }
    *rng = r;
}

/// (X[i], X[i+1]) of each lane's layer `i`, for the eight words at `words` (already in
/// memory), as two vectors: each lane's pair is one 16-byte load, and two unpacks split the
/// pairs. Two `vgatherqpd` instead took 32 cycles a lane group on this machine, and indices
/// taken from a register cost a shuffle each on the port the inserts need.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,avx")]
#[inline]
fn table_pairs_avx512(words: &[f64; LANES]) -> (core::arch::x86_64::__m512d, core::arch::x86_64::__m512d) {
    use core::arch::x86_64::*;
    // SAFETY: every pair read is X[i], X[i + 1] with i < 1024 of 1025 entries.
    unsafe {
        // volatile, so that the words are read from memory and not extracted from a register
        let word = |l: usize| core::ptr::read_volatile(&words[l]).to_bits();
        let pair = |l: usize| _mm_loadu_pd(ZIG_NORM_X.as_ptr().add(zig_layer(word(l))));
        // lanes 0, 2, 4, 6 in `even`, 1, 3, 5, 7 in `odd`: the unpacks then give lane order
        let even = _mm512_insertf64x2::<3>(
            _mm512_insertf64x2::<2>(_mm512_insertf64x2::<1>(_mm512_castpd128_pd512(pair(0)), pair(2)), pair(4)),
            pair(6),
        );
        let odd = _mm512_insertf64x2::<3>(
            _mm512_insertf64x2::<2>(_mm512_insertf64x2::<1>(_mm512_castpd128_pd512(pair(1)), pair(3)), pair(5)),
            pair(7),
        );
        (_mm512_unpacklo_pd(even, odd), _mm512_unpackhi_pd(even, odd))
    }
}

/// [`first_tries_generic`] with AVX-512: one zmm register per state word.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,avx")]
fn first_tries_avx512(rng: &mut LaneRng, out: &mut [f64], redo: &mut [u8]) {
    use core::arch::x86_64::*;
    // SAFETY: every access below is in bounds: the state words are [u64; 8] and each chunk
    // holds 8 values (the table reads are `table_pairs_avx512`'s).
    unsafe {
        let load = |w: &[u64; LANES]| _mm512_loadu_si512(w.as_ptr().cast());
        let [mut s0, mut s1, mut s2, mut s3] = [load(&rng.s[0]), load(&rng.s[1]), load(&rng.s[2]), load(&rng.s[3])];
        let (two, three) = (_mm512_set1_epi64(TWO_BITS as i64), _mm512_set1_pd(3.0));
        // First the batch's words, stored as they are, then the tries from memory.
        for chunk in out.chunks_exact_mut(LANES) {
            let w = _mm512_add_epi64(_mm512_rol_epi64::<23>(_mm512_add_epi64(s0, s3)), s0);
            let t = _mm512_slli_epi64::<17>(s1);
            s2 = _mm512_xor_si512(s2, s0);
            s3 = _mm512_xor_si512(s3, s1);
            s1 = _mm512_xor_si512(s1, s2);
            s0 = _mm512_xor_si512(s0, s3);
            s2 = _mm512_xor_si512(s2, t);
            s3 = _mm512_rol_epi64::<45>(s3);
            _mm512_storeu_si512(chunk.as_mut_ptr().cast(), w);
        }
        for (chunk, m) in out.as_chunks_mut::<LANES>().0.iter_mut().zip(redo.iter_mut()) {
            let w = _mm512_loadu_si512(chunk.as_ptr().cast());
            let u = _mm512_sub_pd(_mm512_castsi512_pd(_mm512_or_si512(_mm512_srli_epi64::<12>(w), two)), three);
            let (xi, xn) = table_pairs_avx512(chunk);
            let x = _mm512_mul_pd(u, xi);
            let ok = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(_mm512_abs_pd(x), xn);
            _mm512_storeu_pd(chunk.as_mut_ptr(), _mm512_mask_blend_pd(ok, _mm512_castsi512_pd(w), x));
            *m = !ok;
        }
        let store = |w: &mut [u64; LANES], v| _mm512_storeu_si512(w.as_mut_ptr().cast(), v);
        let [w0, w1, w2, w3] = &mut rng.s;
        store(w0, s0);
        store(w1, s1);
        store(w2, s2);
        store(w3, s3);
    }
}

/// [`table_pairs_avx512`] for four lanes with AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx")]
#[inline]
fn table_pairs_avx2(words: &[f64; LANES / 2]) -> (core::arch::x86_64::__m256d, core::arch::x86_64::__m256d) {
    use core::arch::x86_64::*;
    // SAFETY: as in `table_pairs_avx512`.
    unsafe {
        let word = |l: usize| core::ptr::read_volatile(&words[l]).to_bits();
        let pair = |l: usize| _mm_loadu_pd(ZIG_NORM_X.as_ptr().add(zig_layer(word(l))));
        let even = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(pair(0)), pair(2));
        let odd = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(pair(1)), pair(3));
        (_mm256_unpacklo_pd(even, odd), _mm256_unpackhi_pd(even, odd))
    }
}

/// [`first_tries_generic`] with AVX2: each state word as two ymm registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx")]
fn first_tries_avx2(rng: &mut LaneRng, out: &mut [f64], redo: &mut [u8]) {
    use core::arch::x86_64::*;
    const H: usize = LANES / 2;
    macro_rules! rol {
        ($v:expr, $l:literal) => {{
            let v = $v;
            _mm256_or_si256(_mm256_slli_epi64::<$l>(v), _mm256_srli_epi64::<{ 64 - $l }>(v))
        }};
    }
    // SAFETY: as in `first_tries_avx512`, half a state word or a chunk at a time.
    unsafe {
        let load = |w: &[u64; LANES], h: usize| _mm256_loadu_si256(w.as_ptr().add(h * H).cast());
        // half-major: s[h] is the four words of lanes 4h..4h+4
        let mut s = [[_mm256_setzero_si256(); 4]; 2];
        for (k, word) in rng.s.iter().enumerate() {
            (s[0][k], s[1][k]) = (load(word, 0), load(word, 1));
        }
        // as with AVX-512: the words first, then the tries
        for chunk in out.chunks_exact_mut(LANES) {
            for (h, [s0, s1, s2, s3]) in s.iter_mut().enumerate() {
                let w = _mm256_add_epi64(rol!(_mm256_add_epi64(*s0, *s3), 23), *s0);
                let t = _mm256_slli_epi64::<17>(*s1);
                *s2 = _mm256_xor_si256(*s2, *s0);
                *s3 = _mm256_xor_si256(*s3, *s1);
                *s1 = _mm256_xor_si256(*s1, *s2);
                *s0 = _mm256_xor_si256(*s0, *s3);
                *s2 = _mm256_xor_si256(*s2, t);
                *s3 = rol!(*s3, 45);
                _mm256_storeu_si256(chunk.as_mut_ptr().add(h * H).cast(), w);
            }
        }
        let (two, three) = (_mm256_set1_epi64x(TWO_BITS as i64), _mm256_set1_pd(3.0));
        let abs = _mm256_castsi256_pd(_mm256_set1_epi64x(i64::MAX));
        for (chunk, m) in out.chunks_exact_mut(LANES).zip(redo.iter_mut()) {
            let mut mask = 0;
            for (h, half) in chunk.as_chunks_mut::<H>().0.iter_mut().enumerate() {
                let w = _mm256_loadu_si256(half.as_ptr().cast());
                let u = _mm256_sub_pd(_mm256_castsi256_pd(_mm256_or_si256(_mm256_srli_epi64::<12>(w), two)), three);
                let (xi, xn) = table_pairs_avx2(half);
                let x = _mm256_mul_pd(u, xi);
                let bad = _mm256_cmp_pd::<_CMP_NLT_UQ>(_mm256_and_pd(x, abs), xn);
                _mm256_storeu_pd(half.as_mut_ptr(), _mm256_blendv_pd(x, _mm256_castsi256_pd(w), bad));
                mask |= _mm256_movemask_pd(bad) << (h * H);
            }
            *m = mask as u8;
        }
        for (k, word) in rng.s.iter_mut().enumerate() {
            for (h, half) in s.iter().enumerate() {
                _mm256_storeu_si256(word.as_mut_ptr().add(h * H).cast(), half[k]);
            }
        }
    }
}

/// Standard normals into `out` on instruction set `isa` (one this CPU supports), whole lane
/// groups of it; see [`fill_normals`].
pub(crate) fn normals_into(isa: Isa, rng: &mut LaneRng, out: &mut [f64]) {
    let mut redo = [0u8; BATCH];
    let whole = out.len() / LANES * LANES;
    for batch in out[..whole].chunks_mut(BATCH * LANES) {
        match isa {
            // SAFETY: the callers pass only `supported()` sets.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { first_tries_avx512(rng, batch, &mut redo) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { first_tries_avx2(rng, batch, &mut redo) },
            _ => first_tries_generic(rng, batch, &mut redo),
        }
        for (chunk, &mask) in batch.chunks_exact_mut(LANES).zip(&redo) {
            if mask != 0 {
                for (l, v) in chunk.iter_mut().enumerate().filter(|&(l, _)| mask >> l & 1 == 1) {
                    *v = rng.normal_after_first(l, v.to_bits());
                }
            }
        }
    }
}

/// [`fill_uniforms`]'s body, for callers already compiled for an instruction set.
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

/// Fills `out` with standard normals (the ziggurat), [`LANES`] at a time: value `8 g + l` is
/// lane `l`'s `g`-th normal; the words of its rare second tries come from lane `l` too, after
/// the first tries of its batch of [`BATCH`] lane groups. A remainder shorter than [`LANES`]
/// is left untouched.
pub fn fill_normals(rng: &mut LaneRng, out: &mut [f64]) {
    fill_normals_isa(isa(), rng, out)
}

/// [`fill_normals`] on a given instruction set (one this CPU lacks runs as the baseline);
/// every set gives the same bits.
pub fn fill_normals_isa(isa: Isa, rng: &mut LaneRng, out: &mut [f64]) {
    normals_into(if isa.supported() { isa } else { Isa::Baseline }, rng, out)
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
    fn every_isa_draws_the_same_bits() {
        // several batches and a ragged end; 2^18 normals take the wedge and the tail paths
        // too (about 960 and 14 of them)
        let len = (1 << 18) + 5 * LANES + 3;
        let (mut z_ref, mut u_ref) = (vec![0.0; len], vec![0.0; 3 * LANES]);
        let mut rng = LaneRng::new(11);
        fill_normals_isa(Isa::Baseline, &mut rng, &mut z_ref);
        fill_uniforms_isa(Isa::Baseline, &mut rng, &mut u_ref);
        assert!(z_ref.iter().any(|z| z.abs() > ZIG_NORM_R), "no draw from the tail");
        assert_eq!(&z_ref[len - 3..], &[0.0; 3], "the ragged end is left untouched");
        for isa in Isa::ALL.into_iter().filter(|i| i.supported()) {
            let (mut z, mut u) = (vec![0.0; z_ref.len()], vec![0.0; u_ref.len()]);
            let mut rng = LaneRng::new(11);
            fill_normals_isa(isa, &mut rng, &mut z);
            fill_uniforms_isa(isa, &mut rng, &mut u);
            assert_eq!(z.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), z_ref.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), "{isa:?}");
            assert_eq!(u.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), u_ref.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), "{isa:?}");
        }
    }

    #[test]
    fn accepted_first_tries_are_the_words_own_values() {
        // A value is its word's first try unless that try failed: then it comes from the slow
        // path, whose words each lane draws after its batch's first tries.
        let mut rng = LaneRng::new(21);
        let mut z = vec![0.0; BATCH * LANES];
        let (mut redone, mut draws) = (0, 0);
        for _ in 0..16 {
            let mut words = rng.clone();
            fill_normals(&mut rng, &mut z);
            for chunk in z.chunks_exact(LANES) {
                for (&v, w) in chunk.iter().zip(words.next()) {
                    draws += 1;
                    match zig_first(w) {
                        (x, true) => assert_eq!(v.to_bits(), x.to_bits()),
                        (x, false) => {
                            redone += 1;
                            assert!(v.is_finite() && v.abs() < 9.0 && v.to_bits() != w, "{v} from {w:#x} ({x})");
                        }
                    }
                }
            }
        }
        // 0.37 % of first tries fail
        assert!((10..70).contains(&redone), "{redone} second tries in {draws} draws");
    }

    #[test]
    fn second_tries_complete_the_normal() {
        // The first tries give the density g(x) = sum_i [|x| < X[i+1]] / (2 N X[i]) (layer i
        // with probability 1/N, then x uniform on [-X[i], X[i])), so what the slow path
        // returns for the words whose first try failed must have the density
        // (phi - g) / (1 - P_fast): checked on |z| by Kolmogorov–Smirnov, 2^17 of them.
        use crate::mc::dist::phi;
        let (x, n) = (&ZIG_NORM_X, ZIG_LAYERS as f64);
        let p_fast: f64 = (0..ZIG_LAYERS).map(|i| x[i + 1] / x[i]).sum::<f64>() / n;
        let g_abs = |t: f64| (0..ZIG_LAYERS).map(|i| t.min(x[i + 1]) / x[i]).sum::<f64>() / n;
        let cdf = |t: f64| (2.0 * phi(t) - 1.0 - g_abs(t)) / (1.0 - p_fast);
        let (mut words, mut slow) = (LaneRng::new(31), LaneRng::new(32));
        let mut z = Vec::with_capacity(1 << 17);
        while z.len() < 1 << 17 {
            for w in words.next() {
                if !zig_first(w).1 {
                    z.push(slow.normal_after_first(0, w).abs());
                }
            }
        }
        let d = ks_distance(z, cdf);
        assert!(d < 1.95 / ((1 << 17) as f64).sqrt(), "KS distance {d} (P_fast {p_fast})");
    }

    #[test]
    fn the_wedge_squeeze_decides_as_exp_does() {
        // every layer's wedge, random y over its height and y within a few ulp of the density
        // (where the bounds must hand over to exp)
        let mut rng = LaneRng::new(41);
        let (mut by_bounds, mut tests) = (0u64, 0u64);
        for _ in 0..200_000 {
            for w in rng.next() {
                let i = 1 + zig_layer(w) % (ZIG_LAYERS - 1);
                let (x0, x1) = (ZIG_NORM_X[i], ZIG_NORM_X[i + 1]);
                let x = (x1 + (x0 - x1) * (one_to_two(w.rotate_left(17)) - 1.0)).copysign(zig_u(w));
                let e = libm::exp(-x * x / 2.0);
                let f = one_to_two(w.rotate_left(41)) - 1.0;
                let ys = [
                    ZIG_NORM_F[i + 1] + (ZIG_NORM_F[i] - ZIG_NORM_F[i + 1]) * f,
                    e,
                    f64::from_bits(e.to_bits() + 3),
                    f64::from_bits(e.to_bits() - 3),
                    e * (1.0 + 2e-12 * (f - 0.5)),
                ];
                for y in ys {
                    assert_eq!(wedge_accepts(i, x, y), y < e, "layer {i}, x {x}, y {y:e}, exp {e:e}");
                }
                let ((lo, hi), y) = (wedge_bounds(i, x), ys[0]);
                tests += 1;
                by_bounds += u64::from(y < lo || y >= hi);
            }
        }
        assert!(by_bounds as f64 > 0.99 * tests as f64, "the bounds decide {by_bounds} of {tests}");
    }

    #[test]
    fn the_layers_have_equal_area() {
        use super::super::ziggurat_tables::ZIG_NORM_V;
        let (x, f, n) = (&ZIG_NORM_X, &ZIG_NORM_F, ZIG_LAYERS);
        let rel = |a: f64, b: f64| ((a - b) / b).abs();
        assert_eq!((x[1], x[n], f[n]), (ZIG_NORM_R, 0.0, 1.0));
        // the base: the rectangle under f(R) to X[0], which is [0, R] x [0, f(R)] plus the tail
        let tail = (core::f64::consts::PI / 2.0).sqrt() * libm::erfc(ZIG_NORM_R / 2f64.sqrt());
        assert!(rel(ZIG_NORM_R * f[1] + tail, ZIG_NORM_V) < 1e-14);
        assert!(rel(x[0] * f[1], ZIG_NORM_V) < 1e-14, "X[0] is V / f(R)");
        for i in 1..n {
            assert!(x[i + 1] < x[i] && rel(f[i], libm::exp(-x[i] * x[i] / 2.0)) < 1e-14, "layer {i}");
            // F[i + 1] - F[i] loses digits near the top, where F is close to 1
            assert!(rel(x[i] * (f[i + 1] - f[i]), ZIG_NORM_V) < 1e-11, "layer {i}: area {}", x[i] * (f[i + 1] - f[i]));
        }
    }

    /// Kolmogorov–Smirnov distance between the sample `x` and the distribution `cdf`.
    fn ks_distance(mut x: Vec<f64>, cdf: impl Fn(f64) -> f64) -> f64 {
        x.sort_by(f64::total_cmp);
        let n = x.len() as f64;
        x.iter()
            .enumerate()
            .map(|(i, &v)| {
                let f = cdf(v);
                (f - i as f64 / n).abs().max(((i + 1) as f64 / n - f).abs())
            })
            .fold(0.0, f64::max)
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
        // neighbouring lanes, and a lane's consecutive draws, are uncorrelated
        let groups = n / LANES;
        let lanes = z.chunks_exact(LANES).map(|c| c[1] * c[2]).sum::<f64>() / groups as f64;
        let draws = z.chunks_exact(2 * LANES).map(|c| c[3] * c[3 + LANES]).sum::<f64>() / (groups / 2) as f64;
        assert!(lanes.abs() < 5.0 / (groups as f64).sqrt(), "lane product {lanes}");
        assert!(draws.abs() < 5.0 / ((groups / 2) as f64).sqrt(), "consecutive product {draws}");
    }

    #[test]
    fn the_tail_beyond_r_is_the_normal_tail() {
        // P(|z| > R) = erfc(R / sqrt 2) = 5.4e-5: about 900 of 2^24 draws, which must be
        // distributed as |z| given |z| > R, on both sides
        use crate::mc::dist::phi;
        let (n, mut rng) = (1 << 24, LaneRng::new(13));
        let mut z = vec![0.0; 1 << 20];
        let mut tail: Vec<f64> = Vec::new();
        for _ in 0..n / z.len() {
            fill_normals(&mut rng, &mut z);
            tail.extend(z.iter().filter(|v| v.abs() > ZIG_NORM_R));
        }
        let expected = 2.0 * phi(-ZIG_NORM_R) * n as f64;
        let m = tail.len() as f64;
        assert!((m - expected).abs() < 5.0 * expected.sqrt(), "{m} beyond R, {expected} expected");
        let below = tail.iter().filter(|&&v| v < 0.0).count() as f64;
        assert!((below - m / 2.0).abs() < 2.5 * m.sqrt(), "{below} of {m} below -R");
        let d = ks_distance(tail.iter().map(|v| v.abs()).collect(), |t| 1.0 - phi(-t) / phi(-ZIG_NORM_R));
        assert!(d < 1.95 / m.sqrt(), "KS distance of the tail {d}");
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
