//! The paper's metrics (crates/metrics) over lists: offline scores of predicted trees against
//! reference trees, and simulation SR / Pass@k / BT-valid over attempts grouped by task.

use crate::errors::{bad_argument, guard};
use metrics::offline::{OfflineReport, OfflineScorer, Subset};
use metrics::sim::{AttemptOutcome, TaskAttempts, summarize_tasks};
use metrics::structure::TagSet;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::collections::BTreeMap;

/// Scores `predictions` (raw model text or XML; None: no output) against `references` (the
/// reference trees, same length and order). `subsets`: "linear" / "decorator" per sample (None:
/// inferred from the reference's tags); `times`: seconds per prediction; `tags`: "paper" (five
/// decorator tags) or "reference" (nine). Returns `{"scores": [per sample], "all", "linear",
/// "decorator"}`, the summaries as `bt-eval` reports them.
#[pyfunction]
#[pyo3(signature = (references, predictions, subsets=None, times=None, tags="paper"))]
fn offline_metrics<'py>(
    py: Python<'py>,
    references: Vec<String>,
    predictions: Vec<Option<String>>,
    subsets: Option<Vec<Option<String>>>,
    times: Option<Vec<Option<f64>>>,
    tags: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let n = references.len();
    let same_length = |name: &str, len: usize| {
        if len == n { Ok(()) } else { Err(bad_argument(py, format!("{name} has {len} entries, references {n}"))) }
    };
    same_length("predictions", predictions.len())?;
    let subsets = subsets.unwrap_or_else(|| vec![None; n]);
    same_length("subsets", subsets.len())?;
    let times = times.unwrap_or_else(|| vec![None; n]);
    same_length("times", times.len())?;
    let tags = match tags {
        "paper" => TagSet::Paper,
        "reference" => TagSet::Reference,
        other => return Err(bad_argument(py, format!("tags must be 'paper' or 'reference', not '{other}'"))),
    };
    let subsets = subsets
        .iter()
        .map(|label| match label {
            None => Ok(None),
            Some(l) => Subset::parse(l)
                .map(Some)
                .ok_or_else(|| bad_argument(py, format!("'{l}' is not a subset (linear or decorator)"))),
        })
        .collect::<PyResult<Vec<_>>>()?;
    guard(py, || {
        let scores = py.detach(|| {
            let scorer =
                OfflineScorer::new(bt_validate::Validator::new(bt_core::Registry::pal_v1(), Default::default()), tags);
            (0..n)
                .map(|i| {
                    let gold = scorer.gold(&references[i], subsets[i]);
                    let mut score = scorer.score(&gold, predictions[i].as_deref());
                    score.time = times[i];
                    score
                })
                .collect::<Vec<_>>()
        });
        let report = OfflineReport::new(&scores);
        let out = PyDict::new(py);
        out.set_item("scores", pythonize::pythonize(py, &scores)?)?;
        out.set_item("all", pythonize::pythonize(py, &report.all)?)?;
        out.set_item("linear", pythonize::pythonize(py, &report.linear)?)?;
        out.set_item("decorator", pythonize::pythonize(py, &report.decorator)?)?;
        Ok(out)
    })
}

/// The simulation metrics over `attempts`, each `(task, attempt, success, bt_valid)` with attempts
/// numbered from 1 per task: `{"tasks", "attempts", "bt_valid", "sr", "pass_any",
/// "pass_unbiased", "k"}` (ratios as `{"count", "total"}`, means as `{"mean", "std"}` or None).
#[pyfunction]
#[pyo3(signature = (attempts, k=3))]
fn sim_metrics<'py>(py: Python<'py>, attempts: Vec<(String, u32, bool, bool)>, k: u32) -> PyResult<Bound<'py, PyAny>> {
    guard(py, || {
        let mut tasks: BTreeMap<String, TaskAttempts> = BTreeMap::new();
        for (task, number, success, bt_valid) in attempts {
            tasks
                .entry(task.clone())
                .or_default()
                .insert(number, AttemptOutcome { success, bt_valid })
                .map_err(|e| bad_argument(py, format!("task {task}: {e}")))?;
        }
        Ok(pythonize::pythonize(py, &summarize_tasks(tasks.values(), k))?)
    })
}

/// The unbiased Pass@k estimate for `n` samples with `c` successes, or None when undefined
/// (`n < k`, `k == 0` or `c > n`).
#[pyfunction]
fn pass_at_k(n: usize, c: usize, k: usize) -> Option<f64> {
    metrics::sim::pass_at_k(n, c, k)
}

/// Adds the metric functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(offline_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(sim_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(pass_at_k, m)?)
}
