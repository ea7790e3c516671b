//! Node-by-node tests of both modes with a scripted [`Leaves`].

use super::*;
use std::collections::{HashMap, VecDeque};

use Status::{Failure as F, Running as R, Success as S};

/// Leaves that return scripted statuses per node type (then `fallback`), recording every call.
#[derive(Default)]
struct Script {
    queues: HashMap<String, VecDeque<Status>>,
    fallback: Option<Status>,
    calls: Vec<String>,
    halted: Vec<String>,
}

impl Script {
    fn new() -> Self {
        Self::default()
    }

    fn on(mut self, id: &str, statuses: &[Status]) -> Self {
        self.queues.entry(id.into()).or_default().extend(statuses.iter().copied());
        self
    }

    fn otherwise(mut self, status: Status) -> Self {
        self.fallback = Some(status);
        self
    }

    fn answer(&mut self, kind: &str, call: &LeafCall<'_>) -> Status {
        let args: Vec<String> = call.params.iter().map(|(k, v)| format!("{k}={v}")).collect();
        self.calls.push(format!("{kind}{}({})", call.id, args.join(",")));
        self.queues.get_mut(call.id).and_then(VecDeque::pop_front).or(self.fallback).unwrap_or(S)
    }
}

impl Leaves for Script {
    fn action(&mut self, call: &LeafCall<'_>) -> Status {
        self.answer("", call)
    }

    fn condition(&mut self, call: &LeafCall<'_>) -> Status {
        self.answer("?", call)
    }

    fn halt(&mut self, call: &LeafCall<'_>) {
        self.halted.push(call.id.to_string());
    }
}

fn tree(body: &str) -> String {
    format!(r#"<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree">{body}</BehaviorTree></root>"#)
}

fn reference(body: &str, leaves: &mut Script) -> RunResult {
    run_text(&tree(body), &ExecOptions::new(ExecMode::Reference), leaves)
}

fn btcpp(body: &str, leaves: &mut Script) -> RunResult {
    run_text(&tree(body), &ExecOptions::new(ExecMode::BtCpp), leaves)
}

fn finished(result: &RunResult) -> Status {
    match result.outcome {
        Outcome::Finished(status) => status,
        ref other => panic!("not finished: {other}"),
    }
}

// ---------------------------------------------------------------- Reference mode

#[test]
fn reference_sequence_stops_at_the_first_failure_in_one_tick() {
    let mut leaves = Script::new().on("GRASP", &[F]);
    let result = reference(
        "<Sequence><NAVIGATE_TO obj='cup'/><Action ID='GRASP' obj='cup' name='g'/><PLACE_ON_TOP obj='t'/></Sequence>",
        &mut leaves,
    );
    assert_eq!((finished(&result), result.ticks, result.leaf_calls), (F, 1, 2));
    assert_eq!(leaves.calls, ["NAVIGATE_TO(obj=cup)", "GRASP(obj=cup)"]);
    let failing = result.first_failing_leaf().unwrap();
    assert_eq!((failing.id.as_str(), &*failing.path, failing.tick), ("GRASP", "0/1", 1));
}

#[test]
fn reference_fallback_and_timeout_pass_through() {
    let mut leaves = Script::new().on("OPEN", &[F]);
    let result = reference(
        "<Timeout msec='1'><Fallback><OPEN obj='a'/><CLOSE obj='a'/><CUT obj='a'/></Fallback></Timeout>",
        &mut leaves,
    );
    assert_eq!((finished(&result), result.ticks), (S, 1));
    assert_eq!(leaves.calls, ["OPEN(obj=a)", "CLOSE(obj=a)"]);
    let mut leaves = Script::new().otherwise(F);
    assert_eq!(finished(&reference("<Fallback><OPEN/><CLOSE/></Fallback>", &mut leaves)), F);
}

#[test]
fn reference_parallel_thresholds() {
    let body = |attr: &str| format!("<Parallel {attr}><OPEN/><CLOSE/><CUT/></Parallel>");
    for (attr, want) in
        [("", S), ("success_threshold='0'", S), ("success_threshold='2'", S), ("success_threshold='3'", F)]
    {
        let mut leaves = Script::new().on("CLOSE", &[F]);
        let result = reference(&body(attr), &mut leaves);
        assert_eq!(finished(&result), want, "{attr}");
        assert_eq!(leaves.calls.len(), 3, "every child is ticked: {attr}");
    }
    let mut leaves = Script::new().otherwise(F);
    assert_eq!(finished(&reference(&body(""), &mut leaves)), S);
}

#[test]
fn reference_retry_re_executes_side_effects() {
    let mut leaves = Script::new().on("GRASP", &[F, F, S]);
    let result = reference(
        "<RetryUntilSuccessful num_attempts='5'><Sequence><NAVIGATE_TO/><GRASP/></Sequence></RetryUntilSuccessful>",
        &mut leaves,
    );
    assert_eq!((finished(&result), result.ticks), (S, 1));
    assert_eq!(leaves.calls, ["NAVIGATE_TO()", "GRASP()", "NAVIGATE_TO()", "GRASP()", "NAVIGATE_TO()", "GRASP()"]);
    let mut leaves = Script::new().otherwise(F);
    let result = reference("<RetryUntilSuccessful num_attempts='3'><GRASP/></RetryUntilSuccessful>", &mut leaves);
    assert_eq!((finished(&result), result.leaf_calls, result.first_failure), (F, 3, Some(0)));
}

#[test]
fn reference_unbounded_retry_hits_the_budget() {
    for attrs in ["", "num_attempts='0'", "num_attempts='-2'"] {
        let mut leaves = Script::new().otherwise(F);
        let result = reference(&format!("<RetryUntilSuccessful {attrs}><GRASP/></RetryUntilSuccessful>"), &mut leaves);
        assert_eq!(result.outcome, Outcome::BudgetExhausted(BudgetLimit::LeafCalls), "{attrs}");
        assert_eq!((result.ticks, result.leaf_calls, result.status()), (1, 10_000, R));
        assert!(!result.bt_success());
    }
    let mut options = ExecOptions::new(ExecMode::Reference);
    options.budget.max_leaf_calls = 7;
    let result = run_text(
        &tree("<RetryUntilSuccessful><GRASP/></RetryUntilSuccessful>"),
        &options,
        &mut Script::new().otherwise(F),
    );
    assert_eq!((result.leaf_calls, result.trace.len()), (7, 7));
}

#[test]
fn reference_load_failures_run_nothing() {
    for body in [
        "<Sequence><Condition ID='IS_HOLDING' obj='x'/><GRASP/></Sequence>",
        "<Sequence><GRASP/><Inverter><OPEN/></Inverter></Sequence>",
        "<ForceSuccess><GRASP/></ForceSuccess>",
        "<ReactiveSequence><GRASP/></ReactiveSequence>",
        "<SubTree ID='Missing'/>",
    ] {
        let mut leaves = Script::new();
        let result = reference(body, &mut leaves);
        assert!(result.load_error().is_some(), "{body}");
        assert_eq!((result.ticks, result.leaf_calls, leaves.calls.len()), (0, 0, 0), "{body}");
    }
}

#[test]
fn reference_running_leaves_take_further_ticks() {
    // Not something the authors' synchronous primitives do, but it must stay bounded.
    let mut leaves = Script::new().on("GRASP", &[R, R, S]);
    let result = reference("<Sequence><NAVIGATE_TO/><GRASP/></Sequence>", &mut leaves);
    assert_eq!((finished(&result), result.ticks), (S, 3));
    assert_eq!(leaves.calls, ["NAVIGATE_TO()", "GRASP()", "GRASP()", "GRASP()"]);
    let mut leaves = Script::new().otherwise(R);
    let result = reference("<GRASP/>", &mut leaves);
    assert_eq!((result.outcome.clone(), result.ticks), (Outcome::BudgetExhausted(BudgetLimit::Ticks), 1000));
}

#[test]
fn reference_subtree_substitution_reaches_the_leaves() {
    let xml = r#"<root main_tree_to_execute="MainTree">
        <BehaviorTree ID="MainTree"><Sequence><SubTree ID="Fetch" item="cup"/><SubTree ID="Fetch" item="mug"/></Sequence></BehaviorTree>
        <BehaviorTree ID="Fetch"><Sequence><NAVIGATE_TO obj="{item}"/><Action ID="GRASP" obj="{item}"/><RELEASE/></Sequence></BehaviorTree>
    </root>"#;
    let mut leaves = Script::new();
    let result = run_text(xml, &ExecOptions::new(ExecMode::Reference), &mut leaves);
    assert_eq!(finished(&result), S);
    assert_eq!(
        leaves.calls,
        ["NAVIGATE_TO(obj=cup)", "GRASP(obj=cup)", "RELEASE()", "NAVIGATE_TO(obj=mug)", "GRASP(obj=mug)", "RELEASE()"]
    );
    assert_eq!(&*result.trace[4].path, "0/1:Fetch/1");
}

// ---------------------------------------------------------------- BtCpp mode

#[test]
fn btcpp_sequence_resumes_at_the_running_child() {
    let mut leaves = Script::new().on("GRASP", &[R, R, S]);
    let result = btcpp("<Sequence><NAVIGATE_TO/><GRASP/><OPEN/></Sequence>", &mut leaves);
    assert_eq!((finished(&result), result.ticks), (S, 3));
    assert_eq!(leaves.calls, ["NAVIGATE_TO()", "GRASP()", "GRASP()", "GRASP()", "OPEN()"]);
    let mut leaves = Script::new().on("OPEN", &[F]);
    assert_eq!(finished(&btcpp("<Sequence><NAVIGATE_TO/><OPEN/><CUT/></Sequence>", &mut leaves)), F);
    assert_eq!(leaves.calls, ["NAVIGATE_TO()", "OPEN()"]);
}

#[test]
fn btcpp_sequence_with_memory_keeps_its_place_after_failure_and_halt() {
    // BT.CPP 4: SequenceWithMemory keeps current_child_idx_ on FAILURE and on halt(), so a parent
    // that resets it (Retry) or halts it (ReactiveSequence) resumes it at the same child.
    let retry = |seq: &str| {
        format!("<RetryUntilSuccessful num_attempts='2'><{seq}><NAVIGATE_TO/><OPEN/></{seq}></RetryUntilSuccessful>")
    };
    let mut leaves = Script::new().on("OPEN", &[F, S]);
    assert_eq!(finished(&btcpp(&retry("SequenceWithMemory"), &mut leaves)), S);
    assert_eq!(leaves.calls, ["NAVIGATE_TO()", "OPEN()", "OPEN()"]);
    let mut leaves = Script::new().on("OPEN", &[F, S]);
    assert_eq!(finished(&btcpp(&retry("Sequence"), &mut leaves)), S);
    assert_eq!(leaves.calls, ["NAVIGATE_TO()", "OPEN()", "NAVIGATE_TO()", "OPEN()"]);

    let body = "<RetryUntilSuccessful num_attempts='2'><ReactiveSequence><IS_OPEN/><SequenceWithMemory><NAVIGATE_TO/><GRASP/></SequenceWithMemory></ReactiveSequence></RetryUntilSuccessful>";
    let mut leaves = Script::new().on("IS_OPEN", &[S, F, S]).on("GRASP", &[R, S]);
    let result = btcpp(body, &mut leaves);
    assert_eq!((finished(&result), result.ticks), (S, 2));
    assert_eq!(leaves.calls, ["?IS_OPEN()", "NAVIGATE_TO()", "GRASP()", "?IS_OPEN()", "?IS_OPEN()", "GRASP()"]);
    assert_eq!(leaves.halted, ["GRASP"]);
}

#[test]
fn btcpp_fallback() {
    let mut leaves = Script::new().on("OPEN", &[F, F]).on("CLOSE", &[R, S]);
    let result = btcpp("<Fallback><OPEN/><CLOSE/><CUT/></Fallback>", &mut leaves);
    assert_eq!((finished(&result), result.ticks), (S, 2));
    assert_eq!(leaves.calls, ["OPEN()", "CLOSE()", "CLOSE()"], "the failed child is not re-ticked");
}

#[test]
fn btcpp_reactive_sequence_rechecks_conditions_while_a_child_runs() {
    let mut leaves = Script::new().on("IS_HOLDING", &[S, S, F]).otherwise(R);
    let result = btcpp(
        "<ReactiveSequence><Condition ID='IS_HOLDING' obj='cup'/><PLACE_ON_TOP obj='t'/></ReactiveSequence>",
        &mut leaves,
    );
    assert_eq!((finished(&result), result.ticks), (F, 3));
    assert_eq!(
        leaves.calls,
        [
            "?IS_HOLDING(obj=cup)",
            "PLACE_ON_TOP(obj=t)",
            "?IS_HOLDING(obj=cup)",
            "PLACE_ON_TOP(obj=t)",
            "?IS_HOLDING(obj=cup)"
        ]
    );
    assert_eq!(leaves.halted, ["PLACE_ON_TOP"], "the running action is halted when the condition fails");
    // A plain Sequence does not re-check.
    let mut leaves = Script::new().on("IS_HOLDING", &[S, F]).on("PLACE_ON_TOP", &[R, S]);
    let result = btcpp("<Sequence><IS_HOLDING obj='cup'/><PLACE_ON_TOP obj='t'/></Sequence>", &mut leaves);
    assert_eq!(finished(&result), S);
    assert_eq!(leaves.calls, ["?IS_HOLDING(obj=cup)", "PLACE_ON_TOP(obj=t)", "PLACE_ON_TOP(obj=t)"]);
}

#[test]
fn btcpp_reactive_fallback() {
    let mut leaves = Script::new().on("IS_OPEN", &[F, S]).on("OPEN", &[R]);
    let result = btcpp("<ReactiveFallback><IS_OPEN obj='door'/><OPEN obj='door'/></ReactiveFallback>", &mut leaves);
    assert_eq!((finished(&result), result.ticks), (S, 2));
    assert_eq!(leaves.calls, ["?IS_OPEN(obj=door)", "OPEN(obj=door)", "?IS_OPEN(obj=door)"]);
    assert_eq!(leaves.halted, ["OPEN"]);
}

#[test]
fn btcpp_parallel_thresholds() {
    let body = |attrs: &str| format!("<Parallel {attrs}><OPEN/><CLOSE/><CUT/></Parallel>");
    // Default: all must succeed, one failure fails.
    let mut leaves = Script::new();
    assert_eq!(finished(&btcpp(&body(""), &mut leaves)), S);
    let mut leaves = Script::new().on("OPEN", &[F]);
    let result = btcpp(&body(""), &mut leaves);
    assert_eq!(finished(&result), F);
    assert_eq!(leaves.calls, ["OPEN()"], "failure_count=1 stops at the first failure");
    // success_count=2: succeeds as soon as two did; the running child is halted.
    let mut leaves = Script::new().on("OPEN", &[R]).on("CUT", &[S]);
    let result = btcpp(&body("success_count='2'"), &mut leaves);
    assert_eq!(finished(&result), S);
    assert_eq!(leaves.calls, ["OPEN()", "CLOSE()", "CUT()"]);
    assert_eq!(leaves.halted, ["OPEN"]);
    // Completed children are not ticked again while others run.
    let mut leaves = Script::new().on("OPEN", &[R, R, S]);
    let result = btcpp(&body(""), &mut leaves);
    assert_eq!((finished(&result), result.ticks), (S, 3));
    assert_eq!(leaves.calls, ["OPEN()", "CLOSE()", "CUT()", "OPEN()", "OPEN()"]);
    // failure_count=2 tolerates one failure; success becomes impossible after two with -1.
    let mut leaves = Script::new().on("CLOSE", &[F]);
    assert_eq!(finished(&btcpp(&body("success_count='2' failure_count='2'"), &mut leaves)), S);
    let mut leaves = Script::new().on("OPEN", &[F]).on("CLOSE", &[F]);
    let result = btcpp(&body("success_count='2' failure_count='3'"), &mut leaves);
    assert_eq!(finished(&result), F);
    assert_eq!(leaves.calls, ["OPEN()", "CLOSE()"]);
}

#[test]
fn btcpp_retry_counts() {
    let mut leaves = Script::new().on("GRASP", &[F, F, S]);
    let result = btcpp("<RetryUntilSuccessful num_attempts='3'><GRASP/></RetryUntilSuccessful>", &mut leaves);
    assert_eq!((finished(&result), result.leaf_calls, result.ticks), (S, 3, 1));
    let mut leaves = Script::new().otherwise(F);
    let result = btcpp("<RetryUntilSuccessful num_attempts='2'><GRASP/></RetryUntilSuccessful>", &mut leaves);
    assert_eq!((finished(&result), result.leaf_calls), (F, 2));
    let mut leaves = Script::new();
    let result = btcpp("<RetryUntilSuccessful num_attempts='0'><GRASP/></RetryUntilSuccessful>", &mut leaves);
    assert_eq!((finished(&result), result.leaf_calls), (F, 0));
    let mut leaves = Script::new().otherwise(F);
    let result = btcpp("<RetryUntilSuccessful num_attempts='-1'><GRASP/></RetryUntilSuccessful>", &mut leaves);
    assert_eq!(result.budget_exhausted(), Some(BudgetLimit::LeafCalls));
    // A loop that calls no leaf is stopped by the step budget.
    let result =
        btcpp("<RetryUntilSuccessful num_attempts='-1'><AlwaysFailure/></RetryUntilSuccessful>", &mut Script::new());
    assert_eq!((result.budget_exhausted(), result.ticks, result.leaf_calls), (Some(BudgetLimit::Steps), 1, 0));
    // Running suspends the loop; the count survives across ticks.
    let mut leaves = Script::new().on("GRASP", &[F, R, F]);
    let result = btcpp("<RetryUntilSuccessful num_attempts='2'><GRASP/></RetryUntilSuccessful>", &mut leaves);
    assert_eq!((finished(&result), result.ticks, result.leaf_calls), (F, 2, 3));
}

#[test]
fn btcpp_repeat() {
    let mut leaves = Script::new();
    let result = btcpp("<Repeat num_cycles='3'><Sequence><GRASP/><RELEASE/></Sequence></Repeat>", &mut leaves);
    assert_eq!((finished(&result), result.leaf_calls, result.ticks), (S, 6, 1));
    let mut leaves = Script::new().on("GRASP", &[S, F]);
    let result = btcpp("<Repeat num_cycles='5'><GRASP/></Repeat>", &mut leaves);
    assert_eq!((finished(&result), result.leaf_calls), (F, 2));
    let result = btcpp("<Repeat num_cycles='0'><GRASP/></Repeat>", &mut Script::new());
    assert_eq!((finished(&result), result.leaf_calls), (S, 0));
    let result = btcpp("<Repeat num_cycles='-1'><GRASP/></Repeat>", &mut Script::new());
    assert_eq!(result.budget_exhausted(), Some(BudgetLimit::LeafCalls));
}

#[test]
fn btcpp_decorators_and_constant_leaves() {
    for (body, want) in [
        ("<Inverter><GRASP/></Inverter>", F),
        ("<Inverter><AlwaysFailure/></Inverter>", S),
        ("<ForceSuccess><AlwaysFailure/></ForceSuccess>", S),
        ("<ForceFailure><AlwaysSuccess/></ForceFailure>", F),
        ("<AlwaysSuccess/>", S),
        ("<AlwaysFailure/>", F),
        ("<Sequence><AlwaysSuccess/><Inverter><ForceFailure><GRASP/></ForceFailure></Inverter></Sequence>", S),
    ] {
        let result = btcpp(body, &mut Script::new());
        assert_eq!((finished(&result), result.ticks), (want, 1), "{body}");
    }
    // Running passes through every decorator.
    let mut leaves = Script::new().on("GRASP", &[R, F]);
    let result = btcpp("<ForceSuccess><Inverter><GRASP/></Inverter></ForceSuccess>", &mut leaves);
    assert_eq!((finished(&result), result.ticks), (S, 2));
}

#[test]
fn btcpp_keep_running_until_failure() {
    let mut leaves = Script::new().on("GRASP", &[S, S, F]);
    let result = btcpp("<KeepRunningUntilFailure><GRASP/></KeepRunningUntilFailure>", &mut leaves);
    assert_eq!((finished(&result), result.ticks, result.leaf_calls), (F, 3, 3));
    let result = btcpp("<KeepRunningUntilFailure><AlwaysSuccess/></KeepRunningUntilFailure>", &mut Script::new());
    assert_eq!((result.outcome.clone(), result.ticks), (Outcome::BudgetExhausted(BudgetLimit::Ticks), 1000));
    assert_eq!(result.outcome.to_string(), "tick budget exhausted");
}

#[test]
fn btcpp_symbolic_time() {
    // Ticks happen at 0, 10, 20, … ms. Timeout msec=50 fires on the tick at 50 ms (the 6th).
    let mut leaves = Script::new().otherwise(R);
    let result = btcpp("<Timeout msec='50'><NAVIGATE_TO/></Timeout>", &mut leaves);
    assert_eq!((finished(&result), result.ticks, result.leaf_calls), (F, 6, 5));
    assert_eq!(leaves.halted, ["NAVIGATE_TO"]);
    // A child that finishes in time is unaffected; msec=0 never fires.
    let mut leaves = Script::new().on("NAVIGATE_TO", &[R, S]);
    assert_eq!(finished(&btcpp("<Timeout msec='50'><NAVIGATE_TO/></Timeout>", &mut leaves)), S);
    let mut leaves = Script::new().otherwise(R);
    assert_eq!(
        btcpp("<Timeout msec='0'><NAVIGATE_TO/></Timeout>", &mut leaves).budget_exhausted(),
        Some(BudgetLimit::Ticks)
    );
    // Delay 30 ms: the child is first ticked at 30 ms, the 4th tick.
    let result = btcpp("<Delay delay_msec='30'><GRASP/></Delay>", &mut Script::new());
    assert_eq!((finished(&result), result.ticks, result.trace[0].tick), (S, 4, 4));
    // Sleep 20 ms succeeds on the 3rd tick; Sleep 0 at once.
    let result = btcpp("<Sequence><Sleep msec='20'/><GRASP/></Sequence>", &mut Script::new());
    assert_eq!((finished(&result), result.ticks), (S, 3));
    assert_eq!(finished(&btcpp("<Sleep msec='0'/>", &mut Script::new())), S);
    // A different clock rate.
    let mut options = ExecOptions::new(ExecMode::BtCpp);
    options.tick_ms = 25;
    let result = run_text(&tree("<Sleep msec='100'/>"), &options, &mut Script::new());
    assert_eq!(result.ticks, 5);
}

#[test]
fn btcpp_subtrees_with_remapping_run() {
    let xml = r#"<root BTCPP_format="4" main_tree_to_execute="Main">
        <BehaviorTree ID="Main"><Sequence><SubTree ID="Pick" obj="cup"/><SubTree ID="Pick" obj="mug"/></Sequence></BehaviorTree>
        <BehaviorTree ID="Pick"><ReactiveSequence><IS_REACHABLE obj="{obj}"/><GRASP obj="{obj}"/></ReactiveSequence></BehaviorTree>
    </root>"#;
    let mut leaves = Script::new();
    let result = run_text(xml, &ExecOptions::new(ExecMode::BtCpp), &mut leaves);
    assert_eq!(finished(&result), S);
    assert_eq!(leaves.calls, ["?IS_REACHABLE(obj=cup)", "GRASP(obj=cup)", "?IS_REACHABLE(obj=mug)", "GRASP(obj=mug)"]);
    // The same tree is a load failure for the reference executor (no conditions).
    assert!(run_text(xml, &ExecOptions::new(ExecMode::Reference), &mut Script::new()).load_error().is_some());
}

#[test]
fn zero_tick_budget_runs_nothing() {
    let mut options = ExecOptions::new(ExecMode::BtCpp);
    options.budget.max_ticks = 0;
    let result = run_text(&tree("<GRASP/>"), &options, &mut Script::new());
    assert_eq!((result.budget_exhausted(), result.ticks, result.leaf_calls), (Some(BudgetLimit::Ticks), 0, 0));
}

#[test]
fn deep_chains_load_and_run_on_a_small_stack() {
    // The documents are parsed on the test thread; loading and ticking, this module's work, run
    // on a 512 KiB stack.
    let depth = 495;
    let registry = bt_core::Registry::pal_v1();
    let chain =
        |open: &str, leaf: &str, close: &str| tree(&format!("{}{leaf}{}", open.repeat(depth), close.repeat(depth)));
    let (inverters, sequences) =
        (chain("<Inverter>", "<AlwaysSuccess/>", "</Inverter>"), chain("<Sequence>", "<GRASP/>", "</Sequence>"));
    let inverters = bt_core::parse(&inverters, &registry).unwrap();
    let sequences = bt_core::parse(&sequences, &registry).unwrap();
    std::thread::scope(|scope| {
        std::thread::Builder::new()
            .stack_size(512 * 1024)
            .spawn_scoped(scope, || {
                let result = run(&inverters, &ExecOptions::new(ExecMode::BtCpp), &mut Script::new());
                assert_eq!((finished(&result), result.steps), (F, 496), "495 inversions of SUCCESS");
                let result = run(&inverters, &ExecOptions::new(ExecMode::Reference), &mut Script::new());
                assert!(matches!(result.load_error(), Some(LoadError::BrokenInReference { .. })));
                let mut leaves = Script::new();
                let result = run(&sequences, &ExecOptions::new(ExecMode::Reference), &mut leaves);
                assert_eq!((finished(&result), result.ticks, leaves.calls.len()), (S, 1, 1));
                assert_eq!(result.trace[0].path.matches('/').count(), depth);
            })
            .unwrap()
            .join()
            .unwrap();
    });
}

#[test]
fn hostile_inputs_fail_cleanly() {
    for text in ["", "<", "<root>", "not xml at all", "<root><BehaviorTree ID='MainTree'/></root>", "\0<root/>"] {
        for mode in [ExecMode::Reference, ExecMode::BtCpp] {
            let result = run_text(text, &ExecOptions::new(mode), &mut Script::new());
            assert!(result.load_error().is_some(), "{text:?} {mode:?}");
            assert_eq!(result.ticks, 0);
        }
    }
}

#[test]
fn running_leaves_are_halted_when_the_budget_ends_the_run() {
    let mut options = ExecOptions::new(ExecMode::BtCpp);
    options.budget.max_ticks = 3;
    let mut leaves = Script::new().otherwise(R);
    let result = run_text(&tree("<Sequence><NAVIGATE_TO/></Sequence>"), &options, &mut leaves);
    assert_eq!((result.budget_exhausted(), result.ticks, result.leaf_calls), (Some(BudgetLimit::Ticks), 3, 3));
    assert_eq!(leaves.halted, ["NAVIGATE_TO"]);
    assert_eq!(result.first_failure, None);
}

#[test]
fn reference_parallel_waits_for_running_children_without_re_ticking_finished_ones() {
    let mut leaves = Script::new().on("OPEN", &[R, S]).on("CLOSE", &[F]);
    let result = reference("<Parallel success_threshold='1'><OPEN/><CLOSE/></Parallel>", &mut leaves);
    assert_eq!((finished(&result), result.ticks), (S, 2));
    assert_eq!(leaves.calls, ["OPEN()", "CLOSE()", "OPEN()"]);
}
