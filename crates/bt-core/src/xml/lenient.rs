//! A parser that accepts exactly what tinyxml2 11 (vendored in BehaviorTree.CPP 4.8.2) accepts.
//!
//! It is iterative (an explicit stack of open elements), so no input can overflow the call stack,
//! and it stops at [`MAX_ELEMENT_DEPTH`] as tinyxml2 does.

use super::entities::decode;
use super::simple;
use super::{XmlAttribute, XmlDocument, XmlElement, XmlError, XmlErrorKind, XmlNode};
use crate::span::Span;
use std::collections::HashSet;

/// tinyxml2's `TINYXML2_MAX_ELEMENT_DEPTH`: the parse fails when its nesting counter (the document
/// counts one, each open element one more) reaches this value.
pub const MAX_ELEMENT_DEPTH: usize = 500;

/// Parses `text` as tinyxml2 does. Parsing stops at the first NUL byte, as tinyxml2 reads a C string.
pub fn parse(text: &str) -> Result<XmlDocument, XmlError> {
    let parsed_len = memchr::memchr(0, text.as_bytes()).unwrap_or(text.len());
    let mut parser = Parser { src: &text[..parsed_len], pos: 0, simple: parsed_len == text.len(), max_attributes: 0 };
    let nodes = parser.document()?;
    let roots = nodes.iter().filter(|n| matches!(n, XmlNode::Element(_))).count();
    let simple_subset = parser.simple && roots == 1;
    Ok(XmlDocument { nodes, parsed_len, simple_subset, max_attributes: parser.max_attributes })
}

struct Parser<'a> {
    src: &'a str,
    pos: usize,
    /// Everything read so far is in the simple subset of XML 1.0 (see [`simple`]).
    simple: bool,
    /// The most attributes a tag read so far has.
    max_attributes: usize,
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

fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\n' | b'\r' | 0x0b | 0x0c)
}

fn is_name_start(b: u8) -> bool {
    b >= 0x80 || b.is_ascii_alphabetic() || b == b':' || b == b'_'
}

fn is_name_char(b: u8) -> bool {
    is_name_start(b) || b.is_ascii_digit() || b == b'.' || b == b'-'
}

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
        if self.peek().is_some_and(is_name_start) {
            self.pos += 1;
            while self.peek().is_some_and(is_name_char) {
                self.pos += 1;
            }
        }
        // Names end on ASCII bytes or at the end, so this is a char boundary.
        &self.src[start..self.pos]
    }

    fn document(&mut self) -> Result<Vec<XmlNode>, XmlError> {
        self.skip_space();
        if self.rest().starts_with('\u{feff}') {
            self.pos += '\u{feff}'.len_utf8();
            self.simple = false;
        }
        if self.pos == self.src.len() {
            return Err(error(XmlErrorKind::EmptyDocument, "the document is empty", Span::point(0)));
        }
        let mut top: Vec<XmlNode> = Vec::new();
        let mut open: Vec<XmlElement> = Vec::new();
        loop {
            let before_space = self.pos;
            self.skip_space();
            let start = self.pos;
            if start == self.src.len() {
                if let Some(innermost) = open.last() {
                    return Err(error(
                        XmlErrorKind::Parsing,
                        format!("element <{}> is never closed", innermost.name),
                        innermost.span,
                    ));
                }
                return Ok(top);
            }
            let rest = self.rest();
            let node = if rest.starts_with("<?") {
                self.simple = false;
                self.pos += 2;
                self.until("?>").ok_or_else(|| {
                    error(XmlErrorKind::ParsingDeclaration, "unterminated XML declaration", Span::point(start))
                })?;
                let well_located = open.is_empty()
                    && (top.is_empty()
                        || matches!(top.first(), Some(XmlNode::Declaration { .. }))
                            && matches!(top.last(), Some(XmlNode::Declaration { .. })));
                let span = Span::new(start, self.pos);
                if !well_located {
                    return Err(error(
                        XmlErrorKind::ParsingDeclaration,
                        "an XML declaration may only come before everything else",
                        span,
                    ));
                }
                XmlNode::Declaration { span }
            } else if rest.starts_with("<!--") {
                self.pos += 4;
                let text = self
                    .until("-->")
                    .ok_or_else(|| error(XmlErrorKind::ParsingComment, "unterminated comment", Span::point(start)))?;
                self.simple &= simple::comment(text.as_bytes());
                XmlNode::Comment { text: text.into(), span: Span::new(start, self.pos) }
            } else if rest.starts_with("<![CDATA[") {
                self.simple = false;
                self.pos += 9;
                let text = self.until("]]>").ok_or_else(|| {
                    error(XmlErrorKind::ParsingCData, "unterminated CDATA section", Span::point(start))
                })?;
                XmlNode::Text { text: text.replace("\r\n", "\n").into(), span: Span::new(start, self.pos) }
            } else if rest.starts_with("<!") {
                self.simple = false;
                self.pos += 2;
                self.until(">").ok_or_else(|| {
                    error(XmlErrorKind::ParsingUnknown, "unterminated <!…> construct", Span::point(start))
                })?;
                XmlNode::Unknown { span: Span::new(start, self.pos) }
            } else if rest.starts_with('<') {
                let (element, closing) = self.tag(start)?;
                match closing {
                    Closing::EndTag => {
                        // A stray end tag at document level ends the parse without an error.
                        let Some(mut finished) = open.pop() else {
                            self.simple = false;
                            return Ok(top);
                        };
                        if finished.name != element.name {
                            return Err(error(
                                XmlErrorKind::MismatchedElement,
                                format!("</{}> does not close <{}>", element.name, finished.name),
                                element.span,
                            ));
                        }
                        // A finished element keeps no spare room (up to half its children's size).
                        finished.children.shrink_to_fit();
                        XmlNode::Element(finished)
                    }
                    Closing::Closed => XmlNode::Element(element),
                    Closing::Open if self.pos == self.src.len() => {
                        return Err(error(
                            XmlErrorKind::MismatchedElement,
                            format!("element <{}> is never closed", element.name),
                            element.span,
                        ));
                    }
                    Closing::Open => {
                        open.push(element);
                        if open.len() + 1 >= MAX_ELEMENT_DEPTH {
                            return Err(error(
                                XmlErrorKind::ElementDepthExceeded,
                                format!("elements are nested {} deep", open.len()),
                                open.last().map_or(Span::point(start), |e| e.span),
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
                XmlNode::Text { text: decode(raw), span: Span::new(before_space, self.pos) }
            };
            match open.last_mut() {
                Some(parent) => parent.children.push(node),
                None => top.push(node),
            }
        }
    }

    /// Parses a start, empty or end tag beginning at `start` (the `<`).
    fn tag(&mut self, start: usize) -> Result<(XmlElement, Closing), XmlError> {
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
        let mut seen = SeenNames::default();
        let mut element = XmlElement {
            name: name.into(),
            attributes: Vec::new(),
            children: Vec::new(),
            span: Span::new(start, self.pos),
            name_span: Span::new(name_start, self.pos),
        };
        loop {
            let before_space = self.pos;
            self.skip_space();
            match self.peek() {
                None => {
                    return Err(error(
                        XmlErrorKind::ParsingElement,
                        format!("the tag <{}> is not closed", element.name),
                        Span::new(start, self.pos),
                    ));
                }
                Some(b) if is_name_start(b) => {
                    // XML wants whitespace before every attribute; end tags take none.
                    self.simple &= self.pos > before_space && closing == Closing::Open;
                    let attribute = self.attribute().ok_or_else(|| {
                        error(
                            XmlErrorKind::ParsingAttribute,
                            format!("malformed attribute in <{}>", element.name),
                            Span::new(self.pos, self.pos),
                        )
                    })?;
                    let attribute_name = &self.src[attribute.name_span.start..attribute.name_span.end];
                    if !seen.insert(attribute_name, &element.attributes, self.src) {
                        return Err(error(
                            XmlErrorKind::ParsingAttribute,
                            format!("duplicate attribute '{}' in <{}>", attribute.name, element.name),
                            attribute.name_span,
                        ));
                    }
                    element.attributes.push(attribute);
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
                        format!("unexpected character in <{}>", element.name),
                        Span::point(self.pos),
                    ));
                }
            }
        }
        element.span.end = self.pos;
        // Most tags have one or two attributes; the vector's growth would leave room for four.
        element.attributes.shrink_to_fit();
        self.max_attributes = self.max_attributes.max(element.attributes.len());
        Ok((element, closing))
    }

    /// `name = "value"` or `name='value'`; `None` when malformed (the position is then meaningless).
    fn attribute(&mut self) -> Option<XmlAttribute> {
        let name_start = self.pos;
        let name = self.name();
        let name_span = Span::new(name_start, self.pos);
        self.skip_space();
        if self.peek()? != b'=' {
            return None;
        }
        self.pos += 1;
        self.skip_space();
        let quote = self.peek().filter(|&q| q == b'"' || q == b'\'')?;
        self.pos += 1;
        let value_start = self.pos;
        let raw = self.until(if quote == b'"' { "\"" } else { "'" })?;
        self.simple &= simple::name(name) && !raw.contains('<') && simple::text(raw.as_bytes());
        Some(XmlAttribute {
            name: name.into(),
            value: decode(raw),
            name_span,
            value_span: Span::new(value_start, value_start + raw.len()),
        })
    }
}

/// The attribute names of one start tag, for tinyxml2's duplicate check in linear time: a scan of
/// the earlier attributes while there are few, a hash set once a tag has many (see docs/limits.md).
/// The set uses std's randomly keyed hasher: names are the input's, and a fixed hash could be
/// made to collide.
#[derive(Default)]
struct SeenNames<'a> {
    many: HashSet<&'a str>,
}

/// Attributes a start tag may have before duplicates are looked up in a hash set.
const SCANNED_ATTRIBUTES: usize = 16;

impl<'a> SeenNames<'a> {
    /// Records `name`; `false` when one of `earlier` (spans into `src`) already has it.
    fn insert(&mut self, name: &'a str, earlier: &[XmlAttribute], src: &'a str) -> bool {
        if earlier.len() < SCANNED_ATTRIBUTES {
            return !earlier.iter().any(|a| a.name == name);
        }
        if self.many.is_empty() {
            self.many.extend(earlier.iter().map(|a| &src[a.name_span.start..a.name_span.end]));
        }
        self.many.insert(name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(&text[root.attributes[1].value_span.start..root.attributes[1].value_span.end], "x &amp; y");
        assert_eq!(&text[root.span.start..root.span.end], "<root a=\"1\" b='x &amp; y'>");
        let comments: Vec<_> = root
            .children
            .iter()
            .filter_map(|n| match n {
                XmlNode::Comment { text, .. } => Some(text.as_str()),
                _ => None,
            })
            .collect();
        assert_eq!(comments, [" hi "]);
        assert_eq!(root.child_elements().map(|e| e.name.as_str()).collect::<Vec<_>>(), ["A"]);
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
        assert_eq!(doc.max_attributes, 100_000);
        let repeated = format!("<root{attributes} a99999='y'/>");
        let e = parse(&repeated).unwrap_err();
        assert_eq!(e.kind, XmlErrorKind::ParsingAttribute);
        assert_eq!(&repeated[e.span.start..e.span.end], "a99999");
        // Below the hash set's threshold the scan finds duplicates too.
        assert_eq!(kind("<root a='1' b='2' a='3'/>"), Some(XmlErrorKind::ParsingAttribute));
    }

    #[test]
    fn finished_elements_keep_no_spare_capacity() {
        let text = format!("<root>{}</root>", "<a x='1'/>".repeat(1000));
        let doc = parse(&text).unwrap();
        let root = doc.root_element().unwrap();
        assert_eq!(root.children.capacity(), root.children.len());
        assert!(root.child_elements().all(|a| a.attributes.capacity() == 1));
    }
}
