//! The frozen episode plan: every usable episode of the input datasets, in dataset then split
//! order, filtered and capped as the reference does, and partitioned into shards.

use crate::corpus::normalize_instruction;
use crate::rlds::tfrecord::RecordLocation;
use crate::rlds::{Episode, KeyTable, TfdsDataset, discover};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Episodes kept per identical instruction.
pub const DEFAULT_MAX_PER_INSTRUCTION: usize = 25;

/// Instruction fragments that reject an episode (case-insensitive).
const REJECTED_FRAGMENTS: [&str; 13] = [
    "play with",
    "not moving",
    "video format",
    "interact with",
    "make a cup of",
    "make a piece of",
    "end effector",
    "end-effector",
    "transition from",
    "diverse but meaningful",
    "t-shaped block",
    "navigate to the goal",
    "n/a",
];

/// Whether the reference's instruction filter keeps `instruction` (already normalised).
pub fn usable_instruction(instruction: &str) -> bool {
    let lower = instruction.to_lowercase();
    let length = instruction.chars().count();
    let frequency_after = |word: &str| lower.find(word).is_some_and(|i| lower[i..].contains("frequency"));
    (5..=500).contains(&length)
        && !matches!(lower.as_str(), "nan" | "none")
        && !REJECTED_FRAGMENTS.iter().any(|f| if *f == "n/a" { lower == *f } else { lower.contains(f) })
        && !frequency_after("observation")
        && !frequency_after("control")
}

/// One planned episode.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlannedEpisode {
    /// Dataset id (`<name>_<version>`).
    pub dataset: String,
    /// `episode_XXX`, the 0-based index in split order.
    pub episode: String,
    /// `train` or `val` (from the key table).
    pub split: String,
    /// The normalised instruction.
    pub instruction: String,
    /// The TFDS directory.
    pub dataset_dir: PathBuf,
    /// The shard file.
    pub shard: PathBuf,
    /// Record index in the shard.
    pub record: usize,
    /// Byte offset of the record in the shard.
    pub offset: u64,
}

impl PlannedEpisode {
    /// `<dataset>/<episode>`.
    pub fn key(&self) -> String {
        format!("{}/{}", self.dataset, self.episode)
    }

    /// Where the record is.
    pub fn location(&self) -> RecordLocation {
        RecordLocation { index: self.record, offset: self.offset }
    }
}

/// An episode left out, and why.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Skipped {
    /// The dataset directory.
    pub dataset_dir: PathBuf,
    /// What happened (a corrupt record names its shard and index).
    pub reason: String,
}

/// What a plan was made from: a resumed run must name the same.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlanInput {
    /// The RLDS root, canonical (as given when it cannot be resolved).
    pub rlds: PathBuf,
    /// Episodes kept per identical instruction.
    pub max_per_instruction: usize,
}

impl PlanInput {
    /// The input of a plan of `rlds` with `max_per_instruction`.
    pub fn new(rlds: &Path, max_per_instruction: usize) -> Self {
        Self { rlds: rlds.canonicalize().unwrap_or_else(|_| rlds.to_owned()), max_per_instruction }
    }
}

impl std::fmt::Display for PlanInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} (at most {} episodes per instruction)", self.rlds.display(), self.max_per_instruction)
    }
}

/// The plan of a run, frozen in `plan.json` so that resumed runs and shards agree.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Plan {
    /// What it was made from (absent in plans written before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input: Option<PlanInput>,
    /// Episodes to annotate, in order.
    pub episodes: Vec<PlannedEpisode>,
    /// Episodes left out: unreadable, empty or filtered instructions, over the cap.
    pub skipped: Vec<Skipped>,
}

/// Why planning failed.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// A dataset directory is unusable.
    #[error(transparent)]
    Dataset(#[from] crate::rlds::DatasetError),
    /// No dataset under the input directory.
    #[error("no TFDS dataset (a directory with dataset_info.json) under {0}")]
    NoDatasets(PathBuf),
}

impl Plan {
    /// Plans every dataset under `root`.
    pub fn scan(root: &Path, keys: &KeyTable, max_per_instruction: usize) -> Result<Self, PlanError> {
        let dirs = discover(root).map_err(PlanError::Dataset)?;
        if dirs.is_empty() {
            return Err(PlanError::NoDatasets(root.to_owned()));
        }
        let input = Some(PlanInput::new(root, max_per_instruction));
        let mut plan = Plan { input, episodes: Vec::new(), skipped: Vec::new() };
        let mut per_instruction: HashMap<String, usize> = HashMap::new();
        for dir in dirs {
            let dataset = TfdsDataset::open(&dir)?;
            let dataset_keys = keys.lookup(&dataset.name);
            let id = dataset.id();
            let skip = |reason: String| Skipped { dataset_dir: dir.clone(), reason };
            for record in dataset.records() {
                let (at, bytes) = match record {
                    Ok(record) => record,
                    Err(e) => {
                        plan.skipped.push(skip(e.to_string()));
                        continue;
                    }
                };
                let episode_id = format!("episode_{:03}", at.index);
                let shard = at.shard.display().to_string();
                let instruction = match Episode::from_record(&bytes, dataset_keys) {
                    Ok(episode) => normalize_instruction(&episode.instruction),
                    Err(e) => {
                        plan.skipped.push(skip(format!("{shard}: record {}: {e}", at.location.index)));
                        continue;
                    }
                };
                if !usable_instruction(&instruction) {
                    plan.skipped.push(skip(format!("{id}/{episode_id}: instruction {instruction:?} filtered out")));
                    continue;
                }
                let count = per_instruction.entry(instruction.clone()).or_default();
                if *count >= max_per_instruction {
                    plan.skipped.push(skip(format!(
                        "{id}/{episode_id}: over {max_per_instruction} episodes of {instruction:?}"
                    )));
                    continue;
                }
                *count += 1;
                plan.episodes.push(PlannedEpisode {
                    dataset: id.clone(),
                    episode: episode_id,
                    split: dataset_keys.split.clone(),
                    instruction,
                    dataset_dir: dir.clone(),
                    shard: at.shard,
                    record: at.location.index,
                    offset: at.location.offset,
                });
            }
        }
        Ok(plan)
    }

    /// The episodes of shard `index` of `count`: every `count`-th episode from `index`.
    pub fn shard(&self, shard: ShardSpec) -> Vec<&PlannedEpisode> {
        self.episodes.iter().enumerate().filter(|(i, _)| i % shard.count == shard.index).map(|(_, e)| e).collect()
    }
}

/// Shard `index` of `count` (`--shard i/n`, 0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShardSpec {
    /// 0-based shard.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl ShardSpec {
    /// The whole plan.
    pub const ALL: ShardSpec = ShardSpec { index: 0, count: 1 };

    /// The file stem of this shard's records: `episodes`, or `episodes.shard-i-of-n`.
    pub fn stem(self, base: &str) -> String {
        if self.count == 1 { base.to_owned() } else { format!("{base}.shard-{}-of-{}", self.index, self.count) }
    }
}

impl std::str::FromStr for ShardSpec {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let (index, count) = text.split_once('/').ok_or_else(|| format!("shard {text:?} is not i/n"))?;
        let index: usize = index.trim().parse().map_err(|_| format!("shard index {index:?} is not a number"))?;
        let count: usize = count.trim().parse().map_err(|_| format!("shard count {count:?} is not a number"))?;
        if count == 0 || index >= count {
            return Err(format!("shard {index}/{count}: the index must be below the count (0-based)"));
        }
        Ok(Self { index, count })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_filter_rejects_what_the_reference_rejects() {
        assert!(usable_instruction("pick up the red block"));
        assert!(!usable_instruction("play with the toy"));
        assert!(!usable_instruction("move the end-effector up"));
        assert!(!usable_instruction("Observation at 10 Hz frequency"));
        assert!(!usable_instruction("N/A"));
        assert!(!usable_instruction("go"));
        assert!(usable_instruction("Navigate to the kitchen"));
    }

    #[test]
    fn shard_specs_parse_and_partition() {
        assert_eq!("2/4".parse::<ShardSpec>(), Ok(ShardSpec { index: 2, count: 4 }));
        assert!("4/4".parse::<ShardSpec>().is_err());
        assert_eq!(ShardSpec { index: 1, count: 3 }.stem("episodes"), "episodes.shard-1-of-3");
    }
}
