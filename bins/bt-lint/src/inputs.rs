//! Reading the inputs: files, standard input, or JSON Lines records.

use anyhow::{Context, Result};
use rayon::prelude::*;
use serde::Deserialize;
use std::borrow::Cow;
use std::io::{IsTerminal, Read};
use std::path::Path;

/// One text to lint.
pub struct Input {
    /// The name reported (`id`, or the file name).
    pub id: String,
    /// The raw bytes.
    pub bytes: Vec<u8>,
    /// The input is XML by its nature (a `.xml` file, a JSONL `xml` field), not model text.
    pub is_xml: bool,
}

/// A problem with one input that does not stop the others.
pub struct InputError(pub String);

/// Reads every input; unreadable files and malformed JSONL lines come back as errors in order.
pub fn read(files: &[std::path::PathBuf], jsonl: bool) -> Result<Vec<Result<Input, InputError>>> {
    let mut inputs = Vec::new();
    let stdin_only = files.is_empty() || files.iter().all(|f| f.as_os_str() == "-");
    let sources: Vec<(String, bool, Result<Vec<u8>, String>)> = if stdin_only {
        if std::io::stdin().is_terminal() {
            eprintln!("bt-lint: reading a tree from standard input (end with Ctrl-D; see --help)");
        }
        let mut bytes = Vec::new();
        std::io::stdin().read_to_end(&mut bytes).context("cannot read standard input")?;
        vec![("<stdin>".to_owned(), false, Ok(bytes))]
    } else {
        files
            .iter()
            .map(|f| {
                (f.display().to_string(), f.extension().is_some_and(|e| e.eq_ignore_ascii_case("xml")), read_file(f))
            })
            .collect()
    };
    for (name, is_xml, bytes) in sources {
        match (bytes, jsonl) {
            (Err(e), _) => inputs.push(Err(InputError(e))),
            (Ok(bytes), false) => inputs.push(Ok(Input { id: name, bytes, is_xml })),
            (Ok(bytes), true) => inputs.extend(records(&name, &bytes)),
        }
    }
    Ok(inputs)
}

fn read_file(path: &Path) -> Result<Vec<u8>, String> {
    std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))
}

/// Parses `{"id","xml"}` lines (in parallel; order kept); `id` defaults to `<source>:<line>`.
fn records(source: &str, bytes: &[u8]) -> Vec<Result<Input, InputError>> {
    let text = String::from_utf8_lossy(bytes);
    let lines: Vec<(usize, &str)> = text.lines().enumerate().filter(|(_, line)| !line.trim().is_empty()).collect();
    lines.into_par_iter().map(|(i, line)| record(&format!("{source}:{}", i + 1), line)).collect()
}

/// One JSONL record: only the fields bt-lint reads, borrowed where the text allows.
#[derive(Deserialize)]
struct Record<'a> {
    #[serde(borrow)]
    xml: Option<Field<'a>>,
    #[serde(borrow)]
    id: Option<Field<'a>>,
}

/// A field's value as bt-lint tells them apart.
#[derive(Deserialize)]
#[serde(untagged)]
enum Field<'a> {
    Text(#[serde(borrow)] Cow<'a, str>),
    Number(serde_json::Number),
    Other(serde::de::IgnoredAny),
}

fn record(at: &str, line: &str) -> Result<Input, InputError> {
    let record: Record<'_> =
        serde_json::from_str(line).map_err(|e| InputError(format!("{at}: malformed JSON line: {e}")))?;
    let Some(Field::Text(xml)) = record.xml else {
        return Err(InputError(format!("{at}: the line has no string field \"xml\"")));
    };
    let id = match record.id {
        Some(Field::Text(s)) => s.into_owned(),
        Some(Field::Number(n)) => n.to_string(),
        _ => at.to_owned(),
    };
    Ok(Input { id, bytes: xml.into_owned().into_bytes(), is_xml: true })
}
