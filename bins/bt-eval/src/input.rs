//! JSON Lines records, field aliases, and the record of skipped lines.

use anyhow::Result;
use serde_json::{Map, Value, json};

/// A JSON Lines record: the object, or why the line is not one.
pub type Record = Result<Map<String, Value>, String>;

/// The non-blank lines of `text` as (1-based line number, record).
pub fn records(text: &str) -> impl Iterator<Item = (usize, Record)> + '_ {
    text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()).map(|(i, line)| {
        let record = match serde_json::from_str::<Value>(line) {
            Ok(Value::Object(map)) => Ok(map),
            Ok(_) => Err("not a JSON object".to_owned()),
            Err(e) => Err(format!("malformed JSON: {e}")),
        };
        (i + 1, record)
    })
}

/// A field looked up under its aliases.
pub enum Field<'a> {
    /// None of the names is present.
    Absent,
    /// Present and `null`.
    Null(&'static str),
    /// A string.
    Text(&'a str),
}

/// The first of `names` present in `record`; a present value that is neither a string nor null
/// is an error naming the field.
pub fn text_field<'a>(record: &'a Map<String, Value>, names: &[&'static str]) -> Result<Field<'a>, String> {
    for &name in names {
        match record.get(name) {
            None => continue,
            Some(Value::Null) => return Ok(Field::Null(name)),
            Some(Value::String(s)) => return Ok(Field::Text(s)),
            Some(_) => return Err(format!("`{name}` is not a string")),
        }
    }
    Ok(Field::Absent)
}

/// An identifier: a string, or a number written as one.
pub fn id_field(record: &Map<String, Value>, name: &str) -> Result<String, String> {
    match record.get(name) {
        Some(Value::String(s)) if !s.trim().is_empty() => Ok(s.clone()),
        Some(Value::Number(n)) => Ok(n.to_string()),
        Some(Value::String(_)) => Err(format!("`{name}` is empty")),
        Some(Value::Null) | None => Err(format!("no `{name}`")),
        Some(_) => Err(format!("`{name}` is not a string or a number")),
    }
}

/// A number of seconds under one of `names`, if any is a number.
pub fn seconds(record: &Map<String, Value>, names: &[&str]) -> Option<f64> {
    names.iter().find_map(|n| record.get(*n).and_then(Value::as_f64)).filter(|t| t.is_finite() && *t >= 0.0)
}

/// Lines left out of the tables, and warnings, reported on standard error as they come.
#[derive(Debug, Default)]
pub struct Issues {
    quiet: bool,
    skipped: Vec<(String, usize, String)>,
}

impl Issues {
    /// A record that prints unless `quiet`.
    pub fn new(quiet: bool) -> Issues {
        Issues { quiet, skipped: Vec::new() }
    }

    /// Line `line` of `file` is left out because of `message`.
    pub fn skip(&mut self, file: &str, line: usize, message: impl Into<String>) {
        let message = message.into();
        if !self.quiet {
            eprintln!("bt-eval: warning: {file}:{line}: {message}; skipped");
        }
        self.skipped.push((file.to_owned(), line, message));
    }

    /// Something worth knowing that does not leave a line out.
    pub fn warn(&self, file: &str, line: usize, message: impl AsRef<str>) {
        if !self.quiet {
            eprintln!("bt-eval: warning: {file}:{line}: {}", message.as_ref());
        }
    }

    /// How many lines were skipped.
    pub fn skipped(&self) -> usize {
        self.skipped.len()
    }

    /// The skipped lines as JSON.
    pub fn to_json(&self) -> Value {
        Value::Array(
            self.skipped
                .iter()
                .map(|(file, line, message)| json!({"file": file, "line": line, "message": message}))
                .collect(),
        )
    }

    /// The closing line on standard error.
    pub fn summary(&self, scored: usize, what: &str) {
        if self.skipped.is_empty() {
            eprintln!("bt-eval: {scored} {what} scored");
        } else {
            eprintln!("bt-eval: {scored} {what} scored, {} input line(s) skipped (named above)", self.skipped.len());
        }
    }

    /// A note for the tables, when lines were skipped.
    pub fn note(&self) -> Option<String> {
        (!self.skipped.is_empty()).then(|| {
            format!(
                "{} input line(s) were skipped and are not in these numbers (see standard error).",
                self.skipped.len()
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_keep_line_numbers() {
        let text = "{\"id\": 1}\n\n[1]\n{oops\n{\"id\": \"b\"}\n";
        let got: Vec<(usize, bool)> = records(text).map(|(n, r)| (n, r.is_ok())).collect();
        assert_eq!(got, [(1, true), (3, false), (4, false), (5, true)]);
    }

    #[test]
    fn fields_and_aliases() {
        let Value::Object(r) = json!({"id": 7, "vlm_output": null, "bt_xml": "<root/>", "n": 3, "time": 1.5}) else {
            unreachable!()
        };
        assert_eq!(id_field(&r, "id").as_deref(), Ok("7"));
        assert!(matches!(text_field(&r, &["output", "vlm_output"]), Ok(Field::Null("vlm_output"))));
        assert!(matches!(text_field(&r, &["xml", "bt_xml"]), Ok(Field::Text("<root/>"))));
        assert!(matches!(text_field(&r, &["nothing"]), Ok(Field::Absent)));
        assert!(text_field(&r, &["n"]).is_err());
        assert_eq!(seconds(&r, &["seconds", "time"]), Some(1.5));
        assert_eq!(id_field(&r, "missing"), Err("no `missing`".to_owned()));
    }
}
