//! Build, augment, split and inspect the multimodal behaviour-tree dataset.

mod augment;
mod build;
mod config;
mod error;
mod merge;
mod mock_teacher;
mod paper_splits;
mod split;
mod stats;
mod synth_rlds;

use clap::{Parser, Subcommand};
use std::io::Write;
use std::process::ExitCode;

/// Build, augment, split and inspect the multimodal behaviour-tree dataset.
///
/// Exit status: 0 on success, 1 when `build` or `augment --structural` finished but some episodes
/// failed (logged with their reasons; `--resume` retries them), 2 on errors.
#[derive(Parser)]
#[command(name = "bt-data", version, max_term_width = 100)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Build(build::Args),
    Stats(stats::Args),
    Augment(augment::Args),
    Split(split::Args),
    Merge(merge::Args),
    PaperSplits(paper_splits::Args),
    SynthRlds(synth_rlds::Args),
    MockTeacher(mock_teacher::Args),
}

/// How a subcommand that ran to its end went.
pub enum Outcome {
    /// Everything was done; the report goes to standard output.
    Done(String),
    /// The report, and what was left undone (standard error; exit status 1).
    Incomplete {
        /// The report.
        report: String,
        /// What failed.
        problem: String,
    },
}

fn main() -> ExitCode {
    let outcome = match Cli::parse().command {
        Command::Build(args) => build::run(args),
        Command::Stats(args) => stats::run(&args),
        Command::Augment(args) => augment::run(args),
        Command::Split(args) => split::run(&args),
        Command::Merge(args) => merge::run(&args),
        Command::PaperSplits(args) => paper_splits::run(&args),
        Command::SynthRlds(args) => synth_rlds::run(&args),
        Command::MockTeacher(args) => mock_teacher::run(args),
    };
    // A closed pipe (`bt-data stats DIR | head`) is not an error worth a panic.
    match outcome {
        Ok(Outcome::Done(report)) => {
            let _ = writeln!(std::io::stdout(), "{report}");
            ExitCode::SUCCESS
        }
        Ok(Outcome::Incomplete { report, problem }) => {
            let _ = writeln!(std::io::stdout(), "{report}");
            eprintln!("bt-data: {problem}");
            ExitCode::from(1)
        }
        Err(error) => {
            eprintln!("bt-data: {error}");
            ExitCode::from(2)
        }
    }
}
