//! `bt-data build`.

use crate::Outcome;
use crate::config;
use crate::error::Error;
use dataset_teacher::build::run::FAILURES;
use dataset_teacher::build::{BuildOptions, ShardSpec};
use std::path::PathBuf;

/// Annotate RLDS episodes with the teacher (API key from OPENAI_API_KEY) into an append-only,
/// resumable output directory.
///
/// The key is read from the environment variable OPENAI_API_KEY only (a local endpoint may need
/// none); it is sent as a bearer header and written nowhere: text the server sends back has it
/// replaced by <redacted>. An episode that fails after its retries is logged in failures.jsonl
/// and the build exits with status 1; `--resume` retries it. An error no retry can cure (the key
/// or model rejected, an unusable URL, a host that does not resolve) stops the build at once
/// with status 2, keeping the records committed so far.
#[derive(clap::Args)]
pub struct Args {
    /// RLDS root: TFDS dataset directories (with dataset_info.json) at or below it.
    #[arg(long)]
    rlds: PathBuf,
    /// Teacher base URL, up to /v1.
    #[arg(long)]
    teacher_url: Option<String>,
    /// Teacher model (default: the paper's gpt-5-mini).
    #[arg(long)]
    teacher_model: Option<String>,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// TOML configuration; flags override it.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Run shard i of n (0-based), e.g. 3/8.
    #[arg(long)]
    shard: Option<ShardSpec>,
    /// Continue an earlier run in --out (same --rlds and settings: a changed input is refused).
    #[arg(long)]
    resume: bool,
    /// Episodes in flight at once.
    #[arg(long)]
    concurrency: Option<usize>,
    /// Teacher request timeout in seconds.
    #[arg(long, value_parser = config::seconds)]
    timeout_s: Option<f64>,
    /// Backoff base in seconds.
    #[arg(long, value_parser = config::seconds)]
    retry_base_sleep_s: Option<f64>,
    /// Architect attempts per episode.
    #[arg(long)]
    architect_attempts: Option<u32>,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
}

/// Runs the build; [`Outcome::Incomplete`] when episodes failed.
pub fn run(args: Args) -> Result<Outcome, Error> {
    let mut config = config::load(args.config.as_deref(), args.teacher_url, args.teacher_model)?;
    if let Some(k) = args.concurrency {
        config.concurrency = k;
    }
    if let Some(t) = args.timeout_s {
        config.teacher.timeout_s = t;
    }
    if let Some(s) = args.retry_base_sleep_s {
        config.teacher.retry_base_sleep_s = s;
    }
    if let Some(n) = args.architect_attempts {
        config.architect_attempts = n;
    }
    let shard = args.shard.unwrap_or(ShardSpec::ALL);
    let failures = args.out.join(format!("{}.jsonl", shard.stem(FAILURES)));
    let options =
        BuildOptions { rlds: args.rlds, out: args.out, shard, resume: args.resume, progress: !args.quiet, config };
    let summary = dataset_teacher::build::build(&options)?;
    let report = summary.to_string();
    if summary.failed == 0 {
        return Ok(Outcome::Done(report));
    }
    Ok(Outcome::Incomplete {
        report,
        problem: format!(
            "{} of {} episodes failed, {} committed: reasons in {}; `bt-data build --resume` retries them",
            summary.failed,
            summary.planned,
            summary.already_done + summary.succeeded,
            failures.display()
        ),
    })
}
