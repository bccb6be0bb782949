//! `crashmc._core`: the thin pyo3 layer over `crashmc-core`.
//!
//! It only converts arguments (1-D float64 columns of length 1 or n, prepared and broadcast by
//! the Python package), releases the GIL around the parallel batch work, maps errors, and turns
//! structure-of-arrays results into numpy arrays without copying. All physics and all input
//! rules live in the core.

mod columns;
mod errors;
mod infer;
mod mc;
mod stats;
mod weighted;

use std::panic::{catch_unwind, AssertUnwindSafe};

use crashmc_core::batch;
use crashmc_core::kernel::status::OVERFLOW_RULE;
use crashmc_core::kernel::{self, Col, Kernel, ProfileCol};
use crashmc_core::physics::crash3::{self, Crash3Input, ProfileCols};
use crashmc_core::physics::crush::{self, Face};
use crashmc_core::physics::energy::{self, Contact, EnergyInput, EnergyOutput};
use crashmc_core::physics::momentum::{self, MomentumInput, MomentumOutput, RatioMode};
use crashmc_core::physics::nondim::{self, NondimInput, NondimOutput};
use crashmc_core::physics::stiffness;
use crashmc_core::{Invalid, Status};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::{InternalError, ToPyErr};
use pyo3::types::PyDict;

/// (dict of output columns, status array, reason) where reason names the broken rule of an
/// invalid single-sample call, for the Python layer's scalar error messages.
type BatchResult<'py> = (Bound<'py, PyDict>, Bound<'py, PyArray1<u8>>, Option<(&'static str, &'static str)>);

fn columns<'a, const I: usize>(arrays: &'a [PyReadonlyArray1<'_, f64>], names: &[&str; I], n: usize) -> PyResult<[Col<'a>; I]> {
    if arrays.len() != I {
        return Err(PyValueError::new_err(format!("expected {I} input columns, got {}", arrays.len())));
    }
    let mut cols = [Col::broadcast(&f64::NAN); I];
    for (k, a) in arrays.iter().enumerate() {
        let s = a.as_slice().map_err(|_| PyValueError::new_err(format!("{}: column must be contiguous", names[k])))?;
        if s.len() != 1 && s.len() != n {
            return Err(PyValueError::new_err(format!("{}: column has {} values, expected 1 or {n}", names[k], s.len())));
        }
        cols[k] = Col::new(s);
    }
    Ok(cols)
}

fn profile<'a>(arr: &'a PyReadonlyArray2<'_, f64>, name: &str, n: usize) -> PyResult<ProfileCol<'a>> {
    let shape = arr.shape();
    let (rows, width) = (shape[0], shape[1]);
    if rows != 1 && rows != n {
        return Err(PyValueError::new_err(format!("{name}: {rows} profiles, expected 1 or {n}")));
    }
    let data = arr.as_slice().map_err(|_| PyValueError::new_err(format!("{name}: profile array must be contiguous")))?;
    Ok(ProfileCol::new(data, rows, width))
}

fn face(name: &str, s: &str) -> PyResult<Face> {
    Face::parse(s).ok_or_else(|| PyValueError::new_err(format!("{name} must be one of 'front', 'right', 'rear', 'left', got {s:?}")))
}

/// Runs a batch with the GIL released, on `threads` threads, turning any panic into
/// `InternalError` so that it never reaches Python as a PanicException.
pub(crate) fn run_detached<T: Send>(py: Python<'_>, threads: Option<usize>, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    py.detach(|| catch_unwind(AssertUnwindSafe(|| batch::install(threads, f))))
        .map_err(|p| {
            let msg = p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned());
            InternalError::new_err(format!("crashmc core panicked: {}", msg.unwrap_or_default()))
        })?
        .map_err(|e| e.to_py_err(py))
}

/// Samples per GIL-free stretch of a batch: between slabs the binding takes the GIL back to
/// run Python's signal handlers, so Ctrl-C stops a long batch within one slab (tens of ms).
const SLAB: usize = 1 << 18;

/// [`batch::run_range_into`] in slabs of [`SLAB`] samples, each with the GIL released, checking for
/// signals (KeyboardInterrupt) between them. Samples are independent, so the slabs change no bit.
fn run_slabs<const O: usize, K: Kernel<O>>(
    py: Python<'_>,
    threads: Option<usize>,
    mut cols: [&mut [f64]; O],
    st: &mut [u8],
    kernel: &K,
) -> PyResult<()> {
    let n = st.len();
    // Non-temporal stores or plain ones, by the size of the whole batch, not of a slab.
    let nt = batch::non_temporal(n, batch::stored(&cols));
    let mut start = 0;
    while start < n {
        let end = n.min(start + SLAB);
        let slab = cols.each_mut().map(|c| if c.is_empty() { &mut [][..] } else { &mut c[start..end] });
        run_detached(py, threads, || batch::run_range_into_non_temporal(start, slab, &mut st[start..end], kernel, nt))?;
        py.check_signals()?;
        start = end;
    }
    Ok(())
}

/// Caller-provided output buffers (`out=`): one float64 array per output column and the
/// status array, each with one value per sample.
type Out<'py> = (Vec<Bound<'py, PyArray1<f64>>>, Bound<'py, PyArray1<u8>>);

/// Allocates the output columns as numpy arrays ([`columns::fresh_columns`]; Python owns them
/// with no copy), or takes the caller's `out` buffers, which saves the first-
/// touch page faults of fresh memory; fills them with `kernel` with the GIL released; and for
/// an invalid one-sample call adds the rule it breaks (from `why`).
#[allow(clippy::too_many_arguments)]
fn run_model<'py, const O: usize, K: Kernel<O>>(
    py: Python<'py>,
    n: usize,
    threads: Option<usize>,
    names: impl IntoIterator<Item = &'static str>,
    kernel: K,
    why: impl FnOnce() -> Result<(), Invalid>,
    out: Option<Out<'py>>,
    outputs: Option<Vec<usize>>,
) -> PyResult<BatchResult<'py>> {
    // `outputs`: the indices of the wanted output columns (None: all). The others are
    // computed but never stored.
    let mut wanted = [outputs.is_none(); O];
    for k in outputs.unwrap_or_default() {
        *wanted.get_mut(k).ok_or_else(|| PyValueError::new_err(format!("outputs: index {k} is out of range (< {O})")))? = true;
    }
    let count = wanted.iter().filter(|w| **w).count();
    let (arrays, status) = match out {
        Some((arrays, status)) if arrays.len() == count => (arrays, status),
        Some((arrays, _)) => return Err(PyValueError::new_err(format!("out: expected {count} output arrays, got {}", arrays.len()))),
        // SAFETY: `run_slabs` below writes every value of every column (and status) before they
        // are returned; on error they are dropped unseen.
        None => (unsafe { columns::fresh_columns(py, count, n)? }, unsafe { PyArray1::<u8>::new(py, n, false) }),
    };
    let invalid_single = {
        // Borrow checks refuse read-only buffers, one buffer given twice, and a buffer that is
        // also an input column (inputs are borrowed read-only for the call).
        let bad = |e: String| PyValueError::new_err(format!("out: {e}"));
        let mut rw = arrays
            .iter()
            .map(|a| a.try_readwrite().map_err(|e| bad(e.to_string())))
            .collect::<PyResult<Vec<PyReadwriteArray1<'py, f64>>>>()?;
        let mut st_rw = status.try_readwrite().map_err(|e| bad(e.to_string()))?;
        let mut cols_vec = Vec::with_capacity(count);
        for a in rw.iter_mut() {
            cols_vec.push(a.as_slice_mut().map_err(|_| bad("arrays must be C-contiguous".into()))?);
        }
        let st = st_rw.as_slice_mut().map_err(|_| bad("arrays must be C-contiguous".into()))?;
        if cols_vec.iter().any(|c| c.len() != n) || st.len() != n {
            return Err(bad(format!("arrays must have {n} values")));
        }
        let mut it = cols_vec.into_iter();
        let cols: [&mut [f64]; O] = core::array::from_fn(|k| if wanted[k] { it.next().unwrap_or_default() } else { &mut [][..] });
        run_slabs(py, threads, cols, st, &kernel)?;
        n == 1 && st[0] == Status::InvalidInput as u8
    };
    let dict = PyDict::new(py);
    for (name, arr) in names.into_iter().zip(wanted).filter(|(_, w)| *w).map(|(name, _)| name).zip(arrays) {
        dict.set_item(name, arr)?;
    }
    // An invalid sample whose inputs pass validation overflowed f64 (§10 overflow guard).
    let reason = if invalid_single { Some(why().err().map_or(("inputs", OVERFLOW_RULE), |r| (r.arg, r.rule))) } else { None };
    Ok((dict, status, reason))
}

fn ratio_mode(s: &str) -> PyResult<RatioMode> {
    match s {
        "mu_frac" => Ok(RatioMode::FractionOfCritical),
        "mu" => Ok(RatioMode::Absolute),
        "mu_max" => Ok(RatioMode::FrictionLimit),
        _ => Err(PyValueError::new_err(format!("ratio mode must be 'mu_frac', 'mu' or 'mu_max', got {s:?}"))),
    }
}

/// Momentum method (docs/model.md §3) over columns in `MOMENTUM_INPUTS` order.
#[pyfunction(name = "momentum")]
#[pyo3(signature = (columns, n, ratio_mode, threads=None, out=None, outputs=None))]
#[allow(clippy::too_many_arguments)]
fn py_momentum<'py>(
    py: Python<'py>,
    columns: Vec<PyReadonlyArray1<'py, f64>>,
    n: usize,
    ratio_mode: &str,
    threads: Option<usize>,
    out: Option<Out<'py>>,
    outputs: Option<Vec<usize>>,
) -> PyResult<BatchResult<'py>> {
    let mode = self::ratio_mode(ratio_mode)?;
    let cols = self::columns(&columns, &MomentumInput::NAMES, n)?;
    run_model(
        py,
        n,
        threads,
        MomentumOutput::NAMES,
        momentum::kernel(&cols, mode),
        || momentum::validate(&MomentumInput::from_array(&kernel::row(&cols, 0)), mode),
        out,
        outputs,
    )
}

/// Energy method (docs/model.md §4) over columns in `ENERGY_INPUTS` order.
#[pyfunction(name = "energy")]
#[pyo3(signature = (columns, n, sideswipe, threads=None, out=None, outputs=None))]
#[allow(clippy::too_many_arguments)]
fn py_energy<'py>(
    py: Python<'py>,
    columns: Vec<PyReadonlyArray1<'py, f64>>,
    n: usize,
    sideswipe: bool,
    threads: Option<usize>,
    out: Option<Out<'py>>,
    outputs: Option<Vec<usize>>,
) -> PyResult<BatchResult<'py>> {
    let contact = if sideswipe { Contact::Sideswipe } else { Contact::Pinned };
    let cols = self::columns(&columns, &EnergyInput::NAMES, n)?;
    run_model(
        py,
        n,
        threads,
        EnergyOutput::NAMES,
        energy::kernel(&cols, contact),
        || energy::validate(&EnergyInput::from_array(&kernel::row(&cols, 0)), contact),
        out,
        outputs,
    )
}

/// Energy method from two crush profiles (docs/model.md §4 + §6); profiles are (1 or n, points).
#[pyfunction(name = "crash3")]
#[pyo3(signature = (columns, depths1, positions1, face1, depths2, positions2, face2, n, threads=None, out=None, outputs=None))]
#[allow(clippy::too_many_arguments)]
fn py_crash3<'py>(
    py: Python<'py>,
    columns: Vec<PyReadonlyArray1<'py, f64>>,
    depths1: PyReadonlyArray2<'py, f64>,
    positions1: PyReadonlyArray2<'py, f64>,
    face1: &str,
    depths2: PyReadonlyArray2<'py, f64>,
    positions2: PyReadonlyArray2<'py, f64>,
    face2: &str,
    n: usize,
    threads: Option<usize>,
    out: Option<Out<'py>>,
    outputs: Option<Vec<usize>>,
) -> PyResult<BatchResult<'py>> {
    let cols = self::columns(&columns, &Crash3Input::NAMES, n)?;
    let prof = ProfileCols {
        depths1: profile(&depths1, "depths1", n)?,
        positions1: profile(&positions1, "positions1", n)?,
        face1: face("face1", face1)?,
        depths2: profile(&depths2, "depths2", n)?,
        positions2: profile(&positions2, "positions2", n)?,
        face2: face("face2", face2)?,
    };
    run_model(
        py,
        n,
        threads,
        crash3::output_names(),
        crash3::kernel(&cols, &prof),
        || crash3::validate(&Crash3Input::from_array(&kernel::row(&cols, 0)), &prof.at(0)),
        out,
        outputs,
    )
}

/// Non-dimensional model (docs/model.md §8) over columns in `NONDIM_INPUTS` order.
#[pyfunction(name = "nondimensional")]
#[pyo3(signature = (columns, n, threads=None, out=None, outputs=None))]
fn py_nondimensional<'py>(
    py: Python<'py>,
    columns: Vec<PyReadonlyArray1<'py, f64>>,
    n: usize,
    threads: Option<usize>,
    out: Option<Out<'py>>,
    outputs: Option<Vec<usize>>,
) -> PyResult<BatchResult<'py>> {
    let cols = self::columns(&columns, &NondimInput::NAMES, n)?;
    run_model(
        py,
        n,
        threads,
        NondimOutput::NAMES,
        nondim::kernel(&cols),
        || nondim::validate(&NondimInput::from_array(&kernel::row(&cols, 0))),
        out,
        outputs,
    )
}

/// Crush energy (docs/model.md §6); `columns` = [A, B, alpha].
#[pyfunction(name = "crush_energy")]
#[pyo3(signature = (depths, positions, columns, n, threads=None))]
fn py_crush_energy<'py>(
    py: Python<'py>,
    depths: PyReadonlyArray2<'py, f64>,
    positions: PyReadonlyArray2<'py, f64>,
    columns: Vec<PyReadonlyArray1<'py, f64>>,
    n: usize,
    threads: Option<usize>,
) -> PyResult<BatchResult<'py>> {
    let (d, p) = (profile(&depths, "depths", n)?, profile(&positions, "positions", n)?);
    let cols = self::columns(&columns, &["A", "B", "alpha"], n)?;
    run_model(
        py,
        n,
        threads,
        ["energy"],
        crush::energy_kernel(d, p, &cols),
        || {
            let [a, b, alpha] = kernel::row(&cols, 0);
            crush::validate_energy(d.at(0), p.at(0), a, b, alpha)
        },
        None,
        None,
    )
}

/// Crush centroid (docs/model.md §6): columns w, c, area.
#[pyfunction(name = "crush_centroid")]
#[pyo3(signature = (depths, positions, n, threads=None))]
fn py_crush_centroid<'py>(
    py: Python<'py>,
    depths: PyReadonlyArray2<'py, f64>,
    positions: PyReadonlyArray2<'py, f64>,
    n: usize,
    threads: Option<usize>,
) -> PyResult<BatchResult<'py>> {
    let (d, p) = (profile(&depths, "depths", n)?, profile(&positions, "positions", n)?);
    run_model(
        py,
        n,
        threads,
        ["w", "c", "area"],
        crush::centroid_kernel(d, p),
        || crush::validate_profile("depths", "positions", d.at(0), p.at(0)),
        None,
        None,
    )
}

/// Contact point in the body frame (docs/model.md §6); `columns` = [width, a, b].
#[pyfunction(name = "contact_point")]
#[pyo3(signature = (depths, positions, face, columns, n, threads=None))]
fn py_contact_point<'py>(
    py: Python<'py>,
    depths: PyReadonlyArray2<'py, f64>,
    positions: PyReadonlyArray2<'py, f64>,
    face: &str,
    columns: Vec<PyReadonlyArray1<'py, f64>>,
    n: usize,
    threads: Option<usize>,
) -> PyResult<BatchResult<'py>> {
    let (d, p) = (profile(&depths, "depths", n)?, profile(&positions, "positions", n)?);
    let face = self::face("face", face)?;
    let cols = self::columns(&columns, &["width", "a", "b"], n)?;
    run_model(
        py,
        n,
        threads,
        ["x", "y"],
        crush::contact_point_kernel(d, p, face, &cols),
        || {
            let [w, a, b] = kernel::row(&cols, 0);
            crush::validate_dimensions(w, a, b).and_then(|_| crush::validate_profile("depths", "positions", d.at(0), p.at(0)))
        },
        None,
        None,
    )
}

/// Stiffness from a barrier line (docs/model.md §7); `columns` = [mass, b0, b1, width].
#[pyfunction(name = "stiffness_from_barrier")]
#[pyo3(signature = (columns, n))]
fn py_stiffness_from_barrier<'py>(py: Python<'py>, columns: Vec<PyReadonlyArray1<'py, f64>>, n: usize) -> PyResult<BatchResult<'py>> {
    let cols = self::columns(&columns, &["mass", "b0", "b1", "width"], n)?;
    run_model(
        py,
        n,
        None,
        ["A", "B", "G"],
        stiffness::barrier_kernel(&cols),
        || {
            let [m, b0, b1, w] = kernel::row(&cols, 0);
            stiffness::from_barrier(m, b0, b1, w).map(|_| ())
        },
        None,
        None,
    )
}

/// Stiffness from a crash-energy line (docs/model.md §7); `columns` = [d0, d1].
#[pyfunction(name = "stiffness_from_energy_line")]
#[pyo3(signature = (columns, n))]
fn py_stiffness_from_energy_line<'py>(py: Python<'py>, columns: Vec<PyReadonlyArray1<'py, f64>>, n: usize) -> PyResult<BatchResult<'py>> {
    let cols = self::columns(&columns, &["d0", "d1"], n)?;
    run_model(
        py,
        n,
        None,
        ["A", "B", "G"],
        stiffness::energy_line_kernel(&cols),
        || {
            let [d0, d1] = kernel::row(&cols, 0);
            stiffness::from_energy_line(d0, d1).map(|_| ())
        },
        None,
        None,
    )
}

/// Threads a call with `threads` would use (None: the global pool).
#[pyfunction(name = "thread_count")]
#[pyo3(signature = (threads=None))]
fn py_thread_count(threads: Option<usize>) -> usize {
    batch::current_threads(threads)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add("MOMENTUM_INPUTS", MomentumInput::NAMES.to_vec())?;
    m.add("MOMENTUM_OUTPUTS", MomentumOutput::NAMES.to_vec())?;
    m.add("ENERGY_INPUTS", EnergyInput::NAMES.to_vec())?;
    m.add("ENERGY_OUTPUTS", EnergyOutput::NAMES.to_vec())?;
    m.add("CRASH3_INPUTS", Crash3Input::NAMES.to_vec())?;
    m.add("CRASH3_OUTPUTS", crash3::output_names().collect::<Vec<_>>())?;
    m.add("NONDIM_INPUTS", NondimInput::NAMES.to_vec())?;
    m.add("NONDIM_OUTPUTS", NondimOutput::NAMES.to_vec())?;
    m.add("STATUS_NAMES", Status::ALL.iter().map(|s| s.name()).collect::<Vec<_>>())?;
    m.add("SIN_THETA_MIN", energy::SIN_THETA_MIN)?;
    m.add("AMPLIFICATION_MAX", energy::AMPLIFICATION_MAX)?;
    m.add("SPEED_OUTPUTS", energy::SPEED_OUTPUTS.to_vec())?;
    m.add("ALPHA_WARN", crush::ALPHA_WARN)?;
    m.add("ENERGY_RTOL", momentum::ENERGY_RTOL)?;
    m.add("COS_ALPHA_MIN", crush::COS_ALPHA_MIN)?;
    m.add("CHUNK", batch::CHUNK)?;
    m.add("G", crashmc_core::physics::G)?;
    let faces = PyDict::new(m.py());
    for f in crush::Face::ALL {
        faces.set_item(f.name(), f.normal_angle())?;
    }
    m.add("FACE_NORMAL_ANGLES", faces)?;
    m.add("ISA", crashmc_core::simd::isa().name())?;
    m.add_function(wrap_pyfunction!(py_momentum, m)?)?;
    m.add_function(wrap_pyfunction!(py_energy, m)?)?;
    m.add_function(wrap_pyfunction!(py_crash3, m)?)?;
    m.add_function(wrap_pyfunction!(py_nondimensional, m)?)?;
    m.add_function(wrap_pyfunction!(py_crush_energy, m)?)?;
    m.add_function(wrap_pyfunction!(py_crush_centroid, m)?)?;
    m.add_function(wrap_pyfunction!(py_contact_point, m)?)?;
    m.add_function(wrap_pyfunction!(py_stiffness_from_barrier, m)?)?;
    m.add_function(wrap_pyfunction!(py_stiffness_from_energy_line, m)?)?;
    m.add_function(wrap_pyfunction!(py_thread_count, m)?)?;
    m.add_function(wrap_pyfunction!(columns::py_column_cache, m)?)?;
    m.add_class::<columns::ColumnBuffer>()?;
    mc::register(m)?;
    infer::register(m)?;
    stats::register(m)?;
    Ok(())
}
