//! `bt-data split`.

use crate::Outcome;
use crate::error::Error;
use dataset_teacher::split::Variant;
use std::path::PathBuf;

/// Write the training files of a build, split by source dataset:
/// <out>/dataset/<split>/train_e2e.jsonl (or lexical/… with --lexical).
#[derive(clap::Args)]
pub struct Args {
    /// The build directory.
    #[arg(long)]
    out: PathBuf,
    /// Use the lexical variant (written by `bt-data augment`).
    #[arg(long)]
    lexical: bool,
}

/// Writes the files and says how many records each split got.
pub fn run(args: &Args) -> Result<Outcome, Error> {
    let variant = if args.lexical { Variant::Lexical } else { Variant::Plain };
    let summary = dataset_teacher::split::write_splits(&args.out, variant)?;
    let parts: Vec<String> = summary.iter().map(|(split, n)| format!("{split} {n}")).collect();
    Ok(Outcome::Done(format!(
        "wrote {}/{{{}}}/train_e2e.jsonl: {}",
        args.out.join(variant.dir()).display(),
        summary.keys().cloned().collect::<Vec<_>>().join(","),
        parts.join(", ")
    )))
}
