//! The tempered particle system (§13): islands of particles tempered from the prior to the
//! posterior, resampled and moved by Metropolis sweeps whose proposal is the cloud's
//! covariance.

use rayon::prelude::*;

use crate::infer::problem::Problem;
use crate::infer::proposal::{cholesky_lower, Mixture};
use crate::infer::sweep::{Pool, Sweep};
use crate::infer::temper::{plan_stage, Schedule, TARGET_ESS};
use crate::mc::rng::{fill_normals, fill_uniforms, splitmix64, LaneRng};
use crate::mc::{StudyError, TILE};

/// Salt of the proposal fit's generator.
const FIT_SALT: u64 = 0x0F17_0F17_5A17_0003;

/// A sum over one island's (weights, latent rows) into an accumulator.
type IslandSum<'a> = dyn Fn(&[f64], &[f64], &mut [f64]) + Sync + 'a;

/// log Σ exp(x) (−∞ for no finite term).
pub fn log_sum_exp(x: impl Iterator<Item = f64> + Clone) -> f64 {
    let mx = x.clone().fold(f64::NEG_INFINITY, f64::max);
    if mx == f64::NEG_INFINITY {
        return mx;
    }
    mx + x.map(|v| (v - mx).exp()).sum::<f64>().ln()
}

/// A tempered particle system (§13, docs/reconstruction.md).
#[derive(Clone, Debug)]
pub struct Smc {
    pub problem: Problem,
    pub particles: usize,
    pub islands: usize,
    pub seed: u64,
    /// latent coordinates, row-major
    pub z: Vec<f64>,
    /// records ([`Problem::record_len`] a row)
    pub rec: Vec<f64>,
    /// log weights, normalized within each island (log Σ_island exp = 0)
    pub logw: Vec<f64>,
    pub beta: f64,
    /// per island, log of its estimate of Z_β
    pub log_z: Vec<f64>,
    /// model evaluations so far
    pub evals: u64,
    /// calls that drew random numbers (keys the streams)
    pub(crate) calls: u64,
    /// random-walk scale (a multiple of the cloud's covariance Cholesky factor)
    pub scale: f64,
    pub stages: u32,
    /// the tempering schedule so far ([`crate::infer::temper`])
    pub schedule: Schedule,
    /// buffers kept across calls: per-thread work, and the resampling's targets
    pool: Pool,
    spare_z: Vec<f64>,
    spare_rec: Vec<f64>,
}

impl Smc {
    /// Draws `particles` (a multiple of `islands`) from the prior and evaluates them.
    /// Errors name the argument that breaks the rule.
    pub fn new(problem: Problem, particles: usize, islands: usize, seed: u64) -> Result<Smc, StudyError> {
        if particles == 0 {
            return Err(StudyError::option("particles", "must be > 0"));
        }
        if islands == 0 || !particles.is_multiple_of(islands) {
            return Err(StudyError::option("islands", format!("must divide particles ({particles}) into equal islands, got {islands}")));
        }
        let d = problem.dim();
        let r = problem.record_len();
        let mut smc = Smc {
            particles,
            islands,
            seed,
            z: vec![0.0; particles * d],
            rec: vec![f64::NAN; particles * r],
            logw: vec![-((particles / islands) as f64).ln(); particles],
            beta: 0.0,
            log_z: vec![0.0; islands],
            evals: 0,
            calls: 0,
            scale: 2.38 / (d.max(1) as f64).sqrt(),
            stages: 0,
            schedule: Schedule::default(),
            problem,
            pool: Pool::default(),
            spare_z: Vec::new(),
            spare_rec: Vec::new(),
        };
        let key = smc.next_key();
        smc.z.par_chunks_mut(TILE * d.max(1)).enumerate().for_each(|(t, zt)| {
            let mut rng = LaneRng::new(splitmix64(key ^ t as u64));
            let mut buf = vec![0.0; (zt.len()).div_ceil(8) * 8];
            fill_normals(&mut rng, &mut buf);
            zt.copy_from_slice(&buf[..zt.len()]);
        });
        let (z, mut rec) = (std::mem::take(&mut smc.z), std::mem::take(&mut smc.rec));
        smc.problem.evaluate(&z, &mut rec);
        (smc.z, smc.rec) = (z, rec);
        smc.evals += particles as u64;
        // β = 0: the prior restricted to admitted samples with a finite likelihood
        let at = smc.problem.ll_at();
        let finite: Vec<f64> =
            (0..particles).map(|i| if smc.rec[i * r + at] > f64::NEG_INFINITY { 0.0 } else { f64::NEG_INFINITY }).collect();
        smc.apply_increment(&finite);
        Ok(smc)
    }

    fn next_key(&mut self) -> u64 {
        self.calls += 1;
        splitmix64(splitmix64(self.seed) ^ splitmix64(self.calls.wrapping_mul(0x9E37_79B9_7F4A_7C15)))
    }

    fn island_len(&self) -> usize {
        self.particles / self.islands
    }

    /// Log-likelihood (all items) of particle `i`.
    pub fn ll(&self, i: usize) -> f64 {
        self.rec[i * self.problem.record_len() + self.problem.ll_at()]
    }

    /// Adds log incremental weights `inc` to the weights, normalizes each island and adds
    /// each island's log mean increment to its log Z (islands in parallel, each summed in
    /// particle order).
    fn apply_increment(&mut self, inc: &[f64]) {
        let n = self.island_len();
        let lses: Vec<f64> = self
            .logw
            .par_chunks_mut(n)
            .zip(inc.par_chunks(n))
            .map(|(lw, inc)| {
                lw.iter_mut().zip(inc).for_each(|(w, i)| *w += i);
                let lse = log_sum_exp(lw.iter().copied());
                lw.iter_mut().for_each(|w| *w = if lse.is_finite() { *w - lse } else { f64::NEG_INFINITY });
                lse
            })
            .collect();
        self.log_z.iter_mut().zip(lses).for_each(|(z, l)| *z += l);
    }

    /// The particles' records with each residual slot turned into its predictive CDF value
    /// ([`crate::infer::ITEM_SLOTS`]).
    pub fn records(&self) -> Vec<f64> {
        let mut rec = self.rec.clone();
        self.problem.finish_records(&mut rec);
        rec
    }

    /// Mean over islands of ESS / island size of the weights after tempering to `beta`.
    pub fn ess_fraction_at(&self, beta: f64) -> f64 {
        let ll: Vec<f64> = (0..self.particles).map(|i| self.ll(i)).collect();
        self.ess_fraction_with(&ll, beta)
    }

    /// [`Self::ess_fraction_at`] with the log-likelihoods `ll` given: islands in parallel,
    /// summed in island order (the same bits for any thread count).
    fn ess_fraction_with(&self, ll: &[f64], beta: f64) -> f64 {
        let n = self.island_len();
        let db = beta - self.beta;
        let fractions: Vec<f64> = (0..self.islands)
            .into_par_iter()
            .map(|g| {
                let range = g * n..(g + 1) * n;
                let lw = |i: usize| self.logw[i] + if db > 0.0 { db * ll[i] } else { 0.0 };
                let mx = range.clone().map(lw).fold(f64::NEG_INFINITY, f64::max);
                if mx == f64::NEG_INFINITY {
                    return 0.0;
                }
                let (s, s2) = range.map(|i| (lw(i) - mx).exp()).fold((0.0, 0.0), |(a, b), w| (a + w, b + w * w));
                s * s / s2 / n as f64
            })
            .collect();
        fractions.iter().sum::<f64>() / self.islands as f64
    }

    /// The largest β in (current β, 1] whose incremental weights keep [`Self::ess_fraction_at`]
    /// at `target`: bisection until the bracket is within 0.1 % of the step (at most 50
    /// halvings); 1 if it keeps it at β = 1.
    pub fn next_beta(&self, target: f64) -> f64 {
        let ll: Vec<f64> = (0..self.particles).map(|i| self.ll(i)).collect();
        if self.ess_fraction_with(&ll, 1.0) >= target {
            return 1.0;
        }
        let (mut lo, mut hi) = (self.beta, 1.0);
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            if self.ess_fraction_with(&ll, mid) >= target {
                lo = mid;
            } else {
                hi = mid;
            }
            if lo > self.beta && hi - lo <= 1e-3 * (lo - self.beta) {
                break;
            }
        }
        // at least a tiny step, so tempering always advances
        lo.max(self.beta + 1e-12 * (1.0 - self.beta)).min(1.0)
    }

    /// Tempers to `beta`: weights × L^(β - β_old), log Z updated.
    pub fn reweight(&mut self, beta: f64) {
        let db = beta - self.beta;
        let inc: Vec<f64> = (0..self.particles).map(|i| if db > 0.0 { db * self.ll(i) } else { 0.0 }).collect();
        self.apply_increment(&inc);
        self.beta = beta;
        self.stages += 1;
    }

    /// Systematic resampling within each island (one uniform per island); weights equal after.
    pub fn resample(&mut self) {
        let n = self.island_len();
        let key = self.next_key();
        let mut rng = LaneRng::new(key);
        let mut u = vec![0.0; self.islands.div_ceil(8) * 8];
        fill_uniforms(&mut rng, &mut u);
        let logw = &self.logw;
        // the source of each particle, islands in parallel
        let sources: Vec<Vec<usize>> = (0..self.islands)
            .into_par_iter()
            .map(|g| {
                let base = g * n;
                let w: Vec<f64> = logw[base..base + n].iter().map(|v| v.exp()).collect();
                let (mut cum, mut j) = (0.0, 0);
                (0..n)
                    .map(|k| {
                        let target = (k as f64 + u[g]) / n as f64;
                        while j < n - 1 && cum + w[j] < target {
                            cum += w[j];
                            j += 1;
                        }
                        // skip zero-weight particles at the end of the cumulative sum (where
                        // rounding leaves it short of the last targets), forwards, then back
                        // to the last particle with weight
                        while j < n - 1 && logw[base + j] == f64::NEG_INFINITY {
                            j += 1;
                        }
                        let mut i = j;
                        while i > 0 && logw[base + i] == f64::NEG_INFINITY {
                            i -= 1;
                        }
                        base + i
                    })
                    .collect()
            })
            .collect();
        let src: Vec<usize> = sources.concat();
        fn gather(from: &[f64], to: &mut Vec<f64>, width: usize, src: &[usize]) {
            to.resize(from.len(), 0.0);
            if width > 0 {
                to.par_chunks_mut(width).zip(src).for_each(|(row, &i)| row.copy_from_slice(&from[i * width..(i + 1) * width]));
            }
        }
        let (d, r) = (self.problem.dim(), self.problem.record_len());
        gather(&self.z, &mut self.spare_z, d, &src);
        gather(&self.rec, &mut self.spare_rec, r, &src);
        std::mem::swap(&mut self.z, &mut self.spare_z);
        std::mem::swap(&mut self.rec, &mut self.spare_rec);
        let lw = -(n as f64).ln();
        self.logw.iter_mut().for_each(|w| *w = lw);
    }

    /// Lower Cholesky factor of the weighted covariance of the particles' z (with a small
    /// ridge), row-major d × d. The sums run per island in parallel, then in island order.
    pub fn cloud_cholesky(&self) -> Vec<f64> {
        let (d, n) = (self.problem.dim(), self.island_len());
        let w: Vec<f64> = self.weights();
        let islands = |f: &IslandSum<'_>, len: usize| -> Vec<f64> {
            let parts: Vec<Vec<f64>> = (0..self.islands)
                .into_par_iter()
                .map(|g| {
                    let mut acc = vec![0.0; len];
                    f(&w[g * n..(g + 1) * n], &self.z[g * n * d..(g + 1) * n * d], &mut acc);
                    acc
                })
                .collect();
            parts.iter().fold(vec![0.0; len], |mut t, p| {
                t.iter_mut().zip(p).for_each(|(a, b)| *a += b);
                t
            })
        };
        let mean = islands(
            &|w, z, m| {
                for (wi, zi) in w.iter().zip(z.chunks_exact(d)) {
                    m.iter_mut().zip(zi).for_each(|(m, v)| *m += wi * v);
                }
            },
            d,
        );
        let mut cov = islands(
            &|w, z, cov| {
                for (&wi, zi) in w.iter().zip(z.chunks_exact(d)) {
                    if wi == 0.0 {
                        continue;
                    }
                    for a in 0..d {
                        let da = zi[a] - mean[a];
                        for b in 0..=a {
                            cov[a * d + b] += wi * da * (zi[b] - mean[b]);
                        }
                    }
                }
            },
            d * d,
        );
        for a in 0..d {
            cov[a * d + a] += 1e-10 + 1e-6 * cov[a * d + a];
        }
        cholesky_lower(&cov, d)
    }

    /// A defensive mixture ([`Mixture::fit`]) fitted to the weighted particles; None when
    /// they hold no weight or there is no latent coordinate. Its k-means++ start draws from a
    /// generator keyed by the seed alone, so fitting changes no later draw.
    pub fn fit_proposal(&self) -> Option<Mixture> {
        Mixture::fit(&self.z, &self.weights(), self.problem.dim(), splitmix64(splitmix64(self.seed) ^ FIT_SALT))
    }

    /// Normalized weights over all particles: island weights ∝ Z_island.
    pub fn weights(&self) -> Vec<f64> {
        let n = self.island_len();
        let lse = log_sum_exp(self.log_z.iter().copied());
        let mut w = vec![0.0; self.particles];
        for g in 0..self.islands {
            let wg = if lse.is_finite() { (self.log_z[g] - lse).exp() } else { 1.0 / self.islands as f64 };
            for (wi, lw) in w[g * n..(g + 1) * n].iter_mut().zip(&self.logw[g * n..(g + 1) * n]) {
                *wi = wg * lw.exp();
            }
        }
        w
    }

    /// `k` random-walk Metropolis sweeps of every particle at the current β
    /// ([`Self::begin_sweep`], [`Problem::sweep_tiles`], [`Self::end_sweep`]). Returns the
    /// mean acceptance rate.
    pub fn moves(&mut self, k: usize) -> f64 {
        if self.problem.dim() == 0 || k == 0 {
            return 0.0;
        }
        let mut total = 0.0;
        for _ in 0..k {
            let sweep = self.begin_sweep();
            self.pool.fit();
            let accepted = self.problem.sweep_tiles(&sweep, 0, &mut self.z, &mut self.rec, &self.pool);
            total += self.end_sweep(accepted);
        }
        total / k as f64
    }

    /// Starts the next stage of a run of about `n` model evaluations (the rules of
    /// [`crate::infer::temper`]): the next β (one that keeps [`TARGET_ESS`], or 1 when the
    /// budget cannot pay for the stage's sweeps), the reweighting, and below β = 1 the
    /// resampling. Returns the sweeps the stage makes (0 once β = 1: the system is then a
    /// posterior).
    pub fn begin_stage(&mut self, n: u64) -> usize {
        if self.beta >= 1.0 {
            return 0;
        }
        let remaining = i128::from(n) - i128::from(self.evals);
        let stage = plan_stage(self.next_beta(TARGET_ESS), self.schedule.last_acceptance(), remaining, self.particles as i128);
        self.schedule.budget_exhausted |= stage.exhausted;
        self.reweight(stage.beta);
        self.schedule.betas.push(stage.beta);
        if stage.beta >= 1.0 {
            return 0;
        }
        self.resample();
        stage.moves
    }

    /// Books a stage whose sweeps had acceptance rates `rates` (in order).
    pub fn end_stage(&mut self, rates: &[f64]) {
        let acc = rates.iter().fold(0.0, |s, r| s + r) / rates.len().max(1) as f64;
        self.schedule.acceptance.push(acc);
        self.schedule.moves.push(rates.len());
    }

    /// The next sweep's parameters: its random-stream key, β, the scale and the cloud's
    /// Cholesky factor.
    pub fn begin_sweep(&mut self) -> Sweep {
        Sweep { key: self.next_key(), beta: self.beta, scale: self.scale, chol: self.cloud_cholesky() }
    }

    /// Books a sweep of all particles that accepted `accepted` proposals, and adapts the scale
    /// towards an acceptance rate of about 0.25 (× exp(1.5 (rate − 0.25)), in [0.5, 2]).
    /// Returns the acceptance rate.
    pub fn end_sweep(&mut self, accepted: usize) -> f64 {
        self.evals += self.particles as u64;
        let rate = accepted as f64 / self.particles as f64;
        self.scale *= (rate - 0.25).mul_add(1.5, 0.0).exp().clamp(0.5, 2.0);
        rate
    }

    /// ESS (Σw)²/Σw² of the combined weights.
    pub fn ess(&self) -> f64 {
        let w = self.weights();
        let (s, s2) = w.iter().fold((0.0, 0.0), |(a, b), &v| (a + v, b + v * v));
        if s2 > 0.0 {
            s * s / s2
        } else {
            0.0
        }
    }
}

/// ESS of weights given as logs.
pub fn ess_of_log(lw: &[f64]) -> f64 {
    let mx = lw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if mx == f64::NEG_INFINITY {
        return 0.0;
    }
    let (s, s2) = lw.iter().fold((0.0, 0.0), |(a, b), &v| {
        let w = (v - mx).exp();
        (a + w, b + w * w)
    });
    s * s / s2
}
