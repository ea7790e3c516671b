//! Running one tree as one attempt of a task: BT validity (bt-validate) and the episode
//! (bddl-sim), shared by `sim` and `bench`.

use crate::args::{ModeArg, RulesArg, SimOptions};
use bddl_sim::benchmark::{Difficulty, RuleSet, Task};
use bddl_sim::episode::{EpisodeResult, EpisodeSetup, ExecMode, run_episode};
use bt_validate::Validator;
use metrics::structure::tree_text;
use std::fmt;

/// The prompt condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Prompting {
    /// Chain-of-thought prompting.
    Cot,
    /// Zero-shot prompting.
    ZeroShot,
}

impl Prompting {
    /// Both, in table order.
    pub const ALL: [Prompting; 2] = [Prompting::Cot, Prompting::ZeroShot];

    /// `cot`, or `zs` / `zero-shot` / `zero_shot` (any case).
    pub fn parse(s: &str) -> Option<Prompting> {
        match s.trim().to_ascii_lowercase().as_str() {
            "cot" => Some(Prompting::Cot),
            "zs" | "zero-shot" | "zero_shot" | "zeroshot" => Some(Prompting::ZeroShot),
            _ => None,
        }
    }

    /// The key of [`Task::prompt`] and of the suite's prompt data.
    pub fn key(self) -> &'static str {
        match self {
            Prompting::Cot => "cot",
            Prompting::ZeroShot => "zs",
        }
    }
}

impl fmt::Display for Prompting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Prompting::Cot => "cot",
            Prompting::ZeroShot => "zero-shot",
        })
    }
}

/// What the reference recorded for the same output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Recorded {
    /// `result.success`.
    pub success: bool,
    /// The reference executor ran the tree (`result.ticks` ≥ 1).
    pub loaded: bool,
}

/// One scored attempt.
#[derive(Debug, Clone)]
pub struct Episode {
    /// The task id.
    pub task: String,
    /// Its difficulty class.
    pub difficulty: Difficulty,
    /// The model (or planner).
    pub model: String,
    /// The prompt condition.
    pub prompting: Prompting,
    /// The attempt number, from 1.
    pub attempt: u32,
    /// BehaviorTree.CPP would load the tree.
    pub bt_valid: bool,
    /// The reference executor loaded it (bddl-sim, no load error).
    pub loads: bool,
    /// The goal held at the end.
    pub success: bool,
    /// Why it failed, in words, when it did.
    pub failure: Option<String>,
    /// The recorded outcome, when the line carried one.
    pub recorded: Option<Recorded>,
    /// Seconds the model took, when known.
    pub time: Option<f64>,
}

/// Runs trees on suite tasks under fixed options.
pub struct Runner {
    validator: Validator,
    rules: RuleSet,
    mode: ExecMode,
}

/// What one run gave.
pub struct Run {
    /// BT.CPP validity.
    pub bt_valid: bool,
    /// The episode.
    pub result: EpisodeResult,
}

impl Runner {
    /// A runner judging validity with `validator`.
    pub fn new(validator: Validator, options: &SimOptions) -> Runner {
        let rules = match options.rules {
            RulesArg::Omnigibson => RuleSet::Omnigibson,
            RulesArg::Strict => RuleSet::Strict,
        };
        let mode = match options.mode {
            ModeArg::Reference => ExecMode::Reference,
            ModeArg::Btcpp => ExecMode::BtCpp,
        };
        Runner { validator, rules, mode }
    }

    /// The rule set, in words.
    pub fn rules(&self) -> RuleSet {
        self.rules
    }

    /// Runs `text` (a tree, or raw model text whose tree is extracted; text without a tree is run
    /// as it is and fails to load) on `task`; `mapping` scopes the world as in `bt-sim batch`.
    /// Bad input (a mapping naming instances the problem lacks) is an error.
    pub fn run(&self, task: &Task, text: &str, mapping: Option<Vec<(String, String)>>) -> Result<Run, String> {
        let report = self.validator.validate_model_output(text);
        let tree = tree_text(text);
        let xml = tree.as_deref().unwrap_or(text);
        let setup = EpisodeSetup { mode: self.mode, mapping, ..task.setup(task.rules_for(self.rules)) };
        let result = run_episode(&task.problem, xml, &setup);
        if let Some(e) = &result.error {
            return Err(format!("task {}: {e}", task.id));
        }
        Ok(Run { bt_valid: report.btcpp_valid, result })
    }
}

/// The reason an episode failed, in a few words.
pub fn failure_words(result: &EpisodeResult) -> Option<String> {
    if result.success {
        return None;
    }
    if let Some(e) = &result.load_error {
        return Some(format!("does not load: {e}"));
    }
    if result.aborted {
        return Some("simulator crash".into());
    }
    match &result.failure {
        Some(f) => Some(format!("{} {}: {}", f.action, f.obj.as_deref().unwrap_or("-"), f.reason)),
        None => Some(format!("tree {}, goal not reached", result.bt_status)),
    }
}
