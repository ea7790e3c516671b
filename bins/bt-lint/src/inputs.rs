//! Reading the inputs: files, standard input, or JSON Lines records.
//!
//! Reading is split in two so that the costly half runs in parallel: [`read`] loads every source
//! and [`items`] cuts JSONL sources into their non-blank lines (cheap, in input order); [`load`]
//! then decodes one item (a JSONL record's JSON parse included) where it is judged.

use anyhow::{Context, Result};
use serde::de::{Deserialize, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
use std::borrow::Cow;
use std::io::{IsTerminal, Read};
use std::path::Path;

/// One file or standard input, read whole.
pub struct Source {
    /// The name reported (the file name, or `<stdin>`).
    name: String,
    /// The source is XML by its nature (a `.xml` file).
    is_xml: bool,
    /// The bytes, or why they could not be read.
    bytes: Result<Vec<u8>, String>,
}

/// One input before it is decoded, borrowed from its [`Source`].
pub enum Item<'a> {
    /// A whole file or standard input.
    Whole { name: &'a str, bytes: &'a [u8], is_xml: bool },
    /// One non-blank JSON Lines record; `number` is its 1-based line number in `source`.
    Line { source: &'a str, number: usize, line: &'a [u8] },
    /// A file that could not be read, with the reason.
    Unreadable(&'a str),
}

/// One text to lint.
pub struct Input<'a> {
    /// The name reported (`id`, or the file name).
    pub id: Cow<'a, str>,
    /// The raw bytes.
    pub bytes: Cow<'a, [u8]>,
    /// The input is XML by its nature (a `.xml` file, a JSONL `xml` field), not model text.
    pub is_xml: bool,
}

/// A problem with one input that does not stop the others.
pub struct InputError(pub String);

/// Reads every source; an unreadable file is kept as such, to be reported in its place.
pub fn read(files: &[std::path::PathBuf]) -> Result<Vec<Source>> {
    let stdin_only = files.is_empty() || files.iter().all(|f| f.as_os_str() == "-");
    if stdin_only {
        if std::io::stdin().is_terminal() {
            eprintln!("bt-lint: reading a tree from standard input (end with Ctrl-D; see --help)");
        }
        let mut bytes = Vec::new();
        std::io::stdin().read_to_end(&mut bytes).context("cannot read standard input")?;
        return Ok(vec![Source { name: "<stdin>".to_owned(), is_xml: false, bytes: Ok(bytes) }]);
    }
    Ok(files
        .iter()
        .map(|f| Source {
            name: f.display().to_string(),
            is_xml: f.extension().is_some_and(|e| e.eq_ignore_ascii_case("xml")),
            bytes: read_file(f),
        })
        .collect())
}

fn read_file(path: &Path) -> Result<Vec<u8>, String> {
    std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))
}

/// The inputs of `sources` in order: each source whole, or with `jsonl` each of its non-blank
/// lines (lines end at `\n` or `\r\n`, as [`str::lines`] cuts them).
pub fn items(sources: &[Source], jsonl: bool) -> Vec<Item<'_>> {
    let mut items = Vec::new();
    for source in sources {
        match (&source.bytes, jsonl) {
            (Err(e), _) => items.push(Item::Unreadable(e)),
            (Ok(bytes), false) => items.push(Item::Whole { name: &source.name, bytes, is_xml: source.is_xml }),
            (Ok(bytes), true) => {
                items.extend(
                    lines(bytes).enumerate().filter(|(_, line)| !is_blank(line)).map(|(i, line)| Item::Line {
                        source: &source.name,
                        number: i + 1,
                        line,
                    }),
                );
            }
        }
    }
    items
}

/// The lines of `bytes` as [`str::lines`] would cut the text: at `\n`, a `\r` before it dropped.
/// Cutting before UTF-8 decoding is the same as after it: a `\n` byte is never part of a
/// malformed sequence that decoding replaces.
fn lines(bytes: &[u8]) -> impl Iterator<Item = &[u8]> {
    bytes.split_inclusive(|&b| b == b'\n').map(|line| match line.strip_suffix(b"\n") {
        Some(line) => line.strip_suffix(b"\r").unwrap_or(line),
        None => line,
    })
}

/// Whether the line, decoded, is empty or only whitespace (Unicode's, as [`str::trim`] knows it).
fn is_blank(line: &[u8]) -> bool {
    match line.iter().find(|&&b| !(b.is_ascii() && char::from(b).is_whitespace())) {
        None => true,
        Some(b) if b.is_ascii() => false,
        Some(_) => String::from_utf8_lossy(line).trim().is_empty(),
    }
}

/// Decodes one item: a whole source as it is, a JSONL line parsed as `{"id","xml"}` (`id`
/// defaults to `<source>:<line>`).
pub fn load<'a>(item: &Item<'a>) -> Result<Input<'a>, InputError> {
    match *item {
        Item::Whole { name, bytes, is_xml } => {
            Ok(Input { id: Cow::Borrowed(name), bytes: Cow::Borrowed(bytes), is_xml })
        }
        Item::Unreadable(message) => Err(InputError(message.to_owned())),
        Item::Line { source, number, line } => match String::from_utf8_lossy(line) {
            Cow::Borrowed(text) => record(source, number, text),
            Cow::Owned(text) => record(source, number, &text).map(Input::into_owned),
        },
    }
}

impl Input<'_> {
    fn into_owned(self) -> Input<'static> {
        Input { id: Cow::Owned(self.id.into_owned()), bytes: Cow::Owned(self.bytes.into_owned()), is_xml: self.is_xml }
    }
}

/// One JSONL record: only the fields bt-lint reads, borrowed where the text allows.
#[derive(serde::Deserialize)]
struct Record<'a> {
    #[serde(borrow)]
    xml: Option<Field<'a>>,
    #[serde(borrow)]
    id: Option<Field<'a>>,
}

/// A field's value as bt-lint tells them apart.
enum Field<'a> {
    Text(Cow<'a, str>),
    Number(serde_json::Number),
    /// Any other value (skipped over, not kept).
    Other,
}

impl<'de: 'a, 'a> Deserialize<'de> for Field<'a> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(FieldVisitor)
    }
}

/// Reads a [`Field`] straight from the parser (no intermediate buffering of the value).
struct FieldVisitor;

impl<'de> Visitor<'de> for FieldVisitor {
    type Value = Field<'de>;

    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("any JSON value")
    }

    fn visit_borrowed_str<E>(self, v: &'de str) -> Result<Self::Value, E> {
        Ok(Field::Text(Cow::Borrowed(v)))
    }

    fn visit_str<E>(self, v: &str) -> Result<Self::Value, E> {
        Ok(Field::Text(Cow::Owned(v.to_owned())))
    }

    fn visit_string<E>(self, v: String) -> Result<Self::Value, E> {
        Ok(Field::Text(Cow::Owned(v)))
    }

    fn visit_u64<E>(self, v: u64) -> Result<Self::Value, E> {
        Ok(Field::Number(v.into()))
    }

    fn visit_i64<E>(self, v: i64) -> Result<Self::Value, E> {
        Ok(Field::Number(v.into()))
    }

    fn visit_f64<E>(self, v: f64) -> Result<Self::Value, E> {
        Ok(serde_json::Number::from_f64(v).map_or(Field::Other, Field::Number))
    }

    fn visit_bool<E>(self, _: bool) -> Result<Self::Value, E> {
        Ok(Field::Other)
    }

    fn visit_unit<E>(self) -> Result<Self::Value, E> {
        Ok(Field::Other)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        while seq.next_element::<IgnoredAny>()?.is_some() {}
        Ok(Field::Other)
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        while map.next_entry::<IgnoredAny, IgnoredAny>()?.is_some() {}
        Ok(Field::Other)
    }
}

fn record<'a>(source: &str, number: usize, line: &'a str) -> Result<Input<'a>, InputError> {
    let at = || format!("{source}:{number}");
    let record: Record<'_> =
        serde_json::from_str(line).map_err(|e| InputError(format!("{}: malformed JSON line: {e}", at())))?;
    let Some(Field::Text(xml)) = record.xml else {
        return Err(InputError(format!("{}: the line has no string field \"xml\"", at())));
    };
    let id = match record.id {
        Some(Field::Text(s)) => s,
        Some(Field::Number(n)) => Cow::Owned(n.to_string()),
        _ => Cow::Owned(at()),
    };
    let bytes = match xml {
        Cow::Borrowed(xml) => Cow::Borrowed(xml.as_bytes()),
        Cow::Owned(xml) => Cow::Owned(xml.into_bytes()),
    };
    Ok(Input { id, bytes, is_xml: true })
}
