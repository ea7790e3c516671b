//! The lexical pass over a build's records.

use super::lexical::{
    LexicalConfig, LexicalError, TransformType, allowed_actions, apply, draw_changes, rebuild_prompt, rng_for,
    transformed_episodes,
};
use crate::build::run::EPISODES;
use crate::build::store::{Store, StoreError, committed};
use crate::records::EpisodeRecord;
use std::collections::BTreeMap;
use std::path::Path;

/// File stem of the lexical variant of the base records.
pub const EPISODES_LEXICAL: &str = "episodes_lexical";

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
    #[error("{key}: {source}")]
    Lexical {
        /// The record.
        key: String,
        /// The cause.
        source: LexicalError,
    },
    /// An output file could not be replaced.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
}

/// Writes `<out>/episodes_lexical.jsonl`: every base record, the transformed ones with their
/// changed tree, rebuilt Allowed Actions and the changes under `augmentation.lexical`. Half of
/// each dataset's episodes (rounded up) are transformed, each action with p = 0.5, all seeded.
pub fn lexical_pass(out: &Path, seed: u64, config: &LexicalConfig) -> Result<LexicalSummary, AugmentError> {
    let records: Vec<EpisodeRecord> = committed(out, EPISODES)?;
    for suffix in ["jsonl", "manifest.jsonl"] {
        let path = out.join(format!("{EPISODES_LEXICAL}.{suffix}"));
        if let Err(source) = std::fs::remove_file(&path)
            && source.kind() != std::io::ErrorKind::NotFound
        {
            return Err(AugmentError::Io { path: path.display().to_string(), source });
        }
    }
    let mut store = Store::open(out, EPISODES_LEXICAL, false)?;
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
    let mut summary = LexicalSummary { records: records.len(), ..LexicalSummary::default() };
    for (record, transform) in records.iter().zip(transformed) {
        let mut out_record = record.clone();
        if transform {
            summary.transformed += 1;
            let error = |source| AugmentError::Lexical { key: record.key.clone(), source };
            let changes =
                draw_changes(&record.conformance_xml, config, &mut rng_for(seed, &record.key)).map_err(error)?;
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
                out_record.augmentation = Some(serde_json::json!({ "lexical": changes }));
            }
        }
        store.append(&record.key, &out_record)?;
    }
    Ok(summary)
}
