//! The exceptions crashmc raises, defined here and registered in `crashmc._core`
//! (`crashmc.errors` re-exports them), and the one mapping of the core's error types to them:
//! a refused input or option is `InputError(arg, rule)`, a core failure `InternalError`.

use std::ffi::CStr;

use crashmc_core::batch::PoolError;
use crashmc_core::infer::state::StateError;
use crashmc_core::mc::StudyError;
use crashmc_core::stats::StatsError;
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyType};

create_exception!(_core, InternalError, PyRuntimeError, "A failure inside crashmc's Rust core (a bug: please report it).");

/// `InputError`'s class body. It is Python so that Python subclasses (a case file's
/// CaseError, the NHTSA reader's errors) keep their own `__init__`, which a native exception
/// type's `__new__` would not let them.
const INPUT_ERROR: &CStr = cr#"
class InputError(ValueError):
    """An argument breaks a rule of docs/model.md §10 (scalar calls) or has an unusable form.

    ``arg`` names the argument and ``rule`` states the rule it breaks.
    """

    arg = ""
    rule = ""
    value = None

    def __init__(self, arg, rule, value=None, *, show_value=True):
        self.arg = arg
        self.rule = rule
        self.value = value
        message = f"{arg} {rule}"
        if show_value:
            message += f", got {value!r}"
        super().__init__(message)

    def __reduce__(self):
        # pickled by state, not by arguments: a subclass's __init__ takes others, and an
        # error raised on a Dask worker is pickled back to the caller
        return (InputError._rebuild, (type(self), self.args, self.__dict__))

    @staticmethod
    def _rebuild(cls, args, state):
        error = cls.__new__(cls)
        error.args = args
        error.__dict__.update(state)
        return error


# the module that registers it, where pickle finds it
InputError.__module__ = InputError._rebuild.__module__ = "crashmc._core"
"#;

static INPUT_ERROR_TYPE: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// Defines the exceptions and adds them to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let body = PyModule::from_code(py, INPUT_ERROR, c"crashmc/_core/errors.py", c"crashmc._core._errors")?;
    let cls = body.getattr("InputError")?.cast_into::<PyType>()?;
    m.add("InputError", &cls)?;
    let _ = INPUT_ERROR_TYPE.set(py, cls.unbind());
    m.add("InternalError", py.get_type::<InternalError>())?;
    Ok(())
}

/// `InputError(arg, rule)`, shown without a value (the rule states it).
pub(crate) fn input_error(py: Python<'_>, arg: &str, rule: &str) -> PyErr {
    let make = || -> PyResult<PyErr> {
        let cls = INPUT_ERROR_TYPE.get(py).ok_or_else(|| InternalError::new_err("crashmc._core.InputError is not defined"))?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("show_value", false)?;
        Ok(PyErr::from_value(cls.bind(py).call((arg, rule), Some(&kwargs))?))
    };
    make().unwrap_or_else(|err| err)
}

/// A core error as the Python exception its kind maps to.
pub(crate) trait ToPyErr {
    fn to_py_err(self, py: Python<'_>) -> PyErr;
}

impl ToPyErr for StudyError {
    fn to_py_err(self, py: Python<'_>) -> PyErr {
        input_error(py, self.arg(), self.rule())
    }
}

impl ToPyErr for PoolError {
    fn to_py_err(self, py: Python<'_>) -> PyErr {
        input_error(py, "threads", &format!("cannot start {} threads ({})", self.threads, self.reason))
    }
}

/// Statistics and states that cannot be merged or read: a ValueError, which the Python layer
/// reports against the checkpoint or result the bytes came from.
impl ToPyErr for StatsError {
    fn to_py_err(self, _py: Python<'_>) -> PyErr {
        PyValueError::new_err(self.to_string())
    }
}

impl ToPyErr for crashmc_core::stats::codec::DecodeError {
    fn to_py_err(self, _py: Python<'_>) -> PyErr {
        PyValueError::new_err(format!("the bytes are {self}"))
    }
}

impl ToPyErr for StateError {
    fn to_py_err(self, _py: Python<'_>) -> PyErr {
        PyValueError::new_err(self.to_string())
    }
}
