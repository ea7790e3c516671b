//! The exception hierarchy, and the guard that turns a Rust panic into an exception.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use std::panic::{AssertUnwindSafe, catch_unwind};

create_exception!(
    mmbt,
    MmbtError,
    PyException,
    "Base class of every error mmbt raises; `code` is the diagnostic code or None."
);
create_exception!(mmbt, ExtractError, MmbtError, "No tree (or no scene analysis) could be extracted from the text.");
create_exception!(mmbt, UnknownTaskError, MmbtError, "No benchmark task has the name given.");
create_exception!(mmbt, SimulationError, MmbtError, "The episode could not be run (bad input to the simulator).");
create_exception!(mmbt, InternalError, MmbtError, "A bug in mmbt: Rust panicked; the message says where.");

/// Adds the exception classes to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("MmbtError", py.get_type::<MmbtError>())?;
    m.add("ExtractError", py.get_type::<ExtractError>())?;
    m.add("UnknownTaskError", py.get_type::<UnknownTaskError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    Ok(())
}

/// An exception of class `E` with `message`, its `code` attribute set to `code` (None when absent).
pub fn error<E: pyo3::PyTypeInfo>(py: Python<'_>, message: String, code: Option<&str>) -> PyErr {
    let err = PyErr::from_type(py.get_type::<E>(), message);
    // Setting an attribute on a fresh exception instance cannot fail short of memory exhaustion,
    // and then the exception without its code is still the right one to raise.
    let _ = err.value(py).setattr("code", code);
    err
}

/// A `ValueError`-like mmbt error for a bad argument.
pub fn bad_argument(py: Python<'_>, message: String) -> PyErr {
    error::<MmbtError>(py, message, None)
}

/// Runs `body`, turning a panic into `InternalError` so that no unwind reaches Python.
pub fn guard<T>(py: Python<'_>, body: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(result) => result,
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic without a message".to_owned());
            Err(error::<InternalError>(py, format!("internal error (please report it): {what}"), None))
        }
    }
}
