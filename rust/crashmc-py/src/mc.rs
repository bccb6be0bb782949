//! Bindings of the Monte Carlo engine: the typed pieces of a study (`Dist`, `Pair`,
//! `ProfileSpec`, `Model` with `Face`, `Contact`, `RatioMode`), `McStudy` (a validated study)
//! whose runs give `McAccumulator`s (crate::stats). Errors cross in crate::errors.

use std::collections::HashMap;

use crashmc_core::mc::{Blocks, Dist, Model, PairMap, PairSpec, Prior, ProfileSpec, Study, StudyError};
use crashmc_core::physics::crush;
use crashmc_core::physics::energy;
use crashmc_core::physics::momentum;
use crashmc_core::Status;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::ToPyErr;
use crate::run_detached;
use crate::stats::McAccumulator;

/// A damaged face of a vehicle (crash3).
#[pyclass(eq, eq_int, frozen, from_py_object, module = "crashmc._core")]
#[derive(Clone, Copy, PartialEq)]
pub enum Face {
    #[pyo3(name = "FRONT")]
    Front,
    #[pyo3(name = "RIGHT")]
    Right,
    #[pyo3(name = "REAR")]
    Rear,
    #[pyo3(name = "LEFT")]
    Left,
}

impl From<Face> for crush::Face {
    fn from(f: Face) -> crush::Face {
        match f {
            Face::Front => crush::Face::Front,
            Face::Right => crush::Face::Right,
            Face::Rear => crush::Face::Rear,
            Face::Left => crush::Face::Left,
        }
    }
}

/// The energy method's contact (§4): pinned (restitution `e`) or sideswipe (given separation).
#[pyclass(eq, eq_int, frozen, from_py_object, module = "crashmc._core")]
#[derive(Clone, Copy, PartialEq)]
pub enum Contact {
    #[pyo3(name = "PINNED")]
    Pinned,
    #[pyo3(name = "SIDESWIPE")]
    Sideswipe,
}

/// What the momentum method's `ratio` input is (§3): mu_frac, mu or mu_max.
#[pyclass(eq, eq_int, frozen, from_py_object, module = "crashmc._core")]
#[derive(Clone, Copy, PartialEq)]
pub enum RatioMode {
    #[pyo3(name = "MU_FRAC")]
    FractionOfCritical,
    #[pyo3(name = "MU")]
    Absolute,
    #[pyo3(name = "MU_MAX")]
    FrictionLimit,
}

/// The model a study samples.
#[pyclass(frozen, name = "Model", module = "crashmc._core")]
pub struct PyModel {
    pub(crate) inner: Model,
}

#[pymethods]
impl PyModel {
    #[staticmethod]
    fn momentum(ratio: RatioMode) -> Self {
        let mode = match ratio {
            RatioMode::FractionOfCritical => momentum::RatioMode::FractionOfCritical,
            RatioMode::Absolute => momentum::RatioMode::Absolute,
            RatioMode::FrictionLimit => momentum::RatioMode::FrictionLimit,
        };
        PyModel { inner: Model::Momentum(mode) }
    }

    #[staticmethod]
    fn energy(contact: Contact) -> Self {
        let c = match contact {
            Contact::Pinned => energy::Contact::Pinned,
            Contact::Sideswipe => energy::Contact::Sideswipe,
        };
        PyModel { inner: Model::Energy(c) }
    }

    #[staticmethod]
    fn crash3(face1: Face, face2: Face) -> Self {
        PyModel { inner: Model::Crash3 { face1: face1.into(), face2: face2.into() } }
    }

    #[getter]
    fn input_names(&self) -> Vec<&'static str> {
        self.inner.input_names().to_vec()
    }

    #[getter]
    fn output_names(&self) -> Vec<&'static str> {
        self.inner.output_names()
    }

    #[getter]
    fn profile_names(&self) -> Vec<&'static str> {
        self.inner.profile_names().to_vec()
    }

    fn __repr__(&self) -> String {
        format!("Model({:?})", self.inner)
    }
}

/// A scalar input's distribution; checked (naming the input) when a study is built.
#[pyclass(frozen, name = "Dist", module = "crashmc._core")]
pub struct PyDist {
    pub(crate) inner: Dist,
}

#[pymethods]
impl PyDist {
    /// A constant (NaN is allowed for an unknown known speed, `known_v1`/`known_v2`).
    #[staticmethod]
    #[pyo3(name = "const")]
    fn constant(value: f64) -> Self {
        PyDist { inner: Dist::Const(value) }
    }

    #[staticmethod]
    fn normal(mean: f64, sd: f64) -> Self {
        PyDist { inner: Dist::Normal { mean, sd } }
    }

    #[staticmethod]
    fn truncated_normal(mean: f64, sd: f64, lo: f64, hi: f64) -> Self {
        PyDist { inner: Dist::truncated_normal(mean, sd, lo, hi) }
    }

    #[staticmethod]
    fn uniform(lo: f64, hi: f64) -> Self {
        PyDist { inner: Dist::Uniform { lo, hi } }
    }

    #[staticmethod]
    fn triangular(lo: f64, mode: f64, hi: f64) -> Self {
        PyDist { inner: Dist::Triangular { lo, mode, hi } }
    }

    /// exp(Normal(mu, sigma)).
    #[staticmethod]
    fn lognormal(mu: f64, sigma: f64) -> Self {
        PyDist { inner: Dist::LogNormal { mu, sigma } }
    }

    /// Resampled uniformly from `data` (sorted here).
    #[staticmethod]
    fn empirical(mut data: Vec<f64>) -> Self {
        data.sort_by(f64::total_cmp);
        PyDist { inner: Dist::Empirical { sorted: data } }
    }

    fn __repr__(&self) -> String {
        format!("Dist({:?})", self.inner)
    }
}

/// Two inputs sampled jointly on a Gaussian copula with correlation `rho`, as themselves or
/// through a §7 stiffness line.
#[pyclass(frozen, name = "Pair", module = "crashmc._core")]
pub struct PyPair {
    a: String,
    b: String,
    first: Dist,
    second: Dist,
    rho: f64,
    map: PairMap,
}

#[pymethods]
impl PyPair {
    /// Inputs `a`, `b` with marginals `first`, `second`.
    #[staticmethod]
    #[pyo3(signature = (a, b, first, second, *, rho))]
    fn correlated(a: String, b: String, first: PyRef<'_, PyDist>, second: PyRef<'_, PyDist>, rho: f64) -> Self {
        PyPair { a, b, first: first.inner.clone(), second: second.inner.clone(), rho, map: PairMap::Identity }
    }

    /// Stiffness (A, B) = inputs `a`, `b` from a barrier line b0 + b1 · crush of a test
    /// vehicle of `mass` and crush `width` (§7).
    #[staticmethod]
    #[pyo3(signature = (a, b, b0, b1, *, rho, mass, width))]
    fn barrier_line(a: String, b: String, b0: PyRef<'_, PyDist>, b1: PyRef<'_, PyDist>, rho: f64, mass: f64, width: f64) -> Self {
        PyPair { a, b, first: b0.inner.clone(), second: b1.inner.clone(), rho, map: PairMap::Barrier { mass, width } }
    }

    /// Stiffness (A, B) = inputs `a`, `b` from a crash-energy line d0 + d1 · crush (§7).
    #[staticmethod]
    #[pyo3(signature = (a, b, d0, d1, *, rho))]
    fn energy_line(a: String, b: String, d0: PyRef<'_, PyDist>, d1: PyRef<'_, PyDist>, rho: f64) -> Self {
        PyPair { a, b, first: d0.inner.clone(), second: d1.inner.clone(), rho, map: PairMap::EnergyLine }
    }

    fn __repr__(&self) -> String {
        format!("Pair({}, {}, {:?}, {:?}, rho={}, {:?})", self.a, self.b, self.first, self.second, self.rho, self.map)
    }
}

/// A sampled crush profile: point j = mean_j + sd_j z_j + offset_sd z_0, clipped at 0 with
/// `clip_zero` (depths).
#[pyclass(frozen, name = "ProfileSpec", module = "crashmc._core")]
pub struct PyProfileSpec {
    pub(crate) inner: ProfileSpec,
}

#[pymethods]
impl PyProfileSpec {
    #[new]
    #[pyo3(signature = (mean, sd, offset_sd = 0.0, clip_zero = false))]
    fn new(mean: Vec<f64>, sd: Vec<f64>, offset_sd: f64, clip_zero: bool) -> Self {
        PyProfileSpec { inner: ProfileSpec { mean, sd, offset_sd, clip_zero } }
    }

    fn __repr__(&self) -> String {
        format!("{:?}", self.inner)
    }
}

/// A validated Monte Carlo study (see `crashmc.mc`).
#[pyclass(frozen, module = "crashmc._core")]
pub struct McStudy {
    inner: Study,
}

/// A study's scalar distributions, pairs and tracked outputs.
type StudySpec = (Vec<Dist>, Vec<PairSpec>, Vec<usize>);
/// Output columns and the statuses of solved design rows.
type SolvedColumns<'py> = (Vec<Bound<'py, PyArray1<f64>>>, Bound<'py, PyArray1<u8>>);

/// The core's spec of a study from its typed parts: scalars in the model's input order (the
/// inputs of a pair hold placeholders), pairs and tracked outputs resolved by name.
fn spec(
    model: Model,
    inputs: HashMap<String, PyRef<'_, PyDist>>,
    pairs: &[PyRef<'_, PyPair>],
    outputs: &[String],
) -> Result<StudySpec, StudyError> {
    let (scalars, pairs) =
        sampled(model.input_names(), |name| model.input_index(name), inputs, pairs, "is a required input of the model and is missing")?;
    let tracked = outputs.iter().map(|o| model.output_index(o)).collect::<Result<Vec<_>, _>>()?;
    Ok((scalars, pairs, tracked))
}

/// Scalar distributions in the order of `names` (the inputs of a pair hold placeholders) and
/// the pairs, resolved by name with `index`; an input of `names` given neither alone nor in a
/// pair is refused with `missing`.
pub(crate) fn sampled(
    names: &[&str],
    index: impl Fn(&str) -> Result<usize, StudyError>,
    inputs: HashMap<String, PyRef<'_, PyDist>>,
    pairs: &[PyRef<'_, PyPair>],
    missing: &'static str,
) -> Result<(Vec<Dist>, Vec<PairSpec>), StudyError> {
    let pairs = pairs
        .iter()
        .map(|p| {
            Ok(PairSpec { a: index(&p.a)?, b: index(&p.b)?, first: p.first.clone(), second: p.second.clone(), rho: p.rho, map: p.map })
        })
        .collect::<Result<Vec<_>, StudyError>>()?;
    for name in inputs.keys() {
        let k = index(name)?;
        if pairs.iter().any(|p| p.a == k || p.b == k) {
            return Err(StudyError::input(name.clone(), "is given twice (alone and in a pair)"));
        }
    }
    let scalars = names
        .iter()
        .enumerate()
        .map(|(k, name)| match inputs.get(*name) {
            Some(d) => Ok(d.inner.clone()),
            None if pairs.iter().any(|p| p.a == k || p.b == k) => Ok(Dist::Const(0.0)), // set by the pair
            None => Err(StudyError::input(*name, missing)),
        })
        .collect::<Result<Vec<_>, StudyError>>()?;
    Ok((scalars, pairs))
}

pub(crate) fn status_table(codes: &[u8], option: &'static str) -> Result<[bool; Status::ALL.len()], StudyError> {
    let mut acc = [false; Status::ALL.len()];
    for &s in codes {
        *acc.get_mut(s as usize)
            .ok_or_else(|| StudyError::option(option, format!("status codes must be below {}, got {s}", Status::ALL.len())))? = true;
    }
    Ok(acc)
}

/// A design's rows as one row-major slice, checked against the study's coordinates.
fn design<'a>(study: &Study, u: &'a PyReadonlyArray2<'_, f64>) -> Result<&'a [f64], StudyError> {
    let d = study.prior.sampler.dimension_count();
    if u.shape()[1] != d && u.shape()[0] > 0 {
        return Err(StudyError::option("u", format!("must have {d} columns (the study's dimensions), got {}", u.shape()[1])));
    }
    u.as_slice().map_err(|_| StudyError::option("u", "must be a C-contiguous float64 array"))
}

#[pymethods]
impl McStudy {
    /// Validates the study and runs its pilot (block 0, on this thread) with the GIL released
    /// and panics caught. `inputs` maps every model input not set by a pair to its
    /// distribution; `outputs` names the tracked outputs; `accept`, `accept_speeds` are status
    /// codes.
    #[new]
    #[pyo3(signature = (model, inputs, pairs, profiles, *, outputs, accept, accept_speeds, seed, n, block_size, bins))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        model: PyRef<'_, PyModel>,
        inputs: HashMap<String, PyRef<'_, PyDist>>,
        pairs: Vec<PyRef<'_, PyPair>>,
        profiles: Vec<PyRef<'_, PyProfileSpec>>,
        outputs: Vec<String>,
        accept: Vec<u8>,
        accept_speeds: Vec<u8>,
        seed: u64,
        n: u64,
        block_size: usize,
        bins: usize,
    ) -> PyResult<Self> {
        let model = model.inner;
        let profiles: Vec<ProfileSpec> = profiles.iter().map(|p| p.inner.clone()).collect();
        let built = (|| {
            let (scalars, pairs, tracked) = spec(model, inputs, &pairs, &outputs)?;
            Ok::<_, StudyError>((scalars, pairs, tracked, status_table(&accept, "accept")?, status_table(&accept_speeds, "accept")?))
        })();
        let (scalars, pairs, tracked, acc, acc_speeds) = built.map_err(|e| e.to_py_err(py))?;
        let inner = run_detached(py, None, || {
            Study::new(Prior::new(model, scalars, pairs, profiles)?, Blocks::new(seed, n, block_size)?, tracked, acc, acc_speeds, bins)
        })?
        .map_err(|e| e.to_py_err(py))?;
        Ok(McStudy { inner })
    }

    #[getter]
    fn n_blocks(&self) -> u64 {
        self.inner.n_blocks()
    }

    #[getter]
    fn input_names(&self) -> Vec<&'static str> {
        self.inner.prior.model.input_names().to_vec()
    }

    #[getter]
    fn output_names(&self) -> Vec<&'static str> {
        self.inner.prior.model.output_names()
    }

    /// (group, part) of each coordinate of a design, in the order `run_uniforms` reads them.
    #[getter]
    fn dimensions(&self) -> Vec<(String, String)> {
        self.inner.dimensions()
    }

    /// Runs blocks [start, end) with the GIL released; returns their statistics.
    #[pyo3(signature = (start, end, threads=None))]
    fn run(&self, py: Python<'_>, start: u64, end: u64, threads: Option<usize>) -> PyResult<McAccumulator> {
        let study = &self.inner;
        let acc = run_detached(py, threads, || study.run(start..end))?;
        Ok(McAccumulator { inner: acc })
    }

    fn empty(&self) -> McAccumulator {
        McAccumulator { inner: self.inner.empty_accumulator() }
    }

    /// Statistics of a design: `u` is an (m, len(dimensions)) array of uniforms in [0, 1],
    /// mapped to inputs by the core, solved and folded in blocks of `block_size` rows, with
    /// the GIL released.
    #[pyo3(signature = (u, threads=None))]
    fn run_uniforms(&self, py: Python<'_>, u: PyReadonlyArray2<'_, f64>, threads: Option<usize>) -> PyResult<McAccumulator> {
        let study = &self.inner;
        let u = design(study, &u).map_err(|e| e.to_py_err(py))?;
        let acc = run_detached(py, threads, || study.run_uniforms(u))?.map_err(|e| e.to_py_err(py))?;
        Ok(McAccumulator { inner: acc })
    }

    /// The tracked outputs (one array each) and statuses of a design's samples, as
    /// `run_uniforms` maps and solves them.
    #[pyo3(signature = (u, threads=None))]
    fn solve_uniforms<'py>(&self, py: Python<'py>, u: PyReadonlyArray2<'py, f64>, threads: Option<usize>) -> PyResult<SolvedColumns<'py>> {
        let study = &self.inner;
        let u = design(study, &u).map_err(|e| e.to_py_err(py))?;
        let s = run_detached(py, threads, || study.solve_uniforms(u))?.map_err(|e| e.to_py_err(py))?;
        Ok((s.outputs.into_iter().map(|c| c.into_pyarray(py)).collect(), s.status.into_pyarray(py)))
    }

    /// The first k samples: (inputs by column, profiles as (k, points) arrays, outputs by
    /// column, status).
    #[allow(clippy::type_complexity)]
    fn samples<'py>(
        &self,
        py: Python<'py>,
        k: usize,
    ) -> PyResult<(Vec<Bound<'py, PyArray1<f64>>>, Vec<Bound<'py, PyArray2<f64>>>, Vec<Bound<'py, PyArray1<f64>>>, Bound<'py, PyArray1<u8>>)>
    {
        let study = &self.inner;
        let s = run_detached(py, Some(1), || study.samples(k))?;
        let rows = s.status.len();
        let profiles = s
            .profiles
            .into_iter()
            .zip(self.inner.profiles())
            .map(|(p, spec)| {
                Array2::from_shape_vec((rows, spec.mean.len()), p)
                    .map(|a| a.into_pyarray(py))
                    .map_err(|e| PyValueError::new_err(e.to_string()))
            })
            .collect::<PyResult<Vec<_>>>()?;
        Ok((
            s.inputs.into_iter().map(|c| c.into_pyarray(py)).collect(),
            profiles,
            s.outputs.into_iter().map(|c| c.into_pyarray(py)).collect(),
            s.status.into_pyarray(py),
        ))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Face>()?;
    m.add_class::<Contact>()?;
    m.add_class::<RatioMode>()?;
    m.add_class::<PyModel>()?;
    m.add_class::<PyDist>()?;
    m.add_class::<PyPair>()?;
    m.add_class::<PyProfileSpec>()?;
    m.add_class::<McStudy>()?;
    Ok(())
}
