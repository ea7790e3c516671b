//! The typed tree model: a document holds `<BehaviorTree>`s, which hold nodes.
//!
//! The model keeps what BT.CPP looks at and what a writer needs to reproduce a file: attributes in
//! source order with byte spans, comments, the explicit (`<Action ID="GRASP">`) or compact
//! (`<GRASP>`) form of each node, and the root's other children (`<TreeNodesModel>`, `<include>`)
//! as XML. Text content is dropped, as BT.CPP drops it.
//!
//! A [`Document`] is its parsed [`XmlDocument`] plus eight bytes per node (its form, its registered
//! category and where its `ID` is); [`Node`], [`BehaviorTree`], [`Comment`] and the attributes are
//! views into it, made
//! as they are visited, so a parsed tree is never held twice. Trees built or edited in code are
//! [`crate::owned`] trees, which [`Document::to_owned_tree`] makes from a parsed one.

use crate::kind::NodeKind;
use crate::manifest::NodeManifest;
use crate::owned;
use crate::registry::Registry;
use crate::span::Span;
use crate::xml::{self, Attributes, EntryKind, Nodes, XmlAttribute, XmlDocument, XmlElement, XmlError, XmlNode};
use std::fmt;

/// A name/value attribute with spans into the input.
pub type Attribute<'a> = xml::XmlAttribute<'a>;

/// A comment, without its delimiters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Comment<'a> {
    /// Comment text (`" Grasp cup "` for `<!-- Grasp cup -->`).
    pub text: &'a str,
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

/// One node of a tree: a handle (a reference and an index, so that a stack of nodes stays small)
/// whose accessors read the parsed document.
#[derive(Clone, Copy)]
pub struct Node<'a> {
    doc: &'a Document<'a>,
    index: u32,
}

/// A child of a node or tree: a node or a comment.
#[derive(Debug, Clone, Copy)]
pub enum Child<'a> {
    /// A node.
    Node(Node<'a>),
    /// A comment.
    Comment(Comment<'a>),
}

/// A `<BehaviorTree>`.
#[derive(Clone, Copy)]
pub struct BehaviorTree<'a> {
    /// Its `ID`, if written.
    pub id: Option<&'a str>,
    /// Span of the start tag.
    pub span: Span,
    element: XmlElement<'a>,
    doc: &'a Document<'a>,
}

/// A child of `<root>`.
#[derive(Debug, Clone, Copy)]
pub enum RootItem<'a> {
    /// A `<BehaviorTree>`.
    Tree(BehaviorTree<'a>),
    /// A comment.
    Comment(Comment<'a>),
    /// Any other element (`<TreeNodesModel>`, `<include>`, unknown), kept as XML.
    Other(XmlElement<'a>),
}

/// A whole BT.CPP XML document.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Document<'t> {
    xml: XmlDocument<'t>,
    /// What the model knows of each stored node, by the node's index (a default for what is not
    /// a tree's node).
    nodes: Vec<NodeInfo>,
    /// Where the root element is stored.
    root: u32,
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
pub fn parse<'t>(text: &'t str, registry: &Registry) -> Result<Document<'t>, ParseError> {
    let xml = xml::parse(text)?;
    Document::from_xml(xml, registry)
}

/// What the typed model adds to a stored node: 8 bytes, worked out once when the document is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct NodeInfo {
    /// The registered category of the node's type.
    kind: Option<NodeKind>,
    /// The form it is written in.
    form: NodeForm,
    /// Where the registry keeps the manifest of the node's type, or [`NO_MANIFEST`].
    manifest: u16,
    /// The index of the explicit form's `ID` attribute, or [`NO_ID`].
    id_attribute: u32,
}

/// No `ID` attribute (or not the explicit form).
const NO_ID: u32 = u32::MAX;

/// No manifest looked up (a SubTree, an unknown type, or a place past `u16`).
const NO_MANIFEST: u16 = u16::MAX;

impl NodeInfo {
    /// Classifies `element` with `registry`.
    fn of(element: &XmlElement<'_>, registry: &Registry) -> Self {
        let looked_up = |id: &str| {
            let found = registry.place(id);
            let kind = found.and_then(|place| registry.manifests().get(place)).map(|m| m.kind);
            let manifest = found.and_then(|place| u16::try_from(place).ok()).filter(|&p| p != NO_MANIFEST);
            (kind, manifest.unwrap_or(NO_MANIFEST))
        };
        let Some(explicit) = NodeKind::from_explicit_tag(element.name) else {
            let (kind, manifest) = looked_up(element.name);
            return Self { kind, form: NodeForm::Compact, manifest, id_attribute: NO_ID };
        };
        let doc = element.document();
        let id_attribute = doc.attribute_range(element.index()).find(|&i| doc.attribute_is_named(i, "ID"));
        let (kind, manifest) = match explicit {
            NodeKind::SubTree => (Some(NodeKind::SubTree), NO_MANIFEST),
            _ => looked_up(id_attribute.map_or("", |i| doc.attribute_value(i))),
        };
        Self { kind, form: NodeForm::Explicit(explicit), manifest, id_attribute: id_attribute.unwrap_or(NO_ID) }
    }
}

impl Default for NodeInfo {
    fn default() -> Self {
        Self { kind: None, form: NodeForm::Compact, manifest: NO_MANIFEST, id_attribute: NO_ID }
    }
}

impl<'t> Document<'t> {
    /// Builds the typed model on a parsed XML document, classifying every node with `registry`.
    pub fn from_xml(xml: XmlDocument<'t>, registry: &Registry) -> Result<Self, ParseError> {
        let root = xml.root_element().map(|e| e.index()).ok_or(ParseError::MissingRoot)?;
        let mut nodes = vec![NodeInfo::default(); xml.len() as usize];
        for tree in xml.element(root).child_elements().filter(|e| e.name == "BehaviorTree") {
            let end = xml.entry(tree.index()).end;
            for index in tree.index() + 1..end {
                if xml.entry(index).kind == EntryKind::Element {
                    nodes[index as usize] = NodeInfo::of(&xml.element(index), registry);
                }
            }
        }
        Ok(Self { xml, nodes, root })
    }

    /// The same document owning its text.
    pub fn into_owned(self) -> Document<'static> {
        Document { xml: self.xml.into_owned(), nodes: self.nodes, root: self.root }
    }

    /// The root element (BT.CPP requires `<root>`).
    pub fn root_element(&self) -> XmlElement<'_> {
        self.xml.element(self.root)
    }

    /// The first top-level element's tag.
    pub fn root_tag(&self) -> &str {
        self.root_element().name
    }

    /// Span of the root's start tag.
    pub fn root_span(&self) -> Span {
        self.root_element().span
    }

    /// Attributes of the root element in source order.
    pub fn root_attributes(&self) -> Attributes<'_> {
        self.root_element().attributes()
    }

    /// The value of root attribute `name`.
    pub fn root_attribute(&self, name: &str) -> Option<&str> {
        self.root_element().attribute(name)
    }

    /// `main_tree_to_execute`, if given.
    pub fn main_tree_to_execute(&self) -> Option<&str> {
        self.root_attribute("main_tree_to_execute")
    }

    /// The root's children in source order (text and other XML nodes left out).
    pub fn items(&self) -> impl Iterator<Item = RootItem<'_>> {
        self.root_element().children().filter_map(move |child| match child {
            XmlNode::Element(e) if e.name == "BehaviorTree" => {
                Some(RootItem::Tree(BehaviorTree { id: e.attribute("ID"), span: e.span, element: e, doc: self }))
            }
            XmlNode::Element(e) => Some(RootItem::Other(e)),
            XmlNode::Comment { text, span } => Some(RootItem::Comment(Comment { text, span })),
            _ => None,
        })
    }

    /// The `<BehaviorTree>`s in source order.
    pub fn trees(&self) -> impl Iterator<Item = BehaviorTree<'_>> {
        self.items().filter_map(|item| match item {
            RootItem::Tree(tree) => Some(tree),
            _ => None,
        })
    }

    /// The tree BT.CPP would register under `id` (the last one with that ID wins).
    pub fn tree(&self, id: &str) -> Option<BehaviorTree<'_>> {
        self.trees().filter(|t| t.id == Some(id)).last()
    }

    /// The tree BT.CPP would execute: the one named by `main_tree_to_execute`, or the only tree.
    pub fn main_tree(&self) -> Option<BehaviorTree<'_>> {
        match self.main_tree_to_execute() {
            Some(id) => self.tree(id),
            None => {
                let mut trees = self.trees();
                let first = trees.next();
                if trees.next().is_none() { first } else { None }
            }
        }
    }

    /// An owned copy of the document without spans, to edit or compare.
    pub fn to_owned_tree(&self) -> owned::Document {
        owned::Document {
            root_tag: self.root_tag().into(),
            root_attributes: self.root_attributes().map(owned::Attribute::from).collect(),
            items: self
                .items()
                .map(|item| match item {
                    RootItem::Tree(tree) => owned::RootItem::Tree(owned::BehaviorTree {
                        id: tree.id.map(Into::into),
                        attributes: tree.attributes().map(owned::Attribute::from).collect(),
                        children: tree.children().map(owned_child).collect(),
                    }),
                    RootItem::Comment(comment) => owned::RootItem::Comment(comment.into()),
                    RootItem::Other(element) => owned::RootItem::Other(owned_element(&element)),
                })
                .collect(),
        }
    }

    /// The node stored at `index` (an element inside a `<BehaviorTree>`).
    fn node(&self, index: u32) -> Node<'_> {
        Node { doc: self, index }
    }
}

/// Nodes and comments among XML `nodes`.
fn children<'a>(doc: &'a Document<'a>, nodes: Nodes<'a>) -> impl Iterator<Item = Child<'a>> + use<'a> {
    nodes.filter_map(move |child| match child {
        XmlNode::Element(e) => Some(Child::Node(doc.node(e.index()))),
        XmlNode::Comment { text, span } => Some(Child::Comment(Comment { text, span })),
        _ => None,
    })
}

fn owned_child(child: Child<'_>) -> owned::Child {
    match child {
        Child::Node(node) => owned::Child::Node(owned::Node {
            id: node.id().into(),
            form: node.form(),
            kind: node.kind(),
            attributes: node.attributes().map(owned::Attribute::from).collect(),
            children: node.children().map(owned_child).collect(),
        }),
        Child::Comment(comment) => owned::Child::Comment(comment.into()),
    }
}

fn owned_element(element: &XmlElement<'_>) -> owned::Element {
    owned::Element {
        name: element.name.into(),
        attributes: element.attributes().map(owned::Attribute::from).collect(),
        children: element
            .children()
            .filter_map(|child| match child {
                XmlNode::Element(e) => Some(owned::ElementChild::Element(owned_element(&e))),
                XmlNode::Comment { text, span } => Some(owned::ElementChild::Comment(Comment { text, span }.into())),
                _ => None,
            })
            .collect(),
    }
}

impl<'a> BehaviorTree<'a> {
    /// All its attributes, `ID` included, in source order.
    pub fn attributes(&self) -> Attributes<'a> {
        self.element.attributes()
    }

    /// The value of attribute `name`.
    pub fn attribute(&self, name: &str) -> Option<&'a str> {
        self.element.attribute(name)
    }

    /// Children in source order (BT.CPP requires exactly one node).
    pub fn children(&self) -> impl Iterator<Item = Child<'a>> + use<'a> {
        children(self.doc, self.element.children())
    }

    /// The tree's nodes (not comments).
    pub fn nodes(&self) -> NodeRun<'a> {
        NodeRun::children(self.doc, self.element.index())
    }

    /// The tree's single top node, when it has exactly one.
    pub fn top(&self) -> Option<Node<'a>> {
        let mut nodes = self.nodes();
        let first = nodes.next();
        if nodes.next().is_none() { first } else { None }
    }

    /// Every node of the tree, depth first, parents before children.
    pub fn walk(&self) -> Walk<'a> {
        Walk::starting_at(self.nodes())
    }
}

impl fmt::Debug for BehaviorTree<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("BehaviorTree").field("id", &self.id).field("span", &self.span).finish_non_exhaustive()
    }
}

impl<'a> Child<'a> {
    /// The node, if this child is one.
    pub fn as_node(self) -> Option<Node<'a>> {
        match self {
            Child::Node(n) => Some(n),
            Child::Comment(_) => None,
        }
    }
}

impl<'a> Node<'a> {
    fn element(&self) -> XmlElement<'a> {
        self.doc.xml.element(self.index)
    }

    fn info(&self) -> NodeInfo {
        self.doc.nodes[self.index as usize]
    }

    /// The explicit form's `ID` attribute.
    fn id_attribute(&self) -> Option<XmlAttribute<'a>> {
        let index = self.info().id_attribute;
        (index != NO_ID).then(|| self.doc.xml.attribute(index))
    }

    /// The node type named: the `ID` of an explicit tag (empty when missing), otherwise the tag.
    pub fn id(&self) -> &'a str {
        let info = self.info();
        match info.form {
            _ if info.id_attribute != NO_ID => self.doc.xml.attribute_value(info.id_attribute),
            NodeForm::Explicit(_) => "",
            NodeForm::Compact => self.doc.xml.element_name(self.index),
        }
    }

    /// Span of the `ID` value (explicit form) or of the tag name (compact form).
    pub fn id_span(&self) -> Span {
        self.id_attribute().map_or_else(|| self.element().name_span, |id| id.value_span)
    }

    /// The form it was written in.
    pub fn form(&self) -> NodeForm {
        self.info().form
    }

    /// The manifest `registry` has under [`Node::id`] (what `registry.get(node.id())` gives),
    /// found without a lookup when `registry` is the one the document was built with.
    pub fn manifest<'r>(&self, registry: &'r Registry) -> Option<&'r NodeManifest> {
        let place = self.info().manifest;
        let id = self.id();
        match registry.manifests().get(usize::from(place)) {
            Some(manifest) if place != NO_MANIFEST && manifest.id == id => Some(manifest),
            _ => registry.get(id),
        }
    }

    /// The registered category of [`Node::id`]; `None` when the registry does not know it.
    pub fn kind(&self) -> Option<NodeKind> {
        self.info().kind
    }

    /// Span of the start tag.
    pub fn span(&self) -> Span {
        self.element().span
    }

    /// The tag this node is written with.
    pub fn tag(&self) -> &'a str {
        self.element().name
    }

    /// Attributes in source order; for the explicit form the `ID` attribute is not among them.
    pub fn attributes(&self) -> Attributes<'a> {
        let id_attribute = self.info().id_attribute;
        self.element().attributes().without((id_attribute != NO_ID).then_some(id_attribute))
    }

    /// The value of attribute `name`.
    pub fn attribute(&self, name: &str) -> Option<&'a str> {
        self.attributes().value_of(name)
    }

    /// Children in source order.
    pub fn children(&self) -> impl Iterator<Item = Child<'a>> + use<'a> {
        children(self.doc, self.element().children())
    }

    /// The child nodes (not comments).
    pub fn nodes(&self) -> NodeRun<'a> {
        NodeRun::children(self.doc, self.index)
    }

    /// This node alone, as a run of nodes.
    pub fn alone(&self) -> NodeRun<'a> {
        NodeRun { doc: self.doc, next: self.index, end: self.index + 1 }
    }

    /// This node and its descendants, depth first.
    pub fn walk(&self) -> Walk<'a> {
        Walk::starting_at(self.alone())
    }
}

impl fmt::Debug for Node<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Node")
            .field("id", &self.id())
            .field("form", &self.form())
            .field("kind", &self.kind())
            .field("span", &self.span())
            .field("id_span", &self.id_span())
            .finish()
    }
}

/// Sibling nodes in source order (comments and text skipped): a node's children, or one node.
#[derive(Clone)]
pub struct NodeRun<'a> {
    doc: &'a Document<'a>,
    /// The next sibling's index.
    next: u32,
    /// The index just past the last sibling's descendants.
    end: u32,
}

impl<'a> NodeRun<'a> {
    /// The children of the element stored at `parent`.
    fn children(doc: &'a Document<'a>, parent: u32) -> Self {
        Self { doc, next: parent + 1, end: doc.xml.entry(parent).end }
    }
}

impl<'a> Iterator for NodeRun<'a> {
    type Item = Node<'a>;

    fn next(&mut self) -> Option<Node<'a>> {
        while self.next < self.end {
            let index = self.next;
            let entry = self.doc.xml.entry(index);
            self.next = entry.end;
            if entry.kind == EntryKind::Element {
                return Some(self.doc.node(index));
            }
        }
        None
    }
}

/// Depth-first iterator over nodes, parents first (no recursion; memory grows with the depth,
/// not the width).
pub struct Walk<'a> {
    /// The siblings left at each level, innermost last.
    stack: Vec<NodeRun<'a>>,
}

/// Levels a walk makes room for at once (deeper trees grow the stack as usual).
const WALK_LEVELS: usize = 8;

impl<'a> Walk<'a> {
    /// A walk over `top` and everything below it.
    fn starting_at(top: NodeRun<'a>) -> Self {
        let mut stack = Vec::with_capacity(WALK_LEVELS);
        stack.push(top);
        Self { stack }
    }
}

impl<'a> Iterator for Walk<'a> {
    type Item = Node<'a>;

    fn next(&mut self) -> Option<Node<'a>> {
        loop {
            let level = self.stack.last_mut()?;
            match level.next() {
                Some(node) => {
                    self.stack.push(node.nodes());
                    return Some(node);
                }
                None => {
                    self.stack.pop();
                }
            }
        }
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
        assert_eq!(main.id, Some("MainTree"));
        let ids: Vec<_> = main.walk().map(|n| (n.id(), n.kind())).collect();
        assert_eq!(
            ids,
            [
                ("Sequence", Some(NodeKind::Control)),
                ("NAVIGATE_TO", Some(NodeKind::Action)),
                ("PLACE_ON_TOP", Some(NodeKind::Action))
            ]
        );
        let nav = main.walk().nth(1).unwrap();
        assert_eq!(nav.form(), NodeForm::Explicit(NodeKind::Action));
        assert_eq!(nav.attributes().map(|a| a.name).collect::<Vec<_>>(), ["obj"]);
        assert_eq!(nav.attributes().len(), 1);
        assert_eq!(&DATASET_TREE[nav.id_span().start..nav.id_span().end], "NAVIGATE_TO");
        let sequence = main.top().unwrap();
        let children: Vec<_> = sequence.children().map(|c| c.as_node().map(|n| n.id())).collect();
        assert_eq!(children, [None, Some("NAVIGATE_TO"), Some("PLACE_ON_TOP")]);
        assert_eq!(sequence.walk().count(), 3);
        assert_eq!((nav.children().count(), nav.walk().count()), (0, 1));
    }

    #[test]
    fn a_node_costs_eight_bytes_besides_its_xml_and_its_handle_two_words() {
        use std::mem::size_of;
        let registry = Registry::pal_v1();
        let doc = parse(DATASET_TREE, &registry).unwrap();
        assert_eq!(doc.nodes.len(), doc.xml.len() as usize);
        assert_eq!(size_of::<NodeInfo>(), 8);
        assert_eq!(size_of::<Node>(), 2 * size_of::<usize>());
    }

    #[test]
    fn a_node_finds_its_manifest_as_a_lookup_by_id_would_in_any_registry() {
        let registry = Registry::pal_v1();
        let text = r#"<root><BehaviorTree ID="T"><Sequence><GRASP obj="a"/><Action ID="RELEASE"/>
            <NOT_A_NODE/><SubTree ID="T"/><Condition ID="IS_OPEN" obj="b"/></Sequence></BehaviorTree></root>"#;
        let doc = parse(text, &registry).unwrap();
        let other =
            Registry::new(crate::PrimitiveLibrary::from_json(r#"{"primitives":{"IS_OPEN":{},"RELEASE":{}}}"#).unwrap())
                .unwrap();
        let ids = |r: &Registry| {
            doc.main_tree().unwrap().walk().map(|n| (n.id(), n.manifest(r).map(|m| m.id.clone()))).collect::<Vec<_>>()
        };
        for r in [&registry, &other] {
            let expected: Vec<_> =
                doc.main_tree().unwrap().walk().map(|n| (n.id(), r.get(n.id()).map(|m| m.id.clone()))).collect();
            assert_eq!(ids(r), expected);
        }
        assert_eq!(ids(&registry)[1], ("GRASP", Some("GRASP".to_owned())));
        assert_eq!(ids(&other)[1], ("GRASP", None));
        assert_eq!(ids(&registry)[3], ("NOT_A_NODE", None));
    }

    #[test]
    fn a_walk_of_a_wide_tree_holds_one_iterator_per_level() {
        let registry = Registry::pal_v1();
        let text =
            format!("<root><BehaviorTree><Sequence>{}</Sequence></BehaviorTree></root>", "<GRASP/>".repeat(1000));
        let doc = parse(&text, &registry).unwrap();
        let mut walk = doc.main_tree().unwrap().walk();
        assert_eq!(walk.nth(500).map(|n| n.id()), Some("GRASP"));
        assert_eq!(walk.stack.len(), 3);
        assert_eq!(walk.count(), 500);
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
