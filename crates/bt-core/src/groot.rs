//! Groot2-ready files: the same document with `BTCPP_format="4"` on the root and a
//! `<TreeNodesModel>` that declares, with their ports, the library primitives the trees use.
//!
//! Groot2 draws a node type it has no model for as an unknown node without ports; BehaviorTree.CPP
//! itself registers the primitives in code, so a file written for the robot usually has no model.
//! [`to_groot`] edits the text rather than rewriting it: only the root's start tag and the model
//! change, so comments, whitespace and the form of every node (`<Action ID="GRASP"/>` or
//! `<GRASP/>`) stay as they were.
//!
//! An existing `<TreeNodesModel>` is merged: its entries for the primitives the trees use are
//! replaced by the library's declarations, every other entry (a `<SubTree>` model with ports,
//! which BT.CPP reads, or a node the library does not know) is kept verbatim. The declarations are
//! written after the kept entries, sorted by ID, so that converting a converted file changes
//! nothing.

use crate::kind::PortDirection;
use crate::manifest::NodeManifest;
use crate::registry::Registry;
use crate::tree::{Document, ParseError};
use crate::xml::write::escape;
use crate::xml::{self, XmlElement, XmlNode};
use std::collections::BTreeSet;
use std::fmt::Write;

/// Why a text cannot be converted.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GrootError {
    /// The text is not a document BT.CPP can parse.
    #[error(transparent)]
    Parse(#[from] ParseError),
    /// The root has more than one `<TreeNodesModel>` (BT.CPP refuses such a file too).
    #[error("the document has more than one <TreeNodesModel>; merge them into one first")]
    MultipleModels,
}

/// `text` with `BTCPP_format="4"` on its root and a `<TreeNodesModel>` declaring every primitive
/// action and condition of `registry`'s library that its trees use.
pub fn to_groot(text: &str, registry: &Registry) -> Result<String, GrootError> {
    let parsed = xml::parse(text).map_err(ParseError::from)?;
    let document = Document::from_xml(parsed, registry)?;
    let root = document.root_element();
    let used = used_primitives(&document, registry);

    let models: Vec<XmlElement> = root.child_elements().filter(|e| e.name == "TreeNodesModel").collect();
    if models.len() > 1 {
        return Err(GrootError::MultipleModels);
    }
    let style = Style::of(text, &root);
    let mut edits: Vec<(std::ops::Range<usize>, String)> = vec![format_edit(&root)];
    match models.first() {
        Some(model) => {
            let indent = line_indent(text, model.span.start).unwrap_or(&style.child);
            let kept = kept_entries(text, model, &used);
            let range = model.span.start..element_end(text, model);
            edits.push((range, style.model(indent, &kept, &used)));
        }
        None if is_self_closing(text, &root) => {
            let at = root.span.end - 2;
            let model = style.model(&style.child, &[], &used);
            let replacement = format!(">{nl}{}{model}{nl}</{}>", style.child, root.name, nl = style.newline);
            edits.push((at..root.span.end, replacement));
        }
        None => {
            let at = root
                .children()
                .filter(|c| matches!(c, XmlNode::Element(_) | XmlNode::Comment { .. }))
                .last()
                .map_or(root.span.end, |c| node_end(text, &c));
            let model = style.model(&style.child, &[], &used);
            edits.push((at..at, format!("{}{}{model}", style.newline, style.child)));
        }
    }

    edits.sort_by_key(|(range, _)| range.start);
    let mut out = String::with_capacity(text.len() + 64 * (used.len() + 1));
    let mut at = 0;
    for (range, replacement) in edits {
        out.push_str(&text[at..range.start]);
        out.push_str(&replacement);
        at = range.end;
    }
    out.push_str(&text[at..]);
    Ok(out)
}

/// The manifests of the library primitives used anywhere in `document`, sorted by ID.
fn used_primitives<'r>(document: &Document, registry: &'r Registry) -> Vec<&'r NodeManifest> {
    let library = registry.library();
    let ids: BTreeSet<&str> = document
        .trees()
        .flat_map(|tree| tree.walk())
        .map(|node| node.id())
        .filter(|id| library.primitives.contains_key(*id) || library.conditions.contains_key(*id))
        .collect();
    ids.into_iter().filter_map(|id| registry.get(id)).collect()
}

/// The edit that sets `BTCPP_format="4"` on the root: a new value, or a new first attribute.
fn format_edit(root: &XmlElement) -> (std::ops::Range<usize>, String) {
    match root.find_attribute("BTCPP_format") {
        Some(a) => (a.value_span.start..a.value_span.end, "4".to_owned()),
        None => (root.name_span.end..root.name_span.end, " BTCPP_format=\"4\"".to_owned()),
    }
}

/// The source text of the entries of an existing model that are not replaced.
fn kept_entries<'t>(text: &'t str, model: &XmlElement, used: &[&NodeManifest]) -> Vec<&'t str> {
    model
        .children()
        .filter(|child| match child {
            XmlNode::Element(e) => !used.iter().any(|m| e.attribute("ID") == Some(m.id.as_str())),
            XmlNode::Comment { .. } => true,
            _ => false,
        })
        .map(|child| &text[node_start(&child)..node_end(text, &child)])
        .collect()
}

/// How the original is laid out: its newline and indentation.
struct Style {
    newline: &'static str,
    /// The indentation of the root's children.
    child: String,
    /// One level of indentation.
    unit: String,
}

impl Style {
    fn of(text: &str, root: &XmlElement) -> Self {
        let newline = if text.contains("\r\n") { "\r\n" } else { "\n" };
        let root_indent = line_indent(text, root.span.start).unwrap_or("");
        let first_child = root.children().find(|c| matches!(c, XmlNode::Element(_) | XmlNode::Comment { .. }));
        let child_indent = first_child.and_then(|c| line_indent(text, node_start(&c)));
        let unit = match child_indent.and_then(|c| c.strip_prefix(root_indent)) {
            Some(unit) if !unit.is_empty() => unit.to_owned(),
            _ => "  ".to_owned(),
        };
        Self { newline, child: format!("{root_indent}{unit}"), unit }
    }

    /// The `<TreeNodesModel>` element, its first line not indented, the others under `indent`.
    fn model(&self, indent: &str, kept: &[&str], used: &[&NodeManifest]) -> String {
        if kept.is_empty() && used.is_empty() {
            return "<TreeNodesModel/>".to_owned();
        }
        let (nl, unit) = (self.newline, &self.unit);
        let mut out = String::from("<TreeNodesModel>");
        for entry in kept {
            let _ = write!(out, "{nl}{indent}{unit}{entry}");
        }
        for manifest in used {
            let _ = write!(out, "{nl}{indent}{unit}<{} ID=\"{}\"", manifest.kind.explicit_tag(), escape(&manifest.id));
            if manifest.ports.is_empty() {
                out.push_str("/>");
                continue;
            }
            out.push('>');
            for port in &manifest.ports {
                let tag = match port.direction {
                    PortDirection::Input => "input_port",
                    PortDirection::Output => "output_port",
                    PortDirection::InOut => "inout_port",
                };
                let _ = write!(out, "{nl}{indent}{unit}{unit}<{tag} name=\"{}\"", escape(&port.name));
                if port.ty.is_strong() {
                    let _ = write!(out, " type=\"{}\"", escape(port.ty.cpp_name()));
                }
                if let Some(default) = &port.default {
                    let _ = write!(out, " default=\"{}\"", escape(default));
                }
                out.push_str("/>");
            }
            let _ = write!(out, "{nl}{indent}{unit}</{}>", manifest.kind.explicit_tag());
        }
        let _ = write!(out, "{nl}{indent}</TreeNodesModel>");
        out
    }
}

/// The spaces and tabs between the start of the line and `at`, when nothing else precedes `at`.
fn line_indent(text: &str, at: usize) -> Option<&str> {
    let line_start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    let indent = &text[line_start..at];
    indent.bytes().all(|b| b == b' ' || b == b'\t').then_some(indent)
}

fn is_self_closing(text: &str, element: &XmlElement) -> bool {
    text[..element.span.end].ends_with("/>")
}

fn node_start(node: &XmlNode) -> usize {
    match node {
        XmlNode::Element(e) => e.span.start,
        XmlNode::Comment { span, .. }
        | XmlNode::Text { span, .. }
        | XmlNode::Declaration { span }
        | XmlNode::Unknown { span } => span.start,
    }
}

fn node_end(text: &str, node: &XmlNode) -> usize {
    match node {
        XmlNode::Element(e) => element_end(text, e),
        XmlNode::Comment { span, .. }
        | XmlNode::Text { span, .. }
        | XmlNode::Declaration { span }
        | XmlNode::Unknown { span } => span.end,
    }
}

/// The byte just past `element`'s end tag (or past its `/>`).
fn element_end(text: &str, element: &XmlElement) -> usize {
    if is_self_closing(text, element) {
        return element.span.end;
    }
    let after = element.children().last().map_or(element.span.end, |c| node_end(text, &c)).max(element.span.end);
    // Text never holds a raw '<' (CDATA is a node of its own), so the next '<' opens the end tag.
    let close = text[after..].find('<').map_or(text.len(), |i| after + i);
    text[close..].find('>').map_or(text.len(), |i| close + i + 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tree::parse;

    const V3: &str = r#"<root main_tree_to_execute="MainTree">
  <!-- keep me -->
  <BehaviorTree ID="MainTree">
    <Sequence>
      <Action ID="NAVIGATE_TO" obj="table"/>
      <IS_OPEN obj="drawer"/>
      <RELEASE/>
    </Sequence>
  </BehaviorTree>
</root>"#;

    #[test]
    fn the_model_declares_the_used_primitives_and_nothing_else_changes() {
        let groot = to_groot(V3, &Registry::pal_v1()).unwrap();
        // V3 with the format attribute and a model of the primitives it uses, every other byte kept.
        let model = r#"  <TreeNodesModel>
    <Condition ID="IS_OPEN">
      <input_port name="obj" type="std::string"/>
    </Condition>
    <Action ID="NAVIGATE_TO">
      <input_port name="obj" type="std::string"/>
    </Action>
    <Action ID="RELEASE"/>
  </TreeNodesModel>
"#;
        let expected =
            V3.replacen("<root ", "<root BTCPP_format=\"4\" ", 1).replace("</root>", &format!("{model}</root>"));
        assert_eq!(groot, expected);
    }

    #[test]
    fn an_existing_model_is_merged_and_a_second_conversion_changes_nothing() {
        let text = "<root BTCPP_format=\"3\">\n\t<BehaviorTree ID=\"A\">\n\t\t<GRASP obj=\"cup\"/>\n\t</BehaviorTree>\n\
                    \t<TreeNodesModel>\n\t\t<Action ID=\"GRASP\"/>\n\t\t<!-- mine -->\n\t\t<SubTree ID=\"B\"><input_port name=\"x\"/></SubTree>\n\t</TreeNodesModel>\n</root>\n";
        let registry = Registry::pal_v1();
        let groot = to_groot(text, &registry).unwrap();
        assert!(groot.starts_with("<root BTCPP_format=\"4\">\n"), "{groot}");
        assert!(
            groot.contains(
                "\t<TreeNodesModel>\n\t\t<!-- mine -->\n\t\t<SubTree ID=\"B\"><input_port name=\"x\"/></SubTree>\n\
                 \t\t<Action ID=\"GRASP\">\n\t\t\t<input_port name=\"obj\" type=\"std::string\"/>\n\t\t</Action>\n\t</TreeNodesModel>\n</root>\n"
            ),
            "{groot}"
        );
        assert_eq!(to_groot(&groot, &registry).unwrap(), groot);
    }

    #[test]
    fn a_one_line_or_empty_root_gets_a_model_too() {
        let registry = Registry::pal_v1();
        let groot = to_groot("<root><BehaviorTree><GRASP obj=\"a\"/></BehaviorTree></root>", &registry).unwrap();
        assert_eq!(
            groot,
            "<root BTCPP_format=\"4\"><BehaviorTree><GRASP obj=\"a\"/></BehaviorTree>\n  <TreeNodesModel>\n    \
             <Action ID=\"GRASP\">\n      <input_port name=\"obj\" type=\"std::string\"/>\n    </Action>\n  </TreeNodesModel></root>"
        );
        assert_eq!(to_groot("<root/>", &registry).unwrap(), "<root BTCPP_format=\"4\">\n  <TreeNodesModel/>\n</root>");
        let doc = parse(&groot, &registry).unwrap();
        assert_eq!(doc.root_attribute("BTCPP_format"), Some("4"));
    }

    #[test]
    fn unparsable_text_and_two_models_are_errors() {
        let registry = Registry::pal_v1();
        assert!(matches!(to_groot("<root>", &registry), Err(GrootError::Parse(ParseError::Xml(_)))));
        assert_eq!(to_groot("<!-- no root -->", &registry), Err(GrootError::Parse(ParseError::MissingRoot)));
        let two = "<root><TreeNodesModel/><TreeNodesModel/></root>";
        assert_eq!(to_groot(two, &registry), Err(GrootError::MultipleModels));
    }
}
