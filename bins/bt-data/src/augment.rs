//! `bt-data augment`.

use crate::Outcome;
use crate::config;
use crate::error::Error;
use dataset_teacher::augment::lexical::LexicalConfig;
use dataset_teacher::augment::run::{AUGMENT_FAILURES, lexical_variants, read_lexical_log, structural_pass};
use dataset_teacher::augment::structural::StructuralConfig;
use dataset_teacher::teacher::ChatClient;
use std::path::PathBuf;

/// Augment a build's records: structurally through the teacher (augmented.jsonl, with
/// --structural; API key from OPENAI_API_KEY), then lexically (episodes_lexical.jsonl,
/// augmented_lexical.jsonl).
#[derive(clap::Args)]
pub struct Args {
    /// The build directory.
    #[arg(long)]
    out: PathBuf,
    /// Seed of the episode, decorator and action draws.
    #[arg(long, default_value_t = 42)]
    seed: u64,
    /// Run the structural pass first (needs the teacher).
    #[arg(long)]
    structural: bool,
    /// Replay the lexical changes of a recorded log (the reference's augmentation_log.json)
    /// instead of drawing them.
    #[arg(long)]
    replay_lexical: Option<PathBuf>,
    /// Teacher base URL, up to /v1 (structural pass).
    #[arg(long, requires = "structural")]
    teacher_url: Option<String>,
    /// Teacher model (default: the paper's gpt-5-mini).
    #[arg(long, requires = "structural")]
    teacher_model: Option<String>,
    /// TOML configuration ([teacher] table); flags override it.
    #[arg(long, requires = "structural")]
    config: Option<PathBuf>,
}

/// Runs the passes; [`Outcome::Incomplete`] when structural augmentations failed.
pub fn run(args: Args) -> Result<Outcome, Error> {
    let mut report = Vec::new();
    let mut failed = 0;
    if args.structural {
        let config = config::load(args.config.as_deref(), args.teacher_url, args.teacher_model)?;
        let client = ChatClient::new(config.teacher)?;
        let runtime = tokio::runtime::Runtime::new().map_err(Error::io("starting the async runtime"))?;
        let summary =
            runtime.block_on(structural_pass(&args.out, &client, args.seed, &StructuralConfig::embedded()))?;
        failed = summary.failed;
        report.push(format!(
            "structural: {} chosen, {} new, {} from earlier runs, {} failed ({AUGMENT_FAILURES}.jsonl); kinds {:?}; {} requests",
            summary.chosen, summary.succeeded, summary.already_done, summary.failed, summary.kinds, summary.usage.requests
        ));
    }
    let log = args.replay_lexical.as_deref().map(read_lexical_log).transpose()?;
    for (output, summary) in lexical_variants(&args.out, args.seed, log.as_ref(), &LexicalConfig::embedded())? {
        report.push(format!(
            "lexical {output}: {} records, {} transformed, {} changed; changes by type: {:?}",
            summary.records, summary.transformed, summary.changed, summary.by_type
        ));
    }
    let report = report.join("\n");
    if failed == 0 {
        return Ok(Outcome::Done(report));
    }
    Ok(Outcome::Incomplete {
        report,
        problem: format!(
            "{failed} structural augmentation(s) failed: reasons in {}; running `bt-data augment --structural` again retries them",
            args.out.join(format!("{AUGMENT_FAILURES}.jsonl")).display()
        ),
    })
}
