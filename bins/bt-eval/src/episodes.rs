//! One scored attempt, as the tables count it.

use bddl_sim::benchmark::Difficulty;
use bt_judge::Prompting;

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

impl Episode {
    /// The attempt `run` of `task`, as `model` under `prompting` made it.
    pub fn scored(
        task: &bddl_sim::benchmark::Task,
        (model, prompting, attempt): (String, Prompting, u32),
        run: &bt_judge::Run,
        recorded: Option<Recorded>,
        time: Option<f64>,
    ) -> Episode {
        Episode {
            task: task.id.clone(),
            difficulty: task.difficulty,
            model,
            prompting,
            attempt,
            bt_valid: run.bt_valid,
            loads: run.outcome.loads(),
            success: run.outcome == bt_judge::Outcome::Success,
            failure: run.outcome.failure_words(),
            recorded,
            time,
        }
    }
}
