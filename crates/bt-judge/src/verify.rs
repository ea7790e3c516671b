//! Verification of one candidate answer before anything executes it, and the rule that picks
//! one candidate among several.
//!
//! Every candidate goes through bt-validate (XML well-formed, BehaviorTree.CPP 4.8.2 loads it,
//! only allowed primitives with their parameters) and the object check (every `obj` is a listed
//! object). When the symbolic state is known ([`Scene`]: a benchmark task or a scene description
//! file), the tree is also dry-run in bddl-sim under the **strict** (physically plausible) rules
//! with the reference executor's semantics: every action's preconditions must hold when it runs.
//!
//! A candidate **passes** when it is BT.CPP-valid, conformant, names only listed objects and —
//! with a scene — its dry run loads, ends with the root returning SUCCESS and has no failed
//! action. Whether the task's goal holds afterwards is reported but never used to choose, so the
//! benchmark's success measure stays independent of the choice.
//!
//! [`choose`]: the first candidate (in draw order) that passes; when none does, the best by
//! [`Score`], compared field by field: BT.CPP-valid, then conformant (allowed primitives and listed
//! objects), then the dry run loads, then it completes, then fewer failed actions, then more
//! successful ones; ties go to the earlier candidate.

use std::cmp::Ordering;

use bddl_sim::episode::{EpisodeResult, EpisodeSetup, ExecMode, run_episode};
use bddl_sim::primitives::Rules;
use bt_core::Document;
use bt_validate::render::json::JsonReport;
use bt_validate::{Checked, Validator};
use serde::Serialize;

use crate::episode::Outcome;
use crate::prompt::PromptSpec;
use crate::scene::Scene;

/// Checks candidates for one prompt (and, optionally, one scene).
#[derive(Debug, Clone)]
pub struct Verifier {
    validator: Validator,
    prompt: PromptSpec,
    scene: Option<Scene>,
}

/// What a dry run in the scene showed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct DryRun {
    /// The scene's name.
    pub scene: String,
    /// Always `strict`.
    pub rules: &'static str,
    /// The executor loaded the tree.
    pub loads: bool,
    /// Why it did not load, or why the world could not be run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub load_error: Option<String>,
    /// The root returned SUCCESS.
    pub completed: bool,
    /// Actions and conditions executed.
    pub steps: usize,
    /// Of which failed.
    pub failed_steps: usize,
    /// Each failed step: `ACTION obj: reason`.
    pub failures: Vec<String>,
    /// The scene's goal holds at the end (reported only; never used to choose).
    pub goal_reached: bool,
}

/// Everything known about one candidate.
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    /// XML 1.0 well-formed.
    pub xml_valid: bool,
    /// BehaviorTree.CPP 4.8.2 would load it.
    pub btcpp_valid: bool,
    /// Only allowed primitives with their required parameters.
    pub conformant: bool,
    /// The tree judged: the answer itself when it is a bare tree, else the one extracted from it
    /// (not in the JSON: the candidate report carries it).
    #[serde(skip)]
    pub xml: Option<String>,
    /// `obj` values of the tree's nodes that are not in the objects list, in tree order.
    pub unlisted_objects: Vec<String>,
    /// The dry run, when there is a scene.
    pub dry_run: Option<DryRun>,
    /// bt-validate's report in its JSON shape.
    pub validation: serde_json::Value,
    /// The validation errors, as `E0xx: message` lines.
    #[serde(skip)]
    pub errors: Vec<String>,
}

/// The comparison key of [`choose`] (see the [module docs](self)); larger is better.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Score {
    /// BT.CPP-valid.
    pub valid: bool,
    /// Conformant and only listed objects.
    pub conformant: bool,
    /// The dry run loads (false without a scene).
    pub loads: bool,
    /// The dry run completes (false without a scene).
    pub completed: bool,
    /// Failed actions in the dry run (fewer is better).
    pub failed_steps: usize,
    /// Successful steps in the dry run.
    pub succeeded_steps: usize,
}

impl Ord for Score {
    fn cmp(&self, other: &Self) -> Ordering {
        (self.valid, self.conformant, self.loads, self.completed)
            .cmp(&(other.valid, other.conformant, other.loads, other.completed))
            .then(other.failed_steps.cmp(&self.failed_steps))
            .then(self.succeeded_steps.cmp(&other.succeeded_steps))
    }
}

impl PartialOrd for Score {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Verdict {
    /// Whether the candidate passes (see the [module docs](self)).
    pub fn passes(&self) -> bool {
        let score = self.score();
        score.valid
            && score.conformant
            && self.dry_run.as_ref().is_none_or(|d| d.loads && d.completed && d.failed_steps == 0)
    }

    /// The candidate's [`Score`].
    pub fn score(&self) -> Score {
        let run = self.dry_run.as_ref();
        Score {
            valid: self.btcpp_valid,
            conformant: self.conformant && self.unlisted_objects.is_empty(),
            loads: run.is_some_and(|d| d.loads),
            completed: run.is_some_and(|d| d.completed),
            failed_steps: run.map_or(0, |d| d.failed_steps),
            succeeded_steps: run.map_or(0, |d| d.steps - d.failed_steps),
        }
    }

    /// What is wrong, one line per problem (validation errors, unlisted objects, the dry run's
    /// failures), as the repair prompt lists it; empty when it passes.
    pub fn problems(&self) -> Vec<String> {
        let mut out = self.errors.clone();
        if !self.unlisted_objects.is_empty() {
            out.push(format!("objects that are not in the scene: {}", self.unlisted_objects.join(", ")));
        }
        if let Some(run) = &self.dry_run {
            if let Some(e) = &run.load_error {
                out.push(format!("the tree cannot be executed: {e}"));
            }
            for failure in &run.failures {
                out.push(format!("this action fails in the scene: {failure}"));
            }
            if run.loads && run.failures.is_empty() && !run.completed {
                out.push("the tree does not complete successfully in the scene".into());
            }
        }
        out
    }

    /// One line: `passes`, or the first problems.
    pub fn summary(&self) -> String {
        if self.passes() {
            let goal = match &self.dry_run {
                Some(run) if run.goal_reached => ", dry run reaches the goal",
                Some(_) => ", dry run completes (goal not reached)",
                None => "",
            };
            return format!("passes{goal}");
        }
        let problems = self.problems();
        match problems.len() {
            0 => "fails".into(),
            1 => format!("fails: {}", problems[0]),
            n => format!("fails: {} (+{} more)", problems[0], n - 1),
        }
    }
}

impl Verifier {
    /// A verifier for answers to `prompt`, dry-running them in `scene` when given.
    pub fn new(prompt: &PromptSpec, scene: Option<Scene>) -> Self {
        Verifier { validator: prompt.validator(), prompt: prompt.clone(), scene }
    }

    /// The scene, if any.
    pub fn scene(&self) -> Option<&Scene> {
        self.scene.as_ref()
    }

    /// Verifies one answer (raw model text or a bare tree): its tree is extracted and parsed once,
    /// and that parse serves validation, the object check and the dry run's input.
    pub fn verify(&self, text: &str) -> Verdict {
        let Checked { report, tree, document } = self.validator.check_model_output(text);
        let unlisted = document.as_ref().map(|doc| self.unlisted_objects(doc)).unwrap_or_default();
        let errors = report
            .diagnostics
            .iter()
            .filter(|d| d.is_error())
            .map(|d| format!("{}: {}", d.code.as_str(), d.message))
            .collect();
        let dry_run = self.scene.as_ref().map(|scene| dry_run(scene, tree.as_deref().unwrap_or(text)));
        let validation = serde_json::to_value(JsonReport::new("candidate", &report)).unwrap_or(serde_json::Value::Null);
        Verdict {
            xml_valid: report.xml_valid,
            btcpp_valid: report.btcpp_valid,
            conformant: report.conformant,
            xml: tree,
            unlisted_objects: unlisted,
            dry_run,
            validation,
            errors,
        }
    }

    fn unlisted_objects(&self, doc: &Document) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for node in doc.trees().flat_map(|tree| tree.walk()) {
            if let Some(value) = node.attribute("obj")
                && !self.prompt.lists_object(value)
                && !out.iter().any(|o| o == value)
            {
                out.push(value.to_owned());
            }
        }
        out
    }
}

/// The episode a dry run judges: `xml` in `scene` under the strict rules with the reference
/// executor's semantics. Its trace shows every action and condition as executed.
pub fn dry_run_episode(scene: &Scene, xml: &str) -> EpisodeResult {
    let setup = EpisodeSetup {
        rules: Rules::strict(),
        mode: ExecMode::Reference,
        aliases: scene.aliases.clone(),
        ..EpisodeSetup::default()
    };
    run_episode(&scene.problem, xml, &setup)
}

fn dry_run(scene: &Scene, xml: &str) -> DryRun {
    let result = dry_run_episode(scene, xml);
    let outcome = Outcome::of(&result);
    let failures: Vec<String> = result
        .trace
        .iter()
        .filter(|s| !s.success)
        .map(|s| {
            let obj = s.obj.as_deref().unwrap_or("-");
            format!("{} {obj}: {}", s.action, s.reason.as_deref().unwrap_or("failed"))
        })
        .collect();
    DryRun {
        scene: scene.name.clone(),
        rules: "strict",
        loads: outcome.loads(),
        load_error: outcome.load_error().map(str::to_owned),
        completed: result.bt_success,
        steps: result.trace.len(),
        failed_steps: failures.len(),
        failures,
        goal_reached: outcome == Outcome::Success,
    }
}

/// Why [`choose`] picked a candidate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ChoiceReason {
    /// It is the first that passes.
    FirstPassing,
    /// None passes; it has the best [`Score`].
    BestScore,
}

/// The index of the chosen verdict and why (see the [module docs](self)); `None` for none.
pub fn choose(verdicts: &[&Verdict]) -> Option<(usize, ChoiceReason)> {
    if let Some(i) = verdicts.iter().position(|v| v.passes()) {
        return Some((i, ChoiceReason::FirstPassing));
    }
    let mut best: Option<(usize, Score)> = None;
    for (i, v) in verdicts.iter().enumerate() {
        let score = v.score();
        if best.is_none_or(|(_, b)| score > b) {
            best = Some((i, score));
        }
    }
    best.map(|(i, _)| (i, ChoiceReason::BestScore))
}

#[cfg(test)]
mod tests {
    use super::*;
    use bddl_sim::benchmark::Suite;

    use crate::prompt::find_task;
    use crate::prompting::Prompting;

    fn tree(actions: &[(&str, &str)]) -> String {
        let body: String = actions
            .iter()
            .map(|(id, obj)| {
                if obj.is_empty() {
                    format!("<Action ID=\"{id}\"/>")
                } else {
                    format!("<Action ID=\"{id}\" obj=\"{obj}\"/>")
                }
            })
            .collect();
        format!(
            "<root main_tree_to_execute=\"MainTree\"><BehaviorTree ID=\"MainTree\"><Sequence>{body}</Sequence></BehaviorTree></root>"
        )
    }

    fn trash_verifier() -> Verifier {
        let suite = Suite::behavior1k().unwrap();
        let task = find_task(&suite, "01_picking_up_trash").unwrap();
        Verifier::new(&PromptSpec::benchmark(task, Prompting::Cot).unwrap(), Some(Scene::from_task(task)))
    }

    #[test]
    fn a_feasible_tree_passes_the_strict_dry_run() {
        let steps = [
            ("NAVIGATE_TO", "can_of_soda_1"),
            ("GRASP", "can_of_soda_1"),
            ("NAVIGATE_TO", "ashcan"),
            ("PLACE_INSIDE", "ashcan"),
        ];
        let verdict = trash_verifier().verify(&tree(&steps));
        assert!(verdict.passes(), "{verdict:?}");
        let run = verdict.dry_run.as_ref().unwrap();
        assert_eq!((run.steps, run.failed_steps, run.completed, run.goal_reached), (4, 0, true, false));
        assert!(verdict.summary().contains("goal not reached"), "{}", verdict.summary());
    }

    #[test]
    fn place_inside_a_closed_container_before_open_fails_strict_rules() {
        // Task 12: the refrigerator starts closed; strict rules need it opened first.
        let suite = Suite::behavior1k().unwrap();
        let task = find_task(&suite, "12_preparing_lunch_box").unwrap();
        let prompt = PromptSpec::benchmark(task, Prompting::Cot).unwrap();
        let verifier = Verifier::new(&prompt, Some(Scene::from_task(task)));
        let (object, container) = ("chocolate_chip_cookie".to_owned(), "electric_refrigerator".to_owned());
        assert!(prompt.lists_object(&object) && prompt.lists_object(&container));
        let closed = [
            ("NAVIGATE_TO", object.as_str()),
            ("GRASP", object.as_str()),
            ("NAVIGATE_TO", container.as_str()),
            ("PLACE_INSIDE", container.as_str()),
        ];
        let verdict = verifier.verify(&tree(&closed));
        assert!(verdict.btcpp_valid && verdict.conformant, "{verdict:?}");
        assert!(!verdict.passes());
        let run = verdict.dry_run.as_ref().unwrap();
        assert_eq!(run.failed_steps, 1, "{run:?}");
        assert!(run.failures[0].starts_with("PLACE_INSIDE"), "{run:?}");
        assert!(verdict.problems().iter().any(|p| p.contains("PLACE_INSIDE")), "{:?}", verdict.problems());
        let opened = [
            ("NAVIGATE_TO", container.as_str()),
            ("OPEN", container.as_str()),
            ("NAVIGATE_TO", object.as_str()),
            ("GRASP", object.as_str()),
            ("NAVIGATE_TO", container.as_str()),
            ("PLACE_INSIDE", container.as_str()),
        ];
        let verdict = verifier.verify(&tree(&opened));
        assert!(verdict.passes(), "{:?}", verdict.dry_run);
    }

    #[test]
    fn invalid_and_unlisted_trees_fail_and_choose_prefers_the_better() {
        let verifier = trash_verifier();
        let no_tree = verifier.verify("scene_analysis: nothing");
        assert!(!no_tree.xml_valid && !no_tree.passes());
        let unlisted = verifier.verify(&tree(&[("NAVIGATE_TO", "sink")]));
        assert_eq!(unlisted.unlisted_objects, ["sink"]);
        // Read from the parsed tree: single quotes count, a `target_obj` port is no `obj`.
        let quoted = "<root main_tree_to_execute='MainTree'><BehaviorTree ID='MainTree'><Sequence>\
            <Action ID='NAVIGATE_TO' obj='stove'/><Action ID='GRASP' obj=\"can_of_soda_1\" target_obj=\"oven\"/>\
            </Sequence></BehaviorTree></root>";
        assert_eq!(verifier.verify(quoted).unlisted_objects, ["stove"]);
        let answer =
            format!("scene_analysis:\n  target: can\nPlan:\n```xml\n{}\n```", tree(&[("GRASP", "can_of_soda_1")]));
        let extracted = verifier.verify(&answer);
        assert_eq!(extracted.xml.as_deref(), Some(tree(&[("GRASP", "can_of_soda_1")]).as_str()));
        assert!(!unlisted.score().conformant);
        let failing = verifier.verify(&tree(&[("GRASP", "can_of_soda_1"), ("NAVIGATE_TO", "ashcan")]));
        let good = verifier.verify(&tree(&[("NAVIGATE_TO", "can_of_soda_2"), ("GRASP", "can_of_soda_2")]));
        assert!(failing.score() > unlisted.score() && unlisted.score() > no_tree.score());
        assert_eq!(choose(&[&no_tree, &unlisted, &failing]), Some((2, ChoiceReason::BestScore)));
        assert_eq!(choose(&[&no_tree, &good, &failing, &good]), Some((1, ChoiceReason::FirstPassing)));
        assert_eq!(choose(&[&no_tree, &no_tree]), Some((0, ChoiceReason::BestScore)));
        assert_eq!(choose(&[]), None);
    }
}
