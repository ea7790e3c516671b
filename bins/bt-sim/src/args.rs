//! Command-line arguments.

use bt_cli::{ModeArg, RulesArg};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// Run behaviour trees in the symbolic BEHAVIOR-1K world of the paper's 15 tasks.
///
/// The tasks (their BDDL problems, alias tables and prompts) are embedded: no Python and no
/// BDDL_ACTIVITY_DIR are needed. A task is named by its id (`13_loading_the_car`), its activity
/// (`loading_the_car`) or its number (`13`).
///
/// Exit status: `run` 0 when the goal holds at the end, 1 when it does not; `batch` and `tasks` 0;
/// 2 on usage or I/O errors, an unknown task, or (batch) any malformed line.
#[derive(Debug, Parser)]
#[command(name = "bt-sim", version, max_term_width = 100)]
pub struct Args {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run one tree on one task and report the episode.
    Run(RunArgs),
    /// Run JSON Lines records `{"task": .., "bt_xml": .., ...}` and print one JSON result per line.
    ///
    /// Every field other than `bt_xml` is passed through; `success`, `bt_status`, `satisfied`,
    /// `unsatisfied`, `ticks` and `failure` are added. A record's `mapping` object (BDDL instance →
    /// scene name, as in the calibration runs) scopes the world and grounds scene names.
    Batch(BatchArgs),
    /// List the suite: id, difficulty, activity.
    Tasks(TasksArgs),
    /// Generate a linear tree for a task with the symbolic planner (BDDL instance names).
    ///
    /// The tree goes to standard output; the step count and its replay to standard error. Exit 0
    /// when the replayed tree reaches the goal, 1 when it does not, 2 when no plan was found.
    Plan(PlanArgs),
}

/// `bt-sim run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The task: id, activity or number.
    #[arg(long, value_name = "NAME")]
    pub task: String,
    /// The tree (BehaviorTree.CPP XML); `-` reads standard input.
    #[arg(long, value_name = "FILE")]
    pub bt: PathBuf,
    /// The rule set.
    #[arg(long, value_enum, default_value_t = RulesArg::Omnigibson)]
    pub rules: RulesArg,
    /// Tick semantics.
    #[arg(long, value_enum, default_value_t = ModeArg::Reference)]
    pub mode: ModeArg,
    /// Print the episode as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Also print every executed leaf.
    #[arg(long)]
    pub trace: bool,
}

/// `bt-sim batch`.
#[derive(Debug, clap::Args)]
pub struct BatchArgs {
    /// The JSON Lines file; `-` reads standard input.
    #[arg(long, value_name = "FILE")]
    pub jsonl: PathBuf,
    /// The rule set.
    #[arg(long, value_enum, default_value_t = RulesArg::Omnigibson)]
    pub rules: RulesArg,
    /// Tick semantics.
    #[arg(long, value_enum, default_value_t = ModeArg::Reference)]
    pub mode: ModeArg,
}

/// `bt-sim tasks`.
#[derive(Debug, clap::Args)]
pub struct TasksArgs {
    /// One JSON object per task instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// `bt-sim plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// The task: id, activity or number.
    #[arg(long, value_name = "NAME")]
    pub task: String,
    /// The rule set.
    #[arg(long, value_enum, default_value_t = RulesArg::Omnigibson)]
    pub rules: RulesArg,
    /// The search's state budget.
    #[arg(long, value_name = "N", default_value_t = 100_000)]
    pub max_nodes: usize,
}
