//! A parser that accepts exactly what tinyxml2 11 (vendored in BehaviorTree.CPP 4.8.2) accepts.
//!
//! It is iterative (an explicit stack of open elements), so no input can overflow the call stack,
//! and it stops at [`MAX_ELEMENT_DEPTH`] as tinyxml2 does.

use super::entities::decode;
use super::simple;
use super::store::{AttributeEntry, Entry, EntryKind, Span32};
use super::{XmlDocument, XmlError, XmlErrorKind};
use crate::span::Span;
use std::borrow::Cow;
use std::collections::HashSet;

/// tinyxml2's `TINYXML2_MAX_ELEMENT_DEPTH`: the parse fails when its nesting counter (the document
/// counts one, each open element one more) reaches this value.
pub const MAX_ELEMENT_DEPTH: usize = 500;

/// About how many bytes of input a node (or an attribute) takes in a typical tree: the arrays
/// start with room for that many, so that most documents are read without growing them.
const BYTES_PER_NODE: usize = 32;

/// The longest input parsed, in bytes (4 GiB - 1): spans are stored as 32-bit offsets.
pub const MAX_INPUT_LEN: usize = u32::MAX as usize;

/// Parses `text` as tinyxml2 does. Parsing stops at the first NUL byte, as tinyxml2 reads a C string.
pub fn parse(text: &str) -> Result<XmlDocument<'_>, XmlError> {
    check_len(text.len())?;
    let parsed_len = memchr::memchr(0, text.as_bytes()).unwrap_or(text.len());
    let mut parser = Parser {
        src: &text[..parsed_len],
        pos: 0,
        simple: parsed_len == text.len(),
        entries: Vec::with_capacity(parsed_len / BYTES_PER_NODE),
        attributes: Vec::with_capacity(parsed_len / BYTES_PER_NODE),
        decoded: String::new(),
        roots: 0,
    };
    parser.document()?;
    let simple_subset = parser.simple && parser.roots == 1;
    Ok(XmlDocument {
        source: Cow::Borrowed(parser.src),
        entries: parser.entries,
        attributes: parser.attributes,
        decoded: parser.decoded,
        parsed_len,
        simple_subset,
    })
}

/// Refuses an input too long for 32-bit spans.
fn check_len(len: usize) -> Result<(), XmlError> {
    if len > MAX_INPUT_LEN {
        return Err(error(
            XmlErrorKind::InputTooLarge,
            format!("the input is {len} bytes, more than the {MAX_INPUT_LEN} bytes a document may have"),
            Span::point(0),
        ));
    }
    Ok(())
}

struct Parser<'a> {
    src: &'a str,
    pos: usize,
    /// Everything read so far is in the simple subset of XML 1.0 (see [`simple`]).
    simple: bool,
    /// The document's nodes so far.
    entries: Vec<Entry>,
    /// The document's attributes so far.
    attributes: Vec<AttributeEntry>,
    /// Values and text that decoding changed.
    decoded: String,
    /// Top-level elements so far.
    roots: usize,
}

/// How a tag ended.
#[derive(PartialEq)]
enum Closing {
    /// `<x …>`: content follows.
    Open,
    /// `<x …/>`.
    Closed,
    /// `</x>`.
    EndTag,
}

/// A tag just read: its span and its name's.
struct Tag {
    span: Span,
    name: Span32,
}

fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\n' | b'\r' | 0x0b | 0x0c)
}

const fn is_name_start(b: u8) -> bool {
    b >= 0x80 || b.is_ascii_alphabetic() || b == b':' || b == b'_'
}

const fn is_name_char(b: u8) -> bool {
    is_name_start(b) || b.is_ascii_digit() || b == b'.' || b == b'-'
}

/// [`is_name_char`] by byte, for the scan over a name.
static NAME_CHARS: [bool; 256] = {
    let mut table = [false; 256];
    let mut b = 0;
    while b < 256 {
        table[b] = is_name_char(b as u8);
        b += 1;
    }
    table
};

/// The first occurrence of `needle` in `haystack`: memchr on its first byte, then a comparison
/// (cheaper than building a substring searcher for the short terminators used here).
pub(crate) fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    let (&first, tail) = needle.split_first()?;
    let mut from = 0;
    loop {
        let at = from + memchr::memchr(first, &haystack[from..])?;
        if haystack[at + 1..].starts_with(tail) {
            return Some(at);
        }
        from = at + 1;
    }
}

fn error(kind: XmlErrorKind, message: impl Into<String>, span: Span) -> XmlError {
    XmlError { kind, message: message.into(), span }
}

impl<'a> Parser<'a> {
    fn rest(&self) -> &'a str {
        &self.src[self.pos..]
    }

    fn peek(&self) -> Option<u8> {
        self.src.as_bytes().get(self.pos).copied()
    }

    fn skip_space(&mut self) {
        while let Some(b) = self.peek().filter(|&b| is_space(b)) {
            // Vertical tab and form feed are spaces to tinyxml2 but not characters of XML.
            self.simple &= b != 0x0b && b != 0x0c;
            self.pos += 1;
        }
    }

    /// Moves past the next `terminator`, returning the text before it.
    fn until(&mut self, terminator: &str) -> Option<&'a str> {
        let rest = self.rest();
        let found = find(rest.as_bytes(), terminator.as_bytes())?;
        let text = &rest[..found];
        self.pos += found + terminator.len();
        Some(text)
    }

    fn name(&mut self) -> &'a str {
        let start = self.pos;
        let bytes = &self.src.as_bytes()[start..];
        if bytes.first().is_some_and(|&b| is_name_start(b)) {
            let tail = &bytes[1..];
            self.pos += 1 + tail.iter().position(|&b| !NAME_CHARS[usize::from(b)]).unwrap_or(tail.len());
        }
        // Names end on ASCII bytes or at the end, so this is a char boundary.
        &self.src[start..self.pos]
    }

    /// The tag name of the element stored at `index`.
    fn element_name(&self, index: u32) -> &'a str {
        self.entries[index as usize].name.of(self.src)
    }

    /// Stores a node that has no children.
    fn push(&mut self, kind: EntryKind, span: Span, name: Span32) -> u32 {
        let index = self.entries.len() as u32;
        self.entries.push(Entry {
            span: Span32::new(span.start, span.end),
            name,
            first_attribute: self.attributes.len() as u32,
            end: index + 1,
            kind,
        });
        index
    }

    /// Where the text `raw` (a slice of the input) is found after decoding: in the input when
    /// decoding leaves it as it is, otherwise in the side buffer.
    /// `decode` appends the decoded text to the buffer and says so, or leaves it and says not.
    fn decoded(&mut self, raw: &str, decode: impl FnOnce(&str, &mut String) -> bool) -> Result<Span32, Span32> {
        let start = self.decoded.len();
        if !decode(raw, &mut self.decoded) || self.decoded[start..] == *raw {
            self.decoded.truncate(start);
            Ok(self.span_of(raw))
        } else {
            Err(Span32::new(start, self.decoded.len()))
        }
    }

    /// The span of `part`, a slice of the input.
    fn span_of(&self, part: &str) -> Span32 {
        let start = part.as_ptr() as usize - self.src.as_ptr() as usize;
        Span32::new(start, start + part.len())
    }

    /// Stores a text node whose text as written is `raw`.
    fn push_text(&mut self, span: Span, raw: &str, decode: impl FnOnce(&str, &mut String) -> bool) {
        match self.decoded(raw, decode) {
            Ok(name) => self.push(EntryKind::Text, span, name),
            Err(name) => self.push(EntryKind::DecodedText, span, name),
        };
    }

    fn document(&mut self) -> Result<(), XmlError> {
        self.skip_space();
        if self.rest().starts_with('\u{feff}') {
            self.pos += '\u{feff}'.len_utf8();
            self.simple = false;
        }
        if self.pos == self.src.len() {
            return Err(error(XmlErrorKind::EmptyDocument, "the document is empty", Span::point(0)));
        }
        // The open elements, innermost last.
        let mut open: Vec<u32> = Vec::new();
        // The kinds of the first and the last top-level node so far.
        let mut top: Option<(EntryKind, EntryKind)> = None;
        loop {
            let before_space = self.pos;
            self.skip_space();
            let start = self.pos;
            if start == self.src.len() {
                if let Some(&innermost) = open.last() {
                    return Err(error(
                        XmlErrorKind::Parsing,
                        format!("element <{}> is never closed", self.element_name(innermost)),
                        self.entries[innermost as usize].span.get(),
                    ));
                }
                return Ok(());
            }
            let rest = self.rest();
            let kind = if rest.starts_with("<?") {
                self.pos += 2;
                let body = self.until("?>").ok_or_else(|| {
                    error(XmlErrorKind::ParsingDeclaration, "unterminated XML declaration", Span::point(start))
                })?;
                // A plain `<?xml version="1.0"?>` at the very start is well-formed XML.
                self.simple &= start == 0 && simple::declaration(body.as_bytes());
                let well_located =
                    open.is_empty() && top.is_none_or(|(first, last)| first == EntryKind::Declaration && last == first);
                let span = Span::new(start, self.pos);
                if !well_located {
                    return Err(error(
                        XmlErrorKind::ParsingDeclaration,
                        "an XML declaration may only come before everything else",
                        span,
                    ));
                }
                self.push(EntryKind::Declaration, span, Span32::new(start, start));
                EntryKind::Declaration
            } else if rest.starts_with("<!--") {
                self.pos += 4;
                let text = self
                    .until("-->")
                    .ok_or_else(|| error(XmlErrorKind::ParsingComment, "unterminated comment", Span::point(start)))?;
                self.simple &= simple::comment(text.as_bytes());
                let name = self.span_of(text);
                self.push(EntryKind::Comment, Span::new(start, self.pos), name);
                EntryKind::Comment
            } else if rest.starts_with("<![CDATA[") {
                self.simple = false;
                self.pos += 9;
                let text = self.until("]]>").ok_or_else(|| {
                    error(XmlErrorKind::ParsingCData, "unterminated CDATA section", Span::point(start))
                })?;
                self.push_text(Span::new(start, self.pos), text, |raw, out| {
                    let crlf = raw.contains("\r\n");
                    if crlf {
                        out.push_str(&raw.replace("\r\n", "\n"));
                    }
                    crlf
                });
                EntryKind::Text
            } else if rest.starts_with("<!") {
                self.simple = false;
                self.pos += 2;
                self.until(">").ok_or_else(|| {
                    error(XmlErrorKind::ParsingUnknown, "unterminated <!…> construct", Span::point(start))
                })?;
                self.push(EntryKind::Unknown, Span::new(start, self.pos), Span32::new(start, start));
                EntryKind::Unknown
            } else if rest.starts_with('<') {
                let first_attribute = self.attributes.len();
                let (tag, closing) = self.tag(start)?;
                match closing {
                    Closing::EndTag => {
                        // An end tag's attributes belong to no element.
                        self.attributes.truncate(first_attribute);
                        // A stray end tag at document level ends the parse without an error.
                        let Some(finished) = open.pop() else {
                            self.simple = false;
                            return Ok(());
                        };
                        let (open_name, name) = (self.element_name(finished), tag.name.of(self.src));
                        if open_name != name {
                            return Err(error(
                                XmlErrorKind::MismatchedElement,
                                format!("</{name}> does not close <{open_name}>"),
                                tag.span,
                            ));
                        }
                        self.entries[finished as usize].end = self.entries.len() as u32;
                        if !open.is_empty() {
                            continue;
                        }
                        self.roots += 1;
                        EntryKind::Element
                    }
                    Closing::Closed => {
                        if !open.is_empty() {
                            continue;
                        }
                        self.roots += 1;
                        EntryKind::Element
                    }
                    Closing::Open if self.pos == self.src.len() => {
                        return Err(error(
                            XmlErrorKind::MismatchedElement,
                            format!("element <{}> is never closed", tag.name.of(self.src)),
                            tag.span,
                        ));
                    }
                    Closing::Open => {
                        open.push(self.entries.len() as u32 - 1);
                        if open.len() + 1 >= MAX_ELEMENT_DEPTH {
                            return Err(error(
                                XmlErrorKind::ElementDepthExceeded,
                                format!("elements are nested {} deep", open.len()),
                                tag.span,
                            ));
                        }
                        continue;
                    }
                }
            } else {
                // Text runs to the next '<'; with none left, tinyxml2 fails.
                let Some(lt) = memchr::memchr(b'<', rest.as_bytes()) else {
                    return Err(error(
                        XmlErrorKind::ParsingText,
                        "text after the last element",
                        Span::new(start, self.src.len()),
                    ));
                };
                self.pos += lt;
                let raw = &self.src[before_space..self.pos];
                // Outside the root only whitespace is allowed, and whitespace makes no text node.
                self.simple &= !open.is_empty() && simple::text(raw.as_bytes());
                self.push_text(Span::new(before_space, self.pos), raw, decode);
                EntryKind::Text
            };
            if open.is_empty() {
                top = Some((top.map_or(kind, |(first, _)| first), kind));
            }
        }
    }

    /// Parses a start, empty or end tag beginning at `start` (the `<`). A start or empty tag is
    /// stored as an element with its attributes; an end tag's attributes are stored too (for the
    /// duplicate check) and are the caller's to drop.
    fn tag(&mut self, start: usize) -> Result<(Tag, Closing), XmlError> {
        self.pos += 1;
        self.skip_space();
        self.simple &= self.pos == start + 1;
        let mut closing = Closing::Open;
        if self.peek() == Some(b'/') {
            closing = Closing::EndTag;
            self.pos += 1;
        }
        let name_start = self.pos;
        let name = self.name();
        if name.is_empty() {
            return Err(error(XmlErrorKind::Parsing, "expected an element name after '<'", Span::point(start)));
        }
        self.simple &= simple::name(name);
        let first_attribute = self.attributes.len();
        let mut seen = SeenNames::default();
        loop {
            let before_space = self.pos;
            self.skip_space();
            match self.peek() {
                None => {
                    return Err(error(
                        XmlErrorKind::ParsingElement,
                        format!("the tag <{name}> is not closed"),
                        Span::new(start, self.pos),
                    ));
                }
                Some(b) if is_name_start(b) => {
                    // XML wants whitespace before every attribute; end tags take none.
                    self.simple &= self.pos > before_space && closing == Closing::Open;
                    let at = self.pos;
                    let attribute = self.attribute().ok_or_else(|| {
                        error(
                            XmlErrorKind::ParsingAttribute,
                            format!("malformed attribute in <{name}>"),
                            Span::point(at),
                        )
                    })?;
                    let attribute_name = attribute.name.of(self.src);
                    if !seen.insert(attribute_name, &self.attributes[first_attribute..], self.src) {
                        return Err(error(
                            XmlErrorKind::ParsingAttribute,
                            format!("duplicate attribute '{attribute_name}' in <{name}>"),
                            attribute.name.get(),
                        ));
                    }
                    self.attributes.push(attribute);
                }
                Some(b'>') => {
                    self.pos += 1;
                    break;
                }
                Some(b'/') if self.rest().starts_with("/>") => {
                    self.pos += 2;
                    self.simple &= closing == Closing::Open;
                    closing = Closing::Closed;
                    break;
                }
                Some(_) => {
                    return Err(error(
                        XmlErrorKind::ParsingElement,
                        format!("unexpected character in <{name}>"),
                        Span::point(self.pos),
                    ));
                }
            }
        }
        let tag = Tag { span: Span::new(start, self.pos), name: Span32::new(name_start, name_start + name.len()) };
        if closing != Closing::EndTag {
            let index = self.entries.len();
            self.entries.push(Entry {
                span: Span32::new(start, self.pos),
                name: tag.name,
                first_attribute: first_attribute as u32,
                end: index as u32 + 1,
                kind: EntryKind::Element,
            });
        }
        Ok((tag, closing))
    }

    /// `name = "value"` or `name='value'`; `None` when malformed (the position is then meaningless).
    fn attribute(&mut self) -> Option<AttributeEntry> {
        let name_start = self.pos;
        let name = self.name();
        let name_span = Span32::new(name_start, self.pos);
        self.skip_space();
        if self.peek()? != b'=' {
            return None;
        }
        self.pos += 1;
        self.skip_space();
        let quote = self.peek().filter(|&q| q == b'"' || q == b'\'')?;
        self.pos += 1;
        let raw = self.until(if quote == b'"' { "\"" } else { "'" })?;
        self.simple &= simple::name(name) && !raw.contains('<') && simple::text(raw.as_bytes());
        let (value, decoded) = match self.decoded(raw, decode) {
            Ok(value) => (value, None),
            Err(decoded) => (self.span_of(raw), Some(decoded)),
        };
        Some(AttributeEntry::new(name_span, value, decoded))
    }
}

/// The attribute names of one start tag, for tinyxml2's duplicate check in linear time: a scan of
/// the earlier attributes while there are few, a hash set once a tag has many (see docs/limits.md).
/// The set uses std's randomly keyed hasher: names are the input's, and a fixed hash could be
/// made to collide.
/// The set is made only for such a tag (making one reads the thread's random keys).
#[derive(Default)]
struct SeenNames<'a> {
    many: Option<HashSet<&'a str>>,
}

/// Attributes a start tag may have before duplicates are looked up in a hash set.
const SCANNED_ATTRIBUTES: usize = 16;

impl<'a> SeenNames<'a> {
    /// Records `name`; `false` when one of `earlier` (spans into `src`) already has it.
    fn insert(&mut self, name: &'a str, earlier: &[AttributeEntry], src: &'a str) -> bool {
        if earlier.len() < SCANNED_ATTRIBUTES {
            return !earlier.iter().any(|a| a.name.of(src) == name);
        }
        let many = self.many.get_or_insert_with(|| earlier.iter().map(|a| a.name.of(src)).collect());
        many.insert(name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::xml::XmlNode;

    fn kind(text: &str) -> Option<XmlErrorKind> {
        parse(text).err().map(|e| e.kind)
    }

    #[test]
    fn reads_elements_attributes_and_comments_with_spans() {
        let text = "<root a=\"1\" b='x &amp; y'>\n  <!-- hi -->\n  <A/>\n</root>";
        let doc = parse(text).unwrap();
        let root = doc.root_element().unwrap();
        assert_eq!(root.name, "root");
        assert_eq!(root.attribute("b"), Some("x & y"));
        let b = root.attributes().nth(1).unwrap();
        assert_eq!(&text[b.value_span.start..b.value_span.end], "x &amp; y");
        assert_eq!(&text[root.span.start..root.span.end], "<root a=\"1\" b='x &amp; y'>");
        let comments: Vec<_> = root
            .children()
            .filter_map(|n| match n {
                XmlNode::Comment { text, .. } => Some(text),
                _ => None,
            })
            .collect();
        assert_eq!(comments, [" hi "]);
        assert_eq!(root.child_elements().map(|e| e.name).collect::<Vec<_>>(), ["A"]);
    }

    #[test]
    fn tinyxml2_leniencies_are_accepted() {
        for text in [
            "<root/><second/>",
            "junk before <root/>",
            "<root/> trailing text <!-- then a comment -->",
            "<root a=\"x < y & z &foo;\"/>",
            "<root><!-- a -- b --></root>",
            "<!DOCTYPE root><root/>",
            "\u{feff}<root/>",
            "<root a='1'b='2'/>",
            "<root/></stray> anything <at all",
        ] {
            assert!(parse(text).is_ok(), "{text:?} should parse");
        }
    }

    #[test]
    fn tinyxml2_errors_are_reported_with_their_kind() {
        use XmlErrorKind::*;
        assert_eq!(kind(""), Some(EmptyDocument));
        assert_eq!(kind("  \n "), Some(EmptyDocument));
        assert_eq!(kind("<root></Root>"), Some(MismatchedElement));
        assert_eq!(kind("<root a=1/>"), Some(ParsingAttribute));
        assert_eq!(kind("<root a/>"), Some(ParsingAttribute));
        assert_eq!(kind("<root a='1' a='2'/>"), Some(ParsingAttribute));
        assert_eq!(kind("<root/>\n```"), Some(ParsingText));
        assert_eq!(kind("<root><!-- open</root>"), Some(ParsingComment));
        assert_eq!(kind("<root>"), Some(MismatchedElement));
        assert_eq!(kind("<root> "), Some(Parsing));
        assert_eq!(kind("<root><a></root>"), Some(MismatchedElement));
    }

    #[test]
    fn parsing_stops_at_nul() {
        let doc = parse("<root/>\0 garbage that would fail").unwrap();
        assert_eq!(doc.parsed_len, 7);
    }

    #[test]
    fn deep_nesting_is_bounded() {
        let deep = "<a>".repeat(100_000);
        assert_eq!(kind(&deep), Some(XmlErrorKind::ElementDepthExceeded));
        let ok = format!("{}{}", "<a>".repeat(400), "</a>".repeat(400));
        assert!(parse(&ok).is_ok());
    }

    #[test]
    fn duplicates_are_found_among_many_attributes_in_linear_time() {
        let attributes: String = (0..100_000).map(|i| format!(" a{i}='x'")).collect();
        let wide = format!("<root{attributes}/>");
        let doc = parse(&wide).unwrap();
        assert_eq!(doc.root_element().unwrap().attributes().len(), 100_000);
        let repeated = format!("<root{attributes} a99999='y'/>");
        let e = parse(&repeated).unwrap_err();
        assert_eq!(e.kind, XmlErrorKind::ParsingAttribute);
        assert_eq!(&repeated[e.span.start..e.span.end], "a99999");
        // Below the hash set's threshold the scan finds duplicates too.
        assert_eq!(kind("<root a='1' b='2' a='3'/>"), Some(XmlErrorKind::ParsingAttribute));
    }

    #[test]
    fn only_changed_values_are_copied() {
        let text = "<root a='plain' b='x &amp; y' c='&foo;'>t&lt;u<![CDATA[v\r\nw]]><e/></root>";
        let doc = parse(text).unwrap();
        // Only `b`, the text and the CDATA section changed; `&foo;` is kept as written.
        assert_eq!(doc.decoded, "x & yt<uv\nw");
        let root = doc.root_element().unwrap();
        let values: Vec<_> = root.attributes().map(|a| a.value).collect();
        assert_eq!(values, ["plain", "x & y", "&foo;"]);
        let texts: Vec<_> = root
            .children()
            .filter_map(|n| match n {
                XmlNode::Text { text, .. } => Some(text),
                _ => None,
            })
            .collect();
        assert_eq!(texts, ["t<u", "v\nw"]);
        assert_eq!((doc.entries.len(), doc.attributes.len()), (4, 3));
    }

    #[test]
    fn a_plain_declaration_keeps_the_simple_subset() {
        assert!(parse("<?xml version=\"1.0\"?>\n<root/>").unwrap().simple_subset);
        assert!(!parse(" <?xml version=\"1.0\"?><root/>").unwrap().simple_subset);
        assert!(!parse("<?xml version=\"1.1\"?><root/>").unwrap().simple_subset);
        assert!(!parse("<?xml version=\"1.0\"?><?xml version=\"1.0\"?><root/>").unwrap().simple_subset);
    }

    #[test]
    fn inputs_past_32_bit_spans_are_refused() {
        assert!(check_len(MAX_INPUT_LEN).is_ok());
        let e = check_len(MAX_INPUT_LEN + 1).unwrap_err();
        assert_eq!(e.kind, XmlErrorKind::InputTooLarge);
        assert_eq!(
            e.to_string(),
            "MMBT_ERROR_INPUT_TOO_LARGE: the input is 4294967296 bytes, more than the 4294967295 bytes a document may have"
        );
    }
}
