//! One whole episode, the way the authors' ablation driver ran it (docs/simulator.md): build the
//! world of a problem (over the run's mapping keys when given), ground each action's object
//! name, apply the goal short-circuit and the primitive under a [`Rules`] set, run the tree with
//! the executor, then evaluate the goal on the final state.
//!
//! - **Dispatch**: the action ID is checked first (ghosts and unknown IDs fail, nothing is
//!   grounded); the object is the first non-empty of `obj`, `target` and, for `PLACE_*` only,
//!   `dest`; RELEASE needs none. A name that does not ground fails the action with the grounding
//!   error's message. Then, when [`Rules::goal_short_circuit`] is on and the goal holds before the
//!   action, [`short_circuit`] decides; otherwise [`apply`] runs.
//! - **Out-of-scope scene objects**: an alias whose value is a raw scene name the world does not
//!   have (task 16's `door` → `door_bexenl_0`) was found by the real bridge. NAVIGATE_TO
//!   it succeeds, OPEN / CLOSE it succeed with an empty hand (no goal effect), anything else fails
//!   with the grounding error.
//! - **`fix_place_destination`** (Reference mode): a PLACE_INSIDE / PLACE_NEXT_TO
//!   naming the last grasped name (as written) takes the last navigated name instead.
//! - **Step limit**: the symbolic world has no physics steps, so the step-limit half of OmniGibson's
//!   `done` flag is never raised (no recorded run reached the limit).
//! - **Simulator crash** ([`ActionFailure::aborts_episode`]): the episode ends as the
//!   recorded crashes did: every later action fails without effect, `ticks` 0, `success` false and
//!   both condition lists empty.
//! - **Success**: `success` is the goal on the final state (also after a tree that failed to
//!   load, which runs nothing); it does not need the tree to succeed.
//! - **Conditions** (BtCpp mode only): `IS_HOLDING obj` (the hand holds it), `IS_OPEN` / `IS_CLOSED`
//!   (its `open` flag), `IS_EMPTY` (the hand is empty); `IS_VISIBLE`, `IS_REACHABLE` and `IS_GRASPABLE`
//!   succeed when the object grounds; anything else fails.
//!
//! Bad input (a problem whose world cannot be built over the mapping, a goal that cannot be
//! evaluated) gives a failed result with its reason in [`EpisodeResult::error`], never a panic.
//!
//! ```
//! use bddl_sim::bddl::parse_problem;
//! use bddl_sim::episode::{EpisodeSetup, run_episode};
//!
//! let problem = parse_problem("(define (problem p) (:domain omnigibson)
//!     (:objects radio_receiver.n.01_1 - radio_receiver.n.01 floor.n.01_1 - floor.n.01)
//!     (:init (ontop radio_receiver.n.01_1 floor.n.01_1))
//!     (:goal (and (toggled_on ?radio_receiver.n.01_1))))").expect("parses");
//! let xml = r#"<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>
//!     <Action ID="NAVIGATE_TO" obj="radio_receiver.n.01_1"/><Action ID="TOGGLE_ON" obj="radio"/>
//! </Sequence></BehaviorTree></root>"#;
//! let result = run_episode(&problem, xml, &EpisodeSetup::default());
//! assert!(!result.success && !result.bt_success);
//! let failure = result.failure.as_ref().expect("radio is not a known name");
//! assert_eq!((failure.action.as_str(), failure.obj.as_deref()), ("TOGGLE_ON", Some("radio")));
//! assert!(failure.reason.starts_with("unknown object `radio`"));
//! assert_eq!(result.unsatisfied, vec![0]);
//! ```

use crate::bddl::Problem;
use crate::goal::{EvalOptions, evaluate_goal};
use crate::grounding::{AliasTable, Grounder};
use crate::primitives::{ActionFailure, OnDone, Primitive, Reason, Robot, Rules, apply, short_circuit};
use crate::world::{Fact, ObjId, Pred, World};
use bt_exec::{ExecOptions, LeafCall, Leaves, Status, run_text};
use serde::Serialize;

/// The executor settings an [`EpisodeSetup`] holds, from bt-exec.
pub use bt_exec::{Budget, ExecMode};

/// How to run an episode.
#[derive(Debug, Clone, Default)]
pub struct EpisodeSetup {
    /// Preconditions and effects ([`Rules::omnigibson`] by default).
    pub rules: Rules,
    /// Tick semantics ([`ExecMode::Reference`] by default, the scoring reference).
    pub mode: ExecMode,
    /// Executor limits.
    pub budget: Budget,
    /// The task's alias table (grounding rule 2, see [`crate::grounding`]).
    pub aliases: Option<AliasTable>,
    /// The run's `mapping.json` (BDDL instance → scene object name): its keys are the world's
    /// scope and it grounds instance and scene names (grounding rules 1 and 3).
    pub mapping: Option<Vec<(String, String)>>,
}

/// The first failing action.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct EpisodeFailure {
    /// The action ID as written.
    pub action: String,
    /// The object: its instance name when grounded, else the name as written.
    pub obj: Option<String>,
    /// Why it failed.
    pub reason: String,
}

/// One action or condition as executed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct EpisodeStep {
    /// The leaf's path in the tree.
    pub path: String,
    /// The node ID as written.
    pub action: String,
    /// The object name as written (`obj` / `target` / `dest`; after `fix_place_destination`).
    pub obj: Option<String>,
    /// The instance it grounded to.
    pub grounded: Option<String>,
    /// Whether the leaf returned SUCCESS.
    pub success: bool,
    /// Whether the goal short-circuit decided it (no effect).
    pub short_circuit: bool,
    /// Why it failed.
    pub reason: Option<String>,
}

/// Everything an episode reports (the fields of `bddl_result.json` plus diagnostics).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct EpisodeResult {
    /// The goal holds on the final state, whatever the tree returned.
    pub success: bool,
    /// The root returned SUCCESS.
    pub bt_success: bool,
    /// The root's final status: `SUCCESS`, `FAILURE`, or `RUNNING` when a budget ran out.
    pub bt_status: String,
    /// How the executor ended, in words.
    pub outcome: String,
    /// Indices of the goal conditions that hold at the end.
    pub satisfied: Vec<usize>,
    /// Indices of the goal conditions that do not.
    pub unsatisfied: Vec<usize>,
    /// Root ticks (0 when the tree did not load or the simulator crashed).
    pub ticks: u64,
    /// The first failing action.
    pub failure: Option<EpisodeFailure>,
    /// Why the tree did not load.
    pub load_error: Option<String>,
    /// Whether a simulator crash ended the episode.
    pub aborted: bool,
    /// Bad input: the world could not be built or the goal not evaluated.
    pub error: Option<String>,
    /// Every leaf execution.
    pub trace: Vec<EpisodeStep>,
}

impl EpisodeResult {
    fn failed(error: String) -> EpisodeResult {
        EpisodeResult {
            success: false,
            bt_success: false,
            bt_status: "FAILURE".into(),
            outcome: "not run".into(),
            satisfied: Vec::new(),
            unsatisfied: Vec::new(),
            ticks: 0,
            failure: None,
            load_error: None,
            aborted: false,
            error: Some(error),
            trace: Vec::new(),
        }
    }
}

/// Reads a run's `mapping` as recorded in JSON (`{"bddl_instance": "scene_name", …}`) into
/// [`EpisodeSetup::mapping`]'s form: absent or `null` is `None`; anything but an object of
/// strings is an error naming the offending entry.
pub fn mapping_from_json(value: Option<&serde_json::Value>) -> Result<Option<Vec<(String, String)>>, String> {
    match value {
        None | Some(serde_json::Value::Null) => Ok(None),
        Some(serde_json::Value::Object(m)) => m
            .iter()
            .map(|(k, v)| {
                v.as_str().map(|v| (k.clone(), v.to_owned())).ok_or_else(|| format!("mapping `{k}` is not a string"))
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some),
        Some(_) => Err("`mapping` is not an object".into()),
    }
}

/// Runs `tree_xml` on `problem` under `setup` (see the [module docs](self)).
pub fn run_episode(problem: &Problem, tree_xml: &str, setup: &EpisodeSetup) -> EpisodeResult {
    let world = match &setup.mapping {
        Some(mapping) => World::from_problem_with_scope(problem, mapping.iter().map(|(k, _)| k.as_str())),
        None => World::from_problem(problem),
    };
    let world = match world {
        Ok(world) => world,
        Err(e) => return EpisodeResult::failed(format!("world: {e}")),
    };
    let grounder = Grounder::new(
        &world,
        setup.aliases.clone(),
        setup.mapping.as_ref().map(|m| m.iter().map(|(k, v)| (k.as_str(), v.as_str()))),
    );
    let eval = setup.rules.eval_options();
    let mut leaves = EpisodeLeaves {
        problem,
        world,
        robot: Robot::default(),
        grounder: &grounder,
        aliases: setup.aliases.as_ref(),
        rules: &setup.rules,
        mode: setup.mode,
        eval,
        last_grasp_name: None,
        last_nav_name: None,
        trace: Vec::new(),
        failure: None,
        aborted: false,
    };
    let options = ExecOptions { mode: setup.mode, budget: setup.budget, ..ExecOptions::new(setup.mode) };
    let run = run_text(tree_xml, &options, &mut leaves);
    let bt_status = match run.status() {
        Status::Success => "SUCCESS",
        Status::Failure => "FAILURE",
        Status::Running => "RUNNING",
    };
    let mut result = EpisodeResult {
        success: false,
        bt_success: run.bt_success() && !leaves.aborted,
        bt_status: bt_status.into(),
        outcome: run.outcome.to_string(),
        satisfied: Vec::new(),
        unsatisfied: Vec::new(),
        ticks: run.ticks,
        failure: leaves.failure,
        load_error: run.load_error().map(ToString::to_string),
        aborted: leaves.aborted,
        error: None,
        trace: leaves.trace,
    };
    if leaves.aborted {
        result.ticks = 0;
        result.bt_status = "FAILURE".into();
        return result;
    }
    match evaluate_goal(problem, &leaves.world, &eval) {
        Ok(report) => {
            result.success = report.success;
            result.satisfied = report.satisfied;
            result.unsatisfied = report.unsatisfied;
        }
        Err(e) => result.error = Some(format!("goal: {e}")),
    }
    result
}

/// The object name of an action: `obj`, else `target`, else (PLACE_* only) `dest`.
fn object_param<'a>(call: &'a LeafCall<'_>) -> Option<&'a str> {
    let place = call.id.starts_with("PLACE_");
    ["obj", "target", "dest"]
        .into_iter()
        .filter(|k| *k != "dest" || place)
        .find_map(|k| call.param(k).filter(|v| !v.is_empty()))
}

struct EpisodeLeaves<'a> {
    problem: &'a Problem,
    world: World,
    robot: Robot,
    grounder: &'a Grounder,
    aliases: Option<&'a AliasTable>,
    rules: &'a Rules,
    mode: ExecMode,
    eval: EvalOptions,
    last_grasp_name: Option<String>,
    last_nav_name: Option<String>,
    trace: Vec<EpisodeStep>,
    failure: Option<EpisodeFailure>,
    aborted: bool,
}

impl EpisodeLeaves<'_> {
    fn record(
        &mut self,
        call: &LeafCall<'_>,
        written: Option<&str>,
        grounded: Option<ObjId>,
        outcome: Result<bool, (Option<String>, String)>,
    ) -> Status {
        let grounded = grounded.filter(|&o| self.world.exists(o)).map(|o| self.world.name(o).to_owned());
        let (success, short_circuit, reason) = match outcome {
            Ok(short) => (true, short, None),
            Err((obj, reason)) => {
                if self.failure.is_none() {
                    self.failure = Some(EpisodeFailure {
                        action: call.id.to_owned(),
                        obj: obj.or_else(|| grounded.clone()).or_else(|| written.map(str::to_owned)),
                        reason: reason.clone(),
                    });
                }
                (false, false, Some(reason))
            }
        };
        self.trace.push(EpisodeStep {
            path: call.path.to_owned(),
            action: call.id.to_owned(),
            obj: written.map(str::to_owned),
            grounded,
            success,
            short_circuit,
            reason,
        });
        if success { Status::Success } else { Status::Failure }
    }

    fn failure(failure: ActionFailure) -> (Option<String>, String) {
        (failure.object, failure.reason.to_string())
    }

    /// The authors' `fix_place_destination` (Reference mode only): a PLACE_INSIDE or
    /// PLACE_NEXT_TO whose name equals the last GRASP's name (as written) takes the last
    /// NAVIGATE_TO's name instead. The reference rewrote the XML in document order; this follows
    /// execution order, which is the same for trees without retries.
    fn fix_place_destination(&mut self, primitive: Primitive, written: Option<&str>) -> Option<String> {
        let name = written.map(str::to_owned);
        if self.mode != ExecMode::Reference {
            return name;
        }
        match primitive {
            Primitive::Grasp => self.last_grasp_name = name.clone(),
            Primitive::NavigateTo => self.last_nav_name = name.clone(),
            Primitive::PlaceInside | Primitive::PlaceNextTo
                if name.is_some() && name == self.last_grasp_name && self.last_nav_name.is_some() =>
            {
                return self.last_nav_name.clone();
            }
            _ => {}
        }
        name
    }

    /// Whether `name` is an alias of a raw scene object outside the BDDL scope (task 16's `door` →
    /// `door_bexenl_0`): the real bridge found it, the symbolic world does not have it.
    fn out_of_scope(&self, name: &str) -> bool {
        self.aliases.and_then(|a| a.lookup(name)).is_some_and(|(value, _)| {
            self.world.object(value).is_none() && !value.contains(".n.") && !value.contains(".v.")
        })
    }

    /// An action on an out-of-scope scene object (see [`Self::out_of_scope`]): after the goal
    /// short-circuit, NAVIGATE_TO succeeds (and forgets the last navigation target, which the
    /// world cannot name), OPEN / CLOSE succeed with an empty hand and fail while holding, and
    /// anything else fails with the grounding error.
    fn out_of_scope_action(
        &mut self,
        call: &LeafCall<'_>,
        primitive: Primitive,
        name: &str,
        error: crate::grounding::GroundingError,
    ) -> Status {
        let written = Some(name);
        if self.rules.goal_short_circuit && primitive.on_done() != OnDone::Ignores && self.goal_holds() {
            match short_circuit(&self.world, primitive, None, self.rules, true, true) {
                Some(Ok(())) => return self.record(call, written, None, Ok(true)),
                Some(Err(f)) => return self.record(call, written, None, Err(Self::failure(f))),
                None => {}
            }
        }
        let outcome = match primitive {
            Primitive::NavigateTo => {
                self.robot.last_nav = None;
                Ok(false)
            }
            Primitive::Open | Primitive::Close => match self.robot.held {
                Some(held) => Err((None, Reason::Holding(self.world.name(held).to_owned()).to_string())),
                None => Ok(false),
            },
            _ => Err((None, error.to_string())),
        };
        self.record(call, written, None, outcome)
    }

    fn goal_holds(&self) -> bool {
        evaluate_goal(self.problem, &self.world, &self.eval).is_ok_and(|r| r.success)
    }
}

impl Leaves for EpisodeLeaves<'_> {
    fn action(&mut self, call: &LeafCall<'_>) -> Status {
        let written = object_param(call);
        if self.aborted {
            return self.record(call, written, None, Err((None, "episode aborted by a simulator crash".into())));
        }
        let Some(primitive) = Primitive::from_id(call.id) else {
            return self.record(call, written, None, Err((None, Reason::UnknownPrimitive.to_string())));
        };
        if !primitive.is_core() {
            let reason = if primitive.is_ghost() { Reason::NotImplemented } else { Reason::UnknownPrimitive };
            return self.record(call, written, None, Err((None, reason.to_string())));
        }
        let written = self.fix_place_destination(primitive, written);
        let written = written.as_deref();
        let target = if primitive.needs_object() {
            let Some(name) = written else {
                return self.record(call, written, None, Err((None, Reason::MissingObject.to_string())));
            };
            match self.grounder.resolve(name) {
                Ok(g) => Some(g.obj),
                Err(e) if self.out_of_scope(name) => return self.out_of_scope_action(call, primitive, name, e),
                Err(e) => return self.record(call, written, None, Err((Some(name.to_owned()), e.to_string()))),
            }
        } else {
            None
        };
        if self.rules.goal_short_circuit && primitive.on_done() != OnDone::Ignores && self.goal_holds() {
            match short_circuit(&self.world, primitive, target, self.rules, true, true) {
                Some(Ok(())) => return self.record(call, written, target, Ok(true)),
                Some(Err(f)) => return self.record(call, written, target, Err(Self::failure(f))),
                None => {}
            }
        }
        match apply(&mut self.world, &mut self.robot, primitive, target, self.rules) {
            Ok(()) => self.record(call, written, target, Ok(false)),
            Err(f) => {
                if f.aborts_episode() {
                    self.aborted = true;
                }
                self.record(call, written, target, Err(Self::failure(f)))
            }
        }
    }

    fn condition(&mut self, call: &LeafCall<'_>) -> Status {
        let written = object_param(call);
        if self.aborted {
            return self.record(call, written, None, Err((None, "episode aborted by a simulator crash".into())));
        }
        if call.id == "IS_EMPTY" && written.is_none() {
            let outcome = if self.robot.held.is_none() { Ok(false) } else { Err((None, "hand is not empty".into())) };
            return self.record(call, written, None, outcome);
        }
        let Some(name) = written else {
            return self.record(call, written, None, Err((None, Reason::MissingObject.to_string())));
        };
        let obj = match self.grounder.resolve(name) {
            Ok(g) => g.obj,
            Err(e) => return self.record(call, written, None, Err((Some(name.to_owned()), e.to_string()))),
        };
        let open = self.world.holds(&Fact::Unary(Pred::OPEN, obj));
        let holds = match call.id {
            "IS_HOLDING" => self.robot.held == Some(obj),
            "IS_OPEN" => open,
            "IS_CLOSED" => !open,
            "IS_EMPTY" => self.robot.held.is_none(),
            "IS_VISIBLE" | "IS_REACHABLE" | "IS_GRASPABLE" => true,
            _ => return self.record(call, written, Some(obj), Err((None, "unknown condition".into()))),
        };
        let outcome = if holds { Ok(false) } else { Err((None, format!("{} is false", call.id))) };
        self.record(call, written, Some(obj), outcome)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bddl::parse_problem;

    const PROBLEM: &str = "(define (problem p) (:domain omnigibson)
        (:objects can.n.01_1 - can.n.01 ashcan.n.01_1 - ashcan.n.01 tree.n.01_1 - tree.n.01
                  floor.n.01_1 - floor.n.01)
        (:init (ontop can.n.01_1 floor.n.01_1) (ontop ashcan.n.01_1 floor.n.01_1) (ontop tree.n.01_1 floor.n.01_1))
        (:goal (and (inside ?can.n.01_1 ?ashcan.n.01_1))))";

    fn tree(body: &str) -> String {
        format!(
            r#"<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>{body}</Sequence></BehaviorTree></root>"#
        )
    }

    fn run(body: &str) -> EpisodeResult {
        let problem = parse_problem(PROBLEM).expect("parses");
        run_episode(&problem, &tree(body), &EpisodeSetup::default())
    }

    #[test]
    fn a_plan_reaches_the_goal_and_later_place_short_circuits() {
        let r = run(r#"<Action ID="GRASP" obj="can.n.01_1"/><Action ID="PLACE_INSIDE" dest="ashcan.n.01_1"/>
            <Action ID="PLACE_ON_TOP" obj="floor.n.01_1"/>"#);
        assert!(r.success && r.bt_success, "{r:?}");
        assert_eq!((r.ticks, r.satisfied.clone(), r.trace.len()), (1, vec![0], 3));
        assert!(r.trace[2].short_circuit);
        assert!(serde_json::to_string(&r).expect("serialises").contains("\"success\":true"));
    }

    #[test]
    fn object_spellings_ids_and_crashes() {
        let r = run(r#"<Action ID="GRASP" object="can.n.01_1"/>"#);
        assert_eq!(r.failure.expect("fails").reason, "requires 'obj' parameter");
        let r =
            run(r#"<Action ID="GRASP" obj="can.n.01_1"/><Action ID="PLACE_ON_TOP" target="" dest="floor.n.01_1"/>"#);
        assert!(r.bt_success, "{r:?}");
        let r = run(r#"<Action ID="GRASP" dest="can.n.01_1"/>"#);
        assert!(r.failure.is_some());
        let r = run(r#"<Action ID="GO_TO" obj="can.n.01_1"/>"#);
        assert_eq!(r.failure.expect("fails").reason, "Unknown primitive");
        let r = run(r#"<Action ID="POUR" obj="can.n.01_1"/>"#);
        assert_eq!(r.failure.expect("fails").reason, "primitive not implemented");
        let r = run(r#"<Action ID="GRASP" obj="tree.n.01_1"/><Action ID="GRASP" obj="can.n.01_1"/>"#);
        assert!(r.aborted, "{r:?}");
        assert_eq!((r.ticks, r.success, r.satisfied.len() + r.unsatisfied.len()), (0, false, 0));
        let r =
            run(r#"<Fallback><Action ID="GRASP" obj="tree.n.01_1"/><Action ID="GRASP" obj="can.n.01_1"/></Fallback>"#);
        assert!(r.aborted && !r.bt_success && r.ticks == 0, "{r:?}");
        assert_eq!(r.trace[1].reason.as_deref(), Some("episode aborted by a simulator crash"));
    }

    #[test]
    fn bad_input_is_a_failed_result() {
        let problem = parse_problem(PROBLEM).expect("parses");
        let r = run_episode(&problem, "<root>", &EpisodeSetup::default());
        assert!(r.load_error.is_some() && !r.success && r.ticks == 0);
        assert_eq!(r.unsatisfied, vec![0]);
        let setup =
            EpisodeSetup { mapping: Some(vec![("ghost.n.01_1".into(), "ghost_0".into())]), ..Default::default() };
        let r = run_episode(&problem, &tree(""), &setup);
        assert!(r.error.is_some() && !r.success);
    }

    #[test]
    fn an_alias_of_an_out_of_scope_scene_object() {
        let problem = parse_problem(PROBLEM).expect("parses");
        let aliases = AliasTable::from_json(r#"{"door": "door_bexenl_0", "can": "can.n.01_1"}"#).expect("json");
        let setup = EpisodeSetup { aliases: Some(aliases), ..Default::default() };
        let xml = tree(
            r#"<Action ID="NAVIGATE_TO" obj="door"/><Action ID="OPEN" obj="door"/><Action ID="GRASP" obj="can"/>
            <Action ID="PLACE_INSIDE" obj="ashcan.n.01_1"/>"#,
        );
        let r = run_episode(&problem, &xml, &setup);
        assert!(r.success && r.bt_success, "{r:?}");
        let xml = tree(r#"<Action ID="GRASP" obj="can"/><Action ID="OPEN" obj="door"/>"#);
        let r = run_episode(&problem, &xml, &setup);
        assert_eq!(r.failure.expect("fails").reason, "cannot do this while holding can.n.01_1");
        let r = run_episode(&problem, &tree(r#"<Action ID="GRASP" obj="door"/>"#), &setup);
        assert!(r.failure.expect("fails").reason.starts_with("unknown object `door`"));
    }

    #[test]
    fn place_destination_is_rewritten_in_reference_mode() {
        let problem = parse_problem(PROBLEM).expect("parses");
        let rules = Rules { place_target_fallback: false, ..Rules::omnigibson() };
        let xml = tree(
            r#"<Action ID="GRASP" obj="can.n.01_1"/><Action ID="NAVIGATE_TO" obj="ashcan.n.01_1"/>
            <Action ID="PLACE_INSIDE" obj="can.n.01_1"/>"#,
        );
        let r = run_episode(&problem, &xml, &EpisodeSetup { rules: rules.clone(), ..Default::default() });
        assert!(r.success && r.bt_success, "{r:?}");
        assert_eq!(r.trace[2].obj.as_deref(), Some("ashcan.n.01_1"));
        let r = run_episode(&problem, &xml, &EpisodeSetup { rules, mode: ExecMode::BtCpp, ..Default::default() });
        assert!(!r.success && !r.bt_success, "{r:?}");
    }

    #[test]
    fn conditions_in_btcpp_mode() {
        let problem = parse_problem(PROBLEM).expect("parses");
        let setup = EpisodeSetup { mode: ExecMode::BtCpp, ..Default::default() };
        let xml = tree(
            r#"<Action ID="GRASP" obj="can.n.01_1"/><Condition ID="IS_HOLDING" obj="can.n.01_1"/>
            <Condition ID="IS_CLOSED" obj="ashcan.n.01_1"/><Action ID="PLACE_INSIDE" obj="ashcan.n.01_1"/>"#,
        );
        let r = run_episode(&problem, &xml, &setup);
        assert!(r.success && r.bt_success, "{r:?}");
    }

    #[test]
    fn mappings_are_read_strictly() {
        let ok = serde_json::json!({"radio.n.01_1": "radio_89"});
        assert_eq!(mapping_from_json(Some(&ok)), Ok(Some(vec![("radio.n.01_1".into(), "radio_89".into())])));
        assert_eq!(mapping_from_json(None), Ok(None));
        assert_eq!(mapping_from_json(Some(&serde_json::Value::Null)), Ok(None));
        assert!(mapping_from_json(Some(&serde_json::json!({"a": 1}))).unwrap_err().contains("`a`"));
        assert!(mapping_from_json(Some(&serde_json::json!([1]))).is_err());
    }
}
