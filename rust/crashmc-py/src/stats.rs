//! Bindings of the mergeable statistics (`crashmc_core::stats`): `McAccumulator` (a study's)
//! and `WeightedAccumulator` (a weighted run's). Both share merging, their bytes and their
//! counts through [`accumulator_class!`]; each adds its own statistics.

use crashmc_core::stats::weighted::{WeightedAccumulator as WeightedCore, WeightedColumn};
use crashmc_core::stats::Accumulator;
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::errors::ToPyErr;

/// A histogram: counts, range (lo, hi), under- and overflow counts.
type Histogram<'py> = (Bound<'py, PyArray1<u64>>, f64, f64, u64, u64);

/// A Python class over a core accumulator `$core` (fields `n`, `status_counts`; methods
/// `merge`, `to_bytes`, `from_bytes`) with the shared methods, then the class's own.
macro_rules! accumulator_class {
    ($(#[$doc:meta])* $name:ident, $core:ty; $($own:tt)*) => {
        $(#[$doc])*
        #[pyclass(module = "crashmc._core")]
        pub struct $name {
            pub(crate) inner: $core,
        }

        #[pymethods]
        impl $name {
            fn merge(&mut self, other: PyRef<'_, $name>) -> PyResult<()> {
                self.inner.merge(&other.inner).map_err(|e| e.to_py_err(other.py()))
            }

            fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
                PyBytes::new(py, &self.inner.to_bytes())
            }

            #[staticmethod]
            fn from_bytes(py: Python<'_>, data: &[u8]) -> PyResult<Self> {
                <$core>::from_bytes(data).map(|inner| $name { inner }).map_err(|e| e.to_py_err(py))
            }

            #[getter]
            fn n(&self) -> u64 {
                self.inner.n
            }

            #[getter]
            fn status_counts(&self) -> Vec<u64> {
                self.inner.status_counts.to_vec()
            }

            $($own)*
        }
    };
}

accumulator_class! {
    /// Mergeable statistics of a study's blocks.
    McAccumulator, Accumulator;
    fn count(&self, k: usize) -> PyResult<u64> {
        Ok(self.output(k)?.count)
    }

    fn mean(&self, k: usize) -> PyResult<f64> {
        self.output(k)?;
        Ok(self.inner.mean(k))
    }

    fn std(&self, k: usize) -> PyResult<f64> {
        self.output(k)?;
        Ok(self.inner.std(k))
    }

    fn min(&self, k: usize) -> PyResult<f64> {
        let o = self.output(k)?;
        Ok(if o.count == 0 { f64::NAN } else { o.min })
    }

    fn max(&self, k: usize) -> PyResult<f64> {
        let o = self.output(k)?;
        Ok(if o.count == 0 { f64::NAN } else { o.max })
    }

    fn quantile(&self, k: usize, q: f64) -> PyResult<f64> {
        self.output(k)?;
        Ok(self.inner.quantile(k, q))
    }

    /// (counts, lo, hi, under, over) of output k's histogram.
    fn histogram<'py>(&self, py: Python<'py>, k: usize) -> PyResult<Histogram<'py>> {
        let o = self.output(k)?;
        let (lo, hi) = self.inner.ranges[k];
        Ok((o.hist().to_vec().into_pyarray(py), lo, hi, o.under(), o.over()))
    }
}

impl McAccumulator {
    fn output(&self, k: usize) -> PyResult<&crashmc_core::stats::accum::OutputStats> {
        self.inner.outputs.get(k).ok_or_else(|| PyValueError::new_err(format!("no tracked output {k}")))
    }
}

accumulator_class! {
    /// Mergeable statistics of a weighted run's blocks.
    WeightedAccumulator, WeightedCore;
    /// Σ w over all proposals (w relative to the reference likelihood).
    #[getter]
    fn weight_sum(&self) -> f64 {
        self.inner.weight_sum()
    }

    #[getter]
    fn weight_sum_sq(&self) -> f64 {
        self.inner.weight_sum_sq()
    }

    /// The largest single weight over Σ w (NaN without weight).
    #[getter]
    fn largest_fraction(&self) -> f64 {
        if self.inner.total == 0 {
            f64::NAN
        } else {
            self.inner.largest as f64 / self.inner.total as f64
        }
    }

    /// Proposals of positive weight.
    #[getter]
    fn positive(&self) -> u64 {
        self.inner.positive
    }

    /// Proposals whose weight was clamped (a likelihood far above the reference).
    #[getter]
    fn saturated(&self) -> u64 {
        self.inner.saturated
    }

    #[getter]
    fn ess(&self) -> f64 {
        self.inner.ess()
    }

    /// Σ w of column k's finite values.
    fn weight(&self, k: usize) -> PyResult<f64> {
        Ok(self.column(k)?.total() as f64 * crashmc_core::stats::weighted::WEIGHT_UNIT)
    }

    fn mean(&self, k: usize) -> PyResult<f64> {
        self.column(k)?;
        Ok(self.inner.mean(k))
    }

    fn std(&self, k: usize) -> PyResult<f64> {
        self.column(k)?;
        Ok(self.inner.std(k))
    }

    fn min(&self, k: usize) -> PyResult<f64> {
        let c = self.column(k)?;
        Ok(if c.total() == 0 { f64::NAN } else { c.min })
    }

    fn max(&self, k: usize) -> PyResult<f64> {
        let c = self.column(k)?;
        Ok(if c.total() == 0 { f64::NAN } else { c.max })
    }

    fn quantile(&self, k: usize, q: f64) -> PyResult<f64> {
        self.column(k)?;
        Ok(self.inner.quantile(k, q))
    }

    fn cdf(&self, k: usize, x: f64) -> PyResult<f64> {
        self.column(k)?;
        Ok(self.inner.cdf(k, x))
    }

    /// (weights, lo, hi) of column k's histogram: Σ w per bin.
    fn histogram<'py>(&self, py: Python<'py>, k: usize) -> PyResult<(Bound<'py, PyArray1<f64>>, f64, f64)> {
        let c = self.column(k)?;
        let (lo, hi) = self.inner.ranges[k];
        let w: Vec<f64> = c.hist().iter().map(|&v| v as f64 * crashmc_core::stats::weighted::WEIGHT_UNIT).collect();
        Ok((w.into_pyarray(py), lo, hi))
    }
}

impl WeightedAccumulator {
    fn column(&self, k: usize) -> PyResult<&WeightedColumn> {
        self.inner.columns.get(k).ok_or_else(|| PyValueError::new_err(format!("no followed column {k}")))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<McAccumulator>()?;
    m.add_class::<WeightedAccumulator>()
}
