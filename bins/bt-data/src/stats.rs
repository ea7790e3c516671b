//! `bt-data stats`.

use crate::Outcome;
use crate::error::Error;
use std::path::PathBuf;

/// Print the report on a build directory: counts per split and dataset, primitives, tree sizes,
/// the augmentation mix, failures and teacher usage.
#[derive(clap::Args)]
pub struct Args {
    /// The build directory (it must hold episodes.jsonl and its manifest).
    dir: PathBuf,
}

/// Reads the directory's records and formats the report.
pub fn run(args: &Args) -> Result<Outcome, Error> {
    Ok(Outcome::Done(dataset_teacher::stats::Stats::of_dir(&args.dir)?.to_string()))
}
