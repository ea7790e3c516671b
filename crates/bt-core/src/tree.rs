//! The typed tree model: a document holds `<BehaviorTree>`s, which hold nodes.
//!
//! The model keeps what BT.CPP looks at and what a writer needs to reproduce a file: attributes in
//! source order with byte spans, comments, the explicit (`<Action ID="GRASP">`) or compact
//! (`<GRASP>`) form of each node, and the root's other children (`<TreeNodesModel>`, `<include>`)
//! as raw XML. Text content is dropped, as BT.CPP drops it.

use crate::Text;
use crate::kind::NodeKind;
use crate::registry::Registry;
use crate::span::Span;
use crate::xml::{self, XmlAttribute, XmlDocument, XmlElement, XmlError, XmlNode};

/// A name/value attribute with spans into the input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Attribute {
    /// Name as written.
    pub name: Text,
    /// Value after entity processing.
    pub value: Text,
    /// Span of the name (empty for built trees).
    pub name_span: Span,
    /// Span of the value inside its quotes.
    pub value_span: Span,
}

impl Attribute {
    /// An attribute with no source position.
    pub fn new(name: impl Into<Text>, value: impl Into<Text>) -> Self {
        Self { name: name.into(), value: value.into(), name_span: Span::default(), value_span: Span::default() }
    }
}

impl From<&XmlAttribute> for Attribute {
    fn from(a: &XmlAttribute) -> Self {
        Self { name: a.name.clone(), value: a.value.clone(), name_span: a.name_span, value_span: a.value_span }
    }
}

impl From<XmlAttribute> for Attribute {
    fn from(a: XmlAttribute) -> Self {
        Self { name: a.name, value: a.value, name_span: a.name_span, value_span: a.value_span }
    }
}

/// A comment, without its delimiters.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Comment {
    /// Comment text (`" Grasp cup "` for `<!-- Grasp cup -->`).
    pub text: Text,
    /// Span of the whole comment.
    pub span: Span,
}

/// How a node is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeForm {
    /// `<GRASP obj="cup"/>`: the tag is the node type.
    Compact,
    /// `<Action ID="GRASP" obj="cup"/>`: one of the five explicit tags, with an `ID` attribute.
    Explicit(NodeKind),
}

/// One node of a tree.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Node {
    /// The node type named: the `ID` of an explicit tag (empty when missing), otherwise the tag.
    pub id: Text,
    /// The form it was written in.
    pub form: NodeForm,
    /// The registered category of `id`; `None` when the registry does not know it.
    pub kind: Option<NodeKind>,
    /// Attributes in source order; for the explicit form the `ID` attribute is not among them.
    pub attributes: Vec<Attribute>,
    /// Children in source order (a boxed slice, so that a node is no larger than the XML node it
    /// is built from and a parsed tree is converted in place).
    pub children: Box<[Child]>,
    /// Span of the start tag.
    pub span: Span,
    /// Span of the `ID` value (explicit form) or of the tag name (compact form).
    pub id_span: Span,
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
    /// All its attributes, `ID` included, in source order.
    pub attributes: Vec<Attribute>,
    /// Children (BT.CPP requires exactly one node).
    pub children: Vec<Child>,
    /// Span of the start tag.
    pub span: Span,
}

/// A child of `<root>`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RootItem {
    /// A `<BehaviorTree>`.
    Tree(BehaviorTree),
    /// A comment.
    Comment(Comment),
    /// Any other element (`<TreeNodesModel>`, `<include>`, unknown), kept as XML.
    Other(XmlElement),
}

/// A whole BT.CPP XML document.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Document {
    /// The first top-level element's tag (BT.CPP requires `root`).
    pub root_tag: Text,
    /// Attributes of the root element in source order.
    pub root_attributes: Vec<Attribute>,
    /// Span of the root's start tag.
    pub root_span: Span,
    /// The root's children in source order.
    pub items: Vec<RootItem>,
}

/// Why a text is not a document at all.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ParseError {
    /// tinyxml2 (and so BT.CPP) cannot parse the XML.
    #[error("Error parsing the XML: {0}")]
    Xml(XmlError),
    /// There is no element at all (only comments or text).
    #[error("Invalid XML: missing root element")]
    MissingRoot,
}

impl ParseError {
    /// Where the problem is.
    pub fn span(&self) -> Span {
        match self {
            ParseError::Xml(e) => e.span,
            ParseError::MissingRoot => Span::point(0),
        }
    }
}

/// Parses BT.CPP XML as BehaviorTree.CPP 4.8.2 reads it, classifying nodes with `registry`.
pub fn parse(text: &str, registry: &Registry) -> Result<Document, ParseError> {
    let xml = xml::parse(text)?;
    Document::from_xml(xml, registry)
}

impl Document {
    /// Builds the typed model from a parsed XML document, taking its strings.
    pub fn from_xml(xml: XmlDocument, registry: &Registry) -> Result<Self, ParseError> {
        let root = xml.nodes.into_iter().find_map(|n| match n {
            XmlNode::Element(e) => Some(e),
            _ => None,
        });
        let root = root.ok_or(ParseError::MissingRoot)?;
        let items = root
            .children
            .into_iter()
            .filter_map(|child| match child {
                XmlNode::Element(e) if e.name == "BehaviorTree" => Some(RootItem::Tree(BehaviorTree {
                    id: e.attribute("ID").map(Text::from),
                    span: e.span,
                    children: children(e.children, registry),
                    attributes: e.attributes.into_iter().map(Attribute::from).collect(),
                })),
                XmlNode::Element(e) => Some(RootItem::Other(e)),
                XmlNode::Comment { text, span } => Some(RootItem::Comment(Comment { text, span })),
                _ => None,
            })
            .collect();
        Ok(Self {
            root_tag: root.name,
            root_attributes: root.attributes.into_iter().map(Attribute::from).collect(),
            root_span: root.span,
            items,
        })
    }

    /// The value of root attribute `name`.
    pub fn root_attribute(&self, name: &str) -> Option<&str> {
        self.root_attributes.iter().find(|a| a.name == name).map(|a| a.value.as_str())
    }

    /// `main_tree_to_execute`, if given.
    pub fn main_tree_to_execute(&self) -> Option<&str> {
        self.root_attribute("main_tree_to_execute")
    }

    /// The `<BehaviorTree>`s in source order.
    pub fn trees(&self) -> impl Iterator<Item = &BehaviorTree> {
        self.items.iter().filter_map(|item| match item {
            RootItem::Tree(tree) => Some(tree),
            _ => None,
        })
    }

    /// The tree BT.CPP would register under `id` (the last one with that ID wins).
    pub fn tree(&self, id: &str) -> Option<&BehaviorTree> {
        self.trees().filter(|t| t.id.as_deref() == Some(id)).last()
    }

    /// The tree BT.CPP would execute: the one named by `main_tree_to_execute`, or the only tree.
    pub fn main_tree(&self) -> Option<&BehaviorTree> {
        match self.main_tree_to_execute() {
            Some(id) => self.tree(id),
            None => {
                let mut trees = self.trees();
                let first = trees.next();
                if trees.next().is_none() { first } else { None }
            }
        }
    }

    /// A copy with every span set to zero, for comparing structure.
    pub fn without_spans(&self) -> Self {
        let mut copy = self.clone();
        copy.root_span = Span::default();
        copy.root_attributes.iter_mut().for_each(clear_attribute);
        for item in &mut copy.items {
            match item {
                RootItem::Tree(tree) => {
                    tree.span = Span::default();
                    tree.attributes.iter_mut().for_each(clear_attribute);
                    tree.children.iter_mut().for_each(clear_child);
                }
                RootItem::Comment(comment) => comment.span = Span::default(),
                RootItem::Other(_) => {}
            }
        }
        copy
    }
}

fn clear_attribute(a: &mut Attribute) {
    a.name_span = Span::default();
    a.value_span = Span::default();
}

fn clear_child(child: &mut Child) {
    match child {
        Child::Comment(c) => c.span = Span::default(),
        Child::Node(n) => {
            n.span = Span::default();
            n.id_span = Span::default();
            n.attributes.iter_mut().for_each(clear_attribute);
            n.children.iter_mut().for_each(clear_child);
        }
    }
}

impl BehaviorTree {
    /// The tree's nodes (not comments).
    pub fn nodes(&self) -> impl Iterator<Item = &Node> {
        self.children.iter().filter_map(Child::as_node)
    }

    /// The tree's single top node, when it has exactly one.
    pub fn top(&self) -> Option<&Node> {
        let mut nodes = self.nodes();
        let first = nodes.next();
        if nodes.next().is_none() { first } else { None }
    }

    /// Every node of the tree, depth first, parents before children.
    pub fn walk(&self) -> Walk<'_> {
        Walk { stack: self.nodes().collect::<Vec<_>>().into_iter().rev().collect() }
    }
}

impl Child {
    /// The node, if this child is one.
    pub fn as_node(&self) -> Option<&Node> {
        match self {
            Child::Node(n) => Some(n),
            Child::Comment(_) => None,
        }
    }
}

impl Node {
    /// A compact-form node with no position, classified by `registry`.
    pub fn compact(id: &str, registry: &Registry) -> Self {
        Self {
            id: id.into(),
            form: NodeForm::Compact,
            kind: registry.get(id).map(|m| m.kind),
            attributes: Vec::new(),
            children: Box::default(),
            span: Span::default(),
            id_span: Span::default(),
        }
    }

    /// The tag this node is written with.
    pub fn tag(&self) -> &str {
        match self.form {
            NodeForm::Compact => &self.id,
            NodeForm::Explicit(kind) => kind.explicit_tag(),
        }
    }

    /// The value of attribute `name`.
    pub fn attribute(&self, name: &str) -> Option<&str> {
        self.attributes.iter().find(|a| a.name == name).map(|a| a.value.as_str())
    }

    /// The child nodes (not comments).
    pub fn nodes(&self) -> impl Iterator<Item = &Node> {
        self.children.iter().filter_map(Child::as_node)
    }

    /// This node and its descendants, depth first.
    pub fn walk(&self) -> Walk<'_> {
        Walk { stack: vec![self] }
    }
}

/// Depth-first iterator over nodes, parents first (no recursion).
pub struct Walk<'a> {
    stack: Vec<&'a Node>,
}

impl<'a> Iterator for Walk<'a> {
    type Item = &'a Node;

    fn next(&mut self) -> Option<&'a Node> {
        let node = self.stack.pop()?;
        let before = self.stack.len();
        self.stack.extend(node.nodes());
        self.stack[before..].reverse();
        Some(node)
    }
}

/// The typed children of XML `nodes`, built in `nodes`' own allocation (a [`Child`] is no larger
/// than an [`XmlNode`], which the test below holds), so a large tree is never held twice.
fn children(nodes: Vec<XmlNode>, registry: &Registry) -> Vec<Child> {
    nodes
        .into_iter()
        .filter_map(|child| match child {
            XmlNode::Element(e) => Some(Child::Node(node(e, registry))),
            XmlNode::Comment { text, span } => Some(Child::Comment(Comment { text, span })),
            _ => None,
        })
        .collect()
}

fn node(mut element: XmlElement, registry: &Registry) -> Node {
    let explicit = NodeKind::from_explicit_tag(&element.name);
    let (id, id_span, form) = match explicit {
        Some(kind) => {
            // The explicit form's ID becomes the node's id; it is not kept among the attributes.
            let id = element.attributes.iter().position(|a| a.name == "ID").map(|i| element.attributes.remove(i));
            let (id, span) = id.map_or((Text::default(), element.name_span), |a| (a.value, a.value_span));
            (id, span, NodeForm::Explicit(kind))
        }
        None => (element.name, element.name_span, NodeForm::Compact),
    };
    let kind = match explicit {
        Some(NodeKind::SubTree) => Some(NodeKind::SubTree),
        _ => registry.get(&id).map(|m| m.kind),
    };
    Node {
        id,
        form,
        kind,
        attributes: element.attributes.into_iter().map(Attribute::from).collect(),
        children: children(element.children, registry).into_boxed_slice(),
        span: element.span,
        id_span,
    }
}

// The cause is part of the message, so it is not also the error's `source()` (an error chain
// would print it twice).
impl From<XmlError> for ParseError {
    fn from(e: XmlError) -> Self {
        ParseError::Xml(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DATASET_TREE: &str = r#"<root main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <!-- Navigate to table -->
      <Action ID="NAVIGATE_TO" obj="table"/>
      <PLACE_ON_TOP obj="table"/>
    </Sequence>
  </BehaviorTree>
</root>"#;

    #[test]
    fn explicit_and_compact_forms_resolve_to_the_same_node_type() {
        let registry = Registry::pal_v1();
        let doc = parse(DATASET_TREE, &registry).unwrap();
        let main = doc.main_tree().unwrap();
        assert_eq!(main.id.as_deref(), Some("MainTree"));
        let ids: Vec<_> = main.walk().map(|n| (n.id.as_str(), n.kind)).collect();
        assert_eq!(
            ids,
            [
                ("Sequence", Some(NodeKind::Control)),
                ("NAVIGATE_TO", Some(NodeKind::Action)),
                ("PLACE_ON_TOP", Some(NodeKind::Action))
            ]
        );
        let nav = main.walk().nth(1).unwrap();
        assert_eq!(nav.form, NodeForm::Explicit(NodeKind::Action));
        assert_eq!(nav.attributes.len(), 1);
        assert_eq!(&DATASET_TREE[nav.id_span.start..nav.id_span.end], "NAVIGATE_TO");
    }

    #[test]
    fn a_typed_node_fits_in_the_xml_node_it_replaces() {
        use std::mem::{align_of, size_of};
        assert!(size_of::<Child>() <= size_of::<XmlNode>() && align_of::<Child>() == align_of::<XmlNode>());
        assert_eq!(
            (size_of::<Attribute>(), align_of::<Attribute>()),
            (size_of::<XmlAttribute>(), align_of::<XmlAttribute>())
        );
    }

    #[test]
    fn main_tree_selection_follows_btcpp() {
        let registry = Registry::pal_v1();
        let two = "<root><BehaviorTree ID='A'><AlwaysSuccess/></BehaviorTree><BehaviorTree ID='B'><AlwaysSuccess/></BehaviorTree></root>";
        assert!(parse(two, &registry).unwrap().main_tree().is_none());
        let one = "<root><BehaviorTree><AlwaysSuccess/></BehaviorTree></root>";
        assert!(parse(one, &registry).unwrap().main_tree().is_some());
        assert_eq!(parse("<!-- only -->", &registry), Err(ParseError::MissingRoot));
    }
}
