//! The paper's published dataset texts, split as the paper split them (one JSON record per line:
//! `split`, `subset`, `dataset`, `episode`, `instruction`, `student_prompt`, `scene_analysis`,
//! `xml`), turned into the two-turn training records of every split and, for the test split, the
//! reference and prompt files of `bt-eval offline`.

use crate::file_error::{FileError, write_atomically};
use crate::records::{answer_text, conversation, python_json};
use bt_core::prompt::student_user_text;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::io::BufRead;
use std::path::{Path, PathBuf};

/// The split whose reference trees and prompts are written for the offline evaluation.
pub const TEST_SPLIT: &str = "test";
/// The reference trees of the test split (`{"id", "subset", "xml"}` lines).
pub const TEST_GOLD: &str = "test_gold.jsonl";
/// The prompts of the test split (`{"id", "subset", "prompt", …}` lines).
pub const TEST_PROMPTS: &str = "test_prompts.jsonl";

/// Which part of the dataset a record belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Subset {
    /// A linear Sequence of Actions (a base episode, lexically augmented).
    Linear,
    /// A tree with decorators (a structural augmentation).
    Decorator,
}

/// One record of the split file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PaperRecord {
    /// `train` or `test`.
    pub split: String,
    /// Linear or decorator.
    pub subset: Subset,
    /// Source dataset id.
    pub dataset: String,
    /// Episode id.
    pub episode: String,
    /// The instruction.
    pub instruction: String,
    /// The episode prompt (instruction, allowed actions, …), newline-terminated.
    pub student_prompt: String,
    /// The scene analysis block.
    pub scene_analysis: String,
    /// The answer tree.
    pub xml: String,
}

/// A reference line of `bt-eval offline --gold`.
#[derive(Serialize)]
struct GoldLine<'a> {
    id: &'a str,
    subset: Subset,
    xml: &'a str,
}

/// A prompt line: what a model answers for the test record `id`.
#[derive(Serialize)]
struct PromptLine<'a> {
    id: &'a str,
    subset: Subset,
    instruction: &'a str,
    student_prompt: &'a str,
    prompt: &'a str,
}

impl PaperRecord {
    /// `<dataset>/<episode>/<subset>`: unique within a split (a decorator record shares its
    /// episode with the linear one it was made from).
    pub fn id(&self) -> String {
        let subset = match self.subset {
            Subset::Linear => "linear",
            Subset::Decorator => "decorator",
        };
        format!("{}/{}/{subset}", self.dataset, self.episode)
    }

    /// The training record (no newline): user = the student system prompt, a blank line and the
    /// episode prompt without its final newline; assistant = scene analysis, `Plan:`, tree.
    pub fn training_line(&self) -> String {
        python_json(&conversation(
            student_user_text(&self.student_prompt),
            None,
            answer_text(&self.scene_analysis, &self.xml),
        ))
    }

    fn gold_line(&self, id: &str) -> String {
        python_json(&GoldLine { id, subset: self.subset, xml: &self.xml })
    }

    fn prompt_line(&self, id: &str) -> String {
        let prompt = student_user_text(&self.student_prompt);
        python_json(&PromptLine {
            id,
            subset: self.subset,
            instruction: &self.instruction,
            student_prompt: &self.student_prompt,
            prompt: &prompt,
        })
    }
}

/// Why the split file could not be read or the outputs written.
#[derive(Debug, thiserror::Error)]
pub enum PaperError {
    /// Reading the split file failed.
    #[error("{path}: {cause}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// A line is not a split record.
    #[error("{path}:{line}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// Two records of one split have the same id.
    #[error("{path}:{line}: {split} record {id} is also on line {first}")]
    Duplicate {
        /// The file.
        path: PathBuf,
        /// 1-based line of the second one.
        line: usize,
        /// Their split.
        split: String,
        /// Their id.
        id: String,
        /// 1-based line of the first one.
        first: usize,
    },
    /// The file holds no record.
    #[error("{0}: no record")]
    Empty(PathBuf),
    /// An output could not be written.
    #[error(transparent)]
    Write(#[from] FileError),
}

/// Reads a split file: every non-blank line a [`PaperRecord`], ids unique within each split.
pub fn read_paper_splits(path: &Path) -> Result<Vec<PaperRecord>, PaperError> {
    let file = std::fs::File::open(path).map_err(|source| PaperError::Read { path: path.to_owned(), cause: source })?;
    let mut records = Vec::new();
    let mut first_line: HashMap<(String, String), usize> = HashMap::new();
    for (index, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line_number = index + 1;
        let line = line.map_err(|source| PaperError::Read { path: path.to_owned(), cause: source })?;
        if line.trim().is_empty() {
            continue;
        }
        let record: PaperRecord = serde_json::from_str(&line).map_err(|e| PaperError::Invalid {
            path: path.to_owned(),
            line: line_number,
            message: e.to_string(),
        })?;
        if let Some(&first) = first_line.get(&(record.split.clone(), record.id())) {
            return Err(PaperError::Duplicate {
                path: path.to_owned(),
                line: line_number,
                id: record.id(),
                split: record.split,
                first,
            });
        }
        first_line.insert((record.split.clone(), record.id()), line_number);
        records.push(record);
    }
    if records.is_empty() {
        return Err(PaperError::Empty(path.to_owned()));
    }
    Ok(records)
}

/// One file written.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct WrittenFile {
    /// Its path.
    pub path: PathBuf,
    /// Its lines.
    pub lines: usize,
}

/// What [`write_paper_files`] wrote.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct PaperSummary {
    /// Every file, in the order written.
    pub files: Vec<WrittenFile>,
    /// Records per split and subset.
    pub records: BTreeMap<String, BTreeMap<Subset, usize>>,
}

impl std::fmt::Display for PaperSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (split, subsets) in &self.records {
            let parts: Vec<String> =
                subsets.iter().map(|(subset, n)| format!("{n} {subset:?}").to_lowercase()).collect();
            writeln!(f, "{split}: {} records ({})", subsets.values().sum::<usize>(), parts.join(", "))?;
        }
        let files: Vec<String> = self.files.iter().map(|w| format!("{} ({})", w.path.display(), w.lines)).collect();
        write!(f, "wrote {}", files.join(", "))
    }
}

/// Writes into `out` (created if needed) `<split>.jsonl` for every split, the training records
/// in file order, and for the test split [`TEST_GOLD`] and [`TEST_PROMPTS`], joined on `id`.
pub fn write_paper_files(records: &[PaperRecord], out: &Path) -> Result<PaperSummary, PaperError> {
    let mut by_split: BTreeMap<&str, Vec<&PaperRecord>> = BTreeMap::new();
    let mut summary = PaperSummary { files: Vec::new(), records: BTreeMap::new() };
    for record in records {
        by_split.entry(&record.split).or_default().push(record);
        *summary.records.entry(record.split.clone()).or_default().entry(record.subset).or_default() += 1;
    }
    let mut write = |name: String, lines: Vec<String>| -> Result<(), PaperError> {
        let path = out.join(name);
        let mut text = String::with_capacity(lines.iter().map(|l| l.len() + 1).sum());
        for line in &lines {
            text.push_str(line);
            text.push('\n');
        }
        write_atomically(&path, text.as_bytes())?;
        summary.files.push(WrittenFile { path, lines: lines.len() });
        Ok(())
    };
    for (split, records) in &by_split {
        write(format!("{split}.jsonl"), records.iter().map(|r| r.training_line()).collect())?;
    }
    if let Some(test) = by_split.get(TEST_SPLIT) {
        let ids: Vec<String> = test.iter().map(|r| r.id()).collect();
        write(TEST_GOLD.into(), test.iter().zip(&ids).map(|(r, id)| r.gold_line(id)).collect())?;
        write(TEST_PROMPTS.into(), test.iter().zip(&ids).map(|(r, id)| r.prompt_line(id)).collect())?;
    }
    Ok(summary)
}
