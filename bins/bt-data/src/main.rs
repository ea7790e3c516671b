//! Build, augment, split and inspect the multimodal behaviour-tree dataset.

use clap::{Parser, Subcommand};
use dataset_teacher::augment::lexical::LexicalConfig;
use dataset_teacher::augment::run::{self, LexicalLog, lexical_pass, structural_pass};
use dataset_teacher::augment::structural::StructuralConfig;
use dataset_teacher::build::{BuildConfig, BuildOptions, ShardSpec};
use dataset_teacher::rlds::synth;
use dataset_teacher::split::Variant;
use dataset_teacher::split::{AUGMENTED, AUGMENTED_LEXICAL};
use dataset_teacher::teacher::ApiKey;
use dataset_teacher::teacher::ChatClient;
use dataset_teacher::teacher::mock::{MockOptions, MockTeacher};
use std::io::Write;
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
    /// Augment a build's records: structurally through the teacher (augmented.jsonl, with
    /// --structural), then lexically (episodes_lexical.jsonl, augmented_lexical.jsonl).
    Augment {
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
        #[arg(long)]
        teacher_url: Option<String>,
        /// Teacher model (default: the paper's gpt-5-mini).
        #[arg(long)]
        teacher_model: Option<String>,
        /// TOML configuration ([teacher] table); flags override it.
        #[arg(long)]
        config: Option<PathBuf>,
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

/// The configuration file's settings with the teacher flags and the key from the environment.
fn load_config(path: Option<&PathBuf>, url: Option<String>, model: Option<String>) -> Result<BuildConfig, String> {
    let mut config = match path {
        Some(path) => BuildConfig::from_path(path).map_err(|e| e.to_string())?,
        None => BuildConfig::default(),
    };
    if let Some(url) = url {
        config.teacher.base_url = url;
    }
    if let Some(model) = model {
        config.teacher.model = model;
    }
    config.teacher.api_key = ApiKey::new(std::env::var("OPENAI_API_KEY").ok());
    Ok(config)
}

fn augment(
    out: PathBuf,
    seed: u64,
    structural: Option<BuildConfig>,
    replay: Option<PathBuf>,
) -> Result<String, String> {
    let mut report = Vec::new();
    if let Some(config) = structural {
        let client = ChatClient::new(config.teacher).map_err(|e| e.to_string())?;
        let runtime = tokio::runtime::Runtime::new().map_err(|e| e.to_string())?;
        let summary = runtime
            .block_on(structural_pass(&out, &client, seed, &StructuralConfig::embedded()))
            .map_err(|e| e.to_string())?;
        report.push(format!(
            "structural: {} chosen, {} new, {} from earlier runs, {} failed (augment_failures.jsonl); kinds {:?}; {} requests",
            summary.chosen, summary.succeeded, summary.already_done, summary.failed, summary.kinds, summary.usage.requests
        ));
    }
    let lexical = LexicalConfig::embedded();
    let log = match &replay {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
            Some(serde_json::from_str::<LexicalLog>(&text).map_err(|e| format!("{}: {e}", path.display()))?)
        }
        None => None,
    };
    for (input, output) in
        [(dataset_teacher::build::run::EPISODES, run::EPISODES_LEXICAL), (AUGMENTED, AUGMENTED_LEXICAL)]
    {
        if input == AUGMENTED && !out.join(format!("{AUGMENTED}.manifest.jsonl")).exists() {
            continue;
        }
        let summary = match &log {
            Some(log) => {
                // The log keeps the base and the augmented runs apart by `source`.
                let augmented = input == AUGMENTED;
                let episodes = log
                    .episodes
                    .iter()
                    .filter(|e| (e.source.as_deref() == Some("augmented")) == augmented)
                    .cloned()
                    .collect();
                run::lexical_replay(&out, input, output, &LexicalLog { episodes }, &lexical)
            }
            None => lexical_pass(&out, input, output, seed, &lexical),
        }
        .map_err(|e| e.to_string())?;
        report.push(format!(
            "lexical {output}: {} records, {} transformed, {} changed; changes by type: {:?}",
            summary.records, summary.transformed, summary.changed, summary.by_type
        ));
    }
    Ok(report.join("\n"))
}

fn build(args: BuildArgs) -> Result<String, String> {
    let mut config = load_config(args.config.as_ref(), args.teacher_url, args.teacher_model)?;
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
        Command::Augment { out, seed, structural, replay_lexical, teacher_url, teacher_model, config } => {
            let structural =
                if structural { Some(load_config(config.as_ref(), teacher_url, teacher_model)?) } else { None };
            augment(out, seed, structural, replay_lexical)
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
            // A closed pipe (`bt-data stats DIR | head`) is not an error worth a panic.
            let _ = writeln!(std::io::stdout(), "{message}");
            ExitCode::SUCCESS
        }
        Err(message) => {
            eprintln!("bt-data: {message}");
            ExitCode::FAILURE
        }
    }
}
