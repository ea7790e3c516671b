//! The augmentation passes over a build's records: structural (teacher-applied decorators) and
//! lexical.

use super::lexical::{
    LexicalChange, LexicalConfig, LexicalError, TransformType, allowed_actions, apply, draw_changes, rebuild_prompt,
    rng_for, transformed_episodes,
};
use super::structural::{StructuralConfig, TextTeacher, actions_of, augment_record, select_decorator, select_episodes};
use crate::build::run::{EPISODES, FailureRecord};
use crate::build::store::{Store, StoreError, committed, require_records};
use crate::file_error::{FileError, read_text};
use crate::records::EpisodeRecord;
use crate::split::{AUGMENTED, AUGMENTED_LEXICAL};
use crate::teacher::Usage;
use rand::SeedableRng;
use serde::Deserialize;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// File stem of the lexical variant of the base records.
pub const EPISODES_LEXICAL: &str = "episodes_lexical";
/// File stem of the structural pass's failure log.
pub const AUGMENT_FAILURES: &str = "augment_failures";

/// What the lexical pass did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LexicalSummary {
    /// Records read.
    pub records: usize,
    /// Episodes marked transformed.
    pub transformed: usize,
    /// Transformed episodes whose tree changed.
    pub changed: usize,
    /// Actions changed, by type.
    pub by_type: BTreeMap<String, usize>,
}

/// Why the pass failed.
#[derive(Debug, thiserror::Error)]
pub enum AugmentError {
    /// Reading or writing records failed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// A record's tree could not be transformed.
    #[error("{key}: {cause}")]
    Lexical {
        /// The record.
        key: String,
        /// The cause.
        cause: LexicalError,
    },
    /// An output file could not be replaced.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        cause: std::io::Error,
    },
}

/// Writes `<out>/<output>.jsonl` from `<out>/<input>.jsonl`: every record, the transformed ones
/// with their changed tree, rebuilt Allowed Actions and the changes under
/// `augmentation.lexical`. Half of each dataset's records (rounded up) are transformed, each
/// action with p = 0.5, all seeded.
pub fn lexical_pass(
    out: &Path,
    input: &str,
    output: &str,
    seed: u64,
    config: &LexicalConfig,
) -> Result<LexicalSummary, AugmentError> {
    let records: Vec<EpisodeRecord> = committed(out, input)?;
    let mut per_dataset: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, record) in records.iter().enumerate() {
        per_dataset.entry(&record.dataset).or_default().push(i);
    }
    let mut transformed = vec![false; records.len()];
    for (dataset, positions) in &per_dataset {
        let flags = transformed_episodes(positions.len(), config.episode_fraction, &mut rng_for(seed, dataset));
        for (&position, flag) in positions.iter().zip(flags) {
            transformed[position] = flag;
        }
    }
    write_lexical(out, &records, output, config, |index, record| {
        if !transformed[index] {
            return Ok(None);
        }
        draw_changes(&record.conformance_xml, config, &mut rng_for(seed, &record.key)).map(Some)
    })
}

/// The reference's `augmentation_log.json`: per episode, its logged transformations.
#[derive(Debug, Clone, Deserialize)]
pub struct LexicalLog {
    /// The logged episodes.
    pub episodes: Vec<LoggedEpisode>,
}

/// One episode of the log.
#[derive(Debug, Clone, Deserialize)]
pub struct LoggedEpisode {
    /// Dataset id.
    pub dataset_id: String,
    /// Episode id.
    pub episode_id: String,
    /// `base` or `augmented`.
    #[serde(default)]
    pub source: Option<String>,
    /// Whether the episode was left alone.
    #[serde(default)]
    pub preserved: bool,
    /// The changes.
    #[serde(default)]
    pub transformations: Vec<LexicalChange>,
}

/// Reads a recorded lexical log (the reference's `augmentation_log.json`).
pub fn read_lexical_log(path: &Path) -> Result<LexicalLog, FileError> {
    serde_json::from_str(&read_text(path)?).map_err(|e| FileError::invalid(path, e))
}

/// The lexical variants of a build: `episodes_lexical` from `episodes`, and
/// `augmented_lexical` from `augmented` when the structural pass has run; drawn with `seed`, or
/// replayed from `log` (its base and augmented episodes told apart by `source`). Returns each
/// output's stem and summary.
pub fn lexical_variants(
    out: &Path,
    seed: u64,
    log: Option<&LexicalLog>,
    config: &LexicalConfig,
) -> Result<Vec<(&'static str, LexicalSummary)>, AugmentError> {
    require_records(out, EPISODES)?;
    let mut summaries = Vec::new();
    for (input, output) in [(EPISODES, EPISODES_LEXICAL), (AUGMENTED, AUGMENTED_LEXICAL)] {
        if input == AUGMENTED && require_records(out, AUGMENTED).is_err() {
            continue;
        }
        let summary = match log {
            Some(log) => {
                let augmented = input == AUGMENTED;
                let episodes = log
                    .episodes
                    .iter()
                    .filter(|e| (e.source.as_deref() == Some("augmented")) == augmented)
                    .cloned()
                    .collect();
                lexical_replay(out, input, output, &LexicalLog { episodes }, config)?
            }
            None => lexical_pass(out, input, output, seed, config)?,
        };
        summaries.push((output, summary));
    }
    Ok(summaries)
}

/// Like [`lexical_pass`], but the changes are those a recorded log gives for each record
/// (records it does not name, or names as preserved, stay unchanged).
pub fn lexical_replay(
    out: &Path,
    input: &str,
    output: &str,
    log: &LexicalLog,
    config: &LexicalConfig,
) -> Result<LexicalSummary, AugmentError> {
    let records: Vec<EpisodeRecord> = committed(out, input)?;
    let by_key: HashMap<String, &LoggedEpisode> =
        log.episodes.iter().map(|e| (format!("{}/{}", e.dataset_id, e.episode_id), e)).collect();
    write_lexical(out, &records, output, config, |_, record| {
        Ok(by_key.get(&record.key).filter(|e| !e.preserved).map(|e| e.transformations.clone()))
    })
}

/// Writes every record to a fresh `<out>/<output>.jsonl`, applying the changes `changes_of`
/// gives (`None`: not transformed).
fn write_lexical(
    out: &Path,
    records: &[EpisodeRecord],
    output: &str,
    config: &LexicalConfig,
    mut changes_of: impl FnMut(usize, &EpisodeRecord) -> Result<Option<Vec<LexicalChange>>, LexicalError>,
) -> Result<LexicalSummary, AugmentError> {
    for suffix in ["jsonl", "manifest.jsonl"] {
        let path = out.join(format!("{output}.{suffix}"));
        if let Err(source) = std::fs::remove_file(&path)
            && source.kind() != std::io::ErrorKind::NotFound
        {
            return Err(AugmentError::Io { path: path.display().to_string(), cause: source });
        }
    }
    let mut store = Store::open(out, output, false)?;
    let mut summary = LexicalSummary { records: records.len(), ..LexicalSummary::default() };
    for (index, record) in records.iter().enumerate() {
        let error = |source| AugmentError::Lexical { key: record.key.clone(), cause: source };
        let mut out_record = record.clone();
        if let Some(changes) = changes_of(index, record).map_err(error)? {
            summary.transformed += 1;
            if !changes.is_empty() {
                summary.changed += 1;
                for change in &changes {
                    let name = match change.transform_type {
                        TransformType::Synonym => "synonym",
                        TransformType::Solitary => "solitary",
                        TransformType::TwoParam => "two_param",
                    };
                    *summary.by_type.entry(name.into()).or_default() += 1;
                }
                let xml = apply(&record.conformance_xml, &changes, config).map_err(error)?;
                out_record.student_prompt =
                    rebuild_prompt(&record.student_prompt, &allowed_actions(&xml).map_err(error)?);
                out_record.architect_xml = xml.clone();
                out_record.conformance_xml = xml;
                let mut augmentation = record.augmentation.clone().unwrap_or_else(|| serde_json::json!({}));
                augmentation["lexical"] = serde_json::to_value(&changes).expect("changes serialize");
                out_record.augmentation = Some(augmentation);
            }
        }
        store.append(&record.key, &out_record)?;
    }
    Ok(summary)
}

/// What the structural pass did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct StructuralSummary {
    /// Records chosen for augmentation (all splits).
    pub chosen: usize,
    /// Augmented records committed by earlier runs.
    pub already_done: usize,
    /// Augmented records committed now.
    pub succeeded: usize,
    /// Records whose augmentation failed (logged in `augment_failures.jsonl`).
    pub failed: usize,
    /// Teacher usage.
    pub usage: Usage,
    /// Decorator kind → records committed now.
    pub kinds: BTreeMap<String, usize>,
}

/// Augments `budget_fraction` of each split's base records (seed `seed` for the first split in
/// name order, `seed + 1` for the next, …) into `<out>/augmented.jsonl`; resumable: records
/// already committed are skipped, and the seeded choices come out the same.
pub async fn structural_pass(
    out: &Path,
    teacher: &impl TextTeacher,
    seed: u64,
    config: &StructuralConfig,
) -> Result<StructuralSummary, AugmentError> {
    require_records(out, EPISODES)?;
    let records: Vec<EpisodeRecord> = committed(out, EPISODES)?;
    let mut by_split: BTreeMap<&str, Vec<&EpisodeRecord>> = BTreeMap::new();
    for record in &records {
        by_split.entry(&record.split).or_default().push(record);
    }
    let mut store = Store::open(out, AUGMENTED, true)?;
    let failures_path = out.join(format!("{AUGMENT_FAILURES}.jsonl"));
    let io = |source| AugmentError::Io { path: failures_path.display().to_string(), cause: source };
    let mut failures = std::fs::OpenOptions::new().create(true).append(true).open(&failures_path).map_err(io)?;
    let mut summary = StructuralSummary::default();
    for (offset, split_records) in by_split.values().enumerate() {
        let budget = (split_records.len() as f64 * config.budget_fraction).floor() as usize;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed + offset as u64);
        for index in select_episodes(split_records, budget, config, &mut rng) {
            let record = split_records[index];
            summary.chosen += 1;
            if store.contains(&record.key) {
                summary.already_done += 1;
                continue;
            }
            let actions = actions_of(&record.conformance_xml).map_err(|message| AugmentError::Lexical {
                key: record.key.clone(),
                cause: LexicalError::Parse(message),
            })?;
            let selection = select_decorator(&actions, config, &mut rng_for(seed, &record.key));
            match augment_record(record, &selection, teacher, config, seed).await {
                Ok(augmented) => {
                    summary.usage.add(augmented.usage);
                    *summary.kinds.entry(selection.decorator_type.clone()).or_default() += 1;
                    store.append(&record.key, &augmented)?;
                    summary.succeeded += 1;
                }
                Err((reasons, usage)) => {
                    summary.usage.add(usage);
                    summary.failed += 1;
                    let failure = FailureRecord { key: record.key.clone(), stage: "structural".into(), reasons };
                    let mut line = serde_json::to_string(&failure).expect("failures serialize");
                    line.push('\n');
                    std::io::Write::write_all(&mut failures, line.as_bytes()).map_err(io)?;
                }
            }
        }
    }
    Ok(summary)
}
