//! `mmbt` for Python: the burn-free libraries (bt-core, bt-validate, bddl-sim, metrics) behind a
//! small API. Results come back as plain Python objects (dicts, lists) in the same shapes the
//! command-line tools print as JSON; errors are `mmbt.MmbtError` subclasses, and a panic inside
//! Rust becomes `mmbt.InternalError` instead of crossing into Python.

mod errors;
mod extract;
mod lint;
mod metrics;
mod prompt;
mod sim;

use pyo3::prelude::*;

/// The Python module `mmbt`.
#[pymodule]
fn mmbt(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    lint::register(m)?;
    extract::register(m)?;
    sim::register(m)?;
    metrics::register(m)?;
    prompt::register(m)?;
    Ok(())
}
