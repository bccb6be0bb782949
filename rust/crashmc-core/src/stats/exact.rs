//! Exact summation of f64 values in a wide fixed-point accumulator.
//!
//! Any finite f64 is an integer multiple of 2^-1074 below 2^1024, so a fixed-point number
//! with 32-bit digits from 2^-1100 to 2^1044 holds every sum of them exactly. Addition is then
//! associative and commutative: merging partial results in any order gives the same bits.

use crate::stats::codec::{DecodeError, Reader, Writer};

const DIGIT_BITS: u32 = 32;
const LIMBS: usize = 67;
/// Bit position (from the bottom of limb 0) of 2^0.
const ZERO_POS: i64 = 1100;

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ExactSum {
    limbs: [i64; LIMBS],
    /// additions since the last normalization (each adds < 2^32 to a limb)
    pending: u32,
}

impl Default for ExactSum {
    fn default() -> Self {
        ExactSum { limbs: [0; LIMBS], pending: 0 }
    }
}

impl ExactSum {
    /// Digits of the fixed-point number (each written as 8 bytes by [`Self::to_bytes`]).
    pub const LIMBS: usize = LIMBS;

    /// Adds a finite value exactly (non-finite values are ignored).
    pub fn add(&mut self, x: f64) {
        if x == 0.0 || !x.is_finite() {
            return;
        }
        let bits = x.to_bits();
        let biased = ((bits >> 52) & 0x7ff) as i64;
        let frac = bits & ((1u64 << 52) - 1);
        let (mant, exp2) = if biased == 0 { (frac, -1074) } else { (frac | (1u64 << 52), biased - 1075) };
        let pos = (exp2 + ZERO_POS) as u32; // ≥ 26
        let (k, s) = ((pos / DIGIT_BITS) as usize, pos % DIGIT_BITS);
        let shifted = (mant as u128) << s;
        let sign = if x < 0.0 { -1 } else { 1 };
        let mask = (1u128 << DIGIT_BITS) - 1;
        self.limbs[k] += sign * (shifted & mask) as i64;
        self.limbs[k + 1] += sign * ((shifted >> DIGIT_BITS) & mask) as i64;
        self.limbs[k + 2] += sign * (shifted >> (2 * DIGIT_BITS)) as i64;
        self.pending += 1;
        if self.pending >= 1 << 29 {
            self.normalize();
        }
    }

    /// Adds another exact sum.
    pub fn merge(&mut self, other: &ExactSum) {
        let mut o = other.clone();
        o.normalize();
        self.normalize();
        for (a, b) in self.limbs.iter_mut().zip(o.limbs) {
            *a += b;
        }
        self.normalize();
    }

    /// Propagates carries so that every limb but the top one is in [0, 2^32).
    fn normalize(&mut self) {
        for k in 0..LIMBS - 1 {
            let carry = self.limbs[k] >> DIGIT_BITS; // floor division
            self.limbs[k] -= carry << DIGIT_BITS;
            self.limbs[k + 1] += carry;
        }
        self.pending = 0;
    }

    /// The sum rounded to f64 (a deterministic function of the exact value).
    pub fn value(&self) -> f64 {
        let mut s = self.clone();
        s.normalize();
        let negative = s.limbs[LIMBS - 1] < 0;
        if negative {
            for l in s.limbs.iter_mut() {
                *l = -*l;
            }
            s.normalize();
        }
        let Some(top) = s.limbs.iter().rposition(|&l| l != 0) else { return 0.0 };
        // The top three digits hold ≥ 65 significant bits; a sticky bit for anything below makes
        // the (correctly rounded) u128 → f64 conversion round the exact value correctly.
        let low = top.saturating_sub(2);
        let mut m: u128 = 0;
        for k in (low..=top).rev() {
            m = (m << DIGIT_BITS) | s.limbs[k] as u128;
        }
        if s.limbs[..low].iter().any(|&l| l != 0) {
            m |= 1;
        }
        let v = libm::ldexp(m as f64, low as i32 * DIGIT_BITS as i32 - ZERO_POS as i32);
        if negative {
            -v
        } else {
            v
        }
    }

    pub fn to_bytes(&self, out: &mut Writer) {
        let mut s = self.clone();
        s.normalize();
        for l in s.limbs {
            out.signed(l);
        }
    }

    /// Reads what [`Self::to_bytes`] wrote: normalized digits, so anything else is corrupt
    /// (and could overflow the arithmetic later).
    pub fn from_bytes(r: &mut Reader<'_>) -> Result<ExactSum, DecodeError> {
        let mut s = ExactSum::default();
        for l in s.limbs.iter_mut() {
            *l = r.signed()?;
        }
        let digits_ok = s.limbs[..LIMBS - 1].iter().all(|&l| (0..1i64 << DIGIT_BITS).contains(&l));
        // Sums of up to 2^64 finite doubles stay far below 2^48 in the top digit.
        let top_ok = s.limbs[LIMBS - 1].unsigned_abs() < 1 << 48;
        if digits_ok && top_ok {
            Ok(s)
        } else {
            Err(DecodeError::Damaged)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_are_exact_and_order_free() {
        let xs = [1e300, 1.0, -1e300, 1e-300, 3.5, -2.25, 5e-324, 1e17, -1e17];
        let mut a = ExactSum::default();
        for x in xs {
            a.add(x);
        }
        assert_eq!(a.value(), 1.0 + 3.5 - 2.25); // the 1e-300 and 5e-324 are below f64 resolution of 2.25
        let mut b = ExactSum::default();
        for x in xs.iter().rev() {
            b.add(*x);
        }
        assert_eq!(a.value().to_bits(), b.value().to_bits());
        let mut c = ExactSum::default();
        c.add(0.1);
        let mut d = ExactSum::default();
        d.add(0.2);
        c.merge(&d);
        assert_eq!(c.value(), 0.30000000000000004); // the exact sum of the two doubles, rounded
        let mut neg = ExactSum::default();
        neg.add(-7.0);
        neg.add(2.0);
        assert_eq!(neg.value(), -5.0);
        let mut bytes = Writer::new(b"");
        a.to_bytes(&mut bytes);
        let mut r = Reader::new(&bytes.0, b"").unwrap();
        assert_eq!(ExactSum::from_bytes(&mut r).unwrap().value(), a.value());
    }

    #[test]
    fn many_identical_values_sum_exactly() {
        let mut s = ExactSum::default();
        for _ in 0..1_000_003 {
            s.add(0.1);
        }
        assert_eq!(s.value(), 0.1 * 1_000_003.0_f64);
    }
}
