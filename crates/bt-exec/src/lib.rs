//! # bt-exec
//!
//! A BehaviorTree interpreter: it loads a [`bt_core::Document`] into a flat program and ticks it,
//! with the leaves delegated to a [`Leaves`] implementation (a world's primitives, or a script in
//! tests). It knows nothing of any world; bddl-sim's episodes are one user.
//!
//! Two semantics, picked by [`ExecMode`] (data consulted by the loader, not branches spread
//! through the ticker):
//!
//! - [`ExecMode::Reference`]: the authors' Python executor (docs/simulator.md, "Executor"). Only `Sequence`, `Fallback`,
//!   `Parallel`, `RetryUntilSuccessful`, `Timeout`, `Action`, `SubTree` and the 15 core primitive
//!   names as tags load; anything else (`<Condition>`, `Reactive*`, `Repeat`, `Inverter`,
//!   `AlwaysSuccess`, a ghost primitive as a tag, …) is a load failure with its reason, and the
//!   run then counts 0 ticks. `RetryUntilSuccessful` with `num_attempts` missing or ≤ 0 retries
//!   without bound (the budget stops it and says so); `Timeout` is a pass-through; `Parallel` ticks
//!   every child and succeeds iff at least `success_threshold` (default 0) children succeeded.
//! - [`ExecMode::BtCpp`]: BehaviorTree.CPP 4 semantics for the builtins it implements
//!   (sequences with and without memory, reactive controls, `Parallel` with
//!   `success_count`/`failure_count`, retry/repeat counters, decorators, `Delay`/`Sleep`/`Timeout`
//!   on a symbolic clock, conditions through [`Leaves::condition`]).
//!
//! **Symbolic time** (BtCpp mode): leaves take no time; the clock advances by
//! [`ExecOptions::tick_ms`] between two root ticks (default 10 ms, BT.CPP's `tickWhileRunning`
//! sleep), so tick *k* (1-based) happens at `(k-1)·tick_ms`. `Timeout msec`, `Delay delay_msec` and
//! `Sleep msec` compare that clock with the time of their first tick.
//!
//! **Blackboard** (both modes): resolved at load, statically, one scope per tree instance. In
//! BtCpp mode a `SubTree` element remaps as BT.CPP 4.8.2 does ([`bt_core::instantiate`]):
//! `port="literal"` is an entry of the expanded tree, `port="{outer}"` (outer spaces dropped;
//! `{=}` for the port's own name) reads the parent's entry, `_autoremap` (a BT.CPP bool, else a
//! load failure) lets every other key fall through to the parent; inside, a port written `{key}`,
//! ` {key} `, `{=}` or `=` reads that entry. Reference mode copies each attribute's value into the
//! expanded tree's scope and replaces only a value written exactly `{key}`. A reference with no
//! entry is left as written (a leaf sees `{key}`; a numeric port fails to load).
//! Nothing writes the blackboard at run time (`SetBlackboard`, `Script` and script hooks are
//! unsupported in BtCpp mode and unknown in Reference mode).
//!
//! **Bounds**: loading and ticking use explicit stacks (no recursion); `SubTree` expansion detects
//! cycles and stops at [`MAX_PROGRAM_NODES`] nodes, [`MAX_PROGRAM_DEPTH`] levels or
//! [`MAX_PROGRAM_BYTES`] bytes of copied text; the trace shares parameters with the program. Every run is
//! bounded by a [`Budget`] of root ticks, leaf executions and node ticks.
//!
//! ```
//! use bt_exec::{ExecMode, ExecOptions, LeafCall, Leaves, Status, run_text};
//!
//! struct AllSucceed;
//! impl Leaves for AllSucceed {
//!     fn action(&mut self, _: &LeafCall<'_>) -> Status { Status::Success }
//!     fn condition(&mut self, _: &LeafCall<'_>) -> Status { Status::Success }
//! }
//! let xml = r#"<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree">
//!     <Sequence><Action ID="NAVIGATE_TO" obj="radio"/><TOGGLE_ON obj="radio"/></Sequence>
//! </BehaviorTree></root>"#;
//! let result = run_text(xml, &ExecOptions::new(ExecMode::Reference), &mut AllSucceed);
//! assert!(result.bt_success());
//! assert_eq!((result.ticks, result.leaf_calls), (1, 2));
//! assert_eq!(result.trace[1].id, "TOGGLE_ON");
//! assert_eq!(result.trace[1].param("obj"), Some("radio"));
//! ```

mod load;
mod outcome;
mod tick;

#[cfg(test)]
mod calibration;
#[cfg(test)]
mod tests;

pub use load::{
    LoadError, MAX_PROGRAM_BYTES, MAX_PROGRAM_DEPTH, MAX_PROGRAM_NODES, Program, REFERENCE_BUILTINS,
    REFERENCE_PRIMITIVES, load, load_text,
};
pub use outcome::{BudgetLimit, Outcome, RunResult, TraceEntry};
pub use tick::execute;

use bt_core::Text;

/// What a node returns when ticked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Status {
    /// Done, succeeded.
    Success,
    /// Done, failed.
    Failure,
    /// Not done yet: tick again.
    Running,
}

impl Status {
    /// Whether this is `Success` or `Failure`.
    pub fn is_completed(self) -> bool {
        self != Status::Running
    }
}

/// Which executor's semantics to reproduce.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub enum ExecMode {
    /// The authors' Python executor (docs/simulator.md, "Executor"): the scoring reference.
    #[default]
    Reference,
    /// BehaviorTree.CPP 4's builtin nodes.
    BtCpp,
}

/// Limits that end every run; exceeding one ends it with [`Outcome::BudgetExhausted`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Budget {
    /// Root ticks (default 1000, the authors' tick loop).
    pub max_ticks: u64,
    /// Leaf executions ([`Leaves::action`] / [`Leaves::condition`] calls; default 10 000).
    pub max_leaf_calls: u64,
    /// Node ticks of any kind, which also bounds loops that call no leaf, such as
    /// `RetryUntilSuccessful` over `AlwaysFailure` (default 1 000 000).
    pub max_steps: u64,
}

impl Default for Budget {
    fn default() -> Self {
        Self { max_ticks: 1000, max_leaf_calls: 10_000, max_steps: 1_000_000 }
    }
}

/// How to run a tree.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ExecOptions {
    /// Semantics.
    pub mode: ExecMode,
    /// Limits.
    pub budget: Budget,
    /// Symbolic milliseconds between two root ticks (BtCpp mode's clock; default 10).
    pub tick_ms: u64,
}

impl ExecOptions {
    /// Defaults for `mode`.
    pub fn new(mode: ExecMode) -> Self {
        Self { mode, budget: Budget::default(), tick_ms: 10 }
    }
}

impl Default for ExecOptions {
    fn default() -> Self {
        Self::new(ExecMode::default())
    }
}

/// Whether a leaf acts or checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LeafKind {
    /// An action (`<Action ID=…>`, a primitive tag).
    Action,
    /// A condition (BtCpp mode only).
    Condition,
}

/// One leaf execution, as passed to [`Leaves`].
#[derive(Debug, Clone, Copy)]
pub struct LeafCall<'a> {
    /// The node type (`GRASP`; empty for an `<Action>` without `ID`).
    pub id: &'a str,
    /// Parameters in source order, after `{key}` substitution (`ID` and `name` excluded).
    pub params: &'a [(Text, Text)],
    /// Where the leaf is: `0` is the main tree's top node, `0/2` its third child node (comments
    /// not counted); an expanded `SubTree` appends `:ID` to its own position (`0/1:Pick/0`).
    pub path: &'a str,
    /// The leaf's index in the loaded [`Program`] (stable across ticks).
    pub node: usize,
    /// The root tick this call belongs to (1-based).
    pub tick: u64,
}

impl LeafCall<'_> {
    /// The value of parameter `name` (first occurrence).
    pub fn param(&self, name: &str) -> Option<&str> {
        self.params.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_str())
    }
}

/// The leaves of a tree: what actions and conditions do.
pub trait Leaves {
    /// Executes action `call.id`.
    fn action(&mut self, call: &LeafCall<'_>) -> Status;
    /// Evaluates condition `call.id` (never called in Reference mode, which has no conditions).
    fn condition(&mut self, call: &LeafCall<'_>) -> Status;
    /// A leaf that last returned `Running` is halted (its parent gave up on it). Default: nothing.
    fn halt(&mut self, call: &LeafCall<'_>) {
        let _ = call;
    }
}

/// Parses `text` with [`bt_core::parse`] (PAL v1 registry), loads it for `options.mode` and runs it.
pub fn run_text(text: &str, options: &ExecOptions, leaves: &mut dyn Leaves) -> RunResult {
    match load_text(text, options.mode) {
        Ok(program) => execute(&program, options, leaves),
        Err(error) => RunResult::load_failed(error),
    }
}

/// Loads `doc` for `options.mode` and runs it.
pub fn run(doc: &bt_core::Document, options: &ExecOptions, leaves: &mut dyn Leaves) -> RunResult {
    match load(doc, options.mode) {
        Ok(program) => execute(&program, options, leaves),
        Err(error) => RunResult::load_failed(error),
    }
}
