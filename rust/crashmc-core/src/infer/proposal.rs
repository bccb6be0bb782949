//! Importance proposals in the latent space (docs/reconstruction.md): a Gaussian mixture
//! fitted to a weighted particle cloud by expectation–maximization (1 to
//! [`MAX_COMPONENTS`] components, chosen by BIC), each covariance widened by [`WIDEN`], mixed
//! with the prior N(0, I) in share [`DEFENSIVE`]. A proposal's weight
//! N(z; 0, I) L(z) / q(z) is then at most L(z) / [`DEFENSIVE`]: a mode the fit missed is still
//! proposed, at the prior's rate, with a bounded weight.
//!
//! The fit is deterministic: its sums run over fixed chunks of particles (in parallel),
//! added in chunk order, and its k-means++ start draws from a generator keyed by the caller.
//! A tile's draws and log density ratios depend only on the generator handed in.

use rayon::prelude::*;

use crate::mc::rng::{fill_normals, fill_uniforms, LaneRng};
use crate::mc::TILE;
use crate::simd::fastmath::{exp_clamped, ln_positive};
use crate::simd::{isa, with_isa};
use crate::stats::codec::{DecodeError, Reader, Writer};

/// Share of proposals drawn from the prior N(0, I).
pub const DEFENSIVE: f64 = 0.1;
/// Each fitted covariance is multiplied by this before proposing: tails a little wider than
/// the cloud's (costing about 1.5 % of the effective samples a dimension).
pub const WIDEN: f64 = 1.2;
/// Most mixture components a fit tries.
pub const MAX_COMPONENTS: usize = 4;
/// Most particles a fit reads (every k-th beyond that).
const FIT_ROWS: usize = 1 << 13;
/// Particles per chunk of the fit's sums.
const CHUNK: usize = 512;
/// Expectation–maximization steps at most, and the relative gain in log likelihood below
/// which it stops.
const EM_STEPS: usize = 60;
const EM_TOL: f64 = 1e-6;
/// Effective particles a fitted parameter needs at least.
const ROWS_PER_PARAMETER: f64 = 10.0;
const MAGIC: &[u8] = b"CRASHMC-PROPOSAL-1\n";
/// The largest mean or factor entry a mixture read from bytes may have (latent coordinates
/// are standard normals: a fitted one is within a few tens).
pub const LATENT_BOUND: f64 = 1e6;

/// One Gaussian component of a mixture.
#[derive(Clone, Debug, PartialEq)]
pub struct Component {
    weight: f64,
    mean: Vec<f64>,
    /// lower Cholesky factor of the (widened) covariance, row-major d × d
    chol: Vec<f64>,
    /// −Σ ln L_ii (the density's normalization, less −d/2 ln 2π)
    log_norm: f64,
}

/// −Σ ln L_ii of a lower factor `chol` (row-major d × d).
fn log_norm(chol: &[f64], d: usize) -> f64 {
    -(0..d).map(|a| chol[a * d + a].ln()).sum::<f64>()
}

impl Component {
    fn new(weight: f64, mean: Vec<f64>, chol: Vec<f64>) -> Component {
        let log_norm = log_norm(&chol, mean.len());
        Component { weight, mean, chol, log_norm }
    }

    /// The component's share of the non-defensive proposals.
    pub fn weight(&self) -> f64 {
        self.weight
    }

    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// Lower Cholesky factor of its (widened) covariance, row-major d × d.
    pub fn chol(&self) -> &[f64] {
        &self.chol
    }
}

/// A defensive Gaussian-mixture proposal in d latent dimensions. Built by [`Mixture::fit`]
/// or read by [`Mixture::from_bytes`] (its fields stay consistent with the cached
/// normalizations).
#[derive(Clone, Debug, PartialEq)]
pub struct Mixture {
    dim: usize,
    components: Vec<Component>,
}

/// Buffers of a tile's draws.
pub struct ProposalWork {
    eps: Vec<f64>,
    u: Vec<f64>,
    y: Vec<f64>,
    terms: Vec<f64>,
    pick: Vec<u8>,
}

/// Lower Cholesky factor of a symmetric d × d matrix (row-major, lower triangle read),
/// pivots floored at 1e-300.
pub fn cholesky_lower(cov: &[f64], d: usize) -> Vec<f64> {
    let mut l = vec![0.0; d * d];
    for a in 0..d {
        for b in 0..=a {
            let mut s = cov[a * d + b];
            for k in 0..b {
                s -= l[a * d + k] * l[b * d + k];
            }
            if a == b {
                l[a * d + a] = s.max(1e-300).sqrt();
            } else {
                l[a * d + b] = s / l[b * d + b];
            }
        }
    }
    l
}

/// A Gaussian of the fit (its covariance not yet widened).
#[derive(Clone, Debug)]
struct Gauss {
    weight: f64,
    mean: Vec<f64>,
    chol: Vec<f64>,
    log_norm: f64,
}

impl Gauss {
    fn from_moments(weight: f64, mean: Vec<f64>, mut cov: Vec<f64>) -> Gauss {
        let d = mean.len();
        for a in 0..d {
            cov[a * d + a] += 1e-10 + 1e-6 * cov[a * d + a];
        }
        let chol = cholesky_lower(&cov, d);
        let log_norm = log_norm(&chol, d);
        Gauss { weight, mean, chol, log_norm }
    }

    /// ln N(x; mean, cov) + d/2 ln 2π.
    fn log_density(&self, x: &[f64], y: &mut [f64]) -> f64 {
        let d = self.mean.len();
        let mut q = 0.0;
        for a in 0..d {
            let row = &self.chol[a * d..a * d + a];
            let s = row.iter().zip(&y[..a]).fold(x[a] - self.mean[a], |s, (l, y)| s - l * y);
            y[a] = s / self.chol[a * d + a];
            q += y[a] * y[a];
        }
        self.log_norm - 0.5 * q
    }
}

/// Sums over fixed chunks of rows, in parallel, added in chunk order.
fn chunked_sum(rows: usize, len: usize, f: impl Fn(core::ops::Range<usize>, &mut [f64]) + Sync) -> Vec<f64> {
    let parts: Vec<Vec<f64>> = (0..rows.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut acc = vec![0.0; len];
            f(c * CHUNK..((c + 1) * CHUNK).min(rows), &mut acc);
            acc
        })
        .collect();
    parts.iter().fold(vec![0.0; len], |mut t, p| {
        t.iter_mut().zip(p).for_each(|(a, b)| *a += b);
        t
    })
}

/// A weighted cloud: rows of `z` (d each) with weights `w` summing to 1.
struct Cloud<'a> {
    z: &'a [f64],
    w: &'a [f64],
    d: usize,
}

impl Cloud<'_> {
    fn rows(&self) -> usize {
        self.w.len()
    }

    fn row(&self, i: usize) -> &[f64] {
        &self.z[i * self.d..(i + 1) * self.d]
    }

    /// Weighted mean and covariance (row-major) of the rows, each row's weight times
    /// `resp(i)`; and the total weight.
    fn moments(&self, resp: impl Fn(usize) -> f64 + Sync) -> (f64, Vec<f64>, Vec<f64>) {
        let d = self.d;
        let s1 = chunked_sum(self.rows(), d + 1, |r, acc| {
            for i in r {
                let wi = self.w[i] * resp(i);
                acc[d] += wi;
                acc[..d].iter_mut().zip(self.row(i)).for_each(|(a, x)| *a += wi * x);
            }
        });
        let total = s1[d];
        let mean: Vec<f64> = s1[..d].iter().map(|m| if total > 0.0 { m / total } else { 0.0 }).collect();
        let mut cov = chunked_sum(self.rows(), d * d, |r, acc| {
            for i in r {
                let wi = self.w[i] * resp(i);
                if wi == 0.0 {
                    continue;
                }
                let x = self.row(i);
                for a in 0..d {
                    let da = x[a] - mean[a];
                    for b in 0..=a {
                        acc[a * d + b] += wi * da * (x[b] - mean[b]);
                    }
                }
            }
        });
        cov.iter_mut().for_each(|c| *c = if total > 0.0 { *c / total } else { 0.0 });
        (total, mean, cov)
    }

    /// k-means++ starting means: the first a weighted draw, each next one drawn with
    /// probability ∝ w · (squared distance to the nearest chosen).
    fn seeds(&self, k: usize, rng: &mut LaneRng) -> Vec<Vec<f64>> {
        let mut u = vec![0.0; 8 * k.div_ceil(8).max(1)];
        fill_uniforms(rng, &mut u);
        let mut near = vec![f64::INFINITY; self.rows()];
        let mut out: Vec<Vec<f64>> = Vec::new();
        for &uc in u.iter().take(k) {
            let score: Vec<f64> = self.w.iter().zip(&near).map(|(w, d2)| if out.is_empty() { *w } else { w * d2 }).collect();
            let total: f64 = score.iter().sum();
            let target = uc * total;
            let (mut cum, mut pick) = (0.0, self.rows() - 1);
            for (i, s) in score.iter().enumerate() {
                cum += s;
                if cum > target {
                    pick = i;
                    break;
                }
            }
            let c = self.row(pick).to_vec();
            for (i, d2) in near.iter_mut().enumerate() {
                let e: f64 = self.row(i).iter().zip(&c).map(|(a, b)| (a - b) * (a - b)).sum();
                *d2 = d2.min(e);
            }
            out.push(c);
        }
        out
    }

    /// Responsibilities (row-major, k a row) of `g` for every row, and the weighted log
    /// likelihood Σ w_i ln Σ_c π_c N(z_i; μ_c, Σ_c) (+ d/2 ln 2π).
    fn expect(&self, g: &[Gauss]) -> (Vec<f64>, f64) {
        let (k, d) = (g.len(), self.d);
        let mut resp = vec![0.0; self.rows() * k];
        let lls: Vec<f64> = resp
            .par_chunks_mut(CHUNK * k)
            .enumerate()
            .map(|(c, rc)| {
                let mut y = vec![0.0; d];
                let mut ll = 0.0;
                for (j, r) in rc.chunks_exact_mut(k).enumerate() {
                    let i = c * CHUNK + j;
                    for (rc, gc) in r.iter_mut().zip(g) {
                        *rc = gc.weight.ln() + gc.log_density(self.row(i), &mut y);
                    }
                    let mx = r.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    let s: f64 = r.iter().map(|v| (v - mx).exp()).sum();
                    r.iter_mut().for_each(|v| *v = (*v - mx).exp() / s);
                    ll += self.w[i] * (mx + s.ln());
                }
                ll
            })
            .collect();
        (resp, lls.iter().sum())
    }

    /// Expectation–maximization of a k-component mixture from k-means++ seeds; None when a
    /// component loses its particles. Each starts with the cloud's covariance `cov`. Returns
    /// the mixture and its log likelihood.
    fn em(&self, k: usize, cov: &[f64], rng: &mut LaneRng) -> Option<(Vec<Gauss>, f64)> {
        let mut g: Vec<Gauss> = self.seeds(k, rng).into_iter().map(|m| Gauss::from_moments(1.0 / k as f64, m, cov.to_vec())).collect();
        let mut last = f64::NEG_INFINITY;
        for _ in 0..EM_STEPS {
            let (resp, ll) = self.expect(&g);
            g = (0..k)
                .map(|c| {
                    let (total, mean, cov) = self.moments(|i| resp[i * k + c]);
                    Gauss::from_moments(total, mean, cov)
                })
                .collect();
            if g.iter().any(|c| !(c.weight > 1e-3 && c.log_norm.is_finite())) {
                return None;
            }
            if (ll - last).abs() <= EM_TOL * ll.abs().max(1.0) {
                break;
            }
            last = ll;
        }
        let (_, ll) = self.expect(&g);
        Some((g, ll))
    }
}

impl Mixture {
    /// Fits a mixture to particles `z` (row-major, `dim` a row) of weights `w` (any positive
    /// scale; rows of weight 0 are ignored): 1 to [`MAX_COMPONENTS`] Gaussians, the number with
    /// the least BIC among those the cloud's effective size supports
    /// ([`ROWS_PER_PARAMETER`] a parameter), trying k + 1 only when k lowered the BIC. The
    /// k-means++ seeds draw from a generator keyed by `key`. None when the weights hold no
    /// mass.
    pub fn fit(z: &[f64], w: &[f64], dim: usize, key: u64) -> Option<Mixture> {
        let d = dim;
        let n = w.len();
        if d == 0 || z.len() != n * d {
            return None;
        }
        // the rows that carry weight (finite, positive, at a finite z), then every k-th of them
        let carry: Vec<usize> =
            (0..n).filter(|&i| w[i] > 0.0 && w[i].is_finite() && z[i * d..(i + 1) * d].iter().all(|v| v.is_finite())).collect();
        let stride = carry.len().div_ceil(FIT_ROWS).max(1);
        let rows: Vec<usize> = carry.into_iter().step_by(stride).collect();
        let total: f64 = rows.iter().map(|&i| w[i]).sum();
        if rows.is_empty() || !(total > 0.0) {
            return None;
        }
        let zs: Vec<f64> = rows.iter().flat_map(|&i| z[i * d..(i + 1) * d].iter().copied()).collect();
        let ws: Vec<f64> = rows.iter().map(|&i| w[i] / total).collect();
        let cloud = Cloud { z: &zs, w: &ws, d };
        let ess = 1.0 / ws.iter().map(|v| v * v).sum::<f64>();
        let params = |k: usize| (k - 1) as f64 + k as f64 * (d + d * (d + 1) / 2) as f64;
        let bic = |ll: f64, k: usize| -2.0 * ess * ll + params(k) * ess.ln();
        let (_, mean, cov) = cloud.moments(|_| 1.0);
        let one = vec![Gauss::from_moments(1.0, mean, cov.clone())];
        let (_, ll1) = cloud.expect(&one);
        let mut best = (bic(ll1, 1), one);
        let mut rng = LaneRng::new(key);
        for k in 2..=MAX_COMPONENTS {
            if ess < ROWS_PER_PARAMETER * params(k) {
                break;
            }
            match cloud.em(k, &cov, &mut rng) {
                Some((g, ll)) if bic(ll, k) < best.0 => best = (bic(ll, k), g),
                _ => break,
            }
        }
        let widen = WIDEN.sqrt();
        let components = best.1.into_iter().map(|g| Component::new(g.weight, g.mean, g.chol.iter().map(|v| v * widen).collect())).collect();
        Some(Mixture { dim: d, components })
    }

    /// Latent dimensions.
    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn components(&self) -> &[Component] {
        &self.components
    }

    pub fn work(&self) -> ProposalWork {
        let (d, k) = (self.dim, self.components.len());
        ProposalWork {
            eps: vec![0.0; d * TILE],
            u: vec![0.0; TILE],
            y: vec![0.0; d * TILE],
            terms: vec![0.0; (k + 1) * TILE],
            pick: vec![0; TILE],
        }
    }

    /// Draws a tile: `z` receives [`TILE`] proposals column-major (`z[j·TILE + i]`,
    /// coordinate j of proposal i), `log_ratio` each one's ln N(z; 0, I) − ln q(z). All its
    /// normals are drawn first, then one uniform a proposal that picks the prior (below
    /// [`DEFENSIVE`]) or a component. Lanes in step, compiled for the CPU's instruction set
    /// (every set gives the same bits).
    pub fn draw_tile(&self, rng: &mut LaneRng, w: &mut ProposalWork, z: &mut [f64], log_ratio: &mut [f64]) {
        fill_normals(rng, &mut w.eps);
        fill_uniforms(rng, &mut w.u);
        with_isa!(isa(); q: &Mixture = self, w: &mut ProposalWork = w, z: &mut [f64] = z, out: &mut [f64] = log_ratio => {
            q.place(w, z);
            q.log_ratio(z, w, out)
        })
    }

    /// The tile's proposals from its normals: ε for the lanes that pick the prior, μ_c + L_c ε
    /// for those that pick component c (each component computed for every lane, then
    /// selected).
    #[inline(always)]
    fn place(&self, w: &mut ProposalWork, z: &mut [f64]) {
        let d = self.dim;
        let ProposalWork { eps, u, y, pick, .. } = w;
        for (p, &u) in pick.iter_mut().zip(u.iter()) {
            let mut v = (u - DEFENSIVE) / (1.0 - DEFENSIVE);
            let mut c = self.components.len();
            for (k, comp) in self.components.iter().enumerate() {
                if v < comp.weight {
                    c = k + 1;
                    break;
                }
                v -= comp.weight;
            }
            // 0: the prior; c ≥ 1: component c − 1 (rounding past the last weight: the last)
            *p = if u < DEFENSIVE { 0 } else { c as u8 };
        }
        z[..d * TILE].copy_from_slice(&eps[..d * TILE]);
        let t = &mut y[..TILE];
        for (c, comp) in self.components.iter().enumerate() {
            let label = (c + 1) as u8;
            for a in 0..d {
                t.fill(comp.mean[a]);
                for k in 0..=a {
                    let l = comp.chol[a * d + k];
                    t.iter_mut().zip(&eps[k * TILE..(k + 1) * TILE]).for_each(|(t, e)| *t += l * e);
                }
                let out = &mut z[a * TILE..(a + 1) * TILE];
                for ((o, &t), &p) in out.iter_mut().zip(t.iter()).zip(pick.iter()) {
                    *o = if p == label { t } else { *o };
                }
            }
        }
    }

    /// ln N(z; 0, I) − ln q(z) of a tile of proposals `z` (column-major), lanes in step.
    #[inline(always)]
    fn log_ratio(&self, z: &[f64], w: &mut ProposalWork, out: &mut [f64]) {
        let d = self.dim;
        let ProposalWork { y, terms, .. } = w;
        let half_r2 = &mut terms[..TILE];
        half_r2.fill(0.0);
        for zc in z.chunks_exact(TILE).take(d) {
            half_r2.iter_mut().zip(zc).for_each(|(s, v)| *s += 0.5 * v * v);
        }
        let (first, rest) = terms.split_at_mut(TILE);
        for (c, comp) in self.components.iter().enumerate() {
            let t = &mut rest[c * TILE..(c + 1) * TILE];
            let base = ((1.0 - DEFENSIVE) * comp.weight).ln() + comp.log_norm;
            t.iter_mut().zip(first.iter()).for_each(|(t, h)| *t = base + h);
            for a in 0..d {
                let (done, cur) = y.split_at_mut(a * TILE);
                let ya = &mut cur[..TILE];
                let (mu, inv) = (comp.mean[a], 1.0 / comp.chol[a * d + a]);
                ya.iter_mut().zip(&z[a * TILE..(a + 1) * TILE]).for_each(|(y, x)| *y = x - mu);
                for k in 0..a {
                    let l = comp.chol[a * d + k];
                    ya.iter_mut().zip(&done[k * TILE..(k + 1) * TILE]).for_each(|(y, yk)| *y -= l * yk);
                }
                ya.iter_mut().zip(t.iter_mut()).for_each(|(y, t)| {
                    *y *= inv;
                    *t -= 0.5 * *y * *y;
                });
            }
        }
        // −ln(DEFENSIVE + Σ_c exp(t_c)), as a log-sum-exp, lanes in step
        let ln_def = DEFENSIVE.ln();
        let out = &mut out[..TILE];
        let mx = &mut first[..TILE];
        mx.fill(ln_def);
        for t in rest.chunks_exact(TILE) {
            mx.iter_mut().zip(t).for_each(|(m, &t)| *m = m.max(t));
        }
        out.iter_mut().zip(mx.iter()).for_each(|(o, &m)| *o = exp_clamped(ln_def - m));
        for t in rest.chunks_exact(TILE) {
            out.iter_mut().zip(t).zip(mx.iter()).for_each(|((o, &t), &m)| *o += exp_clamped(t - m));
        }
        out.iter_mut().zip(mx.iter()).for_each(|(o, &m)| *o = -(m + ln_positive(*o)));
    }

    /// The mixture as bytes ([`Self::from_bytes`] reads them back).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer::new(MAGIC);
        w.word(self.dim as u64).word(self.components.len() as u64);
        for c in &self.components {
            w.float(c.weight).floats(&c.mean).floats(&c.chol);
        }
        w.0
    }

    /// Reads [`Self::to_bytes`]; refuses a mixture whose weights are not positive and summing
    /// to 1, whose means and factors are not within ±[`LATENT_BOUND`], or whose factors are not
    /// lower-triangular with a diagonal of at least 10⁻¹⁰⁰.
    pub fn from_bytes(bytes: &[u8]) -> Result<Mixture, DecodeError> {
        let mut r = Reader::new(bytes, MAGIC)?;
        let d = r.count(1 << 12)?;
        let k = r.count(MAX_COMPONENTS)?;
        let mut components = Vec::with_capacity(k);
        for _ in 0..k {
            let weight = r.float()?;
            let (mean, chol) = (r.floats(d)?, r.floats(d * d)?);
            let lower = (0..d).all(|a| chol[a * d + a] >= 1e-100 && (a + 1..d).all(|b| chol[a * d + b] == 0.0));
            if !(weight > 0.0 && lower && mean.iter().chain(&chol).all(|v| v.abs() <= LATENT_BOUND)) {
                return Err(DecodeError::Damaged);
            }
            components.push(Component::new(weight, mean, chol));
        }
        r.finish()?;
        let total: f64 = components.iter().map(|c| c.weight).sum();
        if d == 0 || k == 0 || (total - 1.0).abs() > 1e-9 {
            return Err(DecodeError::Damaged);
        }
        Ok(Mixture { dim: d, components })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mc::rng::splitmix64;

    fn cloud(n: usize, centers: &[(f64, f64, f64)], seed: u64) -> Vec<f64> {
        // rows (x, y): center (cx, cy) with sd s, centers in turn
        let mut rng = LaneRng::new(seed);
        let mut e = vec![0.0; 2 * n.div_ceil(8) * 8];
        fill_normals(&mut rng, &mut e);
        (0..n)
            .flat_map(|i| {
                let (cx, cy, s) = centers[i % centers.len()];
                [cx + s * e[2 * i], cy + s * e[2 * i + 1]]
            })
            .collect()
    }

    /// The density ratio of a tile is the mixture's density computed directly, and the
    /// draws follow it: the mean of N(z; 0, I)/q(z) over draws is 1.
    #[test]
    fn log_ratios_are_the_mixtures_density_and_average_to_one() {
        let z = cloud(6000, &[(1.5, -0.5, 0.3), (-1.0, 0.8, 0.2)], 3);
        let q = Mixture::fit(&z, &vec![1.0; 6000], 2, 11).unwrap();
        assert_eq!(q.components.len(), 2, "two separated clusters");
        let mut w = q.work();
        let (mut zt, mut lr) = (vec![0.0; 2 * TILE], vec![0.0; TILE]);
        let mut rng = LaneRng::new(splitmix64(5));
        let (mut sum, mut count) = (0.0, 0);
        for t in 0..400 {
            q.draw_tile(&mut rng, &mut w, &mut zt, &mut lr);
            for i in 0..TILE {
                let x = [zt[i], zt[TILE + i]];
                let dens = |c: &Component| {
                    let mut y = [0.0; 2];
                    let g = Gauss { weight: c.weight, mean: c.mean.clone(), chol: c.chol.clone(), log_norm: c.log_norm };
                    g.log_density(&x, &mut y).exp()
                };
                let p0 = (-0.5 * (x[0] * x[0] + x[1] * x[1])).exp();
                let qd = DEFENSIVE * p0 + (1.0 - DEFENSIVE) * q.components.iter().map(|c| c.weight * dens(c)).sum::<f64>();
                if t == 0 {
                    assert!((lr[i] - (p0 / qd).ln()).abs() < 1e-12, "{} against {}", lr[i], (p0 / qd).ln());
                }
                sum += lr[i].exp();
                count += 1;
            }
        }
        let mean = sum / count as f64;
        assert!((mean - 1.0).abs() < 0.03, "mean density ratio {mean}");
    }

    /// One Gaussian cloud gets one component with its moments (times WIDEN).
    #[test]
    fn a_gaussian_cloud_is_one_component_with_its_moments() {
        let z = cloud(8000, &[(0.7, -0.2, 0.5)], 9);
        let q = Mixture::fit(&z, &vec![1.0; 8000], 2, 1).unwrap();
        assert_eq!(q.components.len(), 1);
        let c = &q.components[0];
        assert!((c.mean[0] - 0.7).abs() < 0.03 && (c.mean[1] + 0.2).abs() < 0.03, "{:?}", c.mean);
        let sd = c.chol[0] / WIDEN.sqrt();
        assert!((sd - 0.5).abs() < 0.02, "{sd}");
    }

    /// The fit is the same for any thread count, and the bytes read back to the same mixture.
    #[test]
    fn fit_is_deterministic_and_round_trips() {
        let z = cloud(20_000, &[(1.0, 0.0, 0.4), (-1.0, 0.5, 0.3), (0.0, -1.5, 0.2)], 4);
        let w: Vec<f64> = (0..20_000).map(|i| 1.0 + (i % 7) as f64).collect();
        let fit = |t| crate::batch::install(Some(t), || Mixture::fit(&z, &w, 2, 8).unwrap()).unwrap();
        let (a, b) = (fit(1), fit(2));
        assert_eq!(a.to_bytes(), b.to_bytes());
        assert_eq!(Mixture::from_bytes(&a.to_bytes()).unwrap(), a);
        // an entry above the first component's diagonal (row 0, column 1) made non-zero
        let mut bad = a.to_bytes();
        let at = MAGIC.len() + 8 * (2 + 1 + 2 + 1);
        bad[at..at + 8].copy_from_slice(&0.5f64.to_le_bytes());
        assert_eq!(Mixture::from_bytes(&bad), Err(DecodeError::Damaged));
        assert_eq!(Mixture::from_bytes(&a.to_bytes()[..at]), Err(DecodeError::Truncated));
    }
}
