//! The build loop: episodes through frame selection and the teacher, concurrently, into the
//! append-only store; resumable after a kill at any point.

use super::config::BuildConfig;
use super::plan::{Plan, PlanInput, PlannedEpisode, ShardSpec};
use super::store::{Store, StoreError};
use crate::file_error::write_atomically;
use crate::frames::{FrameEmbedder, KeyFrames, ThumbnailEmbedder};
use crate::records::{EpisodeRecord, Source, stable_hash, student_prompt};
use crate::rlds::{Episode, KeyTable};
use crate::teacher::{ChatClient, Prompts, Stage, Teacher, Usage};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// File stem of the base records.
pub const EPISODES: &str = "episodes";
/// The frozen plan.
pub const PLAN_FILE: &str = "plan.json";
/// File stem of the failure log.
pub const FAILURES: &str = "failures";

/// What to build.
#[derive(Debug, Clone)]
pub struct BuildOptions {
    /// The RLDS root (TFDS dataset directories below it).
    pub rlds: PathBuf,
    /// The output directory.
    pub out: PathBuf,
    /// Which shard of the plan to run.
    pub shard: ShardSpec,
    /// Continue an earlier run in `out`.
    pub resume: bool,
    /// Show progress bars.
    pub progress: bool,
    /// Settings.
    pub config: BuildConfig,
}

/// Why a build could not run (per-episode problems are recorded, never raised).
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// Planning failed.
    #[error(transparent)]
    Plan(#[from] super::plan::PlanError),
    /// The output could not be written.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// What happened.
        message: String,
    },
    /// A file could not be read or written.
    #[error(transparent)]
    Io(#[from] crate::file_error::FileError),
    /// `--resume` named another input than the one the build was planned from.
    #[error(
        "{plan}: this build was planned from {was}, not {now}: resume with the same --rlds and \
         settings, or build into another --out"
    )]
    ChangedInput {
        /// The frozen plan.
        plan: PathBuf,
        /// What it was made from.
        was: super::plan::PlanInput,
        /// What this run names.
        now: super::plan::PlanInput,
    },
    /// The teacher failed in a way no retry can cure, so every episode would fail: the build
    /// stopped (records committed so far are kept).
    #[error(
        "{key}: {reason}\nthe build stopped: no episode can succeed until this is fixed (committed records \
         are kept; run again with --resume)"
    )]
    TeacherUnusable {
        /// The episode that met it.
        key: String,
        /// The teacher's error.
        reason: String,
    },
    /// The teacher client could not be set up.
    #[error("teacher client: {0}")]
    Client(crate::teacher::ClientError),
}

/// An episode that could not be annotated, as logged in `failures.jsonl`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FailureRecord {
    /// `<dataset>/<episode>`.
    pub key: String,
    /// `read`, `scene_analysis` or `architect`.
    pub stage: String,
    /// Each attempt's reason.
    pub reasons: Vec<String>,
}

/// What a build did.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct BuildSummary {
    /// Episodes in this shard's plan.
    pub planned: usize,
    /// Episodes left out while planning (unreadable, filtered, capped).
    pub skipped: usize,
    /// Records committed by earlier runs.
    pub already_done: usize,
    /// Records committed by this run.
    pub succeeded: usize,
    /// Episodes that failed in this run (logged with their reasons).
    pub failed: usize,
    /// Architect answers rejected and re-asked in this run.
    pub architect_rejections: usize,
    /// Tokens used by this run.
    pub usage: Usage,
    /// Their cost in dollars.
    pub cost_usd: f64,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// The record file's corrupt manifest lines (1-based) that this run removed: their records
    /// were redone.
    pub dropped_manifest_lines: Vec<usize>,
}

impl BuildSummary {
    /// Episodes handled per second by this run.
    pub fn episodes_per_second(&self) -> f64 {
        (self.succeeded + self.failed) as f64 / self.seconds.max(1e-9)
    }
}

impl std::fmt::Display for BuildSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "planned {} episodes ({} skipped while planning)", self.planned, self.skipped)?;
        writeln!(
            f,
            "records: {} new, {} from earlier runs; {} failed",
            self.succeeded, self.already_done, self.failed
        )?;
        if !self.dropped_manifest_lines.is_empty() {
            let lines: Vec<String> = self.dropped_manifest_lines.iter().map(usize::to_string).collect();
            writeln!(f, "corrupt manifest line(s) {} removed; their records were redone", lines.join(", "))?;
        }
        writeln!(f, "architect answers rejected and re-asked: {}", self.architect_rejections)?;
        writeln!(
            f,
            "teacher: {} requests, {} prompt + {} completion tokens, ${:.4}",
            self.usage.requests, self.usage.prompt_tokens, self.usage.completion_tokens, self.cost_usd
        )?;
        write!(f, "{:.1} s, {:.2} episodes/s", self.seconds, self.episodes_per_second())
    }
}

fn file_error(path: &Path, e: impl std::fmt::Display) -> BuildError {
    BuildError::File { path: path.to_owned(), message: e.to_string() }
}

/// The plan of `out`: the frozen one when resuming, else a fresh scan (frozen on the way).
pub fn load_or_scan_plan(options: &BuildOptions) -> Result<Plan, BuildError> {
    let path = options.out.join(PLAN_FILE);
    let now = PlanInput::new(&options.rlds, options.config.max_per_instruction);
    if options.resume && path.exists() {
        let text = std::fs::read_to_string(&path).map_err(|e| file_error(&path, e))?;
        let plan: Plan = serde_json::from_str(&text).map_err(|e| file_error(&path, e))?;
        return match plan.input.clone() {
            Some(was) if was != now => Err(BuildError::ChangedInput { plan: path, was, now }),
            _ => Ok(plan),
        };
    }
    let plan = Plan::scan(&options.rlds, &KeyTable::embedded(), options.config.max_per_instruction)?;
    write_atomically(&path, serde_json::to_string_pretty(&plan).expect("plans serialize").as_bytes())?;
    Ok(plan)
}

/// Reads one planned episode, selects its key frames and writes its images; returns the contact
/// sheet and the key frames' indices.
fn prepare_images(
    episode: &PlannedEpisode,
    out: &Path,
    embedder: &dyn FrameEmbedder,
    keys: &KeyTable,
) -> Result<(Vec<u8>, Vec<usize>), String> {
    let bytes = crate::rlds::tfrecord::read_record_at(&episode.shard, episode.location()).map_err(|e| e.to_string())?;
    let read = Episode::from_record(&bytes, keys.lookup(&episode.dataset))
        .map_err(|e| format!("{}: record {}: {e}", episode.shard.display(), episode.record))?;
    let key_frames = KeyFrames::select(&read, embedder).map_err(|e| format!("{}: {e}", episode.key()))?;
    let dir = image_dir(out, episode);
    let sheet = key_frames.contact_sheet_jpeg();
    write_atomically(&dir.join("contact_sheet.jpg"), &sheet).map_err(|e| e.to_string())?;
    for n in 0..2 {
        write_atomically(&dir.join(format!("frame{n}.jpg")), &key_frames.student_frame_jpeg(n))
            .map_err(|e| e.to_string())?;
    }
    Ok((sheet, key_frames.indices))
}

/// `<out>/images/<dataset>/<episode>`.
pub fn image_dir(out: &Path, episode: &PlannedEpisode) -> PathBuf {
    out.join("images").join(&episode.dataset).join(&episode.episode)
}

struct Shared {
    teacher: Teacher,
    embedder: Arc<dyn FrameEmbedder>,
    keys: KeyTable,
    store: Mutex<Store>,
    failures: Mutex<std::fs::File>,
    out: PathBuf,
    seed: u64,
    library: bt_core::PrimitiveLibrary,
    /// Set when the teacher failed for good: no further episode is started.
    stopped: std::sync::atomic::AtomicBool,
}

enum Outcome {
    Done { rejected: usize, usage: Usage },
    Failed { rejected: usize, usage: Usage, failure: FailureRecord },
}

async fn process(shared: Arc<Shared>, episode: PlannedEpisode) -> Result<Outcome, BuildError> {
    let key = episode.key();
    let prepared = {
        let (shared, episode) = (shared.clone(), episode.clone());
        tokio::task::spawn_blocking(move || {
            prepare_images(&episode, &shared.out, shared.embedder.as_ref(), &shared.keys)
        })
        .await
        .expect("image preparation does not panic")
    };
    let (sheet, frame_indices) = match prepared {
        Ok(prepared) => prepared,
        Err(reason) => {
            let failure = log_failure(&shared, FailureRecord { key, stage: "read".into(), reasons: vec![reason] })?;
            return Ok(Outcome::Failed { rejected: 0, usage: Usage::default(), failure });
        }
    };
    match shared.teacher.annotate(&episode.instruction, &sheet).await {
        Ok(annotation) => {
            let image = |name: &str| format!("images/{}/{}/{name}", episode.dataset, episode.episode);
            let record = EpisodeRecord {
                key: key.clone(),
                dataset: episode.dataset.clone(),
                episode: episode.episode.clone(),
                split: episode.split.clone(),
                source: Source::Base,
                instruction: episode.instruction.clone(),
                student_prompt: student_prompt(
                    &episode.instruction,
                    &annotation.tree_xml,
                    &shared.library,
                    shared.seed ^ stable_hash(&key),
                ),
                scene_analysis: annotation.scene_analysis,
                architect_xml: annotation.tree_xml.clone(),
                conformance_xml: annotation.tree_xml,
                student_image: image("frame0.jpg"),
                teacher_image: image("contact_sheet.jpg"),
                frame_indices,
                rejected: annotation.rejected.clone(),
                usage: annotation.usage,
                augmentation: None,
            };
            let writer = shared.clone();
            tokio::task::spawn_blocking(move || writer.store.lock().expect("store lock").append(&key, &record))
                .await
                .expect("appending does not panic")?;
            Ok(Outcome::Done { rejected: annotation.rejected.len(), usage: annotation.usage })
        }
        Err(failure) if failure.permanent => {
            shared.stopped.store(true, std::sync::atomic::Ordering::SeqCst);
            Err(BuildError::TeacherUnusable { key, reason: failure.reasons.last().cloned().unwrap_or_default() })
        }
        Err(failure) => {
            let stage = match failure.stage {
                Stage::SceneAnalysis => "scene_analysis",
                Stage::Architect => "architect",
            };
            let rejected = if failure.stage == Stage::Architect { failure.reasons.len() } else { 0 };
            let usage = failure.usage;
            let failure = log_failure(&shared, FailureRecord { key, stage: stage.into(), reasons: failure.reasons })?;
            Ok(Outcome::Failed { rejected, usage, failure })
        }
    }
}

/// Appends `failure` to the failure log and hands it back.
fn log_failure(shared: &Shared, failure: FailureRecord) -> Result<FailureRecord, BuildError> {
    use std::io::Write;
    tracing::warn!(key = failure.key, stage = failure.stage, "episode failed: {}", failure.reasons.join("; "));
    let mut line = serde_json::to_string(&failure).expect("failures serialize");
    line.push('\n');
    let mut file = shared.failures.lock().expect("failure log lock");
    file.write_all(line.as_bytes()).map_err(|e| file_error(&shared.out.join("failures.jsonl"), e))?;
    Ok(failure)
}

/// Runs a build with the default (weights-free) frame embedding.
pub fn build(options: &BuildOptions) -> Result<BuildSummary, BuildError> {
    build_with(options, Arc::new(ThumbnailEmbedder))
}

/// Runs a build: plans (or reloads the plan), then annotates every episode of the shard not yet
/// committed, `concurrency` at a time.
pub fn build_with(options: &BuildOptions, embedder: Arc<dyn FrameEmbedder>) -> Result<BuildSummary, BuildError> {
    let started = Instant::now();
    let plan = load_or_scan_plan(options)?;
    let store = Store::open(&options.out, &options.shard.stem(EPISODES), options.resume)?;
    let mine: Vec<PlannedEpisode> = plan.shard(options.shard).into_iter().cloned().collect();
    let pending: Vec<PlannedEpisode> = mine.iter().filter(|e| !store.contains(&e.key())).cloned().collect();
    let mut summary = BuildSummary {
        planned: mine.len(),
        skipped: plan.skipped.len(),
        already_done: mine.len() - pending.len(),
        dropped_manifest_lines: store.dropped_manifest_lines().to_vec(),
        ..BuildSummary::default()
    };
    let failures_path = options.out.join(format!("{}.jsonl", options.shard.stem(FAILURES)));
    let failures = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&failures_path)
        .map_err(|e| file_error(&failures_path, e))?;
    let mut teacher = Teacher::new(ChatClient::new(options.config.teacher.clone())?);
    teacher.architect_attempts = options.config.architect_attempts;
    if let Some(dir) = &options.config.prompts_dir {
        teacher.prompts = Prompts::from_dir(dir).map_err(|e| file_error(dir, e))?;
    }
    let shared = Arc::new(Shared {
        teacher,
        embedder,
        keys: KeyTable::embedded(),
        store: Mutex::new(store),
        failures: Mutex::new(failures),
        out: options.out.clone(),
        seed: options.config.seed,
        library: bt_core::PrimitiveLibrary::pal_v1(),
        stopped: std::sync::atomic::AtomicBool::new(false),
    });
    let bar = progress_bar(options.progress, pending.len(), summary.already_done);
    let runtime =
        tokio::runtime::Builder::new_multi_thread().enable_all().build().map_err(|e| file_error(&options.out, e))?;
    runtime.block_on(async {
        let limit = Arc::new(tokio::sync::Semaphore::new(options.config.concurrency.max(1)));
        let mut tasks = tokio::task::JoinSet::new();
        for episode in pending {
            let permit = limit.clone().acquire_owned().await.expect("the semaphore is never closed");
            // Set before the failing episode released its permit, so seen here.
            if shared.stopped.load(std::sync::atomic::Ordering::SeqCst) {
                break;
            }
            let shared = shared.clone();
            tasks.spawn(async move {
                let outcome = process(shared, episode).await;
                drop(permit);
                outcome
            });
            while let Some(done) = tasks.try_join_next() {
                tally(&mut summary, done.expect("episode tasks do not panic")?, &bar);
            }
        }
        while let Some(done) = tasks.join_next().await {
            tally(&mut summary, done.expect("episode tasks do not panic")?, &bar);
        }
        Ok::<(), BuildError>(())
    })?;
    bar.finish_and_clear();
    summary.cost_usd = summary.usage.cost_usd(&options.config.teacher);
    summary.seconds = started.elapsed().as_secs_f64();
    Ok(summary)
}

fn tally(summary: &mut BuildSummary, outcome: Outcome, bar: &indicatif::ProgressBar) {
    let (rejected, usage) = match outcome {
        Outcome::Done { rejected, usage } => {
            summary.succeeded += 1;
            (rejected, usage)
        }
        Outcome::Failed { rejected, usage, failure } => {
            summary.failed += 1;
            let last = failure.reasons.last().map_or("", String::as_str);
            bar.println(format!("failed {} ({}): {last}", failure.key, failure.stage));
            (rejected, usage)
        }
    };
    summary.architect_rejections += rejected;
    summary.usage.add(usage);
    bar.set_message(format!("{} failed", summary.failed));
    bar.inc(1);
}

fn progress_bar(show: bool, pending: usize, done: usize) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(pending as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} episodes ({per_sec}, eta {eta}) {msg}",
        )
        .expect("a valid template"),
    );
    if done > 0 {
        bar.println(format!("resuming: {done} records already committed"));
    }
    bar
}

// The cause is part of the message, so it is not also the error's `source()` (an error chain
// would print it twice).
impl From<crate::teacher::ClientError> for BuildError {
    fn from(e: crate::teacher::ClientError) -> Self {
        BuildError::Client(e)
    }
}
