//! Reading the inputs: files, standard input, or JSON Lines records.
//!
//! Reading is split so that the costly half runs in parallel: a [`Reader`] hands out [`Batch`]es
//! (whole files, or a block of whole lines of a JSONL source, read while the block before is
//! judged) and a batch's [`Item`]s borrow from it; [`load`] then decodes one item (a JSONL
//! record's JSON parse included) where it is judged.

use crate::jsonl;
use anyhow::{Context, Result};
use std::borrow::Cow;
use std::io::{IsTerminal, Read};
use std::path::{Path, PathBuf};

/// The bytes of JSON Lines a [`Batch`] holds (whole lines, so a little more where a line crosses).
const BLOCK: usize = 1 << 19;

/// Hands out the inputs in order, one [`Batch`] at a time.
pub struct Reader {
    /// The sources not opened yet, in order.
    pending: std::vec::IntoIter<Origin>,
    /// Read JSON Lines (a block at a time) rather than whole files.
    jsonl: bool,
    /// The JSONL source being read.
    open: Option<Lines>,
}

/// Where a source's bytes come from.
enum Origin {
    Stdin,
    File(PathBuf),
}

/// A JSONL source being read a block at a time.
struct Lines {
    name: String,
    stream: Box<dyn Read + Send>,
    /// Lines handed out so far.
    lines_before: usize,
    /// The start of a line that the last block cut.
    carry: Vec<u8>,
}

/// Consecutive inputs, owned.
pub enum Batch {
    /// Whole sources (without `--jsonl`).
    Whole(Vec<Source>),
    /// A block of whole lines of one JSONL source; `lines_before` lines of it came before.
    Lines { source: String, lines_before: usize, block: Vec<u8> },
    /// A source that could not be read, with the reason.
    Unreadable(String),
}

/// One file or standard input, read whole.
pub struct Source {
    /// The name reported (the file name, or `<stdin>`).
    name: String,
    /// The source is XML by its nature (a `.xml` file).
    is_xml: bool,
    /// The bytes, or why they could not be read.
    bytes: Result<Vec<u8>, String>,
}

/// One input before it is decoded, borrowed from its [`Batch`].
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
    /// The text.
    pub content: Content<'a>,
    /// The input is XML by its nature (a `.xml` file, a JSONL `xml` field), not model text.
    pub is_xml: bool,
}

/// An input's text: a JSONL field (a string), or a whole source (bytes, maybe not UTF-8).
pub enum Content<'a> {
    /// Text known to be UTF-8.
    Text(Cow<'a, str>),
    /// Bytes as read.
    Bytes(&'a [u8]),
}

impl Content<'_> {
    /// The raw bytes.
    pub fn bytes(&self) -> &[u8] {
        match self {
            Content::Text(text) => text.as_bytes(),
            Content::Bytes(bytes) => bytes,
        }
    }

    /// The text, when it is UTF-8.
    pub fn text(&self) -> Result<&str, std::str::Utf8Error> {
        match self {
            Content::Text(text) => Ok(text),
            Content::Bytes(bytes) => std::str::from_utf8(bytes),
        }
    }
}

/// A problem with one input that does not stop the others.
pub struct InputError(pub String);

impl Reader {
    /// A reader of `files` (`-` or none: standard input), as JSON Lines with `jsonl`.
    pub fn new(files: &[PathBuf], jsonl: bool) -> Self {
        let stdin_only = files.is_empty() || files.iter().all(|f| f.as_os_str() == "-");
        let origins = if stdin_only {
            if std::io::stdin().is_terminal() {
                eprintln!("bt-lint: reading a tree from standard input (end with Ctrl-D; see --help)");
            }
            vec![Origin::Stdin]
        } else {
            files.iter().cloned().map(Origin::File).collect()
        };
        Self { pending: origins.into_iter(), jsonl, open: None }
    }

    /// The next inputs, `None` after the last; `spare` is a spent block to read into. Without
    /// `--jsonl` every file is read at once; a JSONL source whose reading fails part way has
    /// its lines before the failure judged and the failure reported after them.
    pub fn next_batch(&mut self, spare: Vec<u8>) -> Result<Option<Batch>> {
        if !self.jsonl {
            let sources: Vec<Source> = self.pending.by_ref().map(read_whole).collect::<Result<_>>()?;
            return Ok((!sources.is_empty()).then_some(Batch::Whole(sources)));
        }
        let mut block = spare;
        loop {
            if let Some(lines) = &mut self.open {
                match lines.next_block(&mut block) {
                    Ok(true) => {
                        let lines_before = lines.lines_before;
                        lines.lines_before += memchr::memchr_iter(b'\n', &block).count();
                        return Ok(Some(Batch::Lines { source: lines.name.clone(), lines_before, block }));
                    }
                    Ok(false) => self.open = None,
                    Err(e) => {
                        let name = std::mem::take(&mut lines.name);
                        self.open = None;
                        if name == "<stdin>" {
                            return Err(e).context("cannot read standard input");
                        }
                        return Ok(Some(Batch::Unreadable(format!("cannot read {name}: {e}"))));
                    }
                }
            }
            let (name, stream): (String, Box<dyn Read + Send>) = match self.pending.next() {
                None => return Ok(None),
                Some(Origin::Stdin) => ("<stdin>".to_owned(), Box::new(std::io::stdin())),
                Some(Origin::File(path)) => match std::fs::File::open(&path) {
                    Ok(file) => (path.display().to_string(), Box::new(file)),
                    Err(e) => return Ok(Some(Batch::Unreadable(format!("cannot read {}: {e}", path.display())))),
                },
            };
            self.open = Some(Lines { name, stream, lines_before: 0, carry: Vec::new() });
        }
    }
}

impl Lines {
    /// Fills `block` with the next whole lines (at least [`BLOCK`] bytes unless the source
    /// ends); `false` when nothing is left.
    fn next_block(&mut self, block: &mut Vec<u8>) -> std::io::Result<bool> {
        block.clear();
        block.append(&mut self.carry);
        loop {
            let want = BLOCK.saturating_sub(block.len()).max(BLOCK / 4);
            block.reserve(want);
            let read = (&mut self.stream).take(want as u64).read_to_end(block)?;
            if read == 0 {
                return Ok(!block.is_empty());
            }
            if block.len() >= BLOCK
                && let Some(end) = memchr::memrchr(b'\n', block)
            {
                self.carry.extend_from_slice(&block[end + 1..]);
                block.truncate(end + 1);
                return Ok(true);
            }
        }
    }
}

/// A whole source (standard input or a file); a file that cannot be read is kept as such.
fn read_whole(origin: Origin) -> Result<Source> {
    Ok(match origin {
        Origin::Stdin => {
            let mut bytes = Vec::new();
            std::io::stdin().read_to_end(&mut bytes).context("cannot read standard input")?;
            Source { name: "<stdin>".to_owned(), is_xml: false, bytes: Ok(bytes) }
        }
        Origin::File(path) => Source {
            name: path.display().to_string(),
            is_xml: path.extension().is_some_and(|e| e.eq_ignore_ascii_case("xml")),
            bytes: read_file(&path),
        },
    })
}

fn read_file(path: &Path) -> Result<Vec<u8>, String> {
    std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))
}

impl Batch {
    /// The inputs of the batch in order: each source whole, or each non-blank line of the block
    /// (lines end at `\n` or `\r\n`, as [`str::lines`] cuts them).
    pub fn items(&self) -> Vec<Item<'_>> {
        match self {
            Batch::Whole(sources) => sources
                .iter()
                .map(|source| match &source.bytes {
                    Ok(bytes) => Item::Whole { name: &source.name, bytes, is_xml: source.is_xml },
                    Err(e) => Item::Unreadable(e),
                })
                .collect(),
            Batch::Lines { source, lines_before, block } => lines(block)
                .enumerate()
                .filter(|(_, line)| !is_blank(line))
                .map(|(i, line)| Item::Line { source, number: lines_before + i + 1, line })
                .collect(),
            Batch::Unreadable(e) => vec![Item::Unreadable(e)],
        }
    }

    /// The block's buffer, to read the next block into.
    pub fn into_spare(self) -> Vec<u8> {
        match self {
            Batch::Lines { block, .. } => block,
            _ => Vec::new(),
        }
    }
}

/// The lines of `bytes` as [`str::lines`] would cut the text: at `\n`, a `\r` before it dropped.
/// Cutting before UTF-8 decoding is the same as after it: a `\n` byte is never part of a
/// malformed sequence that decoding replaces.
fn lines(bytes: &[u8]) -> impl Iterator<Item = &[u8]> {
    let ends = memchr::memchr_iter(b'\n', bytes).map(Some).chain([None]);
    let mut start = 0;
    ends.filter_map(move |end| {
        let line = match end {
            Some(end) => {
                let line = &bytes[start..end];
                start = end + 1;
                line.strip_suffix(b"\r").unwrap_or(line)
            }
            None if start < bytes.len() => &bytes[start..],
            None => return None,
        };
        Some(line)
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
            Ok(Input { id: Cow::Borrowed(name), content: Content::Bytes(bytes), is_xml })
        }
        Item::Unreadable(message) => Err(InputError(message.to_owned())),
        Item::Line { source, number, line } => match std::str::from_utf8(line) {
            Ok(text) => record(source, number, text),
            Err(_) => record(source, number, &String::from_utf8_lossy(line)).map(Input::into_owned),
        },
    }
}

/// A JSONL record as an input; `id` defaults to `<source>:<number>`.
fn record<'a>(source: &str, number: usize, line: &'a str) -> Result<Input<'a>, InputError> {
    let at = || format!("{source}:{number}");
    match jsonl::record(line) {
        Ok(jsonl::RecordFields { id, xml }) => {
            Ok(Input { id: id.unwrap_or_else(|| Cow::Owned(at())), content: Content::Text(xml), is_xml: true })
        }
        Err(jsonl::RecordError::Malformed(e)) => Err(InputError(format!("{}: malformed JSON line: {e}", at()))),
        Err(jsonl::RecordError::NoXml) => Err(InputError(format!("{}: the line has no string field \"xml\"", at()))),
    }
}

impl Input<'_> {
    fn into_owned(self) -> Input<'static> {
        let content = match self.content {
            Content::Text(text) => Content::Text(Cow::Owned(text.into_owned())),
            Content::Bytes(bytes) => Content::Text(Cow::Owned(String::from_utf8_lossy(bytes).into_owned())),
        };
        Input { id: Cow::Owned(self.id.into_owned()), content, is_xml: self.is_xml }
    }
}
