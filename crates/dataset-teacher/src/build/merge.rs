//! Joining the outputs of shards (`--shard i/n` runs) into one record file in plan order.

use super::plan::Plan;
use super::run::{BuildError, EPISODES, PLAN_FILE};
use super::store::{Store, committed};
use crate::records::EpisodeRecord;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// What a merge did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MergeSummary {
    /// Records written.
    pub records: usize,
    /// Record files read.
    pub files: usize,
    /// Records seen more than once (kept once).
    pub duplicates: usize,
}

/// The record files (`episodes.jsonl`, `episodes.shard-i-of-n.jsonl`) of a build directory.
fn record_stems(dir: &Path) -> Result<Vec<String>, BuildError> {
    let error = |e: std::io::Error| BuildError::File { path: dir.to_owned(), message: e.to_string() };
    let mut stems: Vec<String> = std::fs::read_dir(dir)
        .map_err(error)?
        .filter_map(|entry| entry.ok()?.file_name().into_string().ok())
        .filter_map(|name| name.strip_suffix(".manifest.jsonl").map(str::to_owned))
        .filter(|stem| stem == EPISODES || stem.starts_with(&format!("{EPISODES}.shard-")))
        .collect();
    stems.sort();
    Ok(stems)
}

/// Merges the shard records of every directory in `inputs` into `<out>/episodes.jsonl`, in the
/// order of the plan (`plan.json` of the first input), each key once. Images are copied when an
/// input is not `out` itself.
pub fn merge(inputs: &[PathBuf], out: &Path) -> Result<MergeSummary, BuildError> {
    let first = inputs
        .first()
        .ok_or_else(|| BuildError::File { path: out.to_owned(), message: "no input directory".into() })?;
    let plan_path = first.join(PLAN_FILE);
    let plan_text = std::fs::read_to_string(&plan_path)
        .map_err(|e| BuildError::File { path: plan_path.clone(), message: e.to_string() })?;
    let plan: Plan =
        serde_json::from_str(&plan_text).map_err(|e| BuildError::File { path: plan_path, message: e.to_string() })?;
    let mut by_key: HashMap<String, (EpisodeRecord, PathBuf)> = HashMap::new();
    let mut summary = MergeSummary { records: 0, files: 0, duplicates: 0 };
    for dir in inputs {
        for stem in record_stems(dir)? {
            if dir == out && stem == EPISODES {
                continue;
            }
            summary.files += 1;
            for record in committed::<EpisodeRecord>(dir, &stem)? {
                if by_key.contains_key(&record.key) {
                    summary.duplicates += 1;
                } else {
                    by_key.insert(record.key.clone(), (record, dir.clone()));
                }
            }
        }
    }
    let mut store = Store::open(out, EPISODES, false)?;
    for episode in &plan.episodes {
        let Some((record, dir)) = by_key.get(&episode.key()) else { continue };
        if dir != out {
            copy_images(
                &dir.join("images").join(&record.dataset).join(&record.episode),
                &out.join("images").join(&record.dataset).join(&record.episode),
            )?;
        }
        store.append(&record.key, record)?;
        summary.records += 1;
    }
    crate::file_error::write_atomically(&out.join(PLAN_FILE), plan_text.as_bytes())?;
    Ok(summary)
}

fn copy_images(from: &Path, to: &Path) -> Result<(), BuildError> {
    let error = |path: &Path, e: std::io::Error| BuildError::File { path: path.to_owned(), message: e.to_string() };
    std::fs::create_dir_all(to).map_err(|e| error(to, e))?;
    for entry in std::fs::read_dir(from).map_err(|e| error(from, e))? {
        let entry = entry.map_err(|e| error(from, e))?;
        std::fs::copy(entry.path(), to.join(entry.file_name())).map_err(|e| error(&entry.path(), e))?;
    }
    Ok(())
}
