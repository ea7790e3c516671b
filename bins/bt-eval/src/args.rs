//! Command-line arguments.

use crate::shard::Shard;
use crate::vlm::VlmArgs;
use bt_cli::{ModeArg, RulesArg};
use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// Score behaviour-tree predictions with the paper's metrics and print its tables.
///
/// `offline` compares predicted trees with reference trees (structural metrics); `sim` runs
/// predicted trees in the symbolic BEHAVIOR-1K world (BT-valid, SR, Pass@k); `bench` generates the
/// trees with a planner first. With no arguments `bench` uses the symbolic planner: no model
/// weights needed.
///
/// Exit status: 0 when every input line was scored, 1 when some were skipped (each is named on
/// standard error; the tables cover the rest), 2 on usage or I/O errors or when nothing could be
/// scored.
#[derive(Debug, Parser)]
#[command(name = "bt-eval", version, max_term_width = 100)]
pub struct Args {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Structural metrics of predictions against reference trees, joined on `id`.
    ///
    /// GOLD lines: {"id": .., "xml": <reference tree>, "subset": "linear" | "decorator"} (`bt_xml`
    /// or `tree` for `xml`; without `subset` it is inferred from the tree's decorator tags).
    /// PRED lines: {"id": .., "output": <raw model text or XML>} (`text`, `raw`, `vlm_output`,
    /// `xml` or `bt_xml` for `output`), optionally "time": seconds (or `inference_time`).
    ///
    /// Prints XML validity, BT-CPP validity (BehaviorTree.CPP 4.8.2 would load it), structural
    /// compliance (equal decorator-tag sets) and action Jaccard (over BT-CPP-valid outputs, as the
    /// reference reports it, and over all outputs with invalid = 0), overall and for the linear
    /// and decorator subsets, and the time mean ± std. A missing id on either side, a duplicate id
    /// or a malformed line is reported with its line number and skipped.
    Offline(OfflineArgs),
    /// Run predicted trees in the symbolic BEHAVIOR-1K world: BT-valid, SR and Pass@k per model ×
    /// prompting, per difficulty class, and a per-task matrix.
    ///
    /// Lines: {"task", "model", "prompting", "attempt", and "bt_xml" (a tree) and/or "output" (raw
    /// model text, its tree is extracted)}. Aliases: `model_dir` for `model`, `condition` for
    /// `prompting` (cot | zs | zero-shot), `experiment` ("experiment_2" or 2) for `attempt`, `xml`
    /// / `tree` for `bt_xml`, `vlm_output` / `text` / `raw` for `output`. An optional `mapping`
    /// (BDDL instance → scene name) scopes the world as in `bt-sim batch`; an optional recorded
    /// `result` {"success", "ticks", ...} adds a comparison with the recorded outcomes. The
    /// reference calibration file (data/reference/b1k_calibration.jsonl) is read as it is.
    Sim(SimArgs),
    /// Run a planner on all 15 tasks × both prompts through the symbolic world and print the same
    /// tables as `sim`.
    ///
    /// `--planner vlm --model PATH` generates every tree with the model (constrained by default;
    /// `--samples`, `--repair`, `--max-new-tokens`, `--tasks` for a quick run; needs a bt-eval
    /// built with `--features vlm`). `--shard I/N` runs one slice of the run for `merge`.
    Bench(BenchArgs),
    /// Join the `--format json` outputs of `bench --shard 1/N` … `N/N` into the tables of one run
    /// (the same bytes as the unsharded run would print).
    ///
    /// Every shard of the run must be given once, and all must come from the same run (planner,
    /// model, seed, attempts, tasks, rules, tick semantics, k, difficulty classes, bt-eval
    /// version).
    Merge(MergeArgs),
}

/// Output options shared by the subcommands.
#[derive(Debug, clap::Args)]
pub struct OutputArgs {
    /// Output format.
    #[arg(long, value_enum, default_value_t = FormatArg::Markdown)]
    pub format: FormatArg,
    /// Also write the figures (PNG and SVG) into this directory (created if needed).
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// No progress bar and no per-line warnings (the count of skipped lines is still printed).
    #[arg(short, long)]
    pub quiet: bool,
}

/// `bt-eval offline`.
#[derive(Debug, clap::Args)]
pub struct OfflineArgs {
    /// Predictions, JSON Lines; `-` reads standard input.
    #[arg(long, value_name = "PRED.jsonl")]
    pub pred: PathBuf,
    /// Reference trees, JSON Lines.
    #[arg(long, value_name = "GOLD.jsonl")]
    pub gold: PathBuf,
    /// Which decorator tags structural compliance compares: the paper's five or the reference
    /// code's nine.
    #[arg(long, value_enum, default_value_t = TagsArg::Paper)]
    pub tags: TagsArg,
    /// What a gold id without a prediction counts as.
    #[arg(long, value_enum, default_value_t = MissingArg::Skip)]
    pub missing: MissingArg,
    /// The primitive library BT-CPP validity is judged with (JSON, as bt-lint --library); PAL v1
    /// by default.
    #[arg(long, value_name = "FILE")]
    pub library: Option<PathBuf>,
    /// Output options.
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `bt-eval sim`.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// The runs, JSON Lines; `-` reads standard input.
    #[arg(long, value_name = "PRED.jsonl")]
    pub pred: PathBuf,
    /// Which field is run when a line has both a tree and raw output.
    #[arg(long, value_enum, default_value_t = PreferArg::Tree)]
    pub prefer: PreferArg,
    /// The primitive library BT validity is judged with; PAL v1 by default.
    #[arg(long, value_name = "FILE")]
    pub library: Option<PathBuf>,
    /// Simulation options.
    #[command(flatten)]
    pub sim: SimOptions,
    /// Output options.
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `bt-eval bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Which planner writes the trees.
    #[arg(long, value_enum, default_value_t = PlannerArg::Symbolic)]
    pub planner: PlannerArg,
    /// Attempts per task and prompt.
    #[arg(long, value_name = "N", default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub attempts: u32,
    /// Only these tasks (ids, activities or numbers, comma-separated); all 15 by default.
    #[arg(long, value_name = "TASK,..", value_delimiter = ',')]
    pub tasks: Vec<String>,
    /// Run only shard I of N (1-based): a contiguous, deterministic slice of the tasks × prompts ×
    /// attempts; `bt-eval merge` joins the shards' `--format json` outputs.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// Model options (`--planner vlm`); their `--seed` also seeds the random planner (the
    /// symbolic planner is deterministic without one).
    #[command(flatten)]
    pub vlm: VlmArgs,
    /// Simulation options.
    #[command(flatten)]
    pub sim: SimOptions,
    /// Output options.
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `bt-eval merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// The shards' JSON outputs, in any order.
    #[arg(value_name = "SHARD.json", required = true)]
    pub shards: Vec<PathBuf>,
    /// Output options.
    #[command(flatten)]
    pub output: OutputArgs,
}

/// Options of the simulated episodes.
#[derive(Debug, clap::Args)]
pub struct SimOptions {
    /// The rule set.
    #[arg(long, value_enum, default_value_t = RulesArg::Omnigibson)]
    pub rules: RulesArg,
    /// Tick semantics.
    #[arg(long, value_enum, default_value_t = ModeArg::Reference)]
    pub mode: ModeArg,
    /// The k of Pass@k.
    #[arg(long, value_name = "K", default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub k: u32,
    /// How the difficulty table groups the tasks.
    #[arg(long, value_enum, default_value_t = ClassesArg::Paper)]
    pub difficulty: ClassesArg,
}

/// Difficulty classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ClassesArg {
    /// The paper's Table II: easy 00 01 05 06 15 16 18, medium 07 09 12 17 19, hard 02 13 14.
    Paper,
    /// The reference's experiment tracker: low, medium, high (by object count and containers).
    Tracker,
}

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    /// Markdown tables.
    #[value(alias = "md")]
    Markdown,
    /// CSV blocks, one per table (compound cells spread over columns).
    Csv,
    /// One JSON document: {"tables": [...], "skipped": [...], ...}.
    Json,
}

/// Decorator tag sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TagsArg {
    /// RetryUntilSuccessful, Fallback, Condition, Timeout, SubTree (the paper).
    Paper,
    /// The paper's five plus Repeat, Inverter, ForceSuccess, ForceFailure (the reference code).
    Reference,
}

/// What a reference without a prediction counts as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MissingArg {
    /// Report it and leave it out.
    Skip,
    /// Report it and score it as an invalid output (every verdict false, Jaccard 0).
    Invalid,
}

/// Which field of a sim line is run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PreferArg {
    /// The tree (`bt_xml`: what the recorded run executed), else the raw output.
    Tree,
    /// The raw output (its tree extracted), else the tree.
    Output,
}

/// Planners.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlannerArg {
    /// bddl-sim's best-first symbolic planner on the task's BDDL problem (ignores the prompt).
    Symbolic,
    /// A seeded random baseline: 1–12 actions drawn from the prompt's Allowed Actions and
    /// Available Objects.
    Random,
    /// A local model (`--model`) on each task's own prompt, through bt-gen's generation,
    /// verification and choice (bt-plan); needs a build with `--features vlm`.
    Vlm,
}
