//! Bindings of the reconstruction engine (`crashmc_core::infer`, §13): `InferRun`, a tempered
//! particle system built from plain descriptions of the study, the evidence inputs and the
//! items (checked by `crashmc.infer`), driven a call at a time by the Python layer so that
//! Ctrl-C acts between calls.

use crashmc_core::crush::Face;
use crashmc_core::energy;
use crashmc_core::infer::{Column, Item, Mover, Problem, Smc, Sweep as CoreSweep};
use crashmc_core::mc::{Dist, Model, PairMap, PairSpec, ProfileSpec, Sampler, Study, StudyError};
use crashmc_core::momentum;
use crashmc_core::Status;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyReadwriteArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::run_detached;

/// A distribution as (kind, parameters), the keys of `crashmc.mc.distributions`.
type DistDesc = (String, Vec<f64>);
/// (a, b, first, second, rho, map kind, mass, width)
type PairDesc = (String, String, DistDesc, DistDesc, f64, String, f64, f64);
/// (mean, sd, offset_sd, clip_zero)
type ProfileDesc = (Vec<f64>, Vec<f64>, f64, bool);
/// (kind, indices, parameters, faces)
type ItemDesc = (String, Vec<i64>, Vec<f64>, Vec<String>);

fn rows<'py>(py: Python<'py>, data: &[f64], width: usize, start: usize, end: usize, n: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
    if start > end || end > n {
        return Err(pyo3::exceptions::PyValueError::new_err(format!("rows [{start}, {end}) out of [0, {n})")));
    }
    Array2::from_shape_vec((end - start, width), data[start * width..end * width].to_vec())
        .map(|a| a.into_pyarray(py))
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
}

fn input_error(py: Python<'_>, arg: String, rule: String) -> PyErr {
    let make = || -> PyResult<PyErr> {
        let cls = py.import("crashmc.errors")?.getattr("InputError")?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("show_value", false)?;
        Ok(PyErr::from_value(cls.call((arg, rule), Some(&kwargs))?))
    };
    make().unwrap_or_else(|err| err)
}

fn study_error(py: Python<'_>, e: StudyError) -> PyErr {
    input_error(py, e.arg().to_string(), e.rule().to_string())
}

fn dist(d: &DistDesc) -> Result<Dist, StudyError> {
    let p = &d.1;
    let need = |k: usize| if p.len() == k { Ok(()) } else { Err(StudyError::option("inputs", format!("{} takes {k} parameters", d.0))) };
    Ok(match d.0.as_str() {
        "const" => {
            need(1)?;
            Dist::Const(p[0])
        }
        "normal" => {
            need(2)?;
            Dist::Normal { mean: p[0], sd: p[1] }
        }
        "truncnormal" => {
            need(4)?;
            Dist::truncated_normal(p[0], p[1], p[2], p[3])
        }
        "uniform" => {
            need(2)?;
            Dist::Uniform { lo: p[0], hi: p[1] }
        }
        "triangular" => {
            need(3)?;
            Dist::Triangular { lo: p[0], mode: p[1], hi: p[2] }
        }
        "lognormal" => {
            need(2)?;
            Dist::LogNormal { mu: p[0], sigma: p[1] }
        }
        "empirical" => {
            let mut sorted = p.clone();
            sorted.sort_by(f64::total_cmp);
            Dist::Empirical { sorted }
        }
        other => return Err(StudyError::option("inputs", format!("unknown distribution kind {other:?}"))),
    })
}

fn pairs(names: &[&str], descs: &[PairDesc]) -> Result<Vec<PairSpec>, StudyError> {
    descs
        .iter()
        .map(|(a, b, first, second, rho, map, mass, width)| {
            let index = |n: &str| names.iter().position(|x| *x == n).ok_or_else(|| StudyError::input(n.to_string(), "is not an input"));
            let map = match map.as_str() {
                "identity" => PairMap::Identity,
                "barrier" => PairMap::Barrier { mass: *mass, width: *width },
                "energy_line" => PairMap::EnergyLine,
                other => return Err(StudyError::option("pairs", format!("unknown pair map {other:?}"))),
            };
            Ok(PairSpec { a: index(a)?, b: index(b)?, first: dist(first)?, second: dist(second)?, rho: *rho, map })
        })
        .collect()
}

fn profiles(descs: &[ProfileDesc]) -> Vec<ProfileSpec> {
    descs
        .iter()
        .map(|(mean, sd, offset_sd, clip_zero)| ProfileSpec {
            mean: mean.clone(),
            sd: sd.clone(),
            offset_sd: *offset_sd,
            clip_zero: *clip_zero,
        })
        .collect()
}

fn face(s: &str) -> Result<Face, StudyError> {
    Face::parse(s).ok_or_else(|| StudyError::option("face", format!("must be front, right, rear or left, got {s:?}")))
}

fn model(kind: &str, mode: &str, faces: &[String]) -> Result<Model, StudyError> {
    Ok(match kind {
        "momentum" => Model::Momentum(match mode {
            "mu" => momentum::RatioMode::Absolute,
            "mu_max" => momentum::RatioMode::FrictionLimit,
            _ => momentum::RatioMode::FractionOfCritical,
        }),
        "energy" => Model::Energy(if mode == "sideswipe" { energy::Contact::Sideswipe } else { energy::Contact::Pinned }),
        "crash3" => {
            if faces.len() != 2 {
                return Err(StudyError::option("faces", "crash3 needs two faces"));
            }
            Model::Crash3 { face1: face(&faces[0])?, face2: face(&faces[1])? }
        }
        other => return Err(StudyError::option("model", format!("unknown model {other:?}"))),
    })
}

fn idx(v: &[i64], k: usize) -> Result<usize, StudyError> {
    v.get(k).and_then(|&x| usize::try_from(x).ok()).ok_or_else(|| StudyError::option("evidence", "malformed item indices"))
}

fn column(v: &[i64]) -> Result<Column, StudyError> {
    let k = idx(v, 1)?;
    Ok(match v.first() {
        Some(0) => Column::Input(k),
        Some(1) => Column::Output(k),
        Some(2) => Column::Aux(k),
        _ => return Err(StudyError::option("evidence", "malformed column")),
    })
}

fn item(d: &ItemDesc) -> Result<Item, StudyError> {
    let (kind, i, p, faces) = d;
    let par = |k: usize| p.get(k).copied().ok_or_else(|| StudyError::option("evidence", "malformed item parameters"));
    Ok(match kind.as_str() {
        "observe" => Item::Observe { col: column(i)?, value: par(0)?, sd: par(1)? },
        "bounds" => Item::Bounds { col: column(i)?, lo: par(0)?, hi: par(1)? },
        "runout" => Item::RunOut {
            vx: idx(i, 0)?,
            vy: idx(i, 1)?,
            distance: idx(i, 2)?,
            drag: idx(i, 3)?,
            direction: par(0)?,
            direction_sd: par(1)?,
            speed_sd: par(2)?,
        },
        "crush_energy" => Item::CrushEnergy {
            energy_loss: idx(i, 0)?,
            pdof: idx(i, 1)?,
            theta: idx(i, 2)?,
            a: [idx(i, 3)?, idx(i, 5)?],
            b: [idx(i, 4)?, idx(i, 6)?],
            profiles: [idx(i, 7)?, idx(i, 8)?, idx(i, 9)?, idx(i, 10)?],
            faces: [face(faces.first().map_or("front", |s| s.as_str()))?, face(faces.get(1).map_or("front", |s| s.as_str()))?],
            rel_sd: par(0)?,
        },
        other => return Err(StudyError::option("evidence", format!("unknown item kind {other:?}"))),
    })
}

/// A validated reconstruction problem (study, evidence inputs, items): what a particle system
/// is built on, and what a worker of a distributed sweep moves particles with.
#[pyclass(module = "crashmc._core")]
pub struct InferProblem {
    inner: Mover,
}

#[pymethods]
impl InferProblem {
    /// `inputs` holds one distribution per model input, in the model's input order (a
    /// placeholder constant for a paired input); `aux_*` describe the evidence inputs the
    /// same way.
    #[new]
    #[pyo3(signature = (model, mode, faces, inputs, pairs_, profiles_, aux_names, aux_inputs, aux_pairs, aux_profile_names, aux_profiles, items, accept))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        model: String,
        mode: String,
        faces: Vec<String>,
        inputs: Vec<DistDesc>,
        pairs_: Vec<PairDesc>,
        profiles_: Vec<ProfileDesc>,
        aux_names: Vec<String>,
        aux_inputs: Vec<DistDesc>,
        aux_pairs: Vec<PairDesc>,
        aux_profile_names: Vec<String>,
        aux_profiles: Vec<ProfileDesc>,
        items: Vec<ItemDesc>,
        accept: Vec<u8>,
    ) -> PyResult<Self> {
        let built = (|| -> Result<Problem, StudyError> {
            let m = self::model(&model, &mode, &faces)?;
            let names = m.input_names();
            let scalars = inputs.iter().map(dist).collect::<Result<Vec<_>, _>>()?;
            let mut acc = [false; Status::ALL.len()];
            for &s in &accept {
                *acc.get_mut(s as usize).ok_or_else(|| StudyError::option("accept", "unknown status code"))? = true;
            }
            let study = Study::new(m, scalars, pairs(names, &pairs_)?, profiles(&profiles_), vec![], acc, acc, 0, 1, 1, 16)?;
            let an: Vec<&str> = aux_names.iter().map(|s| s.as_str()).collect();
            let apn: Vec<&str> = aux_profile_names.iter().map(|s| s.as_str()).collect();
            let aux_scalars = aux_inputs.iter().map(dist).collect::<Result<Vec<_>, _>>()?;
            let aux = Sampler::new(&an, &apn, aux_scalars, pairs(&an, &aux_pairs)?, profiles(&aux_profiles))?;
            let items = items.iter().map(item).collect::<Result<Vec<_>, _>>()?;
            Ok(Problem::new(study, aux, items, acc))
        })();
        let problem = built.map_err(|e| study_error(py, e))?;
        Ok(InferProblem { inner: Mover::new(problem) })
    }

    /// Latent coordinates of a particle.
    #[getter]
    fn dim(&self) -> usize {
        self.inner.problem.dim()
    }

    /// Values per particle record.
    #[getter]
    fn record_len(&self) -> usize {
        self.inner.problem.record_len()
    }

    /// One Metropolis step of each particle in `z` (rows of `dim`) and `rec` (raw records,
    /// rows of `record_len`), in place, the first row being the first of tile `first_tile` of
    /// the particle system (GIL released). Returns the number of accepted proposals.
    #[pyo3(signature = (sweep, first_tile, z, rec, threads=None))]
    fn sweep(
        &mut self,
        py: Python<'_>,
        sweep: &Sweep,
        first_tile: usize,
        mut z: PyReadwriteArray2<'_, f64>,
        mut rec: PyReadwriteArray2<'_, f64>,
        threads: Option<usize>,
    ) -> PyResult<usize> {
        let (d, r) = (self.inner.problem.dim(), self.inner.problem.record_len());
        let bad = |m: &str| pyo3::exceptions::PyValueError::new_err(m.to_string());
        let (zs, rs) = (z.shape().to_vec(), rec.shape().to_vec());
        if zs[0] != rs[0] || zs[1] != d || rs[1] != r {
            return Err(bad("z and rec must be (m, dim) and (m, record_len) arrays"));
        }
        let z = z.as_slice_mut().map_err(|_| bad("arrays must be C-contiguous"))?;
        let rec = rec.as_slice_mut().map_err(|_| bad("arrays must be C-contiguous"))?;
        let (mover, sw) = (&mut self.inner, sweep.inner.clone());
        run_detached(py, threads, move || mover.sweep(&sw, first_tile, z, rec))
    }
}

/// One Metropolis sweep's parameters: the random-stream key, β, the proposal scale and the
/// proposal covariance's Cholesky factor (row-major). Picklable, for distributed sweeps.
#[pyclass(module = "crashmc._core", frozen)]
pub struct Sweep {
    inner: CoreSweep,
}

#[pymethods]
impl Sweep {
    #[new]
    fn new(key: u64, beta: f64, scale: f64, chol: Vec<f64>) -> Self {
        Sweep { inner: CoreSweep { key, beta, scale, chol } }
    }

    #[getter]
    fn key(&self) -> u64 {
        self.inner.key
    }

    #[getter]
    fn beta(&self) -> f64 {
        self.inner.beta
    }

    #[getter]
    fn scale(&self) -> f64 {
        self.inner.scale
    }

    #[getter]
    fn chol(&self) -> Vec<f64> {
        self.inner.chol.clone()
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (u64, f64, f64, Vec<f64>))> {
        let s = &slf.get().inner;
        Ok((slf.get_type().into_any(), (s.key, s.beta, s.scale, s.chol.clone())))
    }
}

/// A tempered particle system for one reconstruction (see `crashmc.infer`).
#[pyclass(module = "crashmc._core")]
pub struct InferRun {
    inner: Smc,
}

#[pymethods]
impl InferRun {
    /// Draws and evaluates `particles` from the prior of `problem` (GIL released).
    #[new]
    #[pyo3(signature = (problem, *, particles, islands, seed, threads=None))]
    fn new(py: Python<'_>, problem: &InferProblem, particles: usize, islands: usize, seed: u64, threads: Option<usize>) -> PyResult<Self> {
        let problem = problem.inner.problem.clone();
        let smc = run_detached(py, threads, move || Smc::new(problem, particles, islands, seed))?;
        let inner = smc.map_err(|e| input_error(py, "particles".into(), e))?;
        Ok(InferRun { inner })
    }

    /// The system's state as bytes (for a checkpoint).
    fn state_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, pyo3::types::PyBytes> {
        pyo3::types::PyBytes::new(py, &self.inner.state_bytes())
    }

    /// Restores a state written by `state_bytes` of the same system; ValueError otherwise.
    fn restore(&mut self, state: &[u8]) -> PyResult<()> {
        self.inner.restore(state).map_err(pyo3::exceptions::PyValueError::new_err)
    }

    /// The next sweep's parameters (draws its key, computes the cloud's Cholesky factor).
    fn begin_sweep(&mut self) -> Sweep {
        Sweep { inner: self.inner.begin_sweep() }
    }

    /// Books a sweep of all particles with `accepted` accepted proposals; the acceptance rate.
    fn end_sweep(&mut self, accepted: usize) -> f64 {
        self.inner.end_sweep(accepted)
    }

    /// Latent coordinates of particles [start, end), (end - start, dim).
    fn latent_rows<'py>(&self, py: Python<'py>, start: usize, end: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let d = self.inner.problem.dim();
        rows(py, &self.inner.z, d, start, end, self.inner.particles)
    }

    /// Raw records (residuals, not CDF values) of particles [start, end).
    fn record_rows<'py>(&self, py: Python<'py>, start: usize, end: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let r = self.inner.problem.record_len();
        rows(py, &self.inner.rec, r, start, end, self.inner.particles)
    }

    /// Replaces particles [start, start + len) with `z` and raw records `rec`.
    fn set_rows(&mut self, start: usize, z: PyReadonlyArray2<'_, f64>, rec: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        let (d, r) = (self.inner.problem.dim(), self.inner.problem.record_len());
        let bad = |m: &str| pyo3::exceptions::PyValueError::new_err(m.to_string());
        let (z, rec) = (
            z.as_slice().map_err(|_| bad("arrays must be C-contiguous"))?,
            rec.as_slice().map_err(|_| bad("arrays must be C-contiguous"))?,
        );
        let m = rec.len() / r.max(1);
        if z.len() != m * d || rec.len() != m * r || start + m > self.inner.particles {
            return Err(bad("rows out of range or of the wrong shape"));
        }
        self.inner.z[start * d..(start + m) * d].copy_from_slice(z);
        self.inner.rec[start * r..(start + m) * r].copy_from_slice(rec);
        Ok(())
    }

    #[getter]
    fn beta(&self) -> f64 {
        self.inner.beta
    }

    #[getter]
    fn evals(&self) -> u64 {
        self.inner.evals
    }

    #[getter]
    fn particles(&self) -> usize {
        self.inner.particles
    }

    #[getter]
    fn islands(&self) -> usize {
        self.inner.islands
    }

    #[getter]
    fn dim(&self) -> usize {
        self.inner.problem.dim()
    }

    #[getter]
    fn record_len(&self) -> usize {
        self.inner.problem.record_len()
    }

    #[getter]
    fn scale(&self) -> f64 {
        self.inner.scale
    }

    #[getter]
    fn stages(&self) -> u32 {
        self.inner.stages
    }

    /// Per island, the log of its estimate of the normalizing constant at the current β.
    #[getter]
    fn log_z(&self) -> Vec<f64> {
        self.inner.log_z.clone()
    }

    /// Mean over islands of ESS / island size after tempering to `beta`.
    fn ess_fraction_at(&self, beta: f64) -> f64 {
        self.inner.ess_fraction_at(beta)
    }

    /// The next temperature (bisection on the incremental weights' ESS fraction `target`).
    fn next_beta(&self, target: f64) -> f64 {
        self.inner.next_beta(target)
    }

    fn reweight(&mut self, beta: f64) {
        self.inner.reweight(beta)
    }

    fn resample(&mut self) {
        self.inner.resample()
    }

    /// `k` Metropolis steps of every particle (GIL released); the mean acceptance rate.
    #[pyo3(signature = (k, threads=None))]
    fn moves(&mut self, py: Python<'_>, k: usize, threads: Option<usize>) -> PyResult<f64> {
        let smc = &mut self.inner;
        run_detached(py, threads, move || smc.moves(k))
    }

    /// Normalized weights of all particles (islands weighted by their Z).
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.weights().into_pyarray(py)
    }

    /// Log weights within each island (normalized per island).
    fn island_log_weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.logw.clone().into_pyarray(py)
    }

    /// The particles' records, (particles, record_len).
    fn records<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let r = self.inner.problem.record_len();
        Array2::from_shape_vec((self.inner.particles, r), self.inner.records())
            .map(|a| a.into_pyarray(py))
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
    }

    /// The particles' latent coordinates, (particles, dim).
    fn latent<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let d = self.inner.problem.dim();
        Array2::from_shape_vec((self.inner.particles, d), self.inner.z.clone())
            .map(|a| a.into_pyarray(py))
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<InferProblem>()?;
    m.add_class::<Sweep>()?;
    m.add_class::<InferRun>()
}
