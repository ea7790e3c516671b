//! The BEHAVIOR-1K simulator: `mmbt.Suite.behavior1k()`, `suite.task(name)`, `task.run(xml)`.

use crate::errors::{MmbtError, SimulationError, UnknownTaskError, bad_argument, error, guard};
use bddl_sim::benchmark::{BenchmarkError, RuleSet};
use bddl_sim::episode::{ExecMode, run_episode};
use pyo3::prelude::*;
use std::sync::Arc;

/// A benchmark suite: its tasks, parsed once.
#[pyclass(module = "mmbt", frozen)]
pub struct Suite {
    inner: Arc<bddl_sim::benchmark::Suite>,
}

/// One task of a suite.
#[pyclass(module = "mmbt", frozen)]
pub struct Task {
    suite: Arc<bddl_sim::benchmark::Suite>,
    index: usize,
}

fn benchmark_error(py: Python<'_>, e: BenchmarkError) -> PyErr {
    match e {
        BenchmarkError::UnknownTask { .. } => error::<UnknownTaskError>(py, e.to_string(), None),
        other => error::<MmbtError>(py, other.to_string(), None),
    }
}

#[pymethods]
impl Suite {
    /// The paper's 15 BEHAVIOR-1K tasks, from the data embedded in mmbt.
    #[staticmethod]
    fn behavior1k(py: Python<'_>) -> PyResult<Suite> {
        guard(py, || {
            let inner = bddl_sim::benchmark::Suite::behavior1k().map_err(|e| benchmark_error(py, e))?;
            Ok(Suite { inner: Arc::new(inner) })
        })
    }

    /// Every task, in id order.
    fn tasks(&self) -> Vec<Task> {
        (0..self.inner.tasks().len()).map(|index| Task { suite: self.inner.clone(), index }).collect()
    }

    /// The task named `name`: its id (`13_loading_the_car`), activity (`loading_the_car`) or
    /// number (`13`). Raises `UnknownTaskError` naming the closest ids otherwise.
    fn task(&self, py: Python<'_>, name: &str) -> PyResult<Task> {
        guard(py, || {
            let task = self.inner.task(name).map_err(|e| benchmark_error(py, e))?;
            let index = self.inner.tasks().iter().position(|t| t.id == task.id).expect("the suite's own task");
            Ok(Task { suite: self.inner.clone(), index })
        })
    }

    fn __len__(&self) -> usize {
        self.inner.tasks().len()
    }
}

impl Task {
    fn get(&self) -> &bddl_sim::benchmark::Task {
        &self.suite.tasks()[self.index]
    }
}

#[pymethods]
impl Task {
    /// The folder name, `00_turning_on_radio`.
    #[getter]
    fn id(&self) -> &str {
        &self.get().id
    }

    /// The BDDL activity, `turning_on_radio`.
    #[getter]
    fn activity(&self) -> &str {
        &self.get().activity
    }

    /// `"low"`, `"medium"` or `"high"`.
    #[getter]
    fn difficulty(&self) -> String {
        self.get().difficulty.to_string()
    }

    /// How many goal conditions the problem has.
    #[getter]
    fn goal_conditions(&self) -> usize {
        self.get().problem.goal_conditions().len()
    }

    /// The task's prompt: `"cot"` (chain of thought) or `"zs"` (zero-shot).
    fn prompt(&self, py: Python<'_>, condition: &str) -> PyResult<&'static str> {
        self.get()
            .prompt(condition)
            .ok_or_else(|| bad_argument(py, format!("condition must be 'cot' or 'zs', not '{condition}'")))
    }

    /// Runs the tree `xml` on this task, as `bt-sim run --json` does, and returns the episode as
    /// a dict: `task`, `success`, `bt_success`, `bt_status`, `outcome`, `satisfied`,
    /// `unsatisfied`, `ticks`, `failure`, `load_error`, `aborted`, `error`, `trace`. `rules`:
    /// "omnigibson" (the calibrated rules with the task's overrides) or "strict"; `mode`:
    /// "reference" (the scoring reference's tick semantics) or "btcpp". A tree that does not load
    /// is a result (`load_error`), not an exception; `SimulationError` means the episode could not
    /// be set up.
    #[pyo3(signature = (xml, rules="omnigibson", mode="reference", trace=true))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        xml: &str,
        rules: &str,
        mode: &str,
        trace: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let rule_set = match rules {
            "omnigibson" => RuleSet::Omnigibson,
            "strict" => RuleSet::Strict,
            other => return Err(bad_argument(py, format!("rules must be 'omnigibson' or 'strict', not '{other}'"))),
        };
        let exec = match mode {
            "reference" => ExecMode::Reference,
            "btcpp" => ExecMode::BtCpp,
            other => return Err(bad_argument(py, format!("mode must be 'reference' or 'btcpp', not '{other}'"))),
        };
        guard(py, || {
            let task = self.get();
            let setup = bddl_sim::episode::EpisodeSetup { mode: exec, ..task.setup(task.rules_for(rule_set)) };
            let mut result = py.detach(|| run_episode(&task.problem, xml, &setup));
            if let Some(e) = &result.error {
                return Err(error::<SimulationError>(py, format!("task {}: {e}", task.id), None));
            }
            if !trace {
                result.trace.clear();
            }
            let value = pythonize::pythonize(py, &result)?;
            value.set_item("task", &task.id)?;
            Ok(value)
        })
    }

    fn __repr__(&self) -> String {
        format!("<mmbt.Task {}>", self.get().id)
    }
}

/// Adds `Suite` and `Task`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Suite>()?;
    m.add_class::<Task>()
}
