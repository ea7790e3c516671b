//! `bt-data synth-rlds`.

use crate::Outcome;
use crate::error::Error;
use dataset_teacher::rlds::synth;
use std::path::PathBuf;

/// Write a small synthetic TFDS/RLDS dataset (for demos and tests).
#[derive(clap::Args)]
pub struct Args {
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Number of episodes.
    #[arg(long)]
    episodes: usize,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Draw distinct instructions (and their datasets) from this teacher corpus.
    #[arg(long)]
    instructions_from: Option<PathBuf>,
}

/// Writes the datasets.
pub fn run(args: &Args) -> Result<Outcome, Error> {
    let planned = match &args.instructions_from {
        Some(path) => synth::corpus_episodes(&dataset_teacher::corpus::read_corpus(path)?, args.episodes, args.seed),
        None => synth::default_episodes(args.episodes, args.seed),
    };
    let options = synth::SynthOptions { seed: args.seed, ..synth::SynthOptions::default() };
    let dirs = synth::write_datasets(&args.out, &planned, &options).map_err(Error::io(args.out.display()))?;
    Ok(Outcome::Done(format!(
        "wrote {} episodes in {} datasets under {}",
        planned.len(),
        dirs.len(),
        args.out.display()
    )))
}
