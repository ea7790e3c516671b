//! `mmbt.extract`: the tree and the scene analysis found in free model text.

use crate::errors::{ExtractError, error, guard};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The tree in model text, as a dict: `"xml"` (the tree's text), `"start"` and `"end"` (where it
/// lies in `text`, as str indices: `text[start:end]`), and `"scene_analysis"` (a dict of the five
/// `scene_analysis:` fields, or None when the text has no well-formed block). Raises
/// `ExtractError` when the text holds no tree.
#[pyfunction]
fn extract<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyDict>> {
    guard(py, || {
        let tree = bt_core::extract::extract_tree(text).map_err(|e| error::<ExtractError>(py, e.to_string(), None))?;
        let scene = bt_core::extract::extract_scene_analysis(text).ok();
        let char_index = |byte: usize| text[..byte.min(text.len())].chars().count();
        let out = PyDict::new(py);
        out.set_item("xml", &tree.xml)?;
        out.set_item("start", char_index(tree.span.start))?;
        out.set_item("end", char_index(tree.span.end))?;
        match scene {
            Some(scene) => out.set_item("scene_analysis", pythonize::pythonize(py, &scene)?)?,
            None => out.set_item("scene_analysis", py.None())?,
        }
        Ok(out)
    })
}

/// Adds `extract`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(extract, m)?)
}
