//! Input distributions for Monte Carlo studies: inverse CDFs and copula transforms (the
//! draws they map come from [`super::rng`]).

use super::error::StudyError;
use crate::simd::fastmath::ln_positive;
use crate::simd::lanes::LANES;

/// A scalar input's distribution. Parameters are checked by [`Dist::validate`].
#[derive(Clone, Debug, PartialEq)]
pub enum Dist {
    Const(f64),
    Normal {
        mean: f64,
        sd: f64,
    },
    /// Normal(mean, sd) restricted to [lo, hi]; build it with [`Dist::truncated_normal`],
    /// which caches the window's CDF values (two erfc calls per draw otherwise).
    TruncatedNormal {
        mean: f64,
        sd: f64,
        lo: f64,
        hi: f64,
        cdf: TnCdf,
    },
    Uniform {
        lo: f64,
        hi: f64,
    },
    Triangular {
        lo: f64,
        mode: f64,
        hi: f64,
    },
    /// exp(Normal(mu, sigma)): mu, sigma of the underlying normal.
    LogNormal {
        mu: f64,
        sigma: f64,
    },
    /// Resampled uniformly from data (sorted, so that its quantile function serves copulas).
    Empirical {
        sorted: Vec<f64>,
    },
}

/// Φ and 1 - Φ at the standardized window ends of a truncated normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TnCdf {
    a: f64,
    b: f64,
    pa: f64,
    pb: f64,
    qa: f64,
    qb: f64,
}

impl Dist {
    /// Normal(mean, sd) restricted to [lo, hi].
    pub fn truncated_normal(mean: f64, sd: f64, lo: f64, hi: f64) -> Dist {
        let (a, b) = ((lo - mean) / sd, (hi - mean) / sd);
        let cdf = TnCdf { a, b, pa: phi(a), pb: phi(b), qa: phi(-a), qb: phi(-b) };
        Dist::TruncatedNormal { mean, sd, lo, hi, cdf }
    }
}

fn finite(name: &str, v: f64) -> Result<(), String> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(format!("{name} must be finite, got {v}"))
    }
}

impl Dist {
    /// Checks the distribution; errors name `input`.
    pub fn validate(&self, input: &str) -> Result<(), StudyError> {
        self.rule().map_err(|rule| StudyError::input(input, rule))
    }

    /// The rule the distribution breaks, if any.
    fn rule(&self) -> Result<(), String> {
        match self {
            Dist::Const(v) => finite("value", *v),
            Dist::Normal { mean, sd } | Dist::LogNormal { mu: mean, sigma: sd } => {
                finite("mean", *mean)?;
                finite("sd", *sd)?;
                if *sd < 0.0 {
                    Err(format!("sd must be >= 0, got {sd}"))
                } else {
                    Ok(())
                }
            }
            Dist::TruncatedNormal { mean, sd, lo, hi, .. } => {
                finite("mean", *mean)?;
                finite("sd", *sd)?;
                if !(*sd > 0.0) {
                    return Err(format!("sd must be > 0, got {sd}"));
                }
                if lo.is_nan() || hi.is_nan() || !(lo < hi) {
                    return Err(format!("lo must be < hi, got lo={lo}, hi={hi}"));
                }
                let (a, b) = ((lo - mean) / sd, (hi - mean) / sd);
                if !(phi_upper(a) - phi_upper(b) > 0.0) && !(phi(b) - phi(a) > 0.0) {
                    return Err("the truncation window holds no probability".into());
                }
                Ok(())
            }
            Dist::Uniform { lo, hi } => {
                finite("lo", *lo)?;
                finite("hi", *hi)?;
                if lo > hi {
                    Err(format!("lo must be <= hi, got lo={lo}, hi={hi}"))
                } else {
                    Ok(())
                }
            }
            Dist::Triangular { lo, mode, hi } => {
                finite("lo", *lo)?;
                finite("mode", *mode)?;
                finite("hi", *hi)?;
                if !(lo <= mode && mode <= hi) {
                    Err(format!("need lo <= mode <= hi, got {lo}, {mode}, {hi}"))
                } else {
                    Ok(())
                }
            }
            Dist::Empirical { sorted } => {
                if sorted.is_empty() {
                    return Err("data must not be empty".into());
                }
                if sorted.iter().any(|v| !v.is_finite()) {
                    return Err("data must be finite".into());
                }
                if sorted.windows(2).any(|w| w[1] < w[0]) {
                    return Err("data must be sorted".into());
                }
                Ok(())
            }
        }
    }

    /// True for a constant (consumes no random numbers).
    pub fn is_const(&self) -> bool {
        matches!(self, Dist::Const(_))
    }

    /// A central value for the nominal solve: the mean (normal, uniform, triangular), the
    /// median (log-normal, empirical), the mean clipped into the window (truncated normal).
    pub fn center(&self) -> f64 {
        match self {
            Dist::Const(v) => *v,
            Dist::Normal { mean, .. } => *mean,
            Dist::TruncatedNormal { mean, lo, hi, .. } => mean.max(*lo).min(*hi),
            Dist::Uniform { lo, hi } => 0.5 * (lo + hi),
            Dist::Triangular { lo, mode, hi } => (lo + mode + hi) / 3.0,
            Dist::LogNormal { mu, .. } => mu.exp(),
            Dist::Empirical { sorted } => sorted[sorted.len() / 2],
        }
    }

    /// True when a sample is drawn from one standard normal ([`Self::from_normal`]); the
    /// other variants draw one uniform ([`Self::quantile`]).
    pub fn draws_normal(&self) -> bool {
        matches!(self, Dist::Normal { .. } | Dist::LogNormal { .. })
    }

    /// The value at standard-normal score `z` (Gaussian copula): quantile(Φ(z)), computed
    /// directly for the normal and log-normal.
    #[inline]
    pub fn from_normal(&self, z: f64) -> f64 {
        match self {
            Dist::Const(v) => *v,
            Dist::Normal { mean, sd } => mean + sd * z,
            Dist::LogNormal { mu, sigma } => (mu + sigma * z).exp(),
            Dist::TruncatedNormal { .. } => {
                // Work in the tail that keeps precision: Φ(z) for z < 0, 1 - Φ(-z) otherwise.
                self.quantile_split(if z < 0.0 { phi(z) } else { 1.0 - phi(-z) }, z >= 0.0, phi(-z))
            }
            _ => self.quantile(phi(z)),
        }
    }

    /// [`Self::from_normal`] of every score in `z`, into `out`. The common normal case is
    /// one vectorizable loop (the variant is matched once, not per value).
    #[inline(always)]
    pub fn from_normal_into(&self, z: &[f64], out: &mut [f64]) {
        match *self {
            Dist::Normal { mean, sd } => {
                for (o, &z) in out.iter_mut().zip(z) {
                    *o = mean + sd * z;
                }
            }
            _ => {
                for (o, &z) in out.iter_mut().zip(z) {
                    *o = self.from_normal(z);
                }
            }
        }
    }

    /// [`Self::quantile`] of every `u`, into `out`; the truncated normal's Φ⁻¹ in lanes.
    #[inline(always)]
    pub fn quantile_into(&self, u: &[f64], out: &mut [f64]) {
        let n = u.len().min(out.len());
        let out = &mut out[..n];
        if let Dist::TruncatedNormal { mean, sd, lo, hi, cdf } = *self {
            // `quantile_split(u, false, _)` in three passes: the window's probability, its
            // normal score, the clamped value.
            let TnCdf { a, b, pa, pb, qa, qb } = cdf;
            let upper = a > 0.0;
            for (o, &u) in out.iter_mut().zip(u) {
                *o = if upper { qa - u * (qa - qb) } else { pa + u * (pb - pa) };
            }
            phi_inv_in_place(out);
            for o in out.iter_mut() {
                let x = if upper { -*o } else { *o };
                *o = (mean + sd * x.clamp(a, b)).clamp(lo, hi);
            }
            return;
        }
        if let Dist::Uniform { lo, hi } = *self {
            // one vector loop: matching the variant per value cost an indirect jump each
            for (o, &u) in out.iter_mut().zip(u) {
                *o = lo + (hi - lo) * u;
            }
            return;
        }
        for (o, &u) in out.iter_mut().zip(u) {
            *o = self.quantile(u);
        }
    }

    /// Inverse CDF at u in [0, 1).
    #[inline]
    pub fn quantile(&self, u: f64) -> f64 {
        match self {
            Dist::Const(v) => *v,
            Dist::Normal { mean, sd } => mean + sd * phi_inv(u),
            Dist::LogNormal { mu, sigma } => (mu + sigma * phi_inv(u)).exp(),
            Dist::TruncatedNormal { .. } => self.quantile_split(u, false, 1.0 - u),
            Dist::Uniform { lo, hi } => lo + (hi - lo) * u,
            Dist::Triangular { lo, mode, hi } => {
                let (w, left) = (hi - lo, mode - lo);
                if w == 0.0 {
                    *lo
                } else if u * w < left {
                    lo + (u * w * left).sqrt()
                } else {
                    hi - ((1.0 - u) * w * (hi - mode)).sqrt()
                }
            }
            Dist::Empirical { sorted } => {
                let i = ((u * sorted.len() as f64) as usize).min(sorted.len() - 1);
                sorted[i]
            }
        }
    }

    /// Truncated-normal quantile; `upper` selects the complementary form (argument `uc` = 1 - u)
    /// so that windows in the upper tail keep full precision.
    #[inline]
    fn quantile_split(&self, u: f64, upper: bool, uc: f64) -> f64 {
        let Dist::TruncatedNormal { mean, sd, lo, hi, cdf } = *self else { return f64::NAN };
        let TnCdf { a, b, pa, pb, qa, qb } = cdf;
        // (`quantile_into` repeats the `upper == false` case in lanes.)
        let x = if a > 0.0 || (upper && b > 0.0 && a > -b) {
            // Upper tail: work with survival functions Q(x) = Φ(-x).
            let q = if upper { qb + uc * (qa - qb) } else { qa - u * (qa - qb) };
            -phi_inv(q)
        } else {
            phi_inv(pa + u * (pb - pa))
        };
        (mean + sd * x.clamp(a, b)).clamp(lo, hi)
    }
}

/// Standard normal CDF Φ(x) = erfc(-x/√2)/2.
#[inline]
pub fn phi(x: f64) -> f64 {
    0.5 * libm::erfc(-x * core::f64::consts::FRAC_1_SQRT_2)
}

/// 1 - Φ(x) without cancellation.
#[inline]
fn phi_upper(x: f64) -> f64 {
    phi(-x)
}

/// |p - 1/2| up to which [`phi_inv`] is one rational function of p - 1/2.
const PHI_INV_CENTRAL: f64 = 0.425;

/// AS 241's central rational approximation at q = p - 1/2, |q| <= [`PHI_INV_CENTRAL`].
#[inline(always)]
#[allow(clippy::excessive_precision)]
fn phi_inv_central(q: f64) -> f64 {
    let r = 0.180625 - q * q;
    q * (((((((2509.0809287301226727 * r + 33430.575583588128105) * r + 67265.770927008700853) * r + 45921.953931549871457) * r
        + 13731.693765509461125)
        * r
        + 1971.5909503065514427)
        * r
        + 133.14166789178437745)
        * r
        + 3.387132872796366608)
        / (((((((5226.495278852545925 * r + 28729.085735721942674) * r + 39307.89580009271061) * r + 21213.794301586595867) * r
            + 5394.1960214247511077)
            * r
            + 687.1870074920579083)
            * r
            + 42.313330701600911252)
            * r
            + 1.0)
}

/// [`phi_inv`] of every value of `p`, in place, eight at a time: the central formula for
/// all lanes (one vector pass); where a lane is outside it, the near tail for all lanes (a
/// second pass, with [`ln_positive`] in lanes), and [`phi_inv`] itself for what neither
/// covers (p outside (0, 1), or beyond e^-25 from 0 or 1). The same bits as the scalar
/// function.
#[inline(always)]
pub fn phi_inv_in_place(p: &mut [f64]) {
    let (groups, rest) = p.as_chunks_mut::<LANES>();
    for g in groups {
        let (mut x, mut central) = ([0.0; LANES], true);
        for l in 0..LANES {
            let q = g[l] - 0.5;
            x[l] = phi_inv_central(q);
            central &= q.abs() <= PHI_INV_CENTRAL; // false for NaN
        }
        // The other lanes are patched in place after the vector store: patching `x` first
        // made the store a wide reload of narrow writes, a failed store forward per group.
        let p = *g;
        *g = x;
        if !central {
            let mut left = false;
            for l in 0..LANES {
                let q = p[l] - 0.5;
                let (t, near, _) = phi_inv_tail(p[l], q);
                let outside = !(q.abs() <= PHI_INV_CENTRAL);
                g[l] = if outside & near { t } else { g[l] };
                left |= outside & !near;
            }
            if left {
                // phi_inv gives the near-tail lanes their own bits again
                for (v, &p) in g.iter_mut().zip(&p) {
                    if !((p - 0.5).abs() <= PHI_INV_CENTRAL) {
                        *v = phi_inv(p);
                    }
                }
            }
        }
    }
    for v in rest {
        *v = phi_inv(*v);
    }
}

/// AS 241's tail formula for r = sqrt(-ln min(p, 1 - p)) <= 5, at q = p - 1/2, branch-free;
/// whether it applies (0 < p < 1 and r <= 5); and r, for the far tail's formula.
#[inline(always)]
#[allow(clippy::excessive_precision)]
fn phi_inv_tail(p: f64, q: f64) -> (f64, bool, f64) {
    let m = if q < 0.0 { p } else { 1.0 - p };
    let r_tail = (-ln_positive(m)).sqrt();
    let near = m > 0.0 && r_tail <= 5.0; // false for NaN
    let r = r_tail - 1.6;
    let val = (((((((7.7454501427834140764e-4 * r + 0.0227238449892691845833) * r + 0.24178072517745061177) * r
        + 1.27045825245236838258)
        * r
        + 3.64784832476320460504)
        * r
        + 5.7694972214606914055)
        * r
        + 4.6303378461565452959)
        * r
        + 1.42343711074968357734)
        / (((((((1.05075007164441684324e-9 * r + 5.475938084995344946e-4) * r + 0.0151986665636164571966) * r + 0.14810397642748007459)
            * r
            + 0.68976733498510000455)
            * r
            + 1.6763848301838038494)
            * r
            + 2.05319162663775882187)
            * r
            + 1.0);
    (if q < 0.0 { -val } else { val }, near, r_tail)
}

/// Standard normal quantile Φ⁻¹(p), Wichura's AS 241 (PPND16, relative error ~1e-16).
// The coefficients are kept exactly as published, digits beyond f64 included.
#[allow(clippy::excessive_precision)]
pub fn phi_inv(p: f64) -> f64 {
    if !(p > 0.0) {
        return if p == 0.0 { f64::NEG_INFINITY } else { f64::NAN };
    }
    if !(p < 1.0) {
        return if p == 1.0 { f64::INFINITY } else { f64::NAN };
    }
    let q = p - 0.5;
    if q.abs() <= PHI_INV_CENTRAL {
        return phi_inv_central(q);
    }
    let (t, near, r) = phi_inv_tail(p, q);
    if near {
        return t;
    }
    let r = r - 5.0;
    let val = (((((((2.01033439929228813265e-7 * r + 2.71155556874348757815e-5) * r + 0.0012426609473880784386) * r
        + 0.026532189526576123093)
        * r
        + 0.29656057182850489123)
        * r
        + 1.7848265399172913358)
        * r
        + 5.4637849111641143699)
        * r
        + 6.6579046435011037772)
        / (((((((2.04426310338993978564e-15 * r + 1.4215117583164458887e-7) * r + 1.8463183175100546818e-5) * r
            + 7.868691311456132591e-4)
            * r
            + 0.0148753612908506148525)
            * r
            + 0.13692988092273580531)
            * r
            + 0.59983220655588793769)
            * r
            + 1.0);
    if q < 0.0 {
        -val
    } else {
        val
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_quantile_inverts_cdf() {
        for &p in &[1e-300, 1e-12, 0.001, 0.025, 0.3, 0.5, 0.7, 0.975, 0.999, 1.0 - 1e-12] {
            let x = phi_inv(p);
            let back = if p < 0.5 { phi(x) } else { 1.0 - phi(-x) };
            assert!(((back - p) / p.min(1.0 - p)).abs() < 1e-12, "p={p} x={x} back={back}");
        }
        assert!((phi_inv(0.975) - 1.959963984540054).abs() < 1e-14);
    }

    #[test]
    fn truncated_normal_stays_in_its_window_even_far_in_the_tail() {
        let d = Dist::truncated_normal(0.0, 1.0, 8.0, 9.0);
        d.validate("x").unwrap();
        for &u in &[0.0, 0.1, 0.5, 0.9, 0.999999] {
            let x = d.quantile(u);
            assert!((8.0..=9.0).contains(&x), "{x}");
        }
        assert!(d.quantile(0.5) < 8.2); // the density falls steeply: the median sits near lo
        let z = Dist::truncated_normal(10.0, 2.0, 9.0, 14.0);
        assert!((z.from_normal(0.0) - z.quantile(0.5)).abs() < 1e-12);
    }

    #[test]
    fn column_transforms_equal_the_scalar_ones_bit_for_bit() {
        // windows below, around and above the mean (the upper-tail form), and one far out
        let dists = [
            Dist::truncated_normal(0.10, 0.05, 0.0, 0.3),
            Dist::truncated_normal(0.0, 1.0, -0.1, 0.2),
            Dist::truncated_normal(0.0, 1.0, 1.5, 6.0),
            Dist::truncated_normal(0.0, 1.0, 8.0, 9.0),
            Dist::truncated_normal(0.0, 1.0, -9.0, -7.5),
            Dist::Normal { mean: 2.0, sd: 0.5 },
            Dist::Triangular { lo: 1.0, mode: 2.0, hi: 5.0 },
            Dist::Uniform { lo: -0.1, hi: 0.1 },
        ];
        // 0, 1 - 2^-52, the central cut-offs and a spread, not a multiple of the lane width
        let mut u: Vec<f64> = (0..1003).map(|i| (i as f64 * 0.618_033_988_749_895) % 1.0).collect();
        u.extend([0.0, 1.0 - f64::EPSILON, 0.075, 0.925, 0.5]);
        for d in &dists {
            let mut out = vec![0.0; u.len()];
            d.quantile_into(&u, &mut out);
            for (&u, &o) in u.iter().zip(&out) {
                assert_eq!(o.to_bits(), d.quantile(u).to_bits(), "{d:?} at u = {u}");
            }
            let z: Vec<f64> = u.iter().map(|&u| 8.0 * u - 4.0).collect();
            d.from_normal_into(&z, &mut out);
            for (&z, &o) in z.iter().zip(&out) {
                assert_eq!(o.to_bits(), d.from_normal(z).to_bits(), "{d:?} at z = {z}");
            }
        }
        // lane groups with: every kind of lane; near tails beside left-over lanes (e^-25 is
        // 1.4e-11); near tails only; then a remainder
        let mut p = vec![
            0.3,
            f64::NAN,
            0.0,
            1.0,
            1e-300,
            0.999,
            0.5,
            0.2,
            0.01,
            0.99,
            0.05,
            1e-11,
            2e-11,
            5e-324,
            0.93,
            -0.5,
            0.07,
            0.926,
            1e-3,
            1.0 - 1e-9,
            0.0749,
            0.9251,
            0.3,
            0.5,
            0.9,
        ];
        let want: Vec<u64> = p.iter().map(|&p| phi_inv(p).to_bits()).collect();
        phi_inv_in_place(&mut p);
        assert_eq!(p.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), want);
    }

    #[test]
    fn triangular_quantile_endpoints_and_mode() {
        let d = Dist::Triangular { lo: 1.0, mode: 2.0, hi: 5.0 };
        assert_eq!(d.quantile(0.0), 1.0);
        assert!((d.quantile(0.25) - 2.0).abs() < 1e-12); // F(mode) = (mode-lo)/(hi-lo)
        assert!((d.quantile(1.0 - 1e-16) - 5.0).abs() < 1e-6);
    }
}
