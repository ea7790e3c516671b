//! A prepared TFDS dataset directory: `dataset_info.json`, `features.json` and TFRecord shards,
//! one record per episode.

use super::tfrecord::{RecordError, RecordLocation, RecordReader};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Why a dataset directory could not be opened.
pub type DatasetError = crate::file_error::FileError;

#[derive(Debug, Deserialize)]
#[serde(rename_all = "camelCase")]
struct DatasetInfo {
    name: String,
    #[serde(default)]
    version: String,
    #[serde(default)]
    file_format: Option<String>,
    #[serde(default)]
    splits: Vec<SplitInfo>,
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "camelCase")]
struct SplitInfo {
    name: String,
    #[serde(default)]
    shard_lengths: Vec<String>,
    #[serde(default)]
    filepath_template: Option<String>,
}

/// One shard of a split and the global index of its first episode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Shard {
    /// The shard file.
    pub path: PathBuf,
    /// Number of episodes `dataset_info.json` says it holds.
    pub length: usize,
    /// Global index (in split order) of its first episode.
    pub first_episode: usize,
}

/// An opened dataset directory.
#[derive(Debug, Clone)]
pub struct TfdsDataset {
    /// The directory (`<data_dir>/<name>/<version>`).
    pub dir: PathBuf,
    /// The TFDS name.
    pub name: String,
    /// The version (`0.1.0`).
    pub version: String,
    /// The shards of the `train` split, in order; shards missing on disk are left out (their
    /// episodes keep their global indices).
    pub shards: Vec<Shard>,
    /// Paths of the image features in `features.json` (`steps/observation/image`).
    pub image_features: Vec<String>,
}

/// The split the paper's loader reads.
pub const SPLIT: &str = "train";

impl TfdsDataset {
    /// Opens `dir`, which must contain `dataset_info.json`.
    pub fn open(dir: &Path) -> Result<Self, DatasetError> {
        let info_path = dir.join("dataset_info.json");
        let info: DatasetInfo = read_json(&info_path)?;
        let invalid = |message: String| DatasetError::invalid(&info_path, message);
        if let Some(format) = &info.file_format
            && format != "tfrecord"
        {
            return Err(invalid(format!("file format {format:?} is not supported (only tfrecord)")));
        }
        let split =
            info.splits.iter().find(|s| s.name == SPLIT).ok_or_else(|| invalid(format!("no {SPLIT:?} split")))?;
        let lengths = split
            .shard_lengths
            .iter()
            .map(|l| l.parse::<usize>().map_err(|_| invalid(format!("shard length {l:?} is not a number"))))
            .collect::<Result<Vec<_>, _>>()?;
        let template = split.filepath_template.as_deref().unwrap_or("{DATASET}-{SPLIT}.{FILEFORMAT}-{SHARD_X_OF_Y}");
        let mut shards = Vec::new();
        let mut first_episode = 0;
        for (index, &length) in lengths.iter().enumerate() {
            let file = template
                .replace("{DATASET}", &info.name)
                .replace("{SPLIT}", SPLIT)
                .replace("{FILEFORMAT}", "tfrecord")
                .replace("{SHARD_X_OF_Y}", &format!("{index:05}-of-{:05}", lengths.len()));
            let path = dir.join(file);
            if path.exists() {
                shards.push(Shard { path, length, first_episode });
            }
            first_episode += length;
        }
        let features_path = dir.join("features.json");
        let image_features = if features_path.exists() {
            let features: serde_json::Value = read_json(&features_path)?;
            let mut found = Vec::new();
            collect_images(&features, "", &mut found);
            found
        } else {
            Vec::new()
        };
        Ok(Self { dir: dir.to_owned(), name: info.name, version: info.version, shards, image_features })
    }

    /// The dataset id used in output paths: `<name>_<version>`.
    pub fn id(&self) -> String {
        if self.version.is_empty() { self.name.clone() } else { format!("{}_{}", self.name, self.version) }
    }

    /// Every episode's raw record, in split order, with its global index. A damaged shard yields
    /// one error and the other shards still load.
    pub fn records(&self) -> impl Iterator<Item = Result<(EpisodeRef, Vec<u8>), RecordError>> + '_ {
        self.shards.iter().flat_map(|shard| {
            let reader = match RecordReader::open(&shard.path) {
                Ok(reader) => reader,
                Err(e) => return Box::new(std::iter::once(Err(e))) as Box<dyn Iterator<Item = _>>,
            };
            Box::new(reader.map(move |record| {
                record.map(|(location, data)| {
                    (
                        EpisodeRef { shard: shard.path.clone(), location, index: shard.first_episode + location.index },
                        data,
                    )
                })
            }))
        })
    }
}

/// Where an episode's record is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EpisodeRef {
    /// The shard file.
    pub shard: PathBuf,
    /// The record inside it.
    pub location: RecordLocation,
    /// The global episode index in split order.
    pub index: usize,
}

/// Every TFDS dataset directory under `root` (itself, `<name>/<version>` or `<name>` below it),
/// in sorted path order.
pub fn discover(root: &Path) -> Result<Vec<PathBuf>, DatasetError> {
    let mut found = Vec::new();
    visit(root, 0, &mut found)?;
    found.sort();
    Ok(found)
}

fn visit(dir: &Path, depth: usize, found: &mut Vec<PathBuf>) -> Result<(), DatasetError> {
    if dir.join("dataset_info.json").is_file() {
        found.push(dir.to_owned());
        return Ok(());
    }
    if depth == 2 {
        return Ok(());
    }
    let entries = std::fs::read_dir(dir).map_err(|source| DatasetError::Io { path: dir.to_owned(), cause: source })?;
    for entry in entries {
        let entry = entry.map_err(|source| DatasetError::Io { path: dir.to_owned(), cause: source })?;
        if entry.path().is_dir() {
            visit(&entry.path(), depth + 1, found)?;
        }
    }
    Ok(())
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, DatasetError> {
    serde_json::from_str(&crate::file_error::read_text(path)?).map_err(|e| DatasetError::invalid(path, e))
}

/// Collects the `/`-joined paths of `Image` features in a TFDS feature tree.
fn collect_images(node: &serde_json::Value, prefix: &str, found: &mut Vec<String>) {
    let class = node.get("pythonClassName").and_then(|c| c.as_str()).unwrap_or("");
    if class.ends_with("Image") || node.get("image").is_some() {
        found.push(prefix.to_owned());
        return;
    }
    if let Some(features) = node.pointer("/featuresDict/features").and_then(|f| f.as_object()) {
        for (name, child) in features {
            let path = if prefix.is_empty() { name.clone() } else { format!("{prefix}/{name}") };
            collect_images(child, &path, found);
        }
    }
    if let Some(feature) = node.pointer("/sequence/feature") {
        collect_images(feature, prefix, found);
    }
}
