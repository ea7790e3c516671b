//! `bt-data paper-splits`.

use crate::Outcome;
use crate::error::Error;
use dataset_teacher::paper::{read_paper_splits, write_paper_files};
use std::path::PathBuf;

/// Turn the paper's split file (its published dataset texts, one JSON record per line with
/// split, subset, dataset, episode, instruction, student_prompt, scene_analysis, xml) into
/// bt-train's two-turn records, <split>.jsonl for every split (train.jsonl, test.jsonl), and for
/// the test split the files of `bt-eval offline`: test_gold.jsonl (--gold: id, subset, xml) and
/// test_prompts.jsonl (id, subset, instruction, student_prompt and prompt, the full user text a
/// model answers; its answers, as {"id", "output"} lines, are --pred).
#[derive(clap::Args)]
pub struct Args {
    /// The split file.
    #[arg(value_name = "SPLITS.jsonl")]
    splits: PathBuf,
    /// Directory the files are written to (created if needed).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
}

/// Reads the split file and writes the files.
pub fn run(args: &Args) -> Result<Outcome, Error> {
    let records = read_paper_splits(&args.splits)?;
    let summary = write_paper_files(&records, &args.out)?;
    if args.json {
        return Ok(Outcome::Done(serde_json::to_string(&summary).expect("summaries serialize")));
    }
    Ok(Outcome::Done(summary.to_string()))
}
