//! What a run produced: how it ended, counters and the leaf trace.

use super::load::LoadError;
use super::{LeafKind, Status};
use bt_core::Text;
use std::fmt;
use std::sync::Arc;

/// Which [`super::Budget`] limit ended a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BudgetLimit {
    /// `max_ticks` root ticks, the root still `Running`.
    Ticks,
    /// `max_leaf_calls` leaf executions.
    LeafCalls,
    /// `max_steps` node ticks.
    Steps,
}

impl fmt::Display for BudgetLimit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            BudgetLimit::Ticks => "tick budget exhausted",
            BudgetLimit::LeafCalls => "leaf-execution budget exhausted",
            BudgetLimit::Steps => "step budget exhausted",
        })
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// The root returned `Success` or `Failure`.
    Finished(Status),
    /// A limit was reached first (the tree never finished).
    BudgetExhausted(BudgetLimit),
    /// The tree did not load; nothing ran.
    LoadFailed(LoadError),
}

impl fmt::Display for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Outcome::Finished(Status::Success) => f.write_str("finished: SUCCESS"),
            Outcome::Finished(Status::Failure) => f.write_str("finished: FAILURE"),
            Outcome::Finished(Status::Running) => f.write_str("finished: RUNNING"),
            Outcome::BudgetExhausted(limit) => limit.fmt(f),
            Outcome::LoadFailed(error) => write!(f, "load failed: {error}"),
        }
    }
}

/// One leaf execution.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TraceEntry {
    /// The leaf's index in the program.
    pub node: usize,
    /// The leaf's path (see [`super::LeafCall::path`]).
    pub path: Arc<str>,
    /// Action or condition.
    pub kind: LeafKind,
    /// Node type.
    pub id: Text,
    /// Parameters passed (shared with the program).
    pub params: Arc<[(Text, Text)]>,
    /// What it returned.
    pub status: Status,
    /// Root tick (1-based).
    pub tick: u64,
}

impl TraceEntry {
    /// The value of parameter `name`.
    pub fn param(&self, name: &str) -> Option<&str> {
        self.params.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_str())
    }
}

/// Everything a run reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunResult {
    /// How it ended.
    pub outcome: Outcome,
    /// Root ticks performed (0 when loading failed; 1 for a tree of synchronous leaves).
    pub ticks: u64,
    /// Leaf executions.
    pub leaf_calls: u64,
    /// Node ticks of any kind.
    pub steps: u64,
    /// Every leaf execution in order.
    pub trace: Vec<TraceEntry>,
    /// Index in `trace` of the first leaf that returned `Failure`.
    pub first_failure: Option<usize>,
}

impl RunResult {
    /// The result of a tree that did not load.
    pub fn load_failed(error: LoadError) -> Self {
        Self {
            outcome: Outcome::LoadFailed(error),
            ticks: 0,
            leaf_calls: 0,
            steps: 0,
            trace: Vec::new(),
            first_failure: None,
        }
    }

    /// The root's final status: `Running` when a budget ran out, `Failure` when loading failed.
    pub fn status(&self) -> Status {
        match self.outcome {
            Outcome::Finished(status) => status,
            Outcome::BudgetExhausted(_) => Status::Running,
            Outcome::LoadFailed(_) => Status::Failure,
        }
    }

    /// Whether the root returned `Success` (the recorded `bt_success`).
    pub fn bt_success(&self) -> bool {
        self.outcome == Outcome::Finished(Status::Success)
    }

    /// The load error, if loading failed.
    pub fn load_error(&self) -> Option<&LoadError> {
        match &self.outcome {
            Outcome::LoadFailed(error) => Some(error),
            _ => None,
        }
    }

    /// The limit that ended the run, if one did.
    pub fn budget_exhausted(&self) -> Option<BudgetLimit> {
        match self.outcome {
            Outcome::BudgetExhausted(limit) => Some(limit),
            _ => None,
        }
    }

    /// The first failing leaf, if any.
    pub fn first_failing_leaf(&self) -> Option<&TraceEntry> {
        self.first_failure.and_then(|i| self.trace.get(i))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_load_failure_has_no_ticks_and_fails() {
        let result = RunResult::load_failed(LoadError::NoMainTree("MainTree".into()));
        assert_eq!((result.ticks, result.status(), result.bt_success()), (0, Status::Failure, false));
        assert!(result.load_error().is_some());
        assert!(result.to_owned().outcome.to_string().starts_with("load failed"));
        assert_eq!(BudgetLimit::Ticks.to_string(), "tick budget exhausted");
    }
}
