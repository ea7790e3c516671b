//! Append-only outputs with an fsynced manifest.
//!
//! A record is appended to `<stem>.jsonl` and fsynced, then its key and the file's new length are
//! appended to `<stem>.manifest.jsonl` and fsynced. The manifest is the truth: on resume, a torn
//! manifest line is cut, and the records file is cut back to the length the last manifest entry
//! names, dropping any record whose manifest entry never made it to disk. So a process killed at
//! any point loses at most the record in flight, which the resumed run redoes, and never leaves
//! a duplicate.
//!
//! A corrupt manifest line followed by valid ones (damage, not a kill) costs only its own record:
//! the entries after it are kept, the line is reported and removed on resume, and its record
//! (left in the records file, named by no entry) is redone. Each committed record is the last
//! line before its entry's `end`, so such left-over lines are never read.

use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// Why the store could not be opened or written.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// A file operation failed.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// Records exist and the run was not asked to resume.
    #[error("{0} already holds records: pass --resume to continue that run, or choose another --out")]
    Exists(PathBuf),
    /// A file could not be replaced.
    #[error(transparent)]
    File(#[from] crate::file_error::FileError),
    /// The directory does not exist.
    #[error("{0}: no such directory")]
    NoDirectory(PathBuf),
    /// The directory holds no records of the kind asked for.
    #[error("{0} does not exist: not a build directory, or the step that writes it has not run")]
    NoRecords(PathBuf),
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
    dropped_lines: Vec<usize>,
}

fn io_error(path: &Path) -> impl Fn(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io { path: path.to_owned(), cause: source }
}

/// A manifest as read: its committed entries, the byte length of the part to keep, and the
/// 1-based numbers of corrupt lines with valid entries after them.
struct Manifest {
    entries: Vec<ManifestEntry>,
    kept_length: u64,
    corrupt_lines: Vec<usize>,
}

/// Reads a manifest. A line is an entry when it is newline-terminated JSON whose `end` is past
/// the previous entry's; other lines at the end are a torn tail (cut), others are corrupt.
fn read_manifest(path: &Path) -> Result<Manifest, StoreError> {
    let mut text = Vec::new();
    match File::open(path) {
        Ok(mut file) => {
            file.read_to_end(&mut text).map_err(io_error(path))?;
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Ok(Manifest { entries: Vec::new(), kept_length: 0, corrupt_lines: Vec::new() });
        }
        Err(e) => return Err(io_error(path)(e)),
    }
    let mut manifest = Manifest { entries: Vec::new(), kept_length: 0, corrupt_lines: Vec::new() };
    let mut unparsed = Vec::new();
    let mut offset = 0u64;
    for (index, line) in text.split_inclusive(|&b| b == b'\n').enumerate() {
        offset += line.len() as u64;
        let previous_end = manifest.entries.last().map_or(0, |e| e.end);
        let entry = line
            .strip_suffix(b"\n")
            .and_then(|body| serde_json::from_slice::<ManifestEntry>(body).ok())
            .filter(|entry| entry.end > previous_end);
        match entry {
            Some(entry) => {
                manifest.corrupt_lines.append(&mut unparsed);
                manifest.entries.push(entry);
                manifest.kept_length = offset;
            }
            None => unparsed.push(index + 1),
        }
    }
    Ok(manifest)
}

/// The bytes of `entries` as manifest lines.
fn manifest_text(entries: &[ManifestEntry]) -> Vec<u8> {
    let mut text = Vec::new();
    for entry in entries {
        text.extend(serde_json::to_vec(entry).expect("entries serialize"));
        text.push(b'\n');
    }
    text
}

/// Checks that `dir` is a directory holding `<stem>.manifest.jsonl`.
pub fn require_records(dir: &Path, stem: &str) -> Result<(), StoreError> {
    if !dir.is_dir() {
        return Err(StoreError::NoDirectory(dir.to_owned()));
    }
    let manifest = dir.join(format!("{stem}.manifest.jsonl"));
    if !manifest.is_file() {
        return Err(StoreError::NoRecords(manifest));
    }
    Ok(())
}

impl Store {
    /// Opens `<dir>/<stem>.jsonl`. Without `resume`, refuses a file that already holds records.
    pub fn open(dir: &Path, stem: &str, resume: bool) -> Result<Self, StoreError> {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        let records_path = dir.join(format!("{stem}.jsonl"));
        let manifest_path = dir.join(format!("{stem}.manifest.jsonl"));
        let existing = std::fs::metadata(&records_path).map(|m| m.len()).unwrap_or(0);
        let Manifest { entries, kept_length, corrupt_lines } = read_manifest(&manifest_path)?;
        if !resume && (existing > 0 || !entries.is_empty()) {
            return Err(StoreError::Exists(records_path));
        }
        let length = entries.last().map_or(0, |e| e.end);
        if existing < length {
            return Err(StoreError::Invalid {
                path: records_path,
                index: entries.len(),
                message: format!("the manifest names {length} bytes but the file has {existing}"),
            });
        }
        let kept_length = if corrupt_lines.is_empty() {
            kept_length
        } else {
            // Rewritten whole (temporary file and rename): a kill leaves the old or the new one.
            let text = manifest_text(&entries);
            crate::file_error::write_atomically(&manifest_path, &text)?;
            text.len() as u64
        };
        let open = |path: &Path| {
            OpenOptions::new().read(true).write(true).create(true).truncate(false).open(path).map_err(io_error(path))
        };
        let mut records = open(&records_path)?;
        let mut manifest = open(&manifest_path)?;
        records.set_len(length).map_err(io_error(&records_path))?;
        manifest.set_len(kept_length).map_err(io_error(&manifest_path))?;
        records.seek(std::io::SeekFrom::End(0)).map_err(io_error(&records_path))?;
        manifest.seek(std::io::SeekFrom::End(0)).map_err(io_error(&manifest_path))?;
        records.sync_all().map_err(io_error(&records_path))?;
        manifest.sync_all().map_err(io_error(&manifest_path))?;
        let done = entries.into_iter().map(|e| e.key).collect();
        Ok(Self { records_path, manifest_path, records, manifest, length, done, dropped_lines: corrupt_lines })
    }

    /// The 1-based numbers of the corrupt manifest lines this open removed (their records are
    /// no longer committed, so a build redoes them).
    pub fn dropped_manifest_lines(&self) -> &[usize] {
        &self.dropped_lines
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
    let Manifest { entries, .. } = read_manifest(&dir.join(format!("{stem}.manifest.jsonl")))?;
    if entries.is_empty() {
        return Ok(Vec::new());
    }
    let bytes = std::fs::read(&records_path).map_err(io_error(&records_path))?;
    let mut previous_end = 0usize;
    entries
        .iter()
        .enumerate()
        .map(|(index, entry)| {
            let end = usize::try_from(entry.end).unwrap_or(usize::MAX);
            let invalid = |message: String| StoreError::Invalid { path: records_path.clone(), index, message };
            let span =
                bytes.get(previous_end..end).ok_or_else(|| invalid("the file is shorter than its manifest".into()))?;
            // The record is the span's last line: lines before it belong to no entry.
            let start = span[..span.len() - 1].iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
            previous_end = end;
            serde_json::from_slice(&span[start..]).map_err(|e| invalid(e.to_string()))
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

    #[test]
    fn a_corrupt_manifest_line_mid_file_costs_only_its_own_record() {
        let dir = tempfile::tempdir().unwrap();
        let mut store = Store::open(dir.path(), "r", false).unwrap();
        for (key, n) in [("a", 1), ("b", 2), ("c", 3), ("d", 4)] {
            store.append(key, &serde_json::json!({"n": n})).unwrap();
        }
        drop(store);
        let manifest_path = dir.path().join("r.manifest.jsonl");
        let text = std::fs::read_to_string(&manifest_path).unwrap();
        let mut lines: Vec<&str> = text.lines().collect();
        lines[1] = "{\"key\": \"b\", \"end\": 1x}";
        std::fs::write(&manifest_path, lines.join("\n") + "\n").unwrap();

        let values: Vec<serde_json::Value> = committed(dir.path(), "r").unwrap();
        assert_eq!(values, [serde_json::json!({"n": 1}), serde_json::json!({"n": 3}), serde_json::json!({"n": 4})]);
        let mut store = Store::open(dir.path(), "r", true).unwrap();
        assert_eq!(store.dropped_manifest_lines(), [2]);
        assert_eq!((store.len(), store.contains("b")), (3, false));
        store.append("b", &serde_json::json!({"n": 5})).unwrap();
        drop(store);
        let values: Vec<serde_json::Value> = committed(dir.path(), "r").unwrap();
        assert_eq!(values, [1, 3, 4, 5].map(|n| serde_json::json!({"n": n})));
        let store = Store::open(dir.path(), "r", true).unwrap();
        assert!(store.dropped_manifest_lines().is_empty(), "the corrupt line was removed");
        assert_eq!(store.len(), 4);
    }

    #[test]
    fn reading_a_missing_directory_or_build_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nope");
        assert!(matches!(require_records(&missing, "r"), Err(StoreError::NoDirectory(p)) if p == missing));
        assert!(matches!(require_records(dir.path(), "r"), Err(StoreError::NoRecords(_))));
        Store::open(dir.path(), "r", false).unwrap();
        require_records(dir.path(), "r").unwrap();
    }
}
