//! The symbolic state a tree is dry-run in: a benchmark task's BDDL problem, or a scene
//! description file.
//!
//! A scene description is one JSON object:
//!
//! ```json
//! {
//!   "problem": "(define (problem tidy-0) (:domain omnigibson) (:objects …) (:init …) (:goal …))",
//!   "aliases": { "cup": "mug.n.04_1", "cups": ["mug.n.04_1", "mug.n.04_2"] }
//! }
//! ```
//!
//! `problem` is a BDDL problem (the `:init` gives the state, the `:goal` is reported but never
//! used to choose a tree); `aliases` (optional) maps the names a tree may use to instances, as
//! the benchmark's `aliases.json` does — without it a tree names instances (`mug.n.04_1`), task
//! aliases (`mug_1`) or categories (`mug`). No other key is accepted.
//!
//! ```
//! let problem = "(define (problem p) (:domain omnigibson) \
//!     (:objects radio_receiver.n.01_1 - radio_receiver.n.01 floor.n.01_1 - floor.n.01) \
//!     (:init (ontop radio_receiver.n.01_1 floor.n.01_1)) (:goal (and (toggled_on ?radio_receiver.n.01_1))))";
//! let text = serde_json::json!({ "problem": problem, "aliases": { "radio": "radio_receiver.n.01_1" } }).to_string();
//! let scene = bt_judge::scene::Scene::from_json("kitchen.json", &text)?;
//! assert_eq!(scene.name, "kitchen.json");
//! # Ok::<(), bt_judge::JudgeError>(())
//! ```

use bddl_sim::bddl::{Problem, parse_problem};
use bddl_sim::benchmark::Task;
use bddl_sim::grounding::AliasTable;
use serde::Deserialize;

use crate::error::{JudgeError, Result};

/// A symbolic world to dry-run trees in.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Where it came from (a task id or a file name), for reports.
    pub name: String,
    /// The BDDL problem.
    pub problem: Problem,
    /// Names a tree may use for instances.
    pub aliases: Option<AliasTable>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    problem: String,
    #[serde(default)]
    aliases: Option<AliasTable>,
}

impl Scene {
    /// A benchmark task's problem and alias table.
    pub fn from_task(task: &Task) -> Self {
        Scene { name: task.id.clone(), problem: task.problem.clone(), aliases: task.aliases.clone() }
    }

    /// Reads a scene description (see the [module docs](self)); `name` names it in reports.
    pub fn from_json(name: &str, text: &str) -> Result<Self> {
        let file: SceneFile = serde_json::from_str(text).map_err(|e| JudgeError::Scene(format!("{name}: {e}")))?;
        let problem = parse_problem(&file.problem).map_err(|e| JudgeError::Scene(format!("{name}: problem: {e}")))?;
        // A world that cannot be built is refused now rather than in every dry run.
        bddl_sim::world::World::from_problem(&problem).map_err(|e| JudgeError::Scene(format!("{name}: world: {e}")))?;
        Ok(Scene { name: name.to_owned(), problem, aliases: file.aliases })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_scene_files_are_errors() {
        for (text, needle) in [
            ("{", "EOF"),
            (r#"{"problem": "(define"}"#, "problem:"),
            (
                r#"{"problem": "(define (problem p) (:domain d) (:objects) (:init) (:goal (and)))", "rooms": []}"#,
                "unknown field `rooms`",
            ),
            (r#"{"aliases": {}}"#, "missing field `problem`"),
        ] {
            let err = Scene::from_json("s.json", text).unwrap_err().to_string();
            assert!(err.starts_with("scene description: s.json") && err.contains(needle), "{text}: {err}");
        }
    }
}
