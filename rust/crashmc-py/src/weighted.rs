//! Bindings of the weighted engine (`crashmc_core::infer::weighted`) and of its fitted
//! proposals (`crashmc_core::infer::proposal`).

use crashmc_core::infer::proposal::{Mixture, DEFENSIVE, MAX_COMPONENTS, WIDEN};
use crashmc_core::infer::weighted::{Proposals, WeightedRun as CoreWeightedRun};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::errors::ToPyErr;
use crate::infer::InferProblem;
use crate::run_detached;
use crate::stats::WeightedAccumulator;

/// A defensive Gaussian mixture in a problem's latent space (`TemperedRun.fit_proposal`):
/// the share `DEFENSIVE` of proposals from the prior N(0, I), the rest from the components.
/// Picklable (its bytes).
#[pyclass(module = "crashmc._core", frozen)]
pub struct Proposal {
    pub(crate) inner: Mixture,
}

#[pymethods]
impl Proposal {
    /// Reads `to_bytes`; damaged bytes are a ValueError.
    #[staticmethod]
    fn from_bytes(py: Python<'_>, data: &[u8]) -> PyResult<Self> {
        Mixture::from_bytes(data).map(|inner| Proposal { inner }).map_err(|e| e.to_py_err(py))
    }

    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.inner.to_bytes())
    }

    /// Latent dimensions.
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    /// The components' weights (of the non-defensive share).
    #[getter]
    fn weights(&self) -> Vec<f64> {
        self.inner.components().iter().map(|c| c.weight()).collect()
    }

    /// The components' means in the latent space, (components, dim).
    fn means<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (k, d) = (self.inner.components().len(), self.inner.dim());
        let flat = self.inner.components().iter().flat_map(|c| c.mean().iter().copied()).collect();
        Array2::from_shape_vec((k, d), flat).map(|a| a.into_pyarray(py)).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let py = slf.py();
        let from_bytes = slf.get_type().getattr("from_bytes")?;
        Ok((from_bytes, (PyBytes::new(py, &slf.get().inner.to_bytes()),)))
    }

    fn __repr__(&self) -> String {
        format!("Proposal(dim={}, components={}, defensive={DEFENSIVE})", self.inner.dim(), self.inner.components().len())
    }
}

/// The weighted engine on one problem (see `crashmc_core::infer::weighted`): `n` proposals in
/// blocks of `block_size` (the forward engine's, or `proposal`'s when given), weighted by the
/// evidence, the record columns of `columns` that vary followed in histograms of `bins`; the
/// first `keep` proposals kept whole.
#[pyclass(module = "crashmc._core", frozen)]
pub struct WeightedRun {
    inner: CoreWeightedRun,
}

#[pymethods]
impl WeightedRun {
    /// Draws and evaluates the kept proposals (GIL released); errors are crashmc.InputError.
    #[new]
    #[pyo3(signature = (problem, columns, *, seed, n, block_size, bins, keep, proposal=None, threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        problem: &InferProblem,
        columns: Vec<usize>,
        seed: u64,
        n: u64,
        block_size: usize,
        bins: usize,
        keep: usize,
        proposal: Option<PyRef<'_, Proposal>>,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        let problem = problem.inner.problem.clone();
        let proposals = proposal.map_or(Proposals::Prior, |p| Proposals::Fitted(p.inner.clone()));
        let built = run_detached(py, threads, move || CoreWeightedRun::new(problem, columns, seed, n, block_size, bins, keep, proposals))?;
        Ok(WeightedRun { inner: built.map_err(|e| e.to_py_err(py))? })
    }

    #[getter]
    fn n_blocks(&self) -> u64 {
        self.inner.n_blocks()
    }

    #[getter]
    fn n(&self) -> u64 {
        self.inner.n()
    }

    /// The record columns followed (those asked for that vary over the kept proposals).
    #[getter]
    fn columns(&self) -> Vec<usize> {
        self.inner.columns.clone()
    }

    /// The log weight the weights are relative to (the largest of the kept proposals').
    #[getter]
    fn ll_ref(&self) -> f64 {
        self.inner.ll_ref
    }

    /// Whether the proposals come from a fitted mixture (else from the prior).
    #[getter]
    fn fitted(&self) -> bool {
        matches!(self.inner.proposals, Proposals::Fitted(_))
    }

    /// Runs blocks [start, end) with the GIL released; returns their statistics.
    #[pyo3(signature = (start, end, threads=None))]
    fn run(&self, py: Python<'_>, start: u64, end: u64, threads: Option<usize>) -> PyResult<WeightedAccumulator> {
        let run = &self.inner;
        Ok(WeightedAccumulator { inner: run_detached(py, threads, || run.run(start..end))? })
    }

    fn empty(&self) -> WeightedAccumulator {
        WeightedAccumulator { inner: self.inner.empty() }
    }

    /// The kept proposals' records, (keep, record_len), with the predictive CDF values in
    /// place of the residuals.
    fn kept<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let r = self.inner.problem.record_len();
        let mut rec = self.inner.kept().to_vec();
        self.inner.problem.finish_records(&mut rec);
        Array2::from_shape_vec((rec.len() / r, r), rec).map(|a| a.into_pyarray(py)).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The kept proposals' log weights: log L, and with a fitted proposal
    /// log L + ln N(z; 0, I) − ln q(z).
    fn kept_log_weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.kept_log_weights().to_vec().into_pyarray(py)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("DEFENSIVE", DEFENSIVE)?;
    m.add("WIDEN", WIDEN)?;
    m.add("MAX_COMPONENTS", MAX_COMPONENTS)?;
    m.add_class::<Proposal>()?;
    m.add_class::<WeightedRun>()
}
