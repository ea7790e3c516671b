//! The recorded teacher corpus (`teacher_corpus.jsonl`): one line per base episode.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// One recorded episode.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CorpusRecord {
    /// `train` or `val`.
    pub split: String,
    /// Dataset id (`jaco_play_0.1.0`).
    pub dataset: String,
    /// Episode id (`episode_000`).
    pub episode: String,
    /// Normalised instruction.
    pub instruction: String,
    /// The per-episode student prompt (`prompt.md`).
    pub student_prompt: String,
    /// The Scene Analysis output.
    pub scene_analysis: String,
    /// The Architect's tree.
    pub architect_xml: String,
    /// The tree after the conformance check.
    pub conformance_xml: String,
}

/// Why the corpus could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CorpusError {
    /// The file could not be read.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        cause: std::io::Error,
    },
    /// A line is not a corpus record.
    #[error("{path}:{line}: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
}

/// Reads every record of a corpus file.
pub fn read_corpus(path: &Path) -> Result<Vec<CorpusRecord>, CorpusError> {
    let shown = path.display().to_string();
    let text =
        std::fs::read_to_string(path).map_err(|source| CorpusError::Io { path: shown.clone(), cause: source })?;
    text.lines()
        .enumerate()
        .filter(|(_, line)| !line.trim().is_empty())
        .map(|(i, line)| {
            serde_json::from_str(line).map_err(|e| CorpusError::Invalid {
                path: shown.clone(),
                line: i + 1,
                message: e.to_string(),
            })
        })
        .collect()
}

/// Collapses whitespace runs to one space and strips (the reference's normalisation).
pub fn normalize_instruction(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}
