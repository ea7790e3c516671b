//! Reading the inputs: files, standard input, or JSON Lines records.

use anyhow::{Context, Result};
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

/// Parses `{"id","xml"}` lines; `id` defaults to `<source>:<line>`.
fn records(source: &str, bytes: &[u8]) -> Vec<Result<Input, InputError>> {
    let text = String::from_utf8_lossy(bytes);
    text.lines()
        .enumerate()
        .filter(|(_, line)| !line.trim().is_empty())
        .map(|(i, line)| {
            let at = format!("{source}:{}", i + 1);
            let value: serde_json::Value =
                serde_json::from_str(line).map_err(|e| InputError(format!("{at}: malformed JSON line: {e}")))?;
            let xml = value
                .get("xml")
                .and_then(|x| x.as_str())
                .ok_or_else(|| InputError(format!("{at}: the line has no string field \"xml\"")))?;
            let id = match value.get("id") {
                Some(serde_json::Value::String(s)) => s.clone(),
                Some(serde_json::Value::Number(n)) => n.to_string(),
                _ => at,
            };
            Ok(Input { id, bytes: xml.as_bytes().to_vec(), is_xml: true })
        })
        .collect()
}
