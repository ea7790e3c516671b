//! The training files: records split by source dataset into `train` and `val`, written as the
//! two-turn conversations of the reference (`<variant>/<split>/train_e2e.jsonl`).

use crate::augment::run::EPISODES_LEXICAL;
use crate::build::run::EPISODES;
use crate::build::store::{StoreError, committed, require_records};
use crate::file_error::{FileError, write_atomically};
use crate::records::{EpisodeRecord, chat_record, python_json};
use std::collections::BTreeMap;
use std::path::Path;

/// File stem of the structurally augmented records.
pub const AUGMENTED: &str = "augmented";
/// File stem of their lexical variant.
pub const AUGMENTED_LEXICAL: &str = "augmented_lexical";

/// Which trees the training files carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// The teacher's trees (`dataset/`).
    Plain,
    /// The lexically augmented trees (`lexical/`).
    Lexical,
}

impl Variant {
    /// The output sub-directory.
    pub fn dir(self) -> &'static str {
        match self {
            Variant::Plain => "dataset",
            Variant::Lexical => "lexical",
        }
    }

    fn stems(self) -> [&'static str; 2] {
        match self {
            Variant::Plain => [EPISODES, AUGMENTED],
            Variant::Lexical => [EPISODES_LEXICAL, AUGMENTED_LEXICAL],
        }
    }
}

/// Records written per split.
pub type SplitSummary = BTreeMap<String, usize>;

/// Writes `<out>/<variant>/<split>/train_e2e.jsonl` for every split present: the base records
/// in build order, then the augmented ones; image paths stay `images/<dataset>/<episode>/…`,
/// reachable from the split directory through an `images` link to `<out>/images`.
pub fn write_splits(out: &Path, variant: Variant) -> Result<SplitSummary, SplitError> {
    require_records(out, variant.stems()[0])?;
    let mut by_split: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for stem in variant.stems() {
        let records: Vec<EpisodeRecord> = committed(out, stem)?;
        for record in records {
            let line = python_json(&chat_record(&record, &record.student_image));
            by_split.entry(record.split.clone()).or_default().push(line);
        }
    }
    let mut summary = SplitSummary::new();
    for (split, lines) in by_split {
        let dir = out.join(variant.dir()).join(&split);
        let mut text = lines.join("\n");
        text.push('\n');
        write_atomically(&dir.join("train_e2e.jsonl"), text.as_bytes())?;
        link_images(&dir).map_err(|source| SplitError::Io { path: dir.display().to_string(), cause: source })?;
        summary.insert(split, lines.len());
    }
    Ok(summary)
}

#[cfg(unix)]
fn link_images(split_dir: &Path) -> std::io::Result<()> {
    let link = split_dir.join("images");
    if link.symlink_metadata().is_ok() {
        return Ok(());
    }
    std::os::unix::fs::symlink("../../images", link)
}

#[cfg(not(unix))]
fn link_images(_split_dir: &Path) -> std::io::Result<()> {
    Ok(())
}

/// Why the split files could not be written.
#[derive(Debug, thiserror::Error)]
pub enum SplitError {
    /// Reading records failed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// Writing a training file failed.
    #[error(transparent)]
    File(#[from] FileError),
    /// Linking the images failed.
    #[error("{path}: {cause}")]
    Io {
        /// The path.
        path: String,
        /// The cause.
        cause: std::io::Error,
    },
}
