//! `conformant`: the tree uses only the allowed primitives, each with its required parameters and
//! no others. This is the reference system's check (`validate_bt_xml`), extended to every tree of
//! the document, to conditions and to the compact form. BT.CPP would load many non-conformant trees
//! (a missing `obj` only fails at tick), so these rules never change `btcpp_valid`.

use crate::Options;
use crate::codes::Code;
use crate::diagnostic::Diagnostic;
use crate::findings::Findings;
use crate::suggest;
use bt_core::manifest::Requirement;
use bt_core::tree::{Document, Node, NodeForm};
use bt_core::{NodeKind, PortType, Registry};

/// Checks every node of every tree.
pub fn check(doc: &Document, registry: &Registry, options: &Options, out: &mut Findings) {
    for tree in doc.trees() {
        for node in tree.walk() {
            check_node(&node, registry, options, out);
        }
    }
}

fn check_node(node: &Node, registry: &Registry, options: &Options, out: &mut Findings) {
    let Some(kind) = node.kind() else { return };
    if let NodeForm::Explicit(written) = node.form()
        && written != kind
        && written != NodeKind::SubTree
    {
        out.push(
            Diagnostic::new(
                Code::CategoryMismatch,
                node.span(),
                format!("{} is a {kind} but is written as <{}>", node.id(), written.explicit_tag()),
            )
            .with_help(format!("write <{} ID=\"{}\" …>", kind.explicit_tag(), node.id())),
        );
    }
    if !matches!(kind, NodeKind::Action | NodeKind::Condition) {
        return;
    }
    // Library nodes' manifests carry their parameters as ports and their required parameters as
    // `Requirement::AtTick`.
    let Some(manifest) = node.manifest(registry).filter(|m| !m.builtin) else {
        out.push(
            Diagnostic::new(
                Code::NotAllowed,
                node.id_span(),
                format!("{} is a BehaviorTree.CPP builtin, not a robot primitive", node.id()),
            )
            .with_help("use only the primitives of the library"),
        );
        return;
    };
    let allowed = match kind {
        NodeKind::Condition => options.allowed_conditions.as_ref(),
        _ => options.allowed_actions.as_ref(),
    };
    if let Some(allowed) = allowed.filter(|a| !a.contains(node.id())) {
        let list: Vec<_> = allowed.iter().map(String::as_str).collect();
        let noun = if kind == NodeKind::Condition { "conditions" } else { "actions" };
        out.push(Diagnostic::new(
            Code::NotAllowed,
            node.id_span(),
            format!("{} is not among the allowed {noun} [{}]", node.id(), list.join(", ")),
        ));
    }
    for port in manifest.ports.iter().filter(|p| p.required == Requirement::AtTick) {
        if node.attribute(&port.name).is_none() {
            out.push(
                Diagnostic::new(
                    Code::MissingParam,
                    node.span(),
                    format!("{} lacks its required parameter '{}'", node.id(), port.name),
                )
                .with_help(format!("add {}=\"…\"", port.name)),
            );
        }
    }
    for attribute in node.attributes().filter(|a| a.name != "name") {
        match manifest.port(attribute.name) {
            None => {
                out.push(
                    Diagnostic::new(
                        Code::UnknownParam,
                        attribute.name_span,
                        format!("{} has no parameter '{}'", node.id(), attribute.name),
                    )
                    .with_help(suggest::undeclared_port(attribute.name, manifest)),
                );
            }
            Some(port) if port.ty == PortType::String && attribute.value.trim().is_empty() => {
                out.push(Diagnostic::new(
                    Code::EmptyParam,
                    attribute.value_span,
                    format!("{}'s parameter '{}' is empty", node.id(), attribute.name),
                ));
            }
            Some(_) => {}
        }
    }
}
