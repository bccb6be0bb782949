//! Bindings of the reconstruction engine (`crashmc_core::infer`, §13): `TemperedRun`, a tempered
//! particle system built from plain descriptions of the study, the evidence inputs and the
//! items (checked by `crashmc.infer`), driven a call at a time by the Python layer so that
//! Ctrl-C acts between calls.

use std::collections::HashMap;

use crashmc_core::infer::{Column, Item, Mover, Problem, RecordLayout as CoreLayout, Smc, Sweep as CoreSweep};
use crashmc_core::mc::{Prior, ProfileSpec, Sampler, StudyError};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyReadwriteArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::ToPyErr;
use crate::mc::{sampled, status_table, Face, PyDist, PyModel, PyPair, PyProfileSpec};
use crate::run_detached;

fn rows<'py>(py: Python<'py>, data: &[f64], width: usize, start: usize, end: usize, n: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
    if start > end || end > n {
        return Err(pyo3::exceptions::PyValueError::new_err(format!("rows [{start}, {end}) out of [0, {n})")));
    }
    Array2::from_shape_vec((end - start, width), data[start * width..end * width].to_vec())
        .map(|a| a.into_pyarray(py))
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
}

/// A value of a sample that evidence refers to: model input `k`, model output `k` or
/// evidence input `k` (positions in the model's and the problem's name lists).
#[pyclass(frozen, name = "Column", module = "crashmc._core")]
pub struct PyColumn {
    inner: Column,
}

#[pymethods]
impl PyColumn {
    #[staticmethod]
    fn input(k: usize) -> Self {
        PyColumn { inner: Column::Input(k) }
    }

    #[staticmethod]
    fn output(k: usize) -> Self {
        PyColumn { inner: Column::Output(k) }
    }

    #[staticmethod]
    fn aux(k: usize) -> Self {
        PyColumn { inner: Column::Aux(k) }
    }

    fn __repr__(&self) -> String {
        format!("Column({:?})", self.inner)
    }
}

/// One evidence item, a likelihood factor of a sample (docs/model.md §13). Indices are
/// positions in the model's outputs and inputs and the problem's evidence inputs; the problem
/// checks them.
#[pyclass(frozen, name = "Evidence", module = "crashmc._core")]
pub struct PyEvidence {
    inner: Item,
}

#[pymethods]
impl PyEvidence {
    /// A Gaussian observation of `column`.
    #[staticmethod]
    fn observe(column: PyRef<'_, PyColumn>, value: f64, sd: f64) -> Self {
        PyEvidence { inner: Item::Observe { col: column.inner, value, sd } }
    }

    /// `column` within [lo, hi].
    #[staticmethod]
    fn bounds(column: PyRef<'_, PyColumn>, lo: f64, hi: f64) -> Self {
        PyEvidence { inner: Item::Bounds { col: column.inner, lo, hi } }
    }

    /// A run-out to rest: post-impact velocity outputs `vx`, `vy` against the speed of the
    /// evidence inputs `distance`, `drag`, and the `direction` of travel (NaN: speed only).
    #[staticmethod]
    #[pyo3(signature = (vx, vy, distance, drag, *, direction, direction_sd, speed_sd))]
    #[allow(clippy::too_many_arguments)]
    fn runout(vx: usize, vy: usize, distance: usize, drag: usize, direction: f64, direction_sd: f64, speed_sd: f64) -> Self {
        PyEvidence { inner: Item::RunOut { vx, vy, distance, drag, direction, direction_sd, speed_sd } }
    }

    /// The momentum model's energy loss (output `energy_loss`) against the crush energy of
    /// the evidence profiles `profiles` (depths1, positions1, depths2, positions2) with
    /// stiffness evidence inputs `a`, `b`, at the force direction from output `pdof` and
    /// input `theta`.
    #[staticmethod]
    #[pyo3(signature = (energy_loss, pdof, theta, *, faces, a, b, profiles, rel_sd))]
    #[allow(clippy::too_many_arguments)]
    fn crush_energy(
        energy_loss: usize,
        pdof: usize,
        theta: usize,
        faces: (Face, Face),
        a: [usize; 2],
        b: [usize; 2],
        profiles: [usize; 4],
        rel_sd: f64,
    ) -> Self {
        PyEvidence {
            inner: Item::CrushEnergy { energy_loss, pdof, theta, faces: [faces.0.into(), faces.1.into()], a, b, profiles, rel_sd },
        }
    }

    fn __repr__(&self) -> String {
        format!("Evidence({:?})", self.inner)
    }
}

/// Where each value of a particle record lives (`crashmc_core::infer::RecordLayout`): Python
/// reads every offset from it.
#[pyclass(frozen, name = "RecordLayout", module = "crashmc._core")]
pub struct PyRecordLayout {
    inner: CoreLayout,
}

#[pymethods]
impl PyRecordLayout {
    #[new]
    fn new(n_inputs: usize, n_outputs: usize, n_aux: usize, n_items: usize) -> Self {
        PyRecordLayout { inner: CoreLayout { n_inputs, n_outputs, n_aux, n_items } }
    }
    /// Check values per item.
    #[classattr]
    const CHECKS: usize = CoreLayout::CHECKS;
    /// Derived values per item.
    #[classattr]
    const DERIVED: usize = CoreLayout::DERIVED;
    /// Values per record.
    #[getter]
    fn width(&self) -> usize {
        self.inner.width()
    }
    #[getter]
    fn log_likelihood(&self) -> usize {
        self.inner.log_likelihood()
    }
    #[getter]
    fn status(&self) -> usize {
        self.inner.status()
    }
    fn input(&self, k: usize) -> PyResult<usize> {
        within(k, self.inner.n_inputs, "input")?;
        Ok(self.inner.input(k))
    }
    fn output(&self, k: usize) -> PyResult<usize> {
        within(k, self.inner.n_outputs, "output")?;
        Ok(self.inner.output(k))
    }
    fn aux(&self, k: usize) -> PyResult<usize> {
        within(k, self.inner.n_aux, "evidence input")?;
        Ok(self.inner.aux(k))
    }
    fn item_log_likelihood(&self, k: usize) -> PyResult<usize> {
        self.item(k)?;
        Ok(self.inner.item_log_likelihood(k))
    }
    fn item_check(&self, k: usize, j: usize) -> PyResult<usize> {
        self.item(k)?;
        if j >= CoreLayout::CHECKS {
            return Err(PyValueError::new_err(format!("an item has {} check values", CoreLayout::CHECKS)));
        }
        Ok(self.inner.item_check(k, j))
    }
    fn item_derived(&self, k: usize, j: usize) -> PyResult<usize> {
        self.item(k)?;
        if j >= CoreLayout::DERIVED {
            return Err(PyValueError::new_err(format!("an item has {} derived values", CoreLayout::DERIVED)));
        }
        Ok(self.inner.item_derived(k, j))
    }
    fn __repr__(&self) -> String {
        let l = self.inner;
        format!("RecordLayout(n_inputs={}, n_outputs={}, n_aux={}, n_items={})", l.n_inputs, l.n_outputs, l.n_aux, l.n_items)
    }
}

impl PyRecordLayout {
    fn item(&self, k: usize) -> PyResult<()> {
        within(k, self.inner.n_items, "item")
    }
}

/// IndexError unless `k` < `n` (of a record's `what`s).
fn within(k: usize, n: usize, what: &str) -> PyResult<()> {
    if k >= n {
        return Err(pyo3::exceptions::PyIndexError::new_err(format!("{what} {k} of {n}")));
    }
    Ok(())
}

/// A validated reconstruction problem (study, evidence inputs, items): what a particle system
/// is built on, and what a worker of a distributed sweep moves particles with.
#[pyclass(module = "crashmc._core")]
pub struct InferProblem {
    pub(crate) inner: Mover,
}

#[pymethods]
impl InferProblem {
    /// The study as `McStudy` takes it (model, scalar inputs by name, pairs, profiles), the
    /// evidence inputs the same way (names, distributions, pairs, profile names, profiles),
    /// the items and the admitted status codes. Errors are crashmc.InputError.
    #[new]
    #[pyo3(signature = (model, inputs, pairs, profiles, aux_names, aux_inputs, aux_pairs, aux_profile_names, aux_profiles, items, accept))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        model: PyRef<'_, PyModel>,
        inputs: HashMap<String, PyRef<'_, PyDist>>,
        pairs: Vec<PyRef<'_, PyPair>>,
        profiles: Vec<PyRef<'_, PyProfileSpec>>,
        aux_names: Vec<String>,
        aux_inputs: HashMap<String, PyRef<'_, PyDist>>,
        aux_pairs: Vec<PyRef<'_, PyPair>>,
        aux_profile_names: Vec<String>,
        aux_profiles: Vec<PyRef<'_, PyProfileSpec>>,
        items: Vec<PyRef<'_, PyEvidence>>,
        accept: Vec<u8>,
    ) -> PyResult<Self> {
        let m = model.inner;
        let built = (|| -> Result<Problem, StudyError> {
            let acc = status_table(&accept, "accept")?;
            let (scalars, study_pairs) =
                sampled(m.input_names(), |name| m.input_index(name), inputs, &pairs, "is a required input of the model and is missing")?;
            let profiles: Vec<ProfileSpec> = profiles.iter().map(|p| p.inner.clone()).collect();
            let prior = Prior::new(m, scalars, study_pairs, profiles)?;
            let an: Vec<&str> = aux_names.iter().map(|s| s.as_str()).collect();
            let apn: Vec<&str> = aux_profile_names.iter().map(|s| s.as_str()).collect();
            let aux_index = |name: &str| {
                an.iter().position(|n| *n == name).ok_or_else(|| StudyError::input(name.to_string(), "is not an evidence input"))
            };
            let (aux_scalars, aux_pairs) = sampled(&an, aux_index, aux_inputs, &aux_pairs, "is an evidence input without a distribution")?;
            let aux_profiles: Vec<ProfileSpec> = aux_profiles.iter().map(|p| p.inner.clone()).collect();
            let aux = Sampler::new(&an, &apn, aux_scalars, aux_pairs, aux_profiles)?;
            Problem::new(prior, aux, items.iter().map(|i| i.inner.clone()).collect(), acc)
        })();
        let problem = built.map_err(|e| e.to_py_err(py))?;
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

    /// The particle record's layout.
    #[getter]
    fn layout(&self) -> PyRecordLayout {
        PyRecordLayout { inner: self.inner.problem.layout() }
    }

    /// The model outputs the evidence reads (indices, sorted, each once).
    #[getter]
    fn outputs_read(&self) -> Vec<usize> {
        let mut k: Vec<usize> = self.inner.problem.items.iter().flat_map(|i| i.outputs()).collect();
        k.sort_unstable();
        k.dedup();
        k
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
        run_detached(py, threads, move || mover.sweep(&sw, first_tile, z, rec))?.map_err(|e| e.to_py_err(py))
    }
}

/// A sweep's constructor arguments (key, beta, scale, chol), for pickling.
type SweepArgs = (u64, f64, f64, Vec<f64>);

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

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, SweepArgs)> {
        let s = &slf.get().inner;
        Ok((slf.get_type().into_any(), (s.key, s.beta, s.scale, s.chol.clone())))
    }
}

/// A tempered particle system for one reconstruction (see `crashmc.infer`).
#[pyclass(module = "crashmc._core")]
pub struct TemperedRun {
    inner: Smc,
}

#[pymethods]
impl TemperedRun {
    /// Draws and evaluates `particles` from the prior of `problem` (GIL released).
    #[new]
    #[pyo3(signature = (problem, *, particles, islands, seed, threads=None))]
    fn new(py: Python<'_>, problem: &InferProblem, particles: usize, islands: usize, seed: u64, threads: Option<usize>) -> PyResult<Self> {
        let problem = problem.inner.problem.clone();
        let smc = run_detached(py, threads, move || Smc::new(problem, particles, islands, seed))?;
        let inner = smc.map_err(|e| e.to_py_err(py))?;
        Ok(TemperedRun { inner })
    }

    /// The system's state as bytes (for a checkpoint).
    fn state_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, pyo3::types::PyBytes> {
        pyo3::types::PyBytes::new(py, &self.inner.state_bytes())
    }

    /// Restores a state written by `state_bytes` of the same system; ValueError otherwise.
    fn restore(&mut self, py: Python<'_>, state: &[u8]) -> PyResult<()> {
        self.inner.restore(state).map_err(|e| e.to_py_err(py))
    }

    /// Starts the next tempering stage of a run of about `n` model evaluations (temperature,
    /// reweighting, resampling): returns the sweeps to make, 0 once β = 1.
    fn begin_stage(&mut self, n: u64) -> usize {
        self.inner.begin_stage(n)
    }

    /// Books the stage's sweeps by their acceptance rates, in order.
    fn end_stage(&mut self, rates: Vec<f64>) {
        self.inner.end_stage(&rates)
    }

    /// The schedule so far: {"betas", "acceptance", "moves", "budget_exhausted"}.
    #[getter]
    fn schedule<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let s = &self.inner.schedule;
        let d = pyo3::types::PyDict::new(py);
        d.set_item("betas", s.betas.clone())?;
        d.set_item("acceptance", s.acceptance.clone())?;
        d.set_item("moves", s.moves.clone())?;
        d.set_item("budget_exhausted", s.budget_exhausted)?;
        Ok(d)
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
        if z.len() != m * d || rec.len() != m * r || start.checked_add(m).is_none_or(|end| end > self.inner.particles) {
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

    /// A defensive Gaussian mixture fitted to the weighted particles (None when they hold no
    /// weight), GIL released.
    #[pyo3(signature = (threads=None))]
    fn fit_proposal(&self, py: Python<'_>, threads: Option<usize>) -> PyResult<Option<crate::weighted::Proposal>> {
        let smc = &self.inner;
        Ok(run_detached(py, threads, || smc.fit_proposal())?.map(|inner| crate::weighted::Proposal { inner }))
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
}

/// Predicted effective samples per unit time of the ways to spend the budget left at β = 1
/// (`crashmc_core::infer::temper::predicted_rates`): a dict of "prior", "fitted" (when
/// `fitted_fraction` is given) and "moves", from the prior draw's effective fraction at β = 1,
/// the fitted proposal's, and the tempered system's latent dimensions and last acceptance rate.
#[pyfunction]
#[pyo3(signature = (prior_fraction, fitted_fraction, dim, acceptance))]
fn predicted_rates(
    py: Python<'_>,
    prior_fraction: f64,
    fitted_fraction: Option<f64>,
    dim: usize,
    acceptance: f64,
) -> PyResult<Bound<'_, pyo3::types::PyDict>> {
    use crashmc_core::infer::temper;
    let (prior, fitted, moves) = temper::predicted_rates(prior_fraction, fitted_fraction, temper::moves_efficiency(dim, acceptance));
    let d = pyo3::types::PyDict::new(py);
    d.set_item("prior", prior)?;
    if let Some(f) = fitted {
        d.set_item("fitted", f)?;
    }
    d.set_item("moves", moves)?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyColumn>()?;
    m.add_class::<PyEvidence>()?;
    m.add_class::<PyRecordLayout>()?;
    m.add("TILE", crashmc_core::mc::TILE)?;
    m.add("TARGET_ESS", crashmc_core::infer::temper::TARGET_ESS)?;
    m.add_function(wrap_pyfunction!(predicted_rates, m)?)?;
    m.add_class::<InferProblem>()?;
    m.add_class::<Sweep>()?;
    m.add_class::<TemperedRun>()?;
    crate::weighted::register(m)
}
