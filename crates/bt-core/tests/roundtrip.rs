//! Round trips of the typed model through the writer and the tinyxml2-compatible reader.
//!
//! * Property tests: a random owned [`Document`] written in a layout and read back is the same document,
//!   and writing is idempotent (write → parse → write gives the same text), for both layouts.
//! * The teacher corpus (`data/reference/teacher_corpus.jsonl`) round-trips byte for byte through
//!   the v3 layout (three records up to whitespace the model does not keep, see the test).
//!
//! What the generated documents avoid, and why:
//!
//! * NUL anywhere: tinyxml2 reads a C string and stops at the first NUL (`&#0;` too ends a value),
//!   so a NUL cannot come back;
//! * `\r` in comments: tinyxml2 normalises `\r\n` and `\r` to `\n` in comments and attribute
//!   values. Attribute values do hold `\r` here: the writer escapes it as `&#13;`, which survives
//!   (the writer used to write it raw, and it came back as `\n`);
//! * `-->` inside comment text: it would close the comment (a lone `--`, or text ending in `-`, is
//!   fine for tinyxml2 and is generated);
//! * `RootItem::Other` (`<TreeNodesModel>`…): the writer re-indents it, so it is left to the
//!   Groot tests.
//!
//! * Groot2 conversion ([`bt_core::groot::to_groot`]) of the teacher corpus and of the hand-written
//!   documents in `tests/fixtures/groot`: the converted document has the original's trees,
//!   comments and root attributes, a model declaring exactly the library primitives it uses with
//!   their parameters, and converting it again changes nothing. Random documents convert too.
//! * Tree pictures ([`bt_core::layout`]) of random documents have no overlapping boxes.
//!
//! Node forms are what [`layout_form`] gives for the node's kind, since the writer chooses the form
//! from the kind, with the writer's two exceptions, which are generated too: a node type the
//! registry does not know keeps its form (`<Action ID="not a name"/>`), and a compact node with its
//! own `ID` attribute (`<GRASP ID="x"/>`) stays compact.

use bt_core::groot::to_groot;
use bt_core::kind::NodeKind;
use bt_core::layout::layout_document;
use bt_core::owned::{Attribute, BehaviorTree, Child, Comment, Document, Node, RootItem};
use bt_core::xml::write::{Layout, layout_form, to_xml};
use bt_core::{NodeForm, Registry, parse};
use proptest::prelude::*;
use proptest::sample::select;
use std::collections::HashSet;
use std::sync::OnceLock;

/// The teacher corpus: `data/reference/teacher_corpus.jsonl`, or the file of that name in
/// `$MMBT_REFERENCE_DATA` when that variable names another copy of the reference data.
fn teacher_corpus() -> String {
    let dir = std::env::var_os("MMBT_REFERENCE_DATA").map_or_else(
        || std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/reference"),
        std::path::PathBuf::from,
    );
    let path = dir.join("teacher_corpus.jsonl");
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn registry() -> &'static Registry {
    static REGISTRY: OnceLock<Registry> = OnceLock::new();
    REGISTRY.get_or_init(Registry::pal_v1)
}

fn ids_of(kind: NodeKind) -> Vec<String> {
    let ids: Vec<String> = registry().manifests().iter().filter(|m| m.kind == kind).map(|m| m.id.clone()).collect();
    assert!(!ids.is_empty(), "the registry has no {kind} node");
    ids
}

/// Compact names the registry does not know (never one of the five explicit tags).
const UNKNOWN_NAMES: [&str; 9] = [
    "MyCustomNode",
    "sequence",
    "SequenceStar",
    "TryCatch",
    "ns:Node",
    "Ünïcode_Näme",
    "_private",
    "a.b-c1",
    "BehaviorTree",
];

const TREE_IDS: [&str; 5] = ["MainTree", "Sub_1", "Grasp & go", "Ωmega \"tree\"", "<odd>"];

const ATTRIBUTE_NAMES: [&str; 14] = [
    "name",
    "obj",
    "num_attempts",
    "msec",
    "code",
    "value",
    "_skipIf",
    "_while",
    "_autoremap",
    "if",
    "ns:key",
    "ünï",
    "a.b-c",
    "ID",
];

const FRAGMENTS: [&str; 14] = [
    "&amp;", "&lt;", "&gt;", "&quot;", "&apos;", "&#10;", "&#x41;", "&#0;", "&foo;", "&", "<!--", "]]>", "{a}",
    "\u{feff}",
];

/// One piece of an attribute value: mostly printable characters (`\PC`: no control, format,
/// private-use or unassigned code point), the characters XML escapes or normalises, entity-looking
/// fragments, and now and then any other scalar value except NUL.
fn value_piece() -> impl Strategy<Value = String> {
    prop_oneof![
        8 => proptest::string::string_regex("\\PC").unwrap(),
        4 => select(vec!['&', '<', '>', '"', '\'', '\n', '\t', '\r', ' ', ';', '#']).prop_map(String::from),
        2 => select(FRAGMENTS.to_vec()).prop_map(String::from),
        1 => any::<char>().prop_filter("no NUL", |c| *c != '\0').prop_map(String::from),
    ]
}

fn value() -> impl Strategy<Value = String> {
    prop::collection::vec(value_piece(), 0..10).prop_map(|pieces| pieces.concat())
}

fn attribute_name() -> impl Strategy<Value = String> {
    prop_oneof![
        2 => select(ATTRIBUTE_NAMES.to_vec()).prop_map(String::from),
        1 => proptest::string::string_regex("[A-Za-z_:][A-Za-z0-9_.:-]{0,8}").unwrap(),
    ]
}

/// Up to `max` attributes with distinct names; `ID` only where `allow_id`.
fn attributes(max: usize, allow_id: bool) -> impl Strategy<Value = Vec<Attribute>> {
    prop::collection::vec((attribute_name(), value()), 0..=max).prop_map(move |pairs| {
        let mut seen = HashSet::new();
        pairs
            .into_iter()
            .filter(|(name, _)| (allow_id || name != "ID") && seen.insert(name.clone()))
            .map(|(name, value)| Attribute::new(name, value))
            .collect()
    })
}

fn comment() -> impl Strategy<Value = Comment> {
    let piece = prop_oneof![
        6 => proptest::string::string_regex("\\PC").unwrap(),
        3 => select(vec!["-", "--", ">", "<", "!", " ", "\n", "\t", "&amp;"]).prop_map(String::from),
    ];
    prop::collection::vec(piece, 0..12).prop_map(|pieces| {
        let mut text = pieces.concat();
        while text.contains("-->") {
            text = text.replace("-->", "->");
        }
        Comment { text: text.into() }
    })
}

fn tree_id() -> impl Strategy<Value = String> {
    prop_oneof![3 => select(TREE_IDS.to_vec()).prop_map(String::from), 1 => value()]
}

/// A node as the model holds it; its form is set per layout by [`set_forms`].
fn node(id: String, attributes: Vec<Attribute>, children: Vec<Child>) -> Node {
    Node { attributes, children, ..Node::compact(&id, registry()) }
}

/// A `<SubTree ID="id">` reference (its kind does not come from the registry).
fn subtree(id: String, attributes: Vec<Attribute>) -> Node {
    Node {
        kind: Some(NodeKind::SubTree),
        form: NodeForm::Explicit(NodeKind::SubTree),
        ..node(id, attributes, Vec::new())
    }
}

fn leaf() -> impl Strategy<Value = Node> {
    prop_oneof![
        4 => (select(ids_of(NodeKind::Action)), attributes(3, false))
            .prop_map(|(id, attributes)| node(id, attributes, Vec::new())),
        2 => (select(ids_of(NodeKind::Condition)), attributes(2, false))
            .prop_map(|(id, attributes)| node(id, attributes, Vec::new())),
        1 => (tree_id(), attributes(3, false))
            .prop_map(|(id, attributes)| subtree(id, attributes)),
        1 => (select(UNKNOWN_NAMES.to_vec()), attributes(2, true))
            .prop_map(|(id, attributes)| node(id.to_owned(), attributes, Vec::new())),
        // Writer exception: an unknown type in explicit form keeps it; its ID may be any text.
        1 => (value(), select(vec![NodeKind::Action, NodeKind::Condition, NodeKind::Control, NodeKind::Decorator]), attributes(2, false))
            .prop_filter("an unregistered ID", |(id, _, _)| !registry().contains(id))
            .prop_map(|(id, kind, attributes)| Node { form: NodeForm::Explicit(kind), ..node(id, attributes, Vec::new()) }),
        // Writer exception: a compact action with an `ID` attribute of its own stays compact.
        1 => (select(ids_of(NodeKind::Action)), value(), attributes(1, false))
            .prop_map(|(id, own_id, mut attributes)| {
                attributes.insert(0, Attribute::new("ID", own_id));
                node(id, attributes, Vec::new())
            }),
    ]
}

/// A node or comment; nodes nest up to six levels below the `<BehaviorTree>`.
fn child() -> impl Strategy<Value = Child> {
    let base = prop_oneof![4 => leaf().prop_map(Child::Node), 1 => comment().prop_map(Child::Comment)];
    base.prop_recursive(6, 96, 3, |inner| {
        prop_oneof![
            3 => (select(ids_of(NodeKind::Control)), attributes(2, true), prop::collection::vec(inner.clone(), 1..5))
                .prop_map(|(id, attributes, children)| Child::Node(node(id, attributes, children))),
            2 => (select(ids_of(NodeKind::Decorator)), attributes(2, true), prop::collection::vec(inner.clone(), 0..3))
                .prop_map(|(id, attributes, children)| Child::Node(node(id, attributes, children))),
            1 => (select(UNKNOWN_NAMES.to_vec()), attributes(2, true), prop::collection::vec(inner, 0..3))
                .prop_map(|(id, attributes, children)| Child::Node(node(id.to_owned(), attributes, children))),
        ]
    })
}

/// A tree's children: mostly its one top node between comments, now and then anything (BT.CPP
/// rejects an empty or two-node tree, but the model and the writer keep them).
fn tree_children() -> impl Strategy<Value = Vec<Child>> {
    let comments = || prop::collection::vec(comment().prop_map(Child::Comment), 0..2);
    let top = child().prop_filter("a node", |c| matches!(c, Child::Node(_)));
    prop_oneof![
        5 => (comments(), top, comments()).prop_map(|(mut before, top, after)| {
            before.push(top);
            before.extend(after);
            before
        }),
        1 => prop::collection::vec(child(), 0..4),
    ]
}

fn tree() -> impl Strategy<Value = BehaviorTree> {
    (prop::option::weighted(0.9, tree_id()), attributes(2, false), tree_children()).prop_map(|(id, extra, children)| {
        let mut attributes: Vec<Attribute> = id.iter().map(|id| Attribute::new("ID", id.clone())).collect();
        attributes.extend(extra);
        BehaviorTree { id: id.map(Into::into), attributes, children }
    })
}

/// What a document is made of, before a layout fixes its root attributes and node forms.
#[derive(Debug, Clone)]
struct Skeleton {
    main_tree_to_execute: Option<String>,
    items: Vec<RootItem>,
}

fn skeleton() -> impl Strategy<Value = Skeleton> {
    (
        prop::option::of(tree_id()),
        prop::collection::vec(tree(), 1..=3),
        prop::collection::vec((comment(), any::<prop::sample::Index>()), 0..3),
    )
        .prop_map(|(main_tree_to_execute, trees, comments)| {
            let mut items: Vec<RootItem> = trees.into_iter().map(RootItem::Tree).collect();
            for (comment, at) in comments {
                let at = at.index(items.len() + 1);
                items.insert(at, RootItem::Comment(comment));
            }
            Skeleton { main_tree_to_execute, items }
        })
}

/// Gives each node the form `layout` writes it in (see the module documentation).
fn set_forms(children: &mut [Child], layout: Layout) {
    for child in children {
        if let Child::Node(node) = child {
            let own_id = node.attribute("ID").is_some();
            node.form = match layout_form(node.kind, layout) {
                _ if node.kind.is_none() => node.form,
                NodeForm::Explicit(_) if own_id => NodeForm::Compact,
                form => form,
            };
            set_forms(&mut node.children, layout);
        }
    }
}

impl Skeleton {
    /// The document as `layout` writes it: `BTCPP_format="4"` first in v4, none in v3.
    fn document(&self, layout: Layout) -> Document {
        let mut root_attributes = Vec::new();
        if layout == Layout::V4 {
            root_attributes.push(Attribute::new("BTCPP_format", "4"));
        }
        if let Some(main) = &self.main_tree_to_execute {
            root_attributes.push(Attribute::new("main_tree_to_execute", main.clone()));
        }
        let mut items = self.items.clone();
        for item in &mut items {
            if let RootItem::Tree(tree) = item {
                set_forms(&mut tree.children, layout);
            }
        }
        Document { root_tag: "root".into(), root_attributes, items }
    }
}

fn check_round_trip(doc: &Document, layout: Layout) -> Result<(), TestCaseError> {
    let text = to_xml(doc, layout);
    let parsed = parse(&text, registry()).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
    prop_assert_eq!(&parsed.to_owned_tree(), doc, "text:\n{}", text);
    prop_assert_eq!(to_xml(&parsed.to_owned_tree(), layout), text);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn v4_documents_round_trip(skeleton in skeleton()) {
        check_round_trip(&skeleton.document(Layout::V4), Layout::V4)?;
    }

    #[test]
    fn v3_documents_round_trip(skeleton in skeleton()) {
        check_round_trip(&skeleton.document(Layout::V3), Layout::V3)?;
    }

    /// Reading one layout and writing the other gives what writing the other directly gives.
    #[test]
    fn layouts_convert_into_each_other(skeleton in skeleton()) {
        let (v4, v3) = (skeleton.document(Layout::V4), skeleton.document(Layout::V3));
        let (v4_text, v3_text) = (to_xml(&v4, Layout::V4), to_xml(&v3, Layout::V3));
        prop_assert_eq!(to_xml(&parse(&v4_text, registry()).unwrap().to_owned_tree(), Layout::V3), v3_text.clone());
        prop_assert_eq!(to_xml(&parse(&v3_text, registry()).unwrap().to_owned_tree(), Layout::V4), v4_text);
    }

    /// Random documents in either layout convert to Groot files as the corpus does.
    #[test]
    fn random_documents_convert_to_groot(skeleton in skeleton()) {
        for layout in [Layout::V4, Layout::V3] {
            assert_groot_round_trip(&to_xml(&skeleton.document(layout), layout), "a random document");
        }
    }

    /// The picture of a random tree: boxes inside the page, none overlapping, one edge per box but
    /// the first, each from a box drawn before it.
    #[test]
    fn random_trees_lay_out_without_overlap(skeleton in skeleton()) {
        let text = to_xml(&skeleton.document(Layout::V4), Layout::V4);
        let layout = layout_document(&parse(&text, registry()).unwrap()).unwrap();
        for (i, a) in layout.boxes.iter().enumerate() {
            prop_assert!(a.x >= 0.0 && a.y >= 0.0 && a.x + a.width <= layout.width && a.y + a.height <= layout.height);
            for b in &layout.boxes[i + 1..] {
                prop_assert!(!a.overlaps(b), "{:?} overlaps {:?}", a, b);
            }
        }
        prop_assert_eq!(layout.edges.len(), layout.boxes.len() - 1);
        prop_assert!(layout.edges.iter().all(|e| e.parent < e.child));
    }
}

#[test]
fn hand_picked_values_round_trip() {
    let skeleton = Skeleton {
        main_tree_to_execute: Some("Main \"&\" <tree>".into()),
        items: vec![
            RootItem::Comment(Comment { text: " a -- b -".into() }),
            RootItem::Tree(BehaviorTree {
                id: Some("Main \"&\" <tree>".into()),
                attributes: vec![Attribute::new("ID", "Main \"&\" <tree>")],
                children: vec![Child::Node(node(
                    "Sequence".into(),
                    vec![Attribute::new("name", "&#0; &amp; &#x41; &foo; ' \"\n\t\r\r\n\u{feff}\u{7f}\u{1}")],
                    vec![
                        Child::Comment(Comment::default()),
                        Child::Node(node("GRASP".into(), vec![Attribute::new("obj", "")], Vec::new())),
                        Child::Node(subtree("Sub".into(), vec![Attribute::new("_autoremap", "true")])),
                        Child::Node(Node {
                            form: NodeForm::Explicit(NodeKind::Action),
                            ..node("not a name".into(), Vec::new(), Vec::new())
                        }),
                        Child::Node(node("GRASP".into(), vec![Attribute::new("ID", "own")], Vec::new())),
                    ],
                ))],
            }),
        ],
    };
    for layout in [Layout::V4, Layout::V3] {
        check_round_trip(&skeleton.document(layout), layout).unwrap();
    }
}

/// The base dataset's trees are written in the v3 layout: 2-space indent, `/>` without a space,
/// leaves in explicit form. Every one must come back byte for byte, except three records whose
/// LLM text carries whitespace the model does not keep (BT.CPP drops it too): lines 138 and 200
/// end with a newline after `</root>` (the writer ends at `</root>`), line 190 has a blank line
/// between two children. Those must come back byte for byte once that whitespace is removed, and
/// structurally equal.
#[test]
fn teacher_corpus_round_trips_byte_for_byte_in_v3() {
    let text = teacher_corpus();
    let mut count = 0;
    let mut not_exact = Vec::new();
    for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let number = i + 1;
        let record: serde_json::Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("line {number}: {e}"));
        let xml = record["conformance_xml"].as_str().unwrap_or_else(|| panic!("line {number}: no conformance_xml"));
        let doc = parse(xml, registry()).unwrap_or_else(|e| panic!("line {number}: {e}"));
        let written = to_xml(&doc.to_owned_tree(), Layout::V3);
        if written != xml {
            let without_blank_lines: Vec<&str> = xml.lines().filter(|l| !l.trim().is_empty()).collect();
            assert_eq!(written, without_blank_lines.join("\n"), "line {number} does not round-trip");
            not_exact.push(number);
        }
        assert_eq!(parse(&written, registry()).unwrap().to_owned_tree(), doc.to_owned_tree(), "line {number}");
        assert_eq!(doc.root_attributes().next().map(|a| a.name), Some("main_tree_to_execute"));
        for tree in doc.trees() {
            for node in tree.walk() {
                assert_eq!(node.form(), layout_form(node.kind(), Layout::V3), "line {number}: {}", node.id());
            }
        }
        count += 1;
    }
    assert_eq!(count, 1622, "the corpus has 1,622 records");
    assert_eq!(not_exact, [138, 190, 200], "records that differ from the writer's output by whitespace only");
}

/// Checks one Groot2 conversion (see the module comment) and returns the converted text.
fn assert_groot_round_trip(xml: &str, what: &str) -> String {
    let original = parse(xml, registry()).unwrap_or_else(|e| panic!("{what}: {e}"));
    let groot = to_groot(xml, registry()).unwrap_or_else(|e| panic!("{what}: {e}"));
    let converted = parse(&groot, registry()).unwrap_or_else(|e| panic!("{what}: the conversion does not parse: {e}"));
    assert_eq!(to_groot(&groot, registry()).as_ref(), Ok(&groot), "{what}: a second conversion changes the text");

    let is_model = |item: &RootItem| matches!(item, RootItem::Other(e) if e.name == "TreeNodesModel");
    let without_model = |doc: &bt_core::Document| -> Vec<RootItem> {
        doc.to_owned_tree().items.into_iter().filter(|item| !is_model(item)).collect()
    };
    assert_eq!(without_model(&converted), without_model(&original), "{what}: the trees or comments changed");
    let others = |doc: &bt_core::Document| -> Vec<(String, String)> {
        let attributes = doc.root_attributes().filter(|a| a.name != "BTCPP_format");
        attributes.map(|a| (a.name.to_string(), a.value.to_string())).collect()
    };
    assert_eq!(others(&converted), others(&original), "{what}: root attributes");
    assert_eq!(converted.root_attribute("BTCPP_format"), Some("4"), "{what}");

    let library = registry().library();
    let used: std::collections::BTreeSet<&str> = original
        .trees()
        .flat_map(|tree| tree.walk())
        .map(|node| node.id())
        .filter(|id| library.primitives.contains_key(*id) || library.conditions.contains_key(*id))
        .collect();
    let models: Vec<_> = converted
        .items()
        .filter_map(|item| match item {
            bt_core::RootItem::Other(e) if e.name == "TreeNodesModel" => Some(e),
            _ => None,
        })
        .collect();
    let [model] = models.as_slice() else { panic!("{what}: not exactly one <TreeNodesModel>") };
    for id in &used {
        let (tag, spec) = match library.primitives.get(*id) {
            Some(spec) => ("Action", spec),
            None => ("Condition", &library.conditions[*id]),
        };
        let entries: Vec<_> = model.child_elements().filter(|e| e.attribute("ID") == Some(id)).collect();
        let [entry] = entries.as_slice() else { panic!("{what}: {id} is declared {} times", entries.len()) };
        assert_eq!(entry.name, tag, "{what}: {id}");
        let ports: Vec<(&str, Option<&str>)> = entry
            .child_elements()
            .map(|p| {
                assert_eq!(p.name, "input_port", "{what}: {id}");
                (p.attribute("name").unwrap(), p.attribute("type"))
            })
            .collect();
        let expected: Vec<(&str, Option<&str>)> =
            spec.params.keys().map(|name| (name.as_str(), Some("std::string"))).collect();
        assert_eq!(ports, expected, "{what}: ports of {id}");
    }
    groot
}

#[test]
fn teacher_corpus_converts_to_groot_keeping_its_text() {
    let text = teacher_corpus();
    let mut count = 0;
    for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let what = format!("line {}", i + 1);
        let record: serde_json::Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("{what}: {e}"));
        let xml = record["conformance_xml"].as_str().unwrap_or_else(|| panic!("{what}: no conformance_xml"));
        let groot = assert_groot_round_trip(xml, &what);
        // Nothing but the new attribute and the model block was added: the rest is byte for byte.
        let model_start = groot.find("\n  <TreeNodesModel").unwrap_or_else(|| panic!("{what}: no model\n{groot}"));
        let model_end = groot.find("</TreeNodesModel>").map(|i| i + "</TreeNodesModel>".len()).unwrap();
        let restored =
            format!("{}{}", &groot[..model_start], &groot[model_end..]).replacen(" BTCPP_format=\"4\"", "", 1);
        assert_eq!(restored, xml, "{what}");
        count += 1;
    }
    assert_eq!(count, 1622, "the corpus has 1,622 records");
}

#[test]
fn hand_written_documents_convert_to_groot() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/groot");
    let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert_eq!(files.len(), 3, "decorators, subtrees and conditions");
    for path in files {
        let xml = std::fs::read_to_string(&path).unwrap();
        let groot = assert_groot_round_trip(&xml, &path.display().to_string());
        // Comments, the blank line and the indentation of the original survive.
        for line in xml.lines().filter(|l| !l.contains("<root") && !l.contains("TreeNodesModel>")) {
            if !line.contains("<Action ID=\"GRASP\"/>") {
                assert!(groot.lines().any(|g| g == line), "{}: lost line {line:?}\n{groot}", path.display());
            }
        }
    }
    // CRLF line endings are kept, and the model uses them too.
    let crlf = "<root>\r\n  <BehaviorTree>\r\n    <GRASP obj=\"a\"/>\r\n  </BehaviorTree>\r\n</root>\r\n";
    let groot = assert_groot_round_trip(crlf, "crlf");
    assert!(!groot.replace("\r\n", "").contains('\n'), "{groot:?}");
}
