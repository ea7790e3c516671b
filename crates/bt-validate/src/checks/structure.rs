//! Stages 2–7 of BT.CPP's loader: the root, `<include>`, the structural pass over *every*
//! `<BehaviorTree>` (used or not), `<TreeNodesModel>` SubTree entries and tree registration.
//!
//! BT.CPP stops at its first error; we report every error of a stage, in BT.CPP's walk order, so
//! the first one is the error BT.CPP would raise.

use crate::codes::Code;
use crate::diagnostic::Diagnostic;
use crate::findings::Findings;
use crate::suggest;
use bt_core::instantiate::tree_name;
use bt_core::tree::{BehaviorTree, Document, Node, NodeForm, RootItem};
use bt_core::xml::XmlElement;
use bt_core::{NodeKind, Registry, Span};
use std::borrow::Cow;
use std::collections::HashMap;

/// A port of a `<TreeNodesModel>` SubTree entry.
#[derive(Debug, Clone)]
pub struct ModelPort {
    /// Port name.
    pub name: String,
    /// Its default, when given (a port without one is mandatory).
    pub default: Option<String>,
}

/// What the later stages need from this one.
#[derive(Debug, Default)]
pub struct Registered {
    /// SubTree models by ID.
    pub models: HashMap<String, Vec<ModelPort>>,
}

/// Runs stages 2–7 on `doc`, which must have been built with `registry`. Errors go to `out`;
/// `None` means the load stopped here.
pub fn check(doc: &Document, registry: &Registry, out: &mut Findings) -> Option<Registered> {
    if doc.root_attribute("BTCPP_format").is_none() {
        out.push(
            Diagnostic::new(
                Code::MissingFormat,
                doc.root_span(),
                "the first tag of the XML (<root>) should contain the attribute [BTCPP_format=\"4\"]",
            )
            .with_help("add BTCPP_format=\"4\" to <root>; BT.CPP 4 loads the file anyway"),
        );
    }
    let errors_before = out.errors();
    let other = |name: &'static str| {
        doc.items().filter_map(move |item| match item {
            RootItem::Other(e) if e.name == name => Some(e),
            _ => None,
        })
    };
    for include in other("include") {
        let message = match include.attribute("path") {
            None => "<include> must have the attribute [path]".to_owned(),
            Some(path) => {
                format!("<include path=\"{path}\"> loads another file, which a generated tree cannot rely on")
            }
        };
        out.push(Diagnostic::new(Code::Include, include.span, message).with_help("inline the included trees"));
    }
    if stopped(out, errors_before) {
        return None;
    }

    if doc.root_tag() != "root" {
        out.push(
            Diagnostic::new(
                Code::RootName,
                doc.root_span(),
                format!("The XML must have a root node called <root> (found <{}>)", doc.root_tag()),
            )
            .with_help("wrap the trees in <root BTCPP_format=\"4\"> … </root>"),
        );
        return None;
    }
    let models: Vec<XmlElement> = other("TreeNodesModel").collect();
    if let [_, second, ..] = models.as_slice() {
        out.push(Diagnostic::new(
            Code::MultipleModels,
            second.span,
            "Only a single node <TreeNodesModel> is supported",
        ));
        return None;
    }
    if !models.is_empty() {
        for item in doc.items() {
            if let RootItem::Other(e) = item
                && NodeKind::from_explicit_tag(e.name).is_some()
                && e.attribute("ID").is_none_or(str::is_empty)
            {
                out.push(Diagnostic::new(
                    Code::MissingId,
                    e.span,
                    format!("The tag <{}> must have the attribute [ID]", e.name),
                ));
            }
        }
    }
    let walk = Walker { registry, root_children: doc.items().filter(|i| !matches!(i, RootItem::Comment(_))).count() };
    for tree in doc.trees() {
        walk.tree(&tree, out);
    }
    if stopped(out, errors_before) {
        return None;
    }

    let mut registered = Registered::default();
    if let Some(model) = models.first() {
        registered.models = subtree_models(model, out);
        if stopped(out, errors_before) {
            return None;
        }
    }
    let mut trees: HashMap<Cow<'_, str>, BehaviorTree> = HashMap::new();
    for (index, tree) in doc.trees().enumerate() {
        let name = tree_name(index, &tree);
        if let Some(earlier) = trees.insert(name.clone(), tree) {
            out.push(
                Diagnostic::new(
                    Code::DuplicateTree,
                    tree.span,
                    format!("a second <BehaviorTree ID=\"{name}\"> replaces the one at byte {}", earlier.span.start),
                )
                .with_help("give each tree its own ID"),
            );
        }
    }
    Some(registered)
}

fn stopped(out: &Findings, errors_before: usize) -> bool {
    out.errors() > errors_before
}

struct Walker<'r> {
    registry: &'r Registry,
    root_children: usize,
}

impl Walker<'_> {
    fn tree(&self, tree: &BehaviorTree, out: &mut Findings) {
        let id = tree.id.unwrap_or("");
        self.behavior_tree_rules(id, tree.span, tree.nodes().count(), out);
        for node in tree.nodes() {
            self.node(&node, out);
        }
    }

    fn behavior_tree_rules(&self, id: &str, span: Span, children: usize, out: &mut Findings) {
        if id.is_empty() && self.root_children > 1 {
            out.push(
                Diagnostic::new(Code::MissingId, span, "The tag <BehaviorTree> must have the attribute [ID]")
                    .with_help("<root> has more than one child, so every <BehaviorTree> needs an ID"),
            );
        } else if self.registry.contains(id) {
            out.push(Diagnostic::new(
                Code::ReservedId,
                span,
                format!("The attribute [ID] of tag <BehaviorTree> must not use the name of a registered Node ({id})"),
            ));
        } else if children != 1 {
            out.push(
                Diagnostic::new(
                    Code::ChildCount,
                    span,
                    format!("The tag <BehaviorTree> with ID '{id}' must have exactly 1 child (it has {children})"),
                )
                .with_help("wrap the nodes in a <Sequence>"),
            );
        }
    }

    /// Checks `node` and its descendants; the depth is bounded by the XML parser's depth limit.
    fn node(&self, node: &Node, out: &mut Findings) {
        let children = node.nodes().count();
        match node.form() {
            NodeForm::Explicit(kind) if node.id().is_empty() => {
                out.push(Diagnostic::new(
                    Code::MissingId,
                    node.span(),
                    format!("The tag <{}> must have the attribute [ID]", kind.explicit_tag()),
                ));
            }
            NodeForm::Explicit(NodeKind::SubTree) => {
                if children != 0 {
                    out.push(Diagnostic::new(
                        Code::ChildCount,
                        node.span(),
                        format!("<SubTree> with ID '{}' should not have any child", node.id()),
                    ));
                } else if self.registry.contains(node.id()) {
                    out.push(Diagnostic::new(
                        Code::ReservedId,
                        node.id_span(),
                        format!(
                            "The attribute [ID] of tag <SubTree> must not use the name of a registered Node ({})",
                            node.id()
                        ),
                    ));
                }
            }
            NodeForm::Compact if node.id() == "BehaviorTree" => {
                let id = node.attribute("ID").unwrap_or("");
                self.behavior_tree_rules(id, node.span(), children, out);
            }
            _ => self.registered_node(node, children, out),
        }
        for child in node.nodes() {
            self.node(&child, out);
        }
    }

    fn registered_node(&self, node: &Node, children: usize, out: &mut Findings) {
        // The model resolved the node type against this registry when it was built.
        let Some(kind) = node.kind() else {
            out.push(
                Diagnostic::new(Code::UnknownNode, node.id_span(), format!("Node not recognized: {}", node.id()))
                    .with_help_opt(suggest::unknown_node(node.id(), self.registry)),
            );
            return;
        };
        let problem = match kind {
            NodeKind::Decorator if children != 1 => {
                Some(format!("The node '{}' must have exactly 1 child (it has {children})", node.id()))
            }
            NodeKind::Control if children == 0 => {
                Some(format!("The node '{}' must have 1 or more children", node.id()))
            }
            NodeKind::Action | NodeKind::Condition if children != 0 => {
                Some(format!("The node '{}' must not have any child", node.id()))
            }
            _ => None,
        };
        if let Some(message) = problem {
            out.push(Diagnostic::new(Code::ChildCount, node.span(), message));
            return;
        }
        if node.id() == "ReactiveSequence" {
            for child in node.nodes().filter(|c| !self.registry.contains(c.tag())) {
                out.push(
                    Diagnostic::new(Code::UnknownNode, child.span(), format!("Unknown node type: {}", child.tag()))
                        .with_help("children of ReactiveSequence must use the compact form (<GRASP obj=\"…\"/>)"),
                );
            }
        }
    }
}

/// Stage 6: the SubTree entries of `<TreeNodesModel>` and their ports.
fn subtree_models(model: &XmlElement, out: &mut Findings) -> HashMap<String, Vec<ModelPort>> {
    let mut models = HashMap::new();
    for entry in model.child_elements().filter(|e| e.name == "SubTree") {
        let Some(id) = entry.attribute("ID") else {
            out.push(Diagnostic::new(
                Code::ModelWithoutId,
                entry.span,
                "a <SubTree> entry of <TreeNodesModel> must have the attribute [ID]",
            ));
            continue;
        };
        let mut ports = Vec::new();
        for port in entry.child_elements().filter(|p| matches!(p.name, "input_port" | "output_port" | "inout_port")) {
            match port.attribute("name") {
                Some(name) => ports
                    .push(ModelPort { name: name.to_owned(), default: port.attribute("default").map(str::to_owned) }),
                None => out.push(Diagnostic::new(
                    Code::SubtreeModel,
                    port.span,
                    format!("<{}> in the model of SubTree '{id}' must have the attribute [name]", port.name),
                )),
            }
        }
        models.insert(id.to_owned(), ports);
    }
    models
}
