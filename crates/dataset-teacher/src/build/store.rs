//! Append-only outputs with an fsynced manifest.
//!
//! A record is appended to `<stem>.jsonl` and fsynced, then its key and the file's new length are
//! appended to `<stem>.manifest.jsonl` and fsynced. The manifest is the truth: on resume, a torn
//! manifest line is cut, and the records file is cut back to the length the last manifest entry
//! names, dropping any record whose manifest entry never made it to disk. So a process killed at
//! any point loses at most the record in flight, which the resumed run redoes, and never leaves
//! a duplicate.

use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// Why the store could not be opened or written.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// A file operation failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Records exist and the run was not asked to resume.
    #[error("{0} already holds records: pass --resume to continue that run, or choose another --out")]
    Exists(PathBuf),
    /// A committed record does not parse.
    #[error("{path}: record {index}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// 0-based record index.
        index: usize,
        /// What is wrong.
        message: String,
    },
}

#[derive(Debug, Serialize, Deserialize)]
struct ManifestEntry {
    key: String,
    end: u64,
}

/// One append-only record file and its manifest.
#[derive(Debug)]
pub struct Store {
    records_path: PathBuf,
    manifest_path: PathBuf,
    records: File,
    manifest: File,
    length: u64,
    done: HashSet<String>,
}

fn io_error(path: &Path) -> impl Fn(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io { path: path.to_owned(), source }
}

/// The committed entries of a manifest and the byte length of its valid part.
fn read_manifest(path: &Path) -> Result<(Vec<ManifestEntry>, u64), StoreError> {
    let mut text = Vec::new();
    match File::open(path) {
        Ok(mut file) => {
            file.read_to_end(&mut text).map_err(io_error(path))?;
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((Vec::new(), 0)),
        Err(e) => return Err(io_error(path)(e)),
    }
    let mut entries = Vec::new();
    let mut valid = 0u64;
    for line in text.split_inclusive(|&b| b == b'\n') {
        let Some(body) = line.strip_suffix(b"\n") else { break };
        let Ok(entry) = serde_json::from_slice::<ManifestEntry>(body) else { break };
        valid += line.len() as u64;
        entries.push(entry);
    }
    Ok((entries, valid))
}

impl Store {
    /// Opens `<dir>/<stem>.jsonl`. Without `resume`, refuses a file that already holds records.
    pub fn open(dir: &Path, stem: &str, resume: bool) -> Result<Self, StoreError> {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        let records_path = dir.join(format!("{stem}.jsonl"));
        let manifest_path = dir.join(format!("{stem}.manifest.jsonl"));
        let existing = std::fs::metadata(&records_path).map(|m| m.len()).unwrap_or(0);
        let (entries, manifest_length) = read_manifest(&manifest_path)?;
        if !resume && (existing > 0 || !entries.is_empty()) {
            return Err(StoreError::Exists(records_path));
        }
        let length = entries.last().map_or(0, |e| e.end);
        let open = |path: &Path| {
            OpenOptions::new().read(true).write(true).create(true).truncate(false).open(path).map_err(io_error(path))
        };
        let mut records = open(&records_path)?;
        let mut manifest = open(&manifest_path)?;
        if existing < length {
            return Err(StoreError::Invalid {
                path: records_path,
                index: entries.len(),
                message: format!("the manifest names {length} bytes but the file has {existing}"),
            });
        }
        records.set_len(length).map_err(io_error(&records_path))?;
        manifest.set_len(manifest_length).map_err(io_error(&manifest_path))?;
        records.seek(std::io::SeekFrom::End(0)).map_err(io_error(&records_path))?;
        manifest.seek(std::io::SeekFrom::End(0)).map_err(io_error(&manifest_path))?;
        records.sync_all().map_err(io_error(&records_path))?;
        manifest.sync_all().map_err(io_error(&manifest_path))?;
        let done = entries.into_iter().map(|e| e.key).collect();
        Ok(Self { records_path, manifest_path, records, manifest, length, done })
    }

    /// Whether a record with `key` is committed.
    pub fn contains(&self, key: &str) -> bool {
        self.done.contains(key)
    }

    /// Number of committed records.
    pub fn len(&self) -> usize {
        self.done.len()
    }

    /// Whether no record is committed.
    pub fn is_empty(&self) -> bool {
        self.done.is_empty()
    }

    /// Appends and commits one record; a key already committed is not written again.
    pub fn append(&mut self, key: &str, record: &impl Serialize) -> Result<(), StoreError> {
        if self.done.contains(key) {
            return Ok(());
        }
        let mut line = serde_json::to_string(record).expect("records serialize");
        line.push('\n');
        self.records.write_all(line.as_bytes()).map_err(io_error(&self.records_path))?;
        self.records.sync_data().map_err(io_error(&self.records_path))?;
        self.length += line.len() as u64;
        let mut entry =
            serde_json::to_string(&ManifestEntry { key: key.to_owned(), end: self.length }).expect("entries serialize");
        entry.push('\n');
        self.manifest.write_all(entry.as_bytes()).map_err(io_error(&self.manifest_path))?;
        self.manifest.sync_data().map_err(io_error(&self.manifest_path))?;
        self.done.insert(key.to_owned());
        Ok(())
    }
}

/// The committed records of `<dir>/<stem>.jsonl` (those its manifest names), in order.
pub fn committed<T: serde::de::DeserializeOwned>(dir: &Path, stem: &str) -> Result<Vec<T>, StoreError> {
    let records_path = dir.join(format!("{stem}.jsonl"));
    let (entries, _) = read_manifest(&dir.join(format!("{stem}.manifest.jsonl")))?;
    if entries.is_empty() {
        return Ok(Vec::new());
    }
    let bytes = std::fs::read(&records_path).map_err(io_error(&records_path))?;
    let mut start = 0usize;
    entries
        .iter()
        .enumerate()
        .map(|(index, entry)| {
            let end = usize::try_from(entry.end).unwrap_or(usize::MAX);
            let invalid = |message: String| StoreError::Invalid { path: records_path.clone(), index, message };
            let line = bytes.get(start..end).ok_or_else(|| invalid("the file is shorter than its manifest".into()))?;
            start = end;
            serde_json::from_slice(line).map_err(|e| invalid(e.to_string()))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_torn_tail_is_cut_and_uncommitted_records_are_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let mut store = Store::open(dir.path(), "r", false).unwrap();
        store.append("a", &serde_json::json!({"n": 1})).unwrap();
        store.append("b", &serde_json::json!({"n": 2})).unwrap();
        store.append("b", &serde_json::json!({"n": 3})).unwrap();
        drop(store);
        // A record written without its manifest entry, and half a manifest line.
        let mut records = OpenOptions::new().append(true).open(dir.path().join("r.jsonl")).unwrap();
        records.write_all(b"{\"n\": 9}\n").unwrap();
        let mut manifest = OpenOptions::new().append(true).open(dir.path().join("r.manifest.jsonl")).unwrap();
        manifest.write_all(b"{\"key\": \"c\", \"en").unwrap();

        assert!(matches!(Store::open(dir.path(), "r", false), Err(StoreError::Exists(_))));
        let mut store = Store::open(dir.path(), "r", true).unwrap();
        assert_eq!(store.len(), 2);
        assert!(store.contains("b") && !store.contains("c"));
        store.append("c", &serde_json::json!({"n": 4})).unwrap();
        let values: Vec<serde_json::Value> = committed(dir.path(), "r").unwrap();
        assert_eq!(values, [serde_json::json!({"n": 1}), serde_json::json!({"n": 2}), serde_json::json!({"n": 4})]);
        assert_eq!(std::fs::read_to_string(dir.path().join("r.jsonl")).unwrap().lines().count(), 3);
    }
}
