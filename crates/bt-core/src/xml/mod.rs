//! XML as BehaviorTree.CPP reads it.
//!
//! BT.CPP parses with tinyxml2, which is more lenient than XML 1.0 (a second top-level element, a raw
//! `<` inside an attribute value, undefined entities and more are accepted). [`parse`] reproduces
//! tinyxml2 11's acceptance rules exactly so that the BT-CPP verdict can agree with the real library;
//! strict XML 1.0 well-formedness is a separate check (bt-validate). Every element and attribute keeps
//! its byte span in the input. [`mod@write`] serialises an owned tree ([`crate::owned`]) to XML.
//!
//! A parsed [`XmlDocument`] is flat: one small entry per node and per attribute in two arrays,
//! names and values as 32-bit spans into the input, so an element costs a few dozen bytes
//! besides its text; [`XmlElement`], [`XmlNode`] and [`XmlAttribute`] are views into it.
//!
//! Parsing is linear in the input, whatever it holds (hostile text included): nesting stops at
//! [`MAX_ELEMENT_DEPTH`], repeated attributes are found through a hash set on wide tags, and an
//! input over [`MAX_INPUT_LEN`] bytes is refused. docs/limits.md lists every limit of judging.

mod entities;
mod lenient;
mod simple;
mod store;
pub mod write;

pub use lenient::{MAX_ELEMENT_DEPTH, MAX_INPUT_LEN, parse};
pub(crate) use store::{Entry, EntryKind};

use crate::span::Span;
use std::borrow::Cow;
use std::fmt;
use store::{AttributeEntry, Span32};

/// A parsed document: flat arrays of node and attribute entries whose strings are spans into the
/// text it was parsed from (values that entity or newline processing changed live in a side
/// buffer). Nodes are stored in document order, each knowing where its descendants end.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct XmlDocument<'t> {
    /// The text parsed (up to its first NUL byte).
    source: Cow<'t, str>,
    /// Every node, in document order.
    entries: Vec<Entry>,
    /// Every element's attributes, in document order.
    attributes: Vec<AttributeEntry>,
    /// Values and text changed by entity and newline processing.
    decoded: String,
    /// Length in bytes of the text that tinyxml2 saw (it stops at the first NUL byte).
    pub parsed_len: usize,
    /// The whole text is in the simple subset of XML 1.0 (ASCII names, valid references and
    /// characters, one root, no DTD or CDATA, no declaration but a plain `<?xml version="1.0"?>`
    /// first): it is certainly well-formed XML. `false` says nothing either way.
    pub simple_subset: bool,
}

impl<'t> XmlDocument<'t> {
    /// The top-level nodes, in source order.
    pub fn nodes(&self) -> Nodes<'_> {
        Nodes { doc: self, next: 0, end: self.entries.len() as u32 }
    }

    /// The first top-level element, which BT.CPP uses as the root (others are ignored).
    pub fn root_element(&self) -> Option<XmlElement<'_>> {
        self.nodes().find_map(XmlNode::as_element)
    }

    /// The same document owning its text.
    pub fn into_owned(self) -> XmlDocument<'static> {
        XmlDocument { source: Cow::Owned(self.source.into_owned()), ..self }
    }

    /// The node stored at `index`.
    pub(crate) fn node(&self, index: u32) -> XmlNode<'_> {
        let entry = &self.entries[index as usize];
        let span = entry.span.get();
        match entry.kind {
            EntryKind::Element => XmlNode::Element(self.element(index)),
            EntryKind::Comment => XmlNode::Comment { text: self.text(entry.name), span },
            EntryKind::Text => XmlNode::Text { text: self.text(entry.name), span },
            EntryKind::DecodedText => XmlNode::Text { text: entry.name.of(&self.decoded), span },
            EntryKind::Declaration => XmlNode::Declaration { span },
            EntryKind::Unknown => XmlNode::Unknown { span },
        }
    }

    /// The element stored at `index` (which must be one).
    pub(crate) fn element(&self, index: u32) -> XmlElement<'_> {
        let entry = &self.entries[index as usize];
        XmlElement {
            name: self.element_name(index),
            span: entry.span.get(),
            name_span: entry.name.get(),
            doc: self,
            index,
        }
    }

    /// The entry stored at `index`.
    pub(crate) fn entry(&self, index: u32) -> &Entry {
        &self.entries[index as usize]
    }

    /// The tag name of the element stored at `index` (what [`XmlDocument::element`] gives as
    /// `name`, without making the rest).
    pub(crate) fn element_name(&self, index: u32) -> &str {
        self.text(self.entries[index as usize].name)
    }

    /// How many entries there are.
    pub(crate) fn len(&self) -> u32 {
        self.entries.len() as u32
    }

    /// The attribute stored at `index`.
    pub(crate) fn attribute(&self, index: u32) -> XmlAttribute<'_> {
        let a = &self.attributes[index as usize];
        let value = self.attribute_value(index);
        XmlAttribute { name: self.text(a.name), value, name_span: a.name.get(), value_span: a.value.get() }
    }

    /// The value of the attribute stored at `index` (what [`XmlDocument::attribute`] gives as
    /// `value`, without making the rest).
    pub(crate) fn attribute_value(&self, index: u32) -> &str {
        let a = &self.attributes[index as usize];
        match a.decoded() {
            Some(decoded) => decoded.of(&self.decoded),
            None => self.text(a.value),
        }
    }

    /// Whether the attribute stored at `index` is called `name` (a byte comparison).
    pub(crate) fn attribute_is_named(&self, index: u32, name: &str) -> bool {
        self.attributes[index as usize].name.bytes_of(&self.source) == name.as_bytes()
    }

    /// The range of attribute indices of the element at `index`.
    pub(crate) fn attribute_range(&self, index: u32) -> std::ops::Range<u32> {
        let first = self.entries[index as usize].first_attribute;
        let next = self.entries.get(index as usize + 1).map_or(self.attributes.len() as u32, |e| e.first_attribute);
        first..next
    }

    fn text(&self, span: Span32) -> &str {
        span.of(&self.source)
    }
}

/// One XML attribute, with its value after entity and newline processing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct XmlAttribute<'a> {
    /// Attribute name as written.
    pub name: &'a str,
    /// Value with character references and the five predefined entities replaced.
    pub value: &'a str,
    /// Span of the name.
    pub name_span: Span,
    /// Span of the value, between the quotes.
    pub value_span: Span,
}

/// An element of an [`XmlDocument`]: its name and spans, and access to its attributes (source
/// order) and content.
#[derive(Clone, Copy)]
pub struct XmlElement<'a> {
    /// Tag name.
    pub name: &'a str,
    /// Span of the start tag, from `<` to its closing `>`.
    pub span: Span,
    /// Span of the tag name inside the start tag.
    pub name_span: Span,
    doc: &'a XmlDocument<'a>,
    index: u32,
}

impl<'a> XmlElement<'a> {
    /// Attributes in source order.
    pub fn attributes(&self) -> Attributes<'a> {
        Attributes { doc: self.doc, range: self.doc.attribute_range(self.index), skip: None }
    }

    /// The value of attribute `name`, if present.
    pub fn attribute(&self, name: &str) -> Option<&'a str> {
        self.attributes().value_of(name)
    }

    /// The attribute called `name`, if present.
    pub fn find_attribute(&self, name: &str) -> Option<XmlAttribute<'a>> {
        self.attributes().named(name)
    }

    /// Child nodes in source order.
    pub fn children(&self) -> Nodes<'a> {
        Nodes { doc: self.doc, next: self.index + 1, end: self.doc.entries[self.index as usize].end }
    }

    /// Child elements, skipping comments, text and other nodes.
    pub fn child_elements(&self) -> impl Iterator<Item = XmlElement<'a>> + use<'a> {
        self.children().filter_map(XmlNode::as_element)
    }

    /// The document this element belongs to.
    pub fn document(&self) -> &'a XmlDocument<'a> {
        self.doc
    }

    /// Where this element is stored in its document.
    pub(crate) fn index(&self) -> u32 {
        self.index
    }
}

impl fmt::Debug for XmlElement<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("XmlElement").field("name", &self.name).field("span", &self.span).finish_non_exhaustive()
    }
}

/// Attributes of one element, in source order.
#[derive(Clone)]
pub struct Attributes<'a> {
    doc: &'a XmlDocument<'a>,
    range: std::ops::Range<u32>,
    /// An attribute left out (the `ID` of an explicit-form node).
    skip: Option<u32>,
}

impl<'a> Attributes<'a> {
    /// These attributes without the one stored at `index`.
    pub(crate) fn without(self, index: Option<u32>) -> Self {
        Self { skip: index, ..self }
    }

    /// The first of these attributes called `name` (its value is looked at only when the name
    /// matches).
    pub fn named(self, name: &str) -> Option<XmlAttribute<'a>> {
        let doc = self.doc;
        self.place_of(name).map(|i| doc.attribute(i))
    }

    /// The value of the first of these attributes called `name` ([`Attributes::named`]'s value,
    /// without making the rest).
    pub fn value_of(self, name: &str) -> Option<&'a str> {
        let doc = self.doc;
        self.place_of(name).map(|i| doc.attribute_value(i))
    }

    /// Where the first of these attributes called `name` is stored.
    fn place_of(&self, name: &str) -> Option<u32> {
        let skip = self.skip;
        self.range.clone().find(|&i| Some(i) != skip && self.doc.attribute_is_named(i, name))
    }
}

impl<'a> Iterator for Attributes<'a> {
    type Item = XmlAttribute<'a>;

    fn next(&mut self) -> Option<XmlAttribute<'a>> {
        let mut index = self.range.next()?;
        if Some(index) == self.skip {
            index = self.range.next()?;
        }
        Some(self.doc.attribute(index))
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let len = self.len();
        (len, Some(len))
    }
}

impl ExactSizeIterator for Attributes<'_> {
    fn len(&self) -> usize {
        let skipped = self.skip.is_some_and(|s| self.range.contains(&s));
        self.range.len() - usize::from(skipped)
    }
}

/// Sibling nodes in source order.
#[derive(Clone)]
pub struct Nodes<'a> {
    doc: &'a XmlDocument<'a>,
    next: u32,
    end: u32,
}

impl<'a> Iterator for Nodes<'a> {
    type Item = XmlNode<'a>;

    fn next(&mut self) -> Option<XmlNode<'a>> {
        if self.next >= self.end {
            return None;
        }
        let index = self.next;
        self.next = self.doc.entries[index as usize].end;
        Some(self.doc.node(index))
    }
}

/// A node of an XML document.
#[derive(Debug, Clone, Copy)]
pub enum XmlNode<'a> {
    /// An element.
    Element(XmlElement<'a>),
    /// A comment, without its `<!--` and `-->`.
    Comment {
        /// Comment text.
        text: &'a str,
        /// Span of the whole comment.
        span: Span,
    },
    /// Character data (text or CDATA).
    Text {
        /// The text.
        text: &'a str,
        /// Span of the text.
        span: Span,
    },
    /// A `<?…?>` declaration.
    Declaration {
        /// Span of the declaration.
        span: Span,
    },
    /// A DOCTYPE or another `<!…>` construct, which tinyxml2 keeps but ignores.
    Unknown {
        /// Span of the construct.
        span: Span,
    },
}

impl<'a> XmlNode<'a> {
    /// The element, if this node is one.
    pub fn as_element(self) -> Option<XmlElement<'a>> {
        match self {
            XmlNode::Element(element) => Some(element),
            _ => None,
        }
    }
}

/// The kinds of tinyxml2 parse error, named as tinyxml2 names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum XmlErrorKind {
    /// Nothing but whitespace.
    EmptyDocument,
    /// An end tag that does not match its start tag.
    MismatchedElement,
    /// A malformed attribute (unquoted, no value, unterminated or duplicate).
    ParsingAttribute,
    /// A malformed start tag.
    ParsingElement,
    /// Text at the end of the input that no markup follows.
    ParsingText,
    /// An unterminated comment.
    ParsingComment,
    /// An unterminated or misplaced XML declaration.
    ParsingDeclaration,
    /// An unterminated `<!…>` construct.
    ParsingUnknown,
    /// An unterminated CDATA section.
    ParsingCData,
    /// An element that is never closed, or another generic failure.
    Parsing,
    /// Elements nested [`MAX_ELEMENT_DEPTH`] deep or more.
    ElementDepthExceeded,
    /// Not a tinyxml2 error: the input is longer than [`MAX_INPUT_LEN`] bytes, which the
    /// 32-bit spans of [`XmlDocument`] cannot address.
    InputTooLarge,
}

impl XmlErrorKind {
    /// tinyxml2's name for this error.
    pub fn tinyxml2_name(self) -> &'static str {
        match self {
            XmlErrorKind::EmptyDocument => "XML_ERROR_EMPTY_DOCUMENT",
            XmlErrorKind::MismatchedElement => "XML_ERROR_MISMATCHED_ELEMENT",
            XmlErrorKind::ParsingAttribute => "XML_ERROR_PARSING_ATTRIBUTE",
            XmlErrorKind::ParsingElement => "XML_ERROR_PARSING_ELEMENT",
            XmlErrorKind::ParsingText => "XML_ERROR_PARSING_TEXT",
            XmlErrorKind::ParsingComment => "XML_ERROR_PARSING_COMMENT",
            XmlErrorKind::ParsingDeclaration => "XML_ERROR_PARSING_DECLARATION",
            XmlErrorKind::ParsingUnknown => "XML_ERROR_PARSING_UNKNOWN",
            XmlErrorKind::ParsingCData => "XML_ERROR_PARSING_CDATA",
            XmlErrorKind::Parsing => "XML_ERROR_PARSING",
            XmlErrorKind::ElementDepthExceeded => "XML_ERROR_ELEMENT_DEPTH_EXCEEDED",
            XmlErrorKind::InputTooLarge => "MMBT_ERROR_INPUT_TOO_LARGE",
        }
    }
}

/// A tinyxml2-compatible parse failure.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}: {message}", kind.tinyxml2_name())]
pub struct XmlError {
    /// What went wrong.
    pub kind: XmlErrorKind,
    /// A human explanation.
    pub message: String,
    /// Where in the input.
    pub span: Span,
}

impl fmt::Display for XmlErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.tinyxml2_name())
    }
}
