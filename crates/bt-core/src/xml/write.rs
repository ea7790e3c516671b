//! Serialising owned trees ([`crate::owned`]): canonical v4 XML and the v3 layout the dataset uses.
//!
//! Both layouts indent by two spaces, put one element or comment per line, write empty elements
//! as `<X/>` and keep comments and attribute order. They differ in the root and the node form:
//!
//! * [`Layout::V4`]: `<root BTCPP_format="4" …>`, every node in compact form (`<GRASP obj="cup"/>`)
//!   except `<SubTree ID="…"/>`.
//! * [`Layout::V3`]: no `BTCPP_format`; leaves in explicit form (`<Action ID="GRASP" obj="cup"/>`,
//!   `<Condition ID="IS_OPEN" …/>`, `<SubTree ID="…"/>`), controls and decorators compact, as in
//!   the teacher corpus.
//!
//! In both, a node type the registry does not know keeps the form it was read in, and a compact
//! node with an `ID` attribute of its own stays compact, so that every output reads back as the
//! same document.

use crate::kind::NodeKind;
use crate::owned::{Attribute, BehaviorTree, Child, Document, Element, ElementChild, Node, RootItem};
use crate::tree::NodeForm;
use std::fmt::Write;

/// Which XML layout to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Canonical BehaviorTree.CPP v4.
    V4,
    /// The v3 style of the mmbt dataset (loads in v4 too).
    V3,
}

/// Writes `document` in `layout`. The result has no trailing newline.
pub fn to_xml(document: &Document, layout: Layout) -> String {
    let mut out = String::new();
    let attributes = root_attributes(document, layout);
    open_tag(&mut out, &document.root_tag, &attributes, document.items.is_empty());
    for item in &document.items {
        match item {
            RootItem::Tree(tree) => write_tree(&mut out, tree, layout),
            RootItem::Comment(comment) => write_comment(&mut out, 1, &comment.text),
            RootItem::Other(element) => write_element(&mut out, 1, element),
        }
    }
    if !document.items.is_empty() {
        let _ = write!(out, "\n</{}>", document.root_tag);
    }
    out
}

/// The root attributes a layout writes, in order.
pub fn root_attributes(document: &Document, layout: Layout) -> Vec<Attribute> {
    let others = document.root_attributes.iter().filter(|a| a.name != "BTCPP_format").cloned();
    match layout {
        Layout::V4 => std::iter::once(Attribute::new("BTCPP_format", "4")).chain(others).collect(),
        Layout::V3 => others.collect(),
    }
}

/// The form a layout writes a node of category `kind` in.
pub fn layout_form(kind: Option<NodeKind>, layout: Layout) -> NodeForm {
    match (kind, layout) {
        (Some(NodeKind::SubTree), _) => NodeForm::Explicit(NodeKind::SubTree),
        (Some(kind @ (NodeKind::Action | NodeKind::Condition)), Layout::V3) => NodeForm::Explicit(kind),
        _ => NodeForm::Compact,
    }
}

fn indent(out: &mut String, level: usize) {
    out.push('\n');
    for _ in 0..level {
        out.push_str("  ");
    }
}

fn open_tag(out: &mut String, tag: &str, attributes: &[Attribute], empty: bool) {
    out.push('<');
    out.push_str(tag);
    for a in attributes {
        let _ = write!(out, " {}=\"{}\"", a.name, escape(&a.value));
    }
    out.push_str(if empty { "/>" } else { ">" });
}

fn write_comment(out: &mut String, level: usize, text: &str) {
    indent(out, level);
    let _ = write!(out, "<!--{text}-->");
}

fn write_tree(out: &mut String, tree: &BehaviorTree, layout: Layout) {
    indent(out, 1);
    open_tag(out, "BehaviorTree", &tree.attributes, tree.children.is_empty());
    write_children(out, 2, &tree.children, layout);
    if !tree.children.is_empty() {
        indent(out, 1);
        out.push_str("</BehaviorTree>");
    }
}

fn write_children(out: &mut String, level: usize, children: &[Child], layout: Layout) {
    // An explicit stack keeps deep trees off the call stack.
    let mut stack: Vec<(usize, std::slice::Iter<'_, Child>, Option<String>)> = vec![(level, children.iter(), None)];
    while let Some((level, iter, _)) = stack.last_mut() {
        let level = *level;
        match iter.next() {
            Some(Child::Comment(c)) => write_comment(out, level, &c.text),
            Some(Child::Node(node)) => {
                let tag = open_node(out, level, node, layout);
                if !node.children.is_empty() {
                    stack.push((level + 1, node.children.iter(), Some(tag)));
                }
            }
            None => {
                if let Some((_, _, Some(tag))) = stack.pop() {
                    indent(out, level - 1);
                    let _ = write!(out, "</{tag}>");
                }
            }
        }
    }
}

/// The form `node` is written in: [`layout_form`], except where that form cannot hold the node.
///
/// * A node type the registry does not know keeps the form it was read in: its category is
///   unknown, and an explicit ID need not be a tag name (`<Action ID="a b"/>`, `<Action ID=""/>`).
/// * A compact node that carries its own `ID` attribute (`<GRASP ID="x"/>`, which BT.CPP rejects)
///   stays compact: the explicit form would write `ID` twice.
fn node_form(node: &Node, layout: Layout) -> NodeForm {
    if node.kind.is_none() {
        return node.form;
    }
    match layout_form(node.kind, layout) {
        NodeForm::Explicit(_) if node.form == NodeForm::Compact && node.attribute("ID").is_some() => NodeForm::Compact,
        form => form,
    }
}

/// Writes a node's start tag and returns the tag to close it with.
fn open_node(out: &mut String, level: usize, node: &Node, layout: Layout) -> String {
    indent(out, level);
    let form = node_form(node, layout);
    let (tag, mut attributes) = match form {
        NodeForm::Compact => (node.id.to_string(), Vec::new()),
        NodeForm::Explicit(kind) => (kind.explicit_tag().to_owned(), vec![Attribute::new("ID", node.id.clone())]),
    };
    attributes.extend(node.attributes.iter().cloned());
    open_tag(out, &tag, &attributes, node.children.is_empty());
    tag
}

fn write_element(out: &mut String, level: usize, element: &Element) {
    indent(out, level);
    open_tag(out, &element.name, &element.attributes, element.children.is_empty());
    for child in &element.children {
        match child {
            ElementChild::Element(e) => write_element(out, level + 1, e),
            ElementChild::Comment(c) => write_comment(out, level + 1, &c.text),
        }
    }
    if !element.children.is_empty() {
        indent(out, level);
        let _ = write!(out, "</{}>", element.name);
    }
}

/// Escapes an attribute value (or element text) so that both tinyxml2 and strict XML read it
/// back unchanged.
pub fn escape(value: &str) -> String {
    let mut out = String::with_capacity(value.len());
    for c in value.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '\t' => out.push_str("&#9;"),
            _ => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::registry::Registry;
    use crate::tree::parse;

    const V3: &str = r#"<root main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <!-- Navigate to table -->
      <Action ID="NAVIGATE_TO" obj="table"/>
      <RetryUntilSuccessful num_attempts="3">
        <Action ID="PLACE_ON_TOP" obj="table"/>
      </RetryUntilSuccessful>
    </Sequence>
  </BehaviorTree>
</root>"#;

    #[test]
    fn the_dataset_layout_is_reproduced_byte_for_byte() {
        let registry = Registry::pal_v1();
        let doc = parse(V3, &registry).unwrap();
        assert_eq!(to_xml(&doc.to_owned_tree(), Layout::V3), V3);
    }

    #[test]
    fn v4_uses_the_compact_form_and_declares_the_format() {
        let registry = Registry::pal_v1();
        let doc = parse(V3, &registry).unwrap();
        let v4 = to_xml(&doc.to_owned_tree(), Layout::V4);
        assert!(v4.starts_with("<root BTCPP_format=\"4\" main_tree_to_execute=\"MainTree\">"), "{v4}");
        assert!(v4.contains("<NAVIGATE_TO obj=\"table\"/>"), "{v4}");
        let back = parse(&v4, &registry).unwrap();
        assert_eq!(to_xml(&back.to_owned_tree(), Layout::V3), V3);
    }

    #[test]
    fn values_are_escaped() {
        assert_eq!(escape("a<b & \"c\"\nd"), "a&lt;b &amp; &quot;c&quot;&#10;d");
        // A raw `\r` would come back as `\n` (tinyxml2 normalises newlines in values).
        assert_eq!(escape("a\rb"), "a&#13;b");
    }

    /// Writes `text` in both layouts and checks that the output reads back and writes identically.
    fn assert_round_trips(text: &str) -> [String; 2] {
        let registry = Registry::pal_v1();
        let doc = parse(text, &registry).unwrap().to_owned_tree();
        [Layout::V4, Layout::V3].map(|layout| {
            let first = to_xml(&doc, layout);
            let again = parse(&first, &registry).unwrap_or_else(|e| panic!("{layout:?}: {e}\n{first}"));
            assert_eq!(to_xml(&again.to_owned_tree(), layout), first, "{layout:?}");
            first
        })
    }

    #[test]
    fn a_carriage_return_reference_survives_a_round_trip() {
        let [v4, _] = assert_round_trips("<root><BehaviorTree><A x=\"1&#13;2\"/></BehaviorTree></root>");
        assert!(v4.contains("x=\"1&#13;2\""), "{v4}");
    }

    #[test]
    fn a_compact_node_with_an_id_attribute_stays_compact() {
        // Found by fuzzing: the v3 layout wrote `<Action ID="GRASP" ID="GRASP" …/>`.
        let [v4, v3] = assert_round_trips(
            "<root><BehaviorTree ID=\"MainTree\"><GRASP ID=\"GRASP\" obj=\"cup\"/></BehaviorTree></root>",
        );
        assert!(v4.contains("<GRASP ID=\"GRASP\" obj=\"cup\"/>"), "{v4}");
        assert!(v3.contains("<GRASP ID=\"GRASP\" obj=\"cup\"/>"), "{v3}");
    }

    #[test]
    fn an_unknown_explicit_node_keeps_its_form() {
        // A compact `<a b/>` or `</>` would not parse.
        let [v4, v3] = assert_round_trips(
            "<root><BehaviorTree><Action ID=\"a b\"/><Condition ID=\"\"/><Control ID=\"Mine\"/></BehaviorTree></root>",
        );
        for text in [v4, v3] {
            assert!(
                text.contains("<Action ID=\"a b\"/>\n    <Condition ID=\"\"/>\n    <Control ID=\"Mine\"/>"),
                "{text}"
            );
        }
    }
}
