//! XML as BehaviorTree.CPP reads it.
//!
//! BT.CPP parses with tinyxml2, which is more lenient than XML 1.0 (a second top-level element, a raw
//! `<` inside an attribute value, undefined entities and more are accepted). [`parse`] reproduces
//! tinyxml2 11's acceptance rules exactly so that the BT-CPP verdict can agree with the real library;
//! strict XML 1.0 well-formedness is a separate check (bt-validate). Every element and attribute keeps
//! its byte span in the input. [`mod@write`] serialises the typed tree model back to XML.
//!
//! Parsing is linear in the input, whatever it holds (hostile text included): nesting stops at
//! [`MAX_ELEMENT_DEPTH`], repeated attributes are found through a hash set on wide tags, and
//! finished elements keep no spare capacity. docs/limits.md lists every limit of judging.

mod entities;
mod lenient;
mod simple;
pub mod write;

pub use lenient::{MAX_ELEMENT_DEPTH, parse};

use crate::Text;
use crate::span::Span;
use std::fmt;

/// One XML attribute, with its value after entity and newline processing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct XmlAttribute {
    /// Attribute name as written.
    pub name: Text,
    /// Value with character references and the five predefined entities replaced.
    pub value: Text,
    /// Span of the name.
    pub name_span: Span,
    /// Span of the value, between the quotes.
    pub value_span: Span,
}

/// An element with its attributes (source order) and its content.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct XmlElement {
    /// Tag name.
    pub name: Text,
    /// Attributes in source order.
    pub attributes: Vec<XmlAttribute>,
    /// Child nodes in source order.
    pub children: Vec<XmlNode>,
    /// Span of the start tag, from `<` to its closing `>`.
    pub span: Span,
    /// Span of the tag name inside the start tag.
    pub name_span: Span,
}

impl XmlElement {
    /// The value of attribute `name`, if present.
    pub fn attribute(&self, name: &str) -> Option<&str> {
        self.attributes.iter().find(|a| a.name == name).map(|a| a.value.as_str())
    }

    /// The attribute called `name`, if present.
    pub fn find_attribute(&self, name: &str) -> Option<&XmlAttribute> {
        self.attributes.iter().find(|a| a.name == name)
    }

    /// Child elements, skipping comments, text and other nodes.
    pub fn child_elements(&self) -> impl Iterator<Item = &XmlElement> {
        self.children.iter().filter_map(XmlNode::as_element)
    }
}

/// A node of an XML document.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum XmlNode {
    /// An element.
    Element(XmlElement),
    /// A comment, without its `<!--` and `-->`.
    Comment {
        /// Comment text.
        text: Text,
        /// Span of the whole comment.
        span: Span,
    },
    /// Character data (text or CDATA).
    Text {
        /// The text.
        text: Text,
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

impl XmlNode {
    /// The element, if this node is one.
    pub fn as_element(&self) -> Option<&XmlElement> {
        match self {
            XmlNode::Element(element) => Some(element),
            _ => None,
        }
    }
}

/// A parsed document: the top-level nodes, in source order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct XmlDocument {
    /// Top-level nodes.
    pub nodes: Vec<XmlNode>,
    /// Length in bytes of the text that tinyxml2 saw (it stops at the first NUL byte).
    pub parsed_len: usize,
    /// The whole text is in the simple subset of XML 1.0 (ASCII names, no DTD, CDATA or
    /// declaration, valid references and characters, one root): it is certainly well-formed XML.
    /// `false` says nothing either way.
    pub simple_subset: bool,
    /// The most attributes any one element has (a strict check may refuse very wide tags).
    pub max_attributes: usize,
}

impl XmlDocument {
    /// The first top-level element, which BT.CPP uses as the root (others are ignored).
    pub fn root_element(&self) -> Option<&XmlElement> {
        self.nodes.iter().find_map(XmlNode::as_element)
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
