//! Rules BT.CPP checks only when the tree is ticked: the tree loads, but fails at run time.
//! Reported as warnings; they never change `btcpp_valid`.

use crate::codes::Code;
use crate::convert;
use crate::diagnostic::Diagnostic;
use crate::findings::Findings;
use bt_core::PortType;
use bt_core::manifest::{NodeManifest, Requirement};
use bt_core::tree::Node;

/// Tick-time warnings for one instantiated node.
pub fn node_warnings(node: &Node, manifest: &NodeManifest, out: &mut Findings) {
    // Library primitives' required parameters are a conformance matter (reported there).
    if manifest.builtin {
        for port in manifest.ports.iter().filter(|p| p.required == Requirement::AtTick) {
            if node.attribute(&port.name).is_none() {
                out.push(
                    Diagnostic::new(
                        Code::TickMissingPort,
                        node.span(),
                        format!("Missing parameter [{}] in {}", port.name, node.id()),
                    )
                    .with_help(format!(
                        "{} fails on its first tick without {}",
                        node.id(),
                        port.name
                    )),
                );
            }
        }
    }
    let children = node.nodes().count();
    if let Some(range) = &manifest.tick_children
        && !range.contains(&children)
    {
        let wanted = if range.start() == range.end() {
            range.start().to_string()
        } else {
            format!("{} to {}", range.start(), range.end())
        };
        out.push(Diagnostic::new(
            Code::TickChildCount,
            node.span(),
            format!("{} must have {wanted} children (it has {children}); it fails at its first tick", node.id()),
        ));
    }
    let id = node.id();
    for (port, limit_name) in
        [("success_count", "Parallel"), ("failure_count", "Parallel"), ("max_failures", "ParallelAll")]
    {
        if id != limit_name {
            continue;
        }
        let Some(value) = node.attribute(port).and_then(|v| v.parse::<i64>().ok()) else { continue };
        if value > children as i64 {
            out.push(Diagnostic::new(
                Code::TickChildCount,
                node.span(),
                format!("{port}={value} exceeds the {children} children of {}: Number of children is less than threshold. Can never succeed.", node.id()),
            ));
        }
    }
    for port in manifest.ports.iter().filter(|p| p.ty == PortType::NodeStatus) {
        if let Some(value) = node.attribute(&port.name)
            && !value.starts_with('{')
            && !convert::node_status(value)
        {
            out.push(
                Diagnostic::new(
                    Code::TickBadValue,
                    node.span(),
                    format!("{}=\"{value}\" is not a NodeStatus; {} fails at its first tick", port.name, node.id()),
                )
                .with_help("use SUCCESS, FAILURE, RUNNING, IDLE or SKIPPED"),
            );
        }
    }
}
