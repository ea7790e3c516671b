//! The paper's 15-task BEHAVIOR-1K benchmark suite (docs/simulator.md#tasks), as data embedded in the crate.
//!
//! Everything comes from `data/benchmarks/behavior1k/` through `include_str!`, so a fresh clone
//! needs neither Python nor `BDDL_ACTIVITY_DIR`: each task's `problem.bddl` (bddl 3.6.0's
//! `problem0.bddl`, verbatim, MIT), its `task.json` (difficulty, scene, the prompts' rooms,
//! allowed actions and available objects), both prompt texts, and its table in `aliases.json`.
//! The rule set is not duplicated: [`Task::rules`] is [`Rules::omnigibson_for_task`] of the id.
//!
//! ```
//! use bddl_sim::benchmark::{Difficulty, Suite};
//!
//! let suite = Suite::behavior1k()?;
//! assert_eq!(suite.tasks().len(), 15);
//! let task = suite.task("turning_on_radio")?;
//! assert_eq!((task.id.as_str(), task.difficulty), ("00_turning_on_radio", Difficulty::Low));
//! assert!(suite.task("13_loading_the_car").is_ok());
//! let err = suite.task("loading_teh_car").unwrap_err();
//! assert!(err.to_string().contains("13_loading_the_car"), "{err}");
//! # Ok::<(), bddl_sim::benchmark::BenchmarkError>(())
//! ```

use crate::bddl::{BddlError, Problem, parse_problem};
use crate::episode::EpisodeSetup;
use crate::grounding::{AliasFile, AliasTable};
use crate::primitives::Rules;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The tasks' difficulty class (the reference's experiment tracker: low / medium / high).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Difficulty {
    /// 1–3 objects, no containers.
    Low,
    /// 4–8 objects or open/close containers.
    Medium,
    /// Many objects or complex constraints.
    High,
}

impl fmt::Display for Difficulty {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Difficulty::Low => "low",
            Difficulty::Medium => "medium",
            Difficulty::High => "high",
        })
    }
}

/// Which rule set a suite task runs under.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RuleSet {
    /// The calibrated OmniGibson rules with the task's overrides ([`Task::rules`]).
    #[default]
    Omnigibson,
    /// Physically plausible rules ([`Rules::strict`]).
    Strict,
}

impl fmt::Display for RuleSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            RuleSet::Omnigibson => "omnigibson",
            RuleSet::Strict => "strict",
        })
    }
}

/// What one prompt condition shows the model (parsed from the prompt text into `task.json`).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct PromptInfo {
    /// `The robot is in a scene with these rooms: …` (empty when the prompt names none).
    #[serde(default)]
    pub rooms: Vec<String>,
    /// The action IDs of `Allowed Actions: […]`.
    #[serde(default)]
    pub allowed_actions: Vec<String>,
    /// `Available Objects: …`.
    #[serde(default)]
    pub available_objects: Vec<String>,
}

/// Both prompt conditions' [`PromptInfo`].
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct PromptInfos {
    /// Chain-of-thought prompting.
    pub cot: PromptInfo,
    /// Zero-shot prompting.
    pub zs: PromptInfo,
}

/// Which rule preset the task runs under, and the reference's per-task overrides in words.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RulesInfo {
    /// Always `omnigibson_for_task`.
    pub preset: String,
    /// The task id the preset is called with.
    pub task: String,
    /// The overrides (symbolic ones name their [`Rules`] field; physical ones have no effect here).
    #[serde(default)]
    pub notes: Vec<String>,
}

/// The contents of a task's `task.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TaskInfo {
    /// `00_turning_on_radio`.
    pub id: String,
    /// `00`.
    pub folder_id: String,
    /// `turning_on_radio`.
    pub activity: String,
    /// The difficulty class.
    pub difficulty: Difficulty,
    /// The OmniGibson scene, where the recorded runs name it.
    #[serde(default)]
    pub scene: Option<String>,
    /// What the prompts show.
    pub prompts: PromptInfos,
    /// The rule preset.
    pub rules: RulesInfo,
}

/// One benchmark task.
#[derive(Debug, Clone)]
pub struct Task {
    /// The folder name, `00_turning_on_radio`.
    pub id: String,
    /// The BDDL activity, `turning_on_radio`.
    pub activity: String,
    /// The difficulty class.
    pub difficulty: Difficulty,
    /// The problem (bddl 3.6.0's `problem0.bddl`), parsed.
    pub problem: Problem,
    /// The problem's source text.
    pub problem_text: &'static str,
    /// The task's alias table from `aliases.json` (`None` when it has none).
    pub aliases: Option<AliasTable>,
    /// The chain-of-thought prompt (the text after the `__RAW__` marker line).
    pub prompt_cot: &'static str,
    /// The zero-shot prompt.
    pub prompt_zs: &'static str,
    /// Everything in `task.json`.
    pub info: TaskInfo,
}

impl Task {
    /// The task's rule set: [`Rules::omnigibson_for_task`] of its id.
    pub fn rules(&self) -> Rules {
        Rules::omnigibson_for_task(&self.id)
    }

    /// The task's rules under a [`RuleSet`]: [`Task::rules`] or [`Rules::strict`].
    pub fn rules_for(&self, set: RuleSet) -> Rules {
        match set {
            RuleSet::Omnigibson => self.rules(),
            RuleSet::Strict => Rules::strict(),
        }
    }

    /// An [`EpisodeSetup`] for this task under `rules` (its aliases, no mapping, default mode).
    pub fn setup(&self, rules: Rules) -> EpisodeSetup {
        EpisodeSetup { rules, aliases: self.aliases.clone(), ..EpisodeSetup::default() }
    }

    /// The prompt of a condition: `cot` or `zs` (also `zero-shot` / `zero_shot`).
    pub fn prompt(&self, condition: &str) -> Option<&'static str> {
        match condition {
            "cot" => Some(self.prompt_cot),
            "zs" | "zero-shot" | "zero_shot" => Some(self.prompt_zs),
            _ => None,
        }
    }
}

/// Why the suite could not be loaded, or a task not found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BenchmarkError {
    /// An embedded problem file did not parse.
    #[error("task {task}: problem.bddl: {cause}")]
    Problem {
        /// The task id.
        task: String,
        /// The parse error.
        cause: BddlError,
    },
    /// Embedded JSON (a `task.json` or `aliases.json`) is malformed.
    #[error("{file}: {message}")]
    Data {
        /// Which file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// No task has this name.
    #[error("unknown task `{name}`{}", closest_hint(.closest))]
    UnknownTask {
        /// The name as given.
        name: String,
        /// The closest task ids, best first.
        closest: Vec<String>,
    },
}

fn closest_hint(closest: &[String]) -> String {
    if closest.is_empty() { String::new() } else { format!("; closest: {}", closest.join(", ")) }
}

struct Embedded {
    id: &'static str,
    problem: &'static str,
    task_json: &'static str,
    cot: &'static str,
    zs: &'static str,
}

macro_rules! embed {
    ($($id:literal),* $(,)?) => {
        &[$(Embedded {
            id: $id,
            problem: include_str!(concat!("../../../data/benchmarks/behavior1k/", $id, "/problem.bddl")),
            task_json: include_str!(concat!("../../../data/benchmarks/behavior1k/", $id, "/task.json")),
            cot: include_str!(concat!("../../../data/benchmarks/behavior1k/", $id, "/prompt_cot.txt")),
            zs: include_str!(concat!("../../../data/benchmarks/behavior1k/", $id, "/prompt_zs.txt")),
        }),*]
    };
}

const EMBEDDED: &[Embedded] = embed!(
    "00_turning_on_radio",
    "01_picking_up_trash",
    "02_putting_away_Halloween_decorations",
    "05_setting_mousetraps",
    "06_hiding_Easter_eggs",
    "07_picking_up_toys",
    "09_putting_up_Christmas_decorations_inside",
    "12_preparing_lunch_box",
    "13_loading_the_car",
    "14_carrying_in_groceries",
    "15_bringing_in_wood",
    "16_moving_boxes_to_storage",
    "17_bringing_water",
    "18_tidying_bedroom",
    "19_outfit_a_basic_toolbox",
);

const ALIASES: &str = include_str!("../../../data/benchmarks/behavior1k/aliases.json");

/// How many names an unknown-task error suggests.
const SUGGESTIONS: usize = 3;

/// A benchmark suite: its tasks in id order.
#[derive(Debug, Clone)]
pub struct Suite {
    tasks: Vec<Task>,
}

impl Suite {
    /// The paper's 15 BEHAVIOR-1K tasks, from the embedded data; every problem is parsed here.
    pub fn behavior1k() -> Result<Suite, BenchmarkError> {
        let aliases = AliasFile::from_json(ALIASES)
            .map_err(|e| BenchmarkError::Data { file: "aliases.json".into(), message: e.to_string() })?;
        let tasks = EMBEDDED
            .iter()
            .map(|e| {
                let info: TaskInfo = serde_json::from_str(e.task_json).map_err(|err| BenchmarkError::Data {
                    file: format!("{}/task.json", e.id),
                    message: err.to_string(),
                })?;
                if info.id != e.id {
                    return Err(BenchmarkError::Data {
                        file: format!("{}/task.json", e.id),
                        message: format!("id `{}` differs from the folder name", info.id),
                    });
                }
                let problem = parse_problem(e.problem)
                    .map_err(|source| BenchmarkError::Problem { task: e.id.to_owned(), cause: source })?;
                Ok(Task {
                    id: e.id.to_owned(),
                    activity: info.activity.clone(),
                    difficulty: info.difficulty,
                    problem,
                    problem_text: e.problem,
                    aliases: aliases.task(e.id).cloned(),
                    prompt_cot: e.cot,
                    prompt_zs: e.zs,
                    info,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Suite { tasks })
    }

    /// All tasks, in id order.
    pub fn tasks(&self) -> &[Task] {
        &self.tasks
    }

    /// The task named `name`: its id (`13_loading_the_car`), its activity (`loading_the_car`) or its
    /// numeric prefix (`13`). Otherwise [`BenchmarkError::UnknownTask`] with the closest ids.
    pub fn task(&self, name: &str) -> Result<&Task, BenchmarkError> {
        let name_trim = name.trim();
        self.tasks
            .iter()
            .find(|t| t.id == name_trim || t.activity == name_trim || t.info.folder_id == name_trim)
            .or_else(|| {
                // Case-insensitive, and an id with a different prefix still names its activity.
                let lower = name_trim.to_ascii_lowercase();
                let stripped = strip_prefix_number(&lower);
                let number = name_trim.parse::<u32>().ok();
                self.tasks.iter().find(|t| {
                    t.activity.to_ascii_lowercase() == stripped
                        || (number.is_some() && t.info.folder_id.parse::<u32>().ok() == number)
                })
            })
            .ok_or_else(|| BenchmarkError::UnknownTask { name: name.to_owned(), closest: self.closest(name_trim) })
    }

    /// The task ids closest to `name`, best first.
    pub fn closest(&self, name: &str) -> Vec<String> {
        let lower = name.to_ascii_lowercase();
        let stripped = strip_prefix_number(&lower);
        let mut scored: Vec<(f64, &str)> = self
            .tasks
            .iter()
            .map(|t| {
                let s = strsim::jaro_winkler(stripped, &t.activity.to_ascii_lowercase())
                    .max(strsim::jaro_winkler(&lower, &t.id.to_ascii_lowercase()));
                (s, t.id.as_str())
            })
            .collect();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0).then_with(|| a.1.cmp(b.1)));
        scored.into_iter().take(SUGGESTIONS).map(|(_, id)| id.to_owned()).collect()
    }
}

/// `13_loading_the_car` → `loading_the_car`; a name without a numeric prefix is unchanged.
fn strip_prefix_number(name: &str) -> &str {
    match name.split_once('_') {
        Some((head, rest)) if !head.is_empty() && head.bytes().all(|b| b.is_ascii_digit()) => rest,
        _ => name,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_fifteen_load_and_parse() {
        let suite = Suite::behavior1k().expect("the embedded suite loads");
        assert_eq!(suite.tasks().len(), 15);
        for t in suite.tasks() {
            assert!(t.id.ends_with(&t.activity), "{}", t.id);
            assert!(
                t.problem.name.to_lowercase().starts_with(&t.activity.to_lowercase()),
                "{}: {}",
                t.id,
                t.problem.name
            );
            assert!(!t.problem.goal_conditions().is_empty(), "{}", t.id);
            assert!(t.aliases.as_ref().is_some_and(|a| !a.is_empty()), "{}: no aliases", t.id);
            assert!(t.prompt_cot.starts_with("ROLE: Embodied Planner"), "{}", t.id);
            assert!(t.prompt_zs.starts_with("ROLE: Embodied Planner"), "{}", t.id);
            assert!(!t.info.prompts.zs.available_objects.is_empty(), "{}", t.id);
            assert!(t.info.prompts.cot.allowed_actions.contains(&"NAVIGATE_TO".to_owned()), "{}", t.id);
            assert_eq!(t.info.rules.task, t.id);
            assert!(crate::world::World::from_problem(&t.problem).is_ok(), "{}", t.id);
        }
        let count = |d| suite.tasks().iter().filter(|t| t.difficulty == d).count();
        assert_eq!((count(Difficulty::Low), count(Difficulty::Medium), count(Difficulty::High)), (4, 7, 4));
        let groceries = suite.task("14").expect("by number");
        assert_eq!(groceries.rules().step_limit, 15000);
        assert_eq!(groceries.rules_for(RuleSet::Omnigibson), groceries.rules());
        assert_eq!(groceries.rules_for(RuleSet::Strict), Rules::strict());
        assert_eq!(RuleSet::default().to_string(), "omnigibson");
    }

    #[test]
    fn lookup_by_id_activity_and_case() {
        let suite = Suite::behavior1k().expect("loads");
        for name in
            ["05_setting_mousetraps", "setting_mousetraps", "Setting_Mousetraps", "5_setting_mousetraps", "05", "5"]
        {
            assert_eq!(suite.task(name).expect(name).id, "05_setting_mousetraps");
        }
        assert_eq!(suite.task("putting_away_Halloween_decorations").expect("ok").info.folder_id, "02");
        assert!(suite.task("12_preparing_lunch_box").expect("ok").prompt("zs").is_some());
    }

    #[test]
    fn unknown_task_names_the_closest() {
        let suite = Suite::behavior1k().expect("loads");
        let err = suite.task("bringing_woood").expect_err("unknown");
        match &err {
            BenchmarkError::UnknownTask { closest, .. } => assert_eq!(closest[0], "15_bringing_in_wood"),
            other => panic!("{other:?}"),
        }
        assert!(err.to_string().starts_with("unknown task `bringing_woood`; closest: 15_bringing_in_wood"), "{err}");
        assert!(suite.task("03_cleaning_up_plates_and_food").is_err());
    }
}
