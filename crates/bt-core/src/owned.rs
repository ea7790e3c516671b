//! Owned trees, for building documents in code and editing them: what [`crate::xml::write`]
//! writes. They have no spans; a parsed [`crate::tree::Document`] becomes one through
//! [`crate::tree::Document::to_owned_tree`], and written text parses back into the judged model.

use crate::Text;
use crate::kind::NodeKind;
use crate::registry::Registry;
use crate::tree::NodeForm;
use crate::xml::XmlAttribute;

/// A name/value attribute.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Attribute {
    /// Name as written.
    pub name: Text,
    /// Value (before escaping).
    pub value: Text,
}

impl Attribute {
    /// The attribute `name="value"`.
    pub fn new(name: impl Into<Text>, value: impl Into<Text>) -> Self {
        Self { name: name.into(), value: value.into() }
    }
}

impl From<XmlAttribute<'_>> for Attribute {
    fn from(a: XmlAttribute<'_>) -> Self {
        Self::new(a.name, a.value)
    }
}

/// A comment, without its delimiters.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Comment {
    /// Comment text.
    pub text: Text,
}

impl From<crate::tree::Comment<'_>> for Comment {
    fn from(c: crate::tree::Comment<'_>) -> Self {
        Self { text: c.text.into() }
    }
}

/// One node of a tree.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Node {
    /// The node type: the `ID` of an explicit tag, otherwise the tag.
    pub id: Text,
    /// The form it is written in (the writer may choose another, see [`crate::xml::write`]).
    pub form: NodeForm,
    /// The registered category of `id`, if known.
    pub kind: Option<NodeKind>,
    /// Attributes in order; for the explicit form the `ID` attribute is not among them.
    pub attributes: Vec<Attribute>,
    /// Children in order.
    pub children: Vec<Child>,
}

impl Node {
    /// A compact-form node without attributes or children, classified by `registry`.
    pub fn compact(id: &str, registry: &Registry) -> Self {
        Self {
            id: id.into(),
            form: NodeForm::Compact,
            kind: registry.get(id).map(|m| m.kind),
            attributes: Vec::new(),
            children: Vec::new(),
        }
    }

    /// The value of attribute `name`.
    pub fn attribute(&self, name: &str) -> Option<&str> {
        self.attributes.iter().find(|a| a.name == name).map(|a| a.value.as_str())
    }
}

/// A child of a node or tree: a node or a comment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Child {
    /// A node.
    Node(Node),
    /// A comment.
    Comment(Comment),
}

/// A `<BehaviorTree>`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BehaviorTree {
    /// Its `ID`, if written.
    pub id: Option<Text>,
    /// All its attributes, `ID` included, in order.
    pub attributes: Vec<Attribute>,
    /// Children (BT.CPP requires exactly one node).
    pub children: Vec<Child>,
}

/// An element other than a tree (`<TreeNodesModel>`, `<include>`), with its elements and
/// comments.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Element {
    /// Tag name.
    pub name: Text,
    /// Attributes in order.
    pub attributes: Vec<Attribute>,
    /// Child elements and comments in order.
    pub children: Vec<ElementChild>,
}

/// A child of an [`Element`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ElementChild {
    /// An element.
    Element(Element),
    /// A comment.
    Comment(Comment),
}

/// A child of `<root>`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RootItem {
    /// A `<BehaviorTree>`.
    Tree(BehaviorTree),
    /// A comment.
    Comment(Comment),
    /// Any other element.
    Other(Element),
}

/// A whole document.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Document {
    /// The root element's tag (BT.CPP requires `root`).
    pub root_tag: Text,
    /// Attributes of the root element in order.
    pub root_attributes: Vec<Attribute>,
    /// The root's children in order.
    pub items: Vec<RootItem>,
}
