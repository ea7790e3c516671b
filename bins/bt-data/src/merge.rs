//! `bt-data merge`.

use crate::Outcome;
use crate::error::Error;
use std::path::PathBuf;

/// Join shard outputs (`build --shard i/n`) into one episodes.jsonl, in plan order, each episode
/// once, copying images.
#[derive(clap::Args)]
pub struct Args {
    /// The merged output directory.
    #[arg(long)]
    out: PathBuf,
    /// Shard output directories (the first one's plan.json gives the order).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
}

/// Merges and counts.
pub fn run(args: &Args) -> Result<Outcome, Error> {
    let summary = dataset_teacher::build::merge::merge(&args.inputs, &args.out)?;
    Ok(Outcome::Done(format!(
        "merged {} records from {} files ({} duplicates dropped)",
        summary.records, summary.files, summary.duplicates
    )))
}
