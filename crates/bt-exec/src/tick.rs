//! Ticking a [`Program`]: an explicit-stack state machine (no recursion), one state per node.
//!
//! Each node kind is a small resumable function: entered with no child result (a new tick reached
//! it) or resumed with the status its child just returned, it either asks for a child to be
//! ticked or returns a status. Node state mirrors BT.CPP's members (`current_child_idx_`,
//! `try_count_`, the Parallel counters, timer start times) and a subtree is reset or halted by
//! walking its contiguous range; halting a leaf that last returned `Running` calls
//! [`Leaves::halt`].
//!
//! Loops that stay inside one tick (`RetryUntilSuccessful`, `Repeat` over synchronous children)
//! re-enter their child through the machine, so every iteration counts against the budget.

use super::load::NodeType;
use super::outcome::{BudgetLimit, Outcome, RunResult, TraceEntry};
use super::{ExecOptions, LeafCall, LeafKind, Leaves, Program, Status};
use std::sync::Arc;

/// Per-node runtime state; `Default` is BT.CPP's IDLE.
#[derive(Debug, Clone, Copy, Default)]
struct State {
    /// Last returned status; `None` = idle.
    status: Option<Status>,
    /// Current child (sequences, fallbacks, Parallel's loop position).
    idx: usize,
    /// Attempts / cycles done; Parallel: successes.
    count: u64,
    /// Parallel: failures.
    failures: u64,
    /// Symbolic time of the first tick (Timeout, Delay, Sleep).
    start: u64,
}

/// What a node wants next.
enum Next {
    /// Tick this child, then resume me with its status.
    Child(usize),
    /// I return this status.
    Done(Status),
}

/// Runs `program` until the root returns `Success`/`Failure` or a budget limit is reached.
pub fn execute(program: &Program, options: &ExecOptions, leaves: &mut dyn Leaves) -> RunResult {
    let mut machine = Machine {
        program,
        options,
        leaves,
        states: vec![State::default(); program.nodes.len()],
        tick: 0,
        now: 0,
        steps: 0,
        leaf_calls: 0,
        trace: Vec::new(),
        first_failure: None,
    };
    let outcome = machine.run();
    RunResult {
        outcome,
        ticks: machine.tick,
        leaf_calls: machine.leaf_calls,
        steps: machine.steps,
        trace: machine.trace,
        first_failure: machine.first_failure,
    }
}

struct Machine<'a> {
    program: &'a Program,
    options: &'a ExecOptions,
    leaves: &'a mut dyn Leaves,
    states: Vec<State>,
    tick: u64,
    now: u64,
    steps: u64,
    leaf_calls: u64,
    trace: Vec<TraceEntry>,
    first_failure: Option<usize>,
}

impl Machine<'_> {
    fn run(&mut self) -> Outcome {
        if self.program.nodes.is_empty() {
            return Outcome::Finished(Status::Failure);
        }
        loop {
            if self.tick >= self.options.budget.max_ticks {
                self.halt(0, self.program.nodes.len());
                return Outcome::BudgetExhausted(BudgetLimit::Ticks);
            }
            self.now = self.tick.saturating_mul(self.options.tick_ms);
            self.tick += 1;
            match self.tick_root() {
                Ok(Status::Running) => {}
                Ok(status) => return Outcome::Finished(status),
                Err(limit) => {
                    self.halt(0, self.program.nodes.len());
                    return Outcome::BudgetExhausted(limit);
                }
            }
        }
    }

    /// One tick of the root, driven by an explicit stack of the nodes being ticked.
    fn tick_root(&mut self) -> Result<Status, BudgetLimit> {
        let mut stack = vec![0usize];
        let mut returned: Option<Status> = None;
        while let Some(&node) = stack.last() {
            let next = match returned.take() {
                None => {
                    self.steps += 1;
                    if self.steps > self.options.budget.max_steps {
                        return Err(BudgetLimit::Steps);
                    }
                    self.step(node, None)?
                }
                Some(status) => self.step(node, Some(status))?,
            };
            match next {
                Next::Child(child) => stack.push(child),
                Next::Done(status) => {
                    self.states[node].status = Some(status);
                    stack.pop();
                    returned = Some(status);
                }
            }
        }
        Ok(returned.unwrap_or(Status::Failure))
    }

    fn children(&self, node: usize) -> &[usize] {
        &self.program.nodes[node].children
    }

    /// Resets nodes `from..to` to idle, halting leaves that were running.
    fn halt(&mut self, from: usize, to: usize) {
        for i in from..to.min(self.states.len()) {
            if self.states[i].status == Some(Status::Running) {
                let node = &self.program.nodes[i];
                if matches!(node.kind, NodeType::Leaf(_)) {
                    let call =
                        LeafCall { id: &node.id, params: &node.params, path: &node.path, node: i, tick: self.tick };
                    self.leaves.halt(&call);
                }
            }
            // BT.CPP 4's SequenceWithMemory::halt() keeps current_child_idx_.
            let keep = matches!(self.program.nodes[i].kind, NodeType::SequenceWithMemory).then_some(self.states[i].idx);
            self.states[i] = State { idx: keep.unwrap_or(0), ..State::default() };
        }
    }

    /// Resets every descendant of `node`.
    fn reset_children(&mut self, node: usize) {
        self.halt(node + 1, self.program.nodes[node].end);
    }

    /// Resets one node and its descendants.
    fn reset(&mut self, node: usize) {
        self.halt(node, self.program.nodes[node].end);
    }

    /// Halts every child of `node` but the one at `keep`.
    fn halt_others(&mut self, node: usize, keep: usize) {
        let kept = self.children(node)[keep];
        self.halt(node + 1, kept);
        self.halt(self.program.nodes[kept].end, self.program.nodes[node].end);
    }

    fn completed(&self, node: usize) -> bool {
        matches!(self.states[node].status, Some(Status::Success | Status::Failure))
    }

    fn is_running(&self, node: usize) -> bool {
        self.states[node].status == Some(Status::Running)
    }

    fn only_child(&self, node: usize) -> usize {
        self.children(node).first().copied().unwrap_or(node)
    }

    fn step(&mut self, node: usize, returned: Option<Status>) -> Result<Next, BudgetLimit> {
        use NodeType as T;
        let kind = self.program.nodes[node].kind;
        Ok(match kind {
            T::Sequence => self.sequence(node, returned, Status::Failure, false),
            T::SequenceWithMemory => self.sequence(node, returned, Status::Failure, true),
            T::Fallback => self.sequence(node, returned, Status::Success, false),
            T::ReactiveSequence => self.reactive(node, returned, Status::Failure),
            T::ReactiveFallback => self.reactive(node, returned, Status::Success),
            T::Parallel { success, failure } => self.parallel(node, returned, success, failure),
            T::ReferenceParallel { threshold } => self.reference_parallel(node, returned, threshold),
            T::Retry { attempts } => self.loop_until(node, returned, attempts, Status::Failure),
            T::Repeat { cycles } => self.loop_until(node, returned, cycles, Status::Success),
            T::Timeout { msec } => self.timeout(node, returned, msec.unwrap_or(0)),
            T::Delay { msec } => self.delay(node, returned, msec),
            T::Inverter => self.map_child(node, returned, |s| match s {
                Status::Success => Status::Failure,
                Status::Failure => Status::Success,
                Status::Running => Status::Running,
            }),
            T::ForceSuccess => self.map_child(node, returned, |s| if s.is_completed() { Status::Success } else { s }),
            T::ForceFailure => self.map_child(node, returned, |s| if s.is_completed() { Status::Failure } else { s }),
            T::KeepRunningUntilFailure => self.map_child(node, returned, |s| match s {
                Status::Success => Status::Running,
                other => other,
            }),
            T::AlwaysSuccess => Next::Done(Status::Success),
            T::AlwaysFailure => Next::Done(Status::Failure),
            T::Sleep { msec } => self.sleep(node, msec),
            T::Leaf(kind) => Next::Done(self.leaf(node, kind)?),
        })
    }

    /// `Sequence` (`stop` = Failure) and `Fallback` (`stop` = Success), BT.CPP 4: resumes at the
    /// running child; on `stop` resets (or, with memory, keeps its place and halts the rest).
    fn sequence(&mut self, node: usize, returned: Option<Status>, stop: Status, memory: bool) -> Next {
        if let Some(status) = returned {
            if status == Status::Running {
                return Next::Done(Status::Running);
            }
            if status == stop {
                if memory {
                    let child = self.children(node)[self.states[node].idx];
                    self.halt(child, self.program.nodes[node].end);
                } else {
                    self.reset_children(node);
                    self.states[node].idx = 0;
                }
                return Next::Done(stop);
            }
            self.states[node].idx += 1;
        }
        match self.children(node).get(self.states[node].idx) {
            Some(&child) => Next::Child(child),
            None => {
                self.reset_children(node);
                self.states[node].idx = 0;
                Next::Done(if stop == Status::Failure { Status::Success } else { Status::Failure })
            }
        }
    }

    /// `ReactiveSequence` / `ReactiveFallback`: every tick restarts at the first child; a running
    /// child halts all its siblings.
    fn reactive(&mut self, node: usize, returned: Option<Status>, stop: Status) -> Next {
        match returned {
            None => self.states[node].idx = 0,
            Some(Status::Running) => {
                self.halt_others(node, self.states[node].idx);
                return Next::Done(Status::Running);
            }
            Some(status) if status == stop => {
                self.reset_children(node);
                return Next::Done(stop);
            }
            Some(_) => self.states[node].idx += 1,
        }
        match self.children(node).get(self.states[node].idx) {
            Some(&child) => Next::Child(child),
            None => {
                self.reset_children(node);
                Next::Done(if stop == Status::Failure { Status::Success } else { Status::Failure })
            }
        }
    }

    /// BT.CPP 4 `ParallelNode::tick`: completed children are not ticked again; thresholds are
    /// checked after every child.
    fn parallel(&mut self, node: usize, returned: Option<Status>, success: usize, failure: usize) -> Next {
        let n = self.children(node).len();
        let mut check = match returned {
            None => {
                self.states[node].idx = 0;
                false
            }
            Some(status) => {
                match status {
                    Status::Success => self.states[node].count += 1,
                    Status::Failure => self.states[node].failures += 1,
                    Status::Running => {}
                }
                true
            }
        };
        loop {
            if check {
                let state = self.states[node];
                let (succeeded, failed) = (
                    usize::try_from(state.count).unwrap_or(usize::MAX),
                    usize::try_from(state.failures).unwrap_or(usize::MAX),
                );
                if succeeded >= success {
                    self.reset_children(node);
                    self.states[node] = State::default();
                    return Next::Done(Status::Success);
                }
                if n.saturating_sub(failed) < success || failed == failure {
                    self.reset_children(node);
                    self.states[node] = State::default();
                    return Next::Done(Status::Failure);
                }
                self.states[node].idx += 1;
            }
            let Some(&child) = self.children(node).get(self.states[node].idx) else {
                return Next::Done(Status::Running);
            };
            if self.completed(child) {
                check = true;
                continue;
            }
            return Next::Child(child);
        }
    }

    /// The reference Parallel: every child in turn (completed ones are not ticked again while
    /// another runs), then SUCCESS iff at least `threshold` succeeded.
    fn reference_parallel(&mut self, node: usize, returned: Option<Status>, threshold: usize) -> Next {
        match returned {
            None => self.states[node].idx = 0,
            Some(_) => self.states[node].idx += 1,
        }
        while let Some(&child) = self.children(node).get(self.states[node].idx) {
            if !self.completed(child) {
                return Next::Child(child);
            }
            self.states[node].idx += 1;
        }
        let children = self.children(node).to_vec();
        if children.iter().any(|&c| self.is_running(c)) {
            return Next::Done(Status::Running);
        }
        let succeeded = children.iter().filter(|&&c| self.states[c].status == Some(Status::Success)).count();
        self.reset_children(node);
        Next::Done(if succeeded >= threshold { Status::Success } else { Status::Failure })
    }

    /// BT.CPP 4 `RetryNode` (`again_on` = Failure) and `RepeatNode` (`again_on` = Success): the
    /// child is reset and ticked again within the same tick each time it returns `again_on`, until
    /// it returns the other status or `limit` rounds have run (`None`: no limit); after the last
    /// round the node returns `again_on`.
    fn loop_until(&mut self, node: usize, returned: Option<Status>, limit: Option<u64>, again_on: Status) -> Next {
        let child = self.only_child(node);
        let allowed = |count: u64| limit.is_none_or(|k| count < k);
        match returned {
            None if allowed(self.states[node].count) => Next::Child(child),
            Some(Status::Running) => Next::Done(Status::Running),
            Some(status) if status == again_on => {
                self.states[node].count += 1;
                self.reset(child);
                if allowed(self.states[node].count) {
                    Next::Child(child)
                } else {
                    self.states[node].count = 0;
                    Next::Done(again_on)
                }
            }
            None => {
                self.states[node].count = 0;
                Next::Done(again_on)
            }
            Some(other) => {
                self.states[node].count = 0;
                self.reset(child);
                Next::Done(other)
            }
        }
    }

    /// BT.CPP 4 `TimeoutNode` on the symbolic clock: the deadline is checked before ticking the
    /// child, on ticks after the first; `msec` 0 never fires (BT.CPP arms no timer then).
    fn timeout(&mut self, node: usize, returned: Option<Status>, msec: u64) -> Next {
        let child = self.only_child(node);
        match returned {
            None => {
                if !self.is_running(node) {
                    self.states[node].start = self.now;
                } else if msec > 0 && self.now.saturating_sub(self.states[node].start) >= msec {
                    self.reset(child);
                    return Next::Done(Status::Failure);
                }
                Next::Child(child)
            }
            Some(status) => {
                if status.is_completed() {
                    self.reset(child);
                }
                Next::Done(status)
            }
        }
    }

    /// BT.CPP 4 `DelayNode`: RUNNING until `msec` have passed since its first tick, then the child.
    fn delay(&mut self, node: usize, returned: Option<Status>, msec: u64) -> Next {
        let child = self.only_child(node);
        match returned {
            None => {
                if !self.is_running(node) {
                    self.states[node].start = self.now;
                }
                if self.now.saturating_sub(self.states[node].start) >= msec {
                    Next::Child(child)
                } else {
                    Next::Done(Status::Running)
                }
            }
            Some(status) => {
                if status.is_completed() {
                    self.reset(child);
                }
                Next::Done(status)
            }
        }
    }

    /// BT.CPP 4 `SleepNode`: SUCCESS at once for 0, else RUNNING until `msec` have passed.
    fn sleep(&mut self, node: usize, msec: u64) -> Next {
        if !self.is_running(node) {
            if msec == 0 {
                return Next::Done(Status::Success);
            }
            self.states[node].start = self.now;
            return Next::Done(Status::Running);
        }
        if self.now.saturating_sub(self.states[node].start) >= msec {
            Next::Done(Status::Success)
        } else {
            Next::Done(Status::Running)
        }
    }

    /// A one-child decorator whose status is `map` of the child's; the child is reset once done.
    fn map_child(&mut self, node: usize, returned: Option<Status>, map: fn(Status) -> Status) -> Next {
        let child = self.only_child(node);
        match returned {
            None => Next::Child(child),
            Some(status) => {
                if status.is_completed() {
                    self.reset(child);
                }
                Next::Done(map(status))
            }
        }
    }

    fn leaf(&mut self, node: usize, kind: LeafKind) -> Result<Status, BudgetLimit> {
        if self.leaf_calls >= self.options.budget.max_leaf_calls {
            return Err(BudgetLimit::LeafCalls);
        }
        self.leaf_calls += 1;
        let n = &self.program.nodes[node];
        let call = LeafCall { id: &n.id, params: &n.params, path: &n.path, node, tick: self.tick };
        let status = match kind {
            LeafKind::Action => self.leaves.action(&call),
            LeafKind::Condition => self.leaves.condition(&call),
        };
        if status == Status::Failure && self.first_failure.is_none() {
            self.first_failure = Some(self.trace.len());
        }
        self.trace.push(TraceEntry {
            node,
            path: Arc::clone(&n.path),
            kind,
            id: n.id.clone(),
            params: Arc::clone(&n.params),
            status,
            tick: self.tick,
        });
        Ok(status)
    }
}
