//! Build, augment, split and inspect the multimodal behaviour-tree dataset.

use clap::{Parser, Subcommand};
use dataset_teacher::augment::lexical::LexicalConfig;
use dataset_teacher::build::{BuildConfig, BuildOptions, ShardSpec};
use dataset_teacher::rlds::synth;
use dataset_teacher::split::Variant;
use dataset_teacher::teacher::ApiKey;
use dataset_teacher::teacher::mock::{MockOptions, MockTeacher};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "bt-data", version, about = "Build, augment, split and inspect the multimodal behaviour-tree dataset")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Annotate RLDS episodes with the teacher into an append-only, resumable output directory.
    Build(BuildArgs),
    /// Print the report on a build directory.
    Stats {
        /// The build directory.
        dir: PathBuf,
    },
    /// Write the lexical variant of a build's records (episodes_lexical.jsonl).
    Augment {
        /// The build directory.
        #[arg(long)]
        out: PathBuf,
        /// Seed of the episode and action draws.
        #[arg(long, default_value_t = 42)]
        seed: u64,
    },
    /// Write the training files, split by source dataset.
    Split {
        /// The build directory.
        #[arg(long)]
        out: PathBuf,
        /// Use the lexical variant.
        #[arg(long)]
        lexical: bool,
    },
    /// Join shard outputs into one episodes.jsonl, in plan order.
    Merge {
        /// The merged output directory.
        #[arg(long)]
        out: PathBuf,
        /// Shard output directories (the first one's plan.json gives the order).
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
    },
    /// Write a small synthetic TFDS/RLDS dataset.
    SynthRlds {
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
    },
    /// Serve recorded teacher outputs as an OpenAI-compatible endpoint.
    MockTeacher {
        /// The teacher corpus (teacher_corpus.jsonl).
        #[arg(long)]
        corpus: PathBuf,
        /// Address to listen on.
        #[arg(long, default_value = "127.0.0.1:8089")]
        bind: String,
        /// Probability of an injected fault per request.
        #[arg(long, default_value_t = 0.0)]
        fault_rate: f64,
        /// Seed of the fault draws.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Seconds an injected timeout stalls.
        #[arg(long, default_value_t = 30.0)]
        stall_s: f64,
    },
}

#[derive(clap::Args)]
struct BuildArgs {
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
    /// Continue an earlier run in --out.
    #[arg(long)]
    resume: bool,
    /// Episodes in flight at once.
    #[arg(long)]
    concurrency: Option<usize>,
    /// Teacher request timeout in seconds.
    #[arg(long)]
    timeout_s: Option<f64>,
    /// Backoff base in seconds.
    #[arg(long)]
    retry_base_sleep_s: Option<f64>,
    /// Architect attempts per episode.
    #[arg(long)]
    architect_attempts: Option<u32>,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
}

fn build(args: BuildArgs) -> Result<String, String> {
    let mut config = match &args.config {
        Some(path) => BuildConfig::from_path(path).map_err(|e| e.to_string())?,
        None => BuildConfig::default(),
    };
    if let Some(url) = args.teacher_url {
        config.teacher.base_url = url;
    }
    if let Some(model) = args.teacher_model {
        config.teacher.model = model;
    }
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
    config.teacher.api_key = ApiKey::new(std::env::var("OPENAI_API_KEY").ok());
    let options = BuildOptions {
        rlds: args.rlds,
        out: args.out,
        shard: args.shard.unwrap_or(ShardSpec::ALL),
        resume: args.resume,
        progress: !args.quiet,
        config,
    };
    let summary = dataset_teacher::build::build(&options).map_err(|e| e.to_string())?;
    Ok(summary.to_string())
}

fn run(command: Command) -> Result<String, String> {
    match command {
        Command::Build(args) => build(args),
        Command::Stats { dir } => {
            dataset_teacher::stats::Stats::of_dir(&dir).map(|s| s.to_string()).map_err(|e| e.to_string())
        }
        Command::Augment { out, seed } => {
            let summary = dataset_teacher::augment::run::lexical_pass(&out, seed, &LexicalConfig::embedded())
                .map_err(|e| e.to_string())?;
            Ok(format!(
                "lexical: {} records, {} transformed, {} changed; changes by type: {:?}",
                summary.records, summary.transformed, summary.changed, summary.by_type
            ))
        }
        Command::Split { out, lexical } => {
            let variant = if lexical { Variant::Lexical } else { Variant::Plain };
            let summary = dataset_teacher::split::write_splits(&out, variant).map_err(|e| e.to_string())?;
            let parts: Vec<String> = summary.iter().map(|(split, n)| format!("{split} {n}")).collect();
            Ok(format!(
                "wrote {}/{{{}}}/train_e2e.jsonl: {}",
                out.join(variant.dir()).display(),
                summary.keys().cloned().collect::<Vec<_>>().join(","),
                parts.join(", ")
            ))
        }
        Command::Merge { out, inputs } => {
            let summary = dataset_teacher::build::merge::merge(&inputs, &out).map_err(|e| e.to_string())?;
            Ok(format!(
                "merged {} records from {} files ({} duplicates dropped)",
                summary.records, summary.files, summary.duplicates
            ))
        }
        Command::SynthRlds { out, episodes, seed, instructions_from } => {
            let planned = match instructions_from {
                Some(path) => {
                    let corpus = dataset_teacher::corpus::read_corpus(&path).map_err(|e| e.to_string())?;
                    synth::corpus_episodes(&corpus, episodes, seed)
                }
                None => synth::default_episodes(episodes, seed),
            };
            let options = synth::SynthOptions { seed, ..synth::SynthOptions::default() };
            let dirs =
                synth::write_datasets(&out, &planned, &options).map_err(|e| format!("{}: {e}", out.display()))?;
            Ok(format!("wrote {} episodes in {} datasets under {}", planned.len(), dirs.len(), out.display()))
        }
        Command::MockTeacher { corpus, bind, fault_rate, seed, stall_s } => {
            let records = dataset_teacher::corpus::read_corpus(&corpus).map_err(|e| e.to_string())?;
            let options = MockOptions {
                fault_rate,
                seed,
                stall: std::time::Duration::from_secs_f64(stall_s),
                ..MockOptions::default()
            };
            let teacher = std::sync::Arc::new(MockTeacher::new(records, options));
            let runtime = tokio::runtime::Runtime::new().map_err(|e| e.to_string())?;
            runtime.block_on(async {
                let listener = tokio::net::TcpListener::bind(&bind).await.map_err(|e| format!("{bind}: {e}"))?;
                let addr = listener.local_addr().map_err(|e| e.to_string())?;
                eprintln!("mock teacher listening on http://{addr}/v1 (fault rate {fault_rate})");
                tokio::select! {
                    served = dataset_teacher::teacher::mock::serve(listener, teacher.clone()) => served.map_err(|e| e.to_string())?,
                    _ = tokio::signal::ctrl_c() => {}
                }
                Ok::<(), String>(())
            })?;
            Ok(format!("served {} requests; faults injected: {:?}", teacher.requests(), teacher.faults()))
        }
    }
}

fn main() -> ExitCode {
    match run(Cli::parse().command) {
        Ok(message) => {
            println!("{message}");
            ExitCode::SUCCESS
        }
        Err(message) => {
            eprintln!("bt-data: {message}");
            ExitCode::FAILURE
        }
    }
}
