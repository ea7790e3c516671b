//! The student prompt builder (bt-core's `prompt`), for the embedded PAL v1 library.

use crate::errors::guard;
use bt_core::PrimitiveLibrary;
use bt_core::prompt::{STUDENT_SYSTEM_PROMPT, episode_prompt, signature, student_user_text};
use pyo3::prelude::*;

/// The per-episode prompt: `Instruction:` and `Allowed Actions: [ID(params), ...]` lines, plus
/// `Allowed Conditions: [...]` when `conditions` is not empty; each line ends in a newline.
#[pyfunction(name = "episode_prompt")]
#[pyo3(signature = (instruction, actions, conditions=Vec::new()))]
fn py_episode_prompt(
    py: Python<'_>,
    instruction: &str,
    actions: Vec<String>,
    conditions: Vec<String>,
) -> PyResult<String> {
    guard(py, || {
        let actions: Vec<&str> = actions.iter().map(String::as_str).collect();
        let conditions: Vec<&str> = conditions.iter().map(String::as_str).collect();
        Ok(episode_prompt(&PrimitiveLibrary::pal_v1(), instruction, &actions, &conditions))
    })
}

/// The training user text a fine-tuned adapter expects: the system prompt, a blank line, then
/// `episode_prompt` without its final newline.
#[pyfunction(name = "student_user_text")]
fn py_student_user_text(py: Python<'_>, episode_prompt: &str) -> PyResult<String> {
    guard(py, || Ok(student_user_text(episode_prompt)))
}

/// `ID(param, ...)` for a primitive of PAL v1, as the prompts list it.
#[pyfunction(name = "signature")]
fn py_signature(py: Python<'_>, id: &str) -> PyResult<String> {
    guard(py, || Ok(signature(&PrimitiveLibrary::pal_v1(), id)))
}

/// Adds the prompt functions and `STUDENT_SYSTEM_PROMPT`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("STUDENT_SYSTEM_PROMPT", STUDENT_SYSTEM_PROMPT)?;
    m.add_function(wrap_pyfunction!(py_episode_prompt, m)?)?;
    m.add_function(wrap_pyfunction!(py_student_user_text, m)?)?;
    m.add_function(wrap_pyfunction!(py_signature, m)?)
}
