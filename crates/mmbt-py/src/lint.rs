//! `mmbt.lint` and `mmbt.Linter`: bt-validate's verdicts and diagnostics, in the JSON shape of
//! `bt-lint --json` (bt-validate's `JsonReport`, converted field for field).

use crate::errors::{bad_argument, guard};
use bt_core::Registry;
use bt_validate::render::json::JsonReport;
use bt_validate::{Options, Report, Validator};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyString};

/// Whether the input is XML or model text (bt-lint's `--extract`).
#[derive(Clone, Copy)]
enum Extract {
    /// Model text is extracted unless it starts with '<' (bt-lint on standard input).
    Auto,
    /// Always extract the tree from model text.
    Always,
    /// The input is XML as given (bt-lint on a `.xml` file or a `--jsonl` record).
    Never,
}

impl Extract {
    fn parse(py: Python<'_>, name: &str) -> PyResult<Extract> {
        match name {
            "auto" => Ok(Extract::Auto),
            "always" => Ok(Extract::Always),
            "never" => Ok(Extract::Never),
            other => Err(bad_argument(py, format!("extract must be 'auto', 'always' or 'never', not '{other}'"))),
        }
    }
}

/// A validator for one choice of allowed actions and conditions; reuse it for many trees.
#[pyclass(module = "mmbt", frozen)]
pub struct Linter {
    validator: Validator,
}

#[pymethods]
impl Linter {
    /// A linter for the embedded PAL v1 library: `allowed` actions and `conditions` (every one of
    /// the library's when None). An allowed name the library lacks raises `MmbtError`.
    #[new]
    #[pyo3(signature = (allowed=None, conditions=None))]
    fn new(py: Python<'_>, allowed: Option<Vec<String>>, conditions: Option<Vec<String>>) -> PyResult<Linter> {
        guard(py, || {
            let registry = Registry::pal_v1();
            let trim = |names: Vec<String>| {
                names.into_iter().map(|s| s.trim().to_owned()).collect::<std::collections::BTreeSet<_>>()
            };
            let options = Options { allowed_actions: allowed.map(trim), allowed_conditions: conditions.map(trim) };
            if let Some(allowed) = &options.allowed_actions
                && let Some(unknown) = allowed.iter().find(|a| !registry.library().primitives.contains_key(*a))
            {
                return Err(bad_argument(
                    py,
                    format!("allowed names '{unknown}', which is not a primitive of the library"),
                ));
            }
            Ok(Linter { validator: Validator::new(registry, options) })
        })
    }

    /// Judges one input (str or bytes) as `bt-lint --json` does; see `mmbt.lint`.
    #[pyo3(signature = (xml, extract="auto", id="<input>"))]
    fn lint<'py>(&self, xml: &Bound<'py, PyAny>, extract: &str, id: &str) -> PyResult<Bound<'py, PyAny>> {
        let py = xml.py();
        let mode = Extract::parse(py, extract)?;
        let input = Input::from_python(xml)?;
        guard(py, || {
            let report = py.detach(|| judge(&self.validator, &input, mode));
            Ok(pythonize::pythonize(py, &JsonReport::new(id, &report))?)
        })
    }
}

/// The text handed in: a str, or bytes (judged as bytes, so that bad UTF-8 is a diagnostic).
enum Input {
    Text(String),
    Bytes(Vec<u8>),
}

impl Input {
    fn from_python(value: &Bound<'_, PyAny>) -> PyResult<Input> {
        if let Ok(bytes) = value.cast::<PyBytes>() {
            return Ok(Input::Bytes(bytes.as_bytes().to_vec()));
        }
        Ok(Input::Text(value.cast::<PyString>()?.to_str()?.to_owned()))
    }

    fn bytes(&self) -> &[u8] {
        match self {
            Input::Text(s) => s.as_bytes(),
            Input::Bytes(b) => b,
        }
    }
}

/// bt-lint's choice of validator entry point for one input.
fn judge(validator: &Validator, input: &Input, mode: Extract) -> Report {
    match (std::str::from_utf8(input.bytes()), mode) {
        (Ok(text), Extract::Always) => validator.validate_extracted(text),
        (Ok(text), Extract::Auto) => validator.validate_model_output(text),
        _ => validator.validate_bytes(input.bytes()),
    }
}

/// Judges `xml` (str or bytes) as `bt-lint --json` would: a dict `{"id", "xml_valid",
/// "btcpp_valid", "conformant", "diagnostics": [{"code", "name", "severity", "message", "line",
/// "column", "help"?}]}`. `extract`: "auto" (model text is extracted unless it starts with '<'),
/// "always", or "never" (XML as given, as for a `.xml` file).
#[pyfunction]
#[pyo3(signature = (xml, allowed=None, conditions=None, extract="auto", id="<input>"))]
fn lint<'py>(
    xml: &Bound<'py, PyAny>,
    allowed: Option<Vec<String>>,
    conditions: Option<Vec<String>>,
    extract: &str,
    id: &str,
) -> PyResult<Bound<'py, PyAny>> {
    Linter::new(xml.py(), allowed, conditions)?.lint(xml, extract, id)
}

/// Adds `lint` and `Linter`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Linter>()?;
    m.add_function(wrap_pyfunction!(lint, m)?)
}
