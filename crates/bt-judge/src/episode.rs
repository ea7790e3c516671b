//! One answer as one attempt of a benchmark task: its BT.CPP validity (bt-validate) and its
//! episode in the task's symbolic world (bddl-sim), with the episode's end classified once
//! ([`Outcome`]).

use bddl_sim::benchmark::{RuleSet, Task};
use bddl_sim::episode::{EpisodeResult, EpisodeSetup, ExecMode, run_episode};
use bt_validate::{Checked, Validator};

/// Runs answers on suite tasks under fixed rules and tick semantics.
#[derive(Debug, Clone)]
pub struct Runner {
    validator: Validator,
    rules: RuleSet,
    mode: ExecMode,
}

/// What one attempt gave.
#[derive(Debug, Clone)]
pub struct Run {
    /// BehaviorTree.CPP 4.8.2 would load the tree.
    pub bt_valid: bool,
    /// How the episode ended.
    pub outcome: Outcome,
    /// The episode in full (trace, goal literals).
    pub result: EpisodeResult,
}

/// How an episode ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// The task's goal held at the end.
    Success,
    /// The scene is at fault, not the tree: its world could not be built or its goal not
    /// evaluated (the message says why).
    BadScene(String),
    /// The executor could not load the tree (the message says why).
    LoadFailed(String),
    /// The simulator aborted the episode (the reference's crash: an impossible physical state).
    Crashed,
    /// An action failed and the tree gave up.
    ActionFailed {
        /// The action ID as written.
        action: String,
        /// Its object, when it has one.
        obj: Option<String>,
        /// Why it failed.
        reason: String,
    },
    /// The tree ended with `status` (`SUCCESS`, `FAILURE` or `RUNNING` out of ticks) without
    /// reaching the goal.
    GoalNotReached {
        /// The root's last status.
        status: String,
    },
}

impl Outcome {
    /// The classification of `result`.
    pub fn of(result: &EpisodeResult) -> Outcome {
        if result.success {
            return Outcome::Success;
        }
        if let Some(e) = &result.error {
            return Outcome::BadScene(e.clone());
        }
        if let Some(e) = &result.load_error {
            return Outcome::LoadFailed(e.clone());
        }
        if result.aborted {
            return Outcome::Crashed;
        }
        match &result.failure {
            Some(f) => Outcome::ActionFailed { action: f.action.clone(), obj: f.obj.clone(), reason: f.reason.clone() },
            None => Outcome::GoalNotReached { status: result.bt_status.clone() },
        }
    }

    /// Whether the executor loaded the tree and the scene could judge it.
    pub fn loads(&self) -> bool {
        self.load_error().is_none()
    }

    /// Why the tree was not judged: the executor refused it, or the scene is broken.
    pub fn load_error(&self) -> Option<&str> {
        match self {
            Outcome::LoadFailed(e) | Outcome::BadScene(e) => Some(e),
            _ => None,
        }
    }

    /// Why the episode failed, in a few words; `None` for a success.
    pub fn failure_words(&self) -> Option<String> {
        match self {
            Outcome::Success => None,
            Outcome::BadScene(e) => Some(format!("bad scene: {e}")),
            Outcome::LoadFailed(e) => Some(format!("does not load: {e}")),
            Outcome::Crashed => Some("simulator crash".into()),
            Outcome::ActionFailed { action, obj, reason } => {
                Some(format!("{action} {}: {reason}", obj.as_deref().unwrap_or("-")))
            }
            Outcome::GoalNotReached { status } => Some(format!("tree {status}, goal not reached")),
        }
    }
}

impl Runner {
    /// A runner judging validity with `validator`, running episodes under `rules` (each task's
    /// overrides applied) with `mode`'s tick semantics.
    pub fn new(validator: Validator, rules: RuleSet, mode: ExecMode) -> Runner {
        Runner { validator, rules, mode }
    }

    /// The rule set.
    pub fn rules(&self) -> RuleSet {
        self.rules
    }

    /// Runs `text` (a bare tree, or model text whose tree is extracted; text without a tree is
    /// run as it is and fails to load) on `task`; `mapping` scopes the world as in `bt-sim
    /// batch`. Bad input (a mapping naming instances the problem lacks) is an error.
    pub fn run(&self, task: &Task, text: &str, mapping: Option<Vec<(String, String)>>) -> Result<Run, String> {
        let Checked { report, tree, .. } = self.validator.check_model_output(text);
        let setup = EpisodeSetup { mode: self.mode, mapping, ..task.setup(task.rules_for(self.rules)) };
        let result = run_episode(&task.problem, tree.as_deref().unwrap_or(text), &setup);
        if let Some(e) = &result.error {
            return Err(format!("task {}: {e}", task.id));
        }
        Ok(Run { bt_valid: report.btcpp_valid, outcome: Outcome::of(&result), result })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bddl_sim::benchmark::Suite;
    use bt_core::Registry;

    fn runner() -> Runner {
        Runner::new(Validator::new(Registry::pal_v1(), Default::default()), RuleSet::Omnigibson, ExecMode::Reference)
    }

    fn tree(body: &str) -> String {
        format!(
            "<root main_tree_to_execute=\"MainTree\"><BehaviorTree ID=\"MainTree\"><Sequence>{body}</Sequence></BehaviorTree></root>"
        )
    }

    #[test]
    fn outcomes_are_classified_once() {
        let suite = Suite::behavior1k().unwrap();
        let radio = suite.task("00_turning_on_radio").unwrap();
        let good = tree(r#"<Action ID="NAVIGATE_TO" obj="radio"/><Action ID="TOGGLE_ON" obj="radio"/>"#);
        let run = runner().run(radio, &format!("Plan:\n```xml\n{good}\n```"), None).unwrap();
        assert!(run.bt_valid && run.result.success, "{:?}", run.result);
        assert_eq!((run.outcome.clone(), run.outcome.failure_words()), (Outcome::Success, None));
        let idle = runner().run(radio, &tree(r#"<Action ID="NAVIGATE_TO" obj="radio"/>"#), None).unwrap();
        assert_eq!(idle.outcome, Outcome::GoalNotReached { status: "SUCCESS".into() });
        assert_eq!(idle.outcome.failure_words().as_deref(), Some("tree SUCCESS, goal not reached"));
        let none = runner().run(radio, "I cannot do that.", None).unwrap();
        assert!(!none.bt_valid && !none.outcome.loads());
        assert!(none.outcome.failure_words().unwrap().starts_with("does not load: "), "{:?}", none.outcome);
        let failed = runner().run(radio, &tree(r#"<Action ID="TOGGLE_ON" obj="unicorn"/>"#), None).unwrap();
        match &failed.outcome {
            Outcome::ActionFailed { action, obj, reason } => {
                assert_eq!((action.as_str(), obj.as_deref()), ("TOGGLE_ON", Some("unicorn")));
                assert!(reason.starts_with("unknown object `unicorn`"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_scene_that_cannot_be_built_is_its_own_outcome() {
        let suite = Suite::behavior1k().unwrap();
        let radio = suite.task("00_turning_on_radio").unwrap();
        let ghost = vec![("ghost.n.01_1".to_string(), "ghost_0".to_string())];
        let setup = EpisodeSetup { mapping: Some(ghost.clone()), ..task_setup(radio) };
        let outcome = Outcome::of(&run_episode(&radio.problem, &tree(""), &setup));
        assert!(matches!(&outcome, Outcome::BadScene(e) if e.starts_with("world: ")), "{outcome:?}");
        assert!(!outcome.loads() && outcome.failure_words().unwrap().starts_with("bad scene: world: "));
        assert!(
            runner().run(radio, &tree(""), Some(ghost)).unwrap_err().starts_with("task 00_turning_on_radio: world: ")
        );
    }

    fn task_setup(task: &Task) -> EpisodeSetup {
        task.setup(task.rules_for(RuleSet::Omnigibson))
    }
}
