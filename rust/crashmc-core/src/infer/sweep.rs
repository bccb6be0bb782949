//! Metropolis sweeps: one random-walk step of every particle at a temperature, tile by tile,
//! with per-thread buffers kept across calls; [`Mover`] is a worker's side of a distributed
//! sweep.

use std::sync::Mutex;

use rayon::prelude::*;

use crate::infer::evidence::Buffers;
use crate::infer::problem::Problem;
use crate::mc::rng::{fill_normals, fill_uniforms, splitmix64, LaneRng};
use crate::mc::{StudyError, TILE};

/// A move's buffers: the evaluation's, and the proposals, their normals and uniforms.
pub(crate) struct Work {
    b: Buffers,
    zp: Vec<f64>,
    eps: Vec<f64>,
    u: Vec<f64>,
}

/// Per-thread [`Work`] kept across calls: on this kind of machine freshly allocated pages
/// cost more than the evaluations that fill them. Indexed by the rayon thread; a clone
/// starts empty.
#[derive(Default)]
pub(crate) struct Pool(Vec<Mutex<Option<Work>>>);

impl Clone for Pool {
    fn clone(&self) -> Self {
        Pool::default()
    }
}

impl std::fmt::Debug for Pool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Pool({} threads)", self.0.len())
    }
}

impl Pool {
    /// Makes room for every thread of the current rayon pool.
    pub(crate) fn fit(&mut self) {
        let n = rayon::current_num_threads().max(1);
        while self.0.len() < n {
            self.0.push(Mutex::new(None));
        }
    }

    /// Runs `f` with this thread's work buffers.
    fn with<R>(&self, problem: &Problem, f: impl FnOnce(&mut Work) -> R) -> R {
        let k = rayon::current_thread_index().unwrap_or(0) % self.0.len().max(1);
        let mut slot = self.0[k].lock().unwrap_or_else(|e| e.into_inner());
        let d = problem.dim();
        let w = slot.get_or_insert_with(|| Work {
            b: problem.buffers(),
            zp: vec![0.0; TILE * d],
            eps: vec![0.0; TILE * d],
            u: vec![0.0; TILE],
        });
        f(w)
    }
}

/// One Metropolis sweep's parameters (all a tile's moves depend on, beside its particles).
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// keys the tiles' random streams: tile t draws from splitmix64(key ^ t)
    pub key: u64,
    pub beta: f64,
    pub scale: f64,
    /// lower Cholesky factor of the proposal covariance, row-major d × d
    pub chol: Vec<f64>,
}

impl Problem {
    /// One random-walk Metropolis step on π_β(z) ∝ N(z; 0, I) L(z)^β of each particle in `z`
    /// and `rec` (whole tiles, the first being tile `first_tile` of the particle system),
    /// proposals z' = z + scale · L ε; tiles in parallel. Each tile's draws depend only on
    /// (key, its index), so any split of the tiles over calls, threads or machines gives the
    /// same bits. Returns the number of accepted proposals.
    pub(crate) fn sweep_tiles(&self, sweep: &Sweep, first_tile: usize, z: &mut [f64], rec: &mut [f64], pool: &Pool) -> usize {
        let (d, r, at) = (self.dim(), self.record_len(), self.ll_at());
        if d == 0 {
            return 0;
        }
        let Sweep { key, beta, scale, ref chol } = *sweep;
        let accepted: Vec<usize> = z
            .par_chunks_mut(TILE * d)
            .zip(rec.par_chunks_mut(TILE * r))
            .enumerate()
            .map(|(t, (zt, rt))| {
                pool.with(self, |w| {
                    let Work { b, zp, eps, u } = w;
                    let m = rt.len() / r;
                    let mut rng = LaneRng::new(splitmix64(key ^ (first_tile + t) as u64));
                    fill_normals(&mut rng, eps);
                    fill_uniforms(&mut rng, u);
                    for ((zo, zn), e) in zt.chunks_exact(d).zip(zp.chunks_exact_mut(d)).zip(eps.chunks_exact(d)) {
                        for (a, (x, lrow)) in zn.iter_mut().zip(chol.chunks_exact(d)).enumerate() {
                            let s: f64 = lrow[..=a].iter().zip(&e[..=a]).map(|(p, q)| p * q).sum();
                            *x = zo[a] + scale * s;
                        }
                    }
                    self.evaluate_tile(&zp[..m * d], m, b);
                    let mut acc = 0;
                    for i in 0..m {
                        let (zo, zn) = (&mut zt[i * d..(i + 1) * d], &zp[i * d..(i + 1) * d]);
                        let prior = 0.5 * zo.iter().zip(zn).map(|(o, n)| (o - n) * (o + n)).sum::<f64>();
                        let (llo, lln) = (rt[i * r + at], b.ll[i]);
                        let log_ratio = prior + if lln == f64::NEG_INFINITY { f64::NEG_INFINITY } else { beta * (lln - llo) };
                        if log_ratio >= 0.0 || u[i].ln() < log_ratio {
                            zo.copy_from_slice(zn);
                            self.write_record(b, i, &mut rt[i * r..(i + 1) * r]);
                            acc += 1;
                        }
                    }
                    acc
                })
            })
            .collect();
        accepted.iter().sum()
    }
}

/// A [`Problem`] with its own per-thread buffers: a worker's side of a distributed sweep.
#[derive(Clone, Debug)]
pub struct Mover {
    pub problem: Problem,
    pool: Pool,
}

impl Mover {
    pub fn new(problem: Problem) -> Mover {
        Mover { problem, pool: Pool::default() }
    }

    /// [`Problem::sweep_tiles`] on particles `z`, `rec` starting at tile `first_tile`, on the
    /// current rayon pool. `z` and `rec` must hold whole tiles but for the system's last; a
    /// sweep of another dimension or with β outside [0, 1] or a scale that is not positive is
    /// refused.
    pub fn sweep(&mut self, sweep: &Sweep, first_tile: usize, z: &mut [f64], rec: &mut [f64]) -> Result<usize, StudyError> {
        let (d, r) = (self.problem.dim(), self.problem.record_len());
        if sweep.chol.len() != d * d || !sweep.chol.iter().all(|v| v.is_finite()) {
            return Err(StudyError::option("sweep", format!("its Cholesky factor must hold {d} x {d} finite values")));
        }
        if !((0.0..=1.0).contains(&sweep.beta) && sweep.scale.is_finite() && sweep.scale > 0.0) {
            return Err(StudyError::option("sweep", "needs beta in [0, 1] and a finite scale > 0"));
        }
        if d == 0 || !z.len().is_multiple_of(d) || !rec.len().is_multiple_of(r) || z.len() / d != rec.len() / r {
            return Err(StudyError::option("rec", "must hold the same particles as z"));
        }
        self.pool.fit();
        Ok(self.problem.sweep_tiles(sweep, first_tile, z, rec, &self.pool))
    }
}
