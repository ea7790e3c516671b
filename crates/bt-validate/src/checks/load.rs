//! Stage 8 of BT.CPP's loader: choosing the main tree and instantiating it, SubTrees expanded
//! where referenced. Only what the main tree reaches is checked (unused trees get warnings):
//! attribute classes, undeclared ports, load-time value conversion, blackboard port types,
//! constructor-required ports, script syntax, SubTree remapping and models, cycles. Main tree,
//! remapping, blackboard scopes and the `{key}` syntax are bt-core's [`bt_core::instantiate`].

use super::structure::Registered;
use super::tick;
use crate::codes::Code;
use crate::convert;
use crate::diagnostic::Diagnostic;
use crate::findings::Findings;
use crate::script;
use crate::suggest;
use bt_core::builtins::SCRIPT_HOOKS;
use bt_core::instantiate::syntax::{is_port_name, port_key, skips_conversion};
use bt_core::instantiate::{
    Blackboards, MainTreeError, ModelPort, ScopeId, SubtreeCall, SubtreeError, Trees, tree_name,
};
use bt_core::manifest::{NodeManifest, Requirement};
use bt_core::tree::{BehaviorTree, Document, Node, NodeForm, NodeRun};
use bt_core::{NodeKind, PortType, Registry};
use std::collections::HashSet;

/// Nodes the validator instantiates beyond the document's own before it gives up on a tree whose
/// SubTrees multiply (BT.CPP would instantiate them all, slowly).
const EXTRA_NODE_BUDGET: usize = 1_000_000;

/// Runs stage 8 on the main tree. Errors and warnings go to `out`.
pub fn check(doc: &Document, registry: &Registry, registered: &Registered, out: &mut Findings) {
    let trees = Trees::new(doc);
    let (main_name, main) = match trees.main(doc) {
        Ok(main) => main,
        Err(error) => {
            out.push(main_tree_error(doc, &trees, error));
            return;
        }
    };
    let mut loader = Loader {
        doc,
        registry,
        registered,
        trees: &trees,
        out,
        blackboards: Blackboards::new(main_name),
        budget: None,
    };
    if loader.instantiate(main).is_err() || trees.len() == 1 {
        return;
    }
    // Unused trees: BT.CPP never instantiates them, so their problems are only warnings.
    let reached: HashSet<&str> = loader.blackboards.trees().collect();
    for (index, tree) in doc.trees().enumerate() {
        let name = tree_name(index, &tree);
        let registered_here = trees.get(&name).is_some_and(|t| t.span == tree.span);
        if !registered_here || reached.contains(name.as_ref()) {
            continue;
        }
        for node in tree.walk() {
            let mut problems = Findings::default();
            node_checks(&node, manifest_of(&node, registry), &mut problems);
            loader.out.extend(problems.into_iter().filter(Diagnostic::is_error).map(|d| {
                let message = format!("in unused tree '{name}' (not checked by BT.CPP): {}", d.message);
                Diagnostic {
                    code: Code::UnusedTree,
                    severity: Code::UnusedTree.severity(),
                    message: message.into(),
                    ..d
                }
            }));
        }
    }
}

/// The diagnostic for a document whose main tree BT.CPP cannot choose.
fn main_tree_error(doc: &Document, trees: &Trees<'_>, error: MainTreeError) -> Diagnostic {
    match &error {
        MainTreeError::NotFound(name) => {
            let attribute = doc.root_attributes().named("main_tree_to_execute");
            let span = attribute.map_or(doc.root_span(), |a| a.value_span);
            let mut names: Vec<_> = trees.iter().map(|(name, _)| name).collect();
            names.sort_unstable();
            let help = if names.is_empty() {
                format!("there is no <BehaviorTree>: put the nodes inside <BehaviorTree ID=\"{name}\">")
            } else {
                format!("the trees are: {}", names.join(", "))
            };
            Diagnostic::new(Code::MainTree, span, error.to_string()).with_help(help)
        }
        MainTreeError::NotSpecified => {
            let help = if trees.is_empty() {
                "there is no <BehaviorTree>: put the nodes inside <BehaviorTree ID=\"MainTree\">"
            } else {
                "with several trees, say which one runs: <root main_tree_to_execute=\"…\">"
            };
            Diagnostic::new(Code::MainTree, doc.root_span(), error.to_string()).with_help(help)
        }
    }
}

/// The instantiation stopped at a load error.
struct Stop;

struct Loader<'a, 'd> {
    doc: &'a Document<'d>,
    registry: &'a Registry,
    registered: &'a Registered,
    trees: &'a Trees<'d>,
    out: &'a mut Findings,
    /// One scope per tree instance; an entry is the type of the port that created it.
    blackboards: Blackboards<'d, PortType>,
    /// Nodes left to instantiate; set when the first SubTree is expanded (before that, every node
    /// instantiated is one of the document's own).
    budget: Option<usize>,
}

impl<'d> Loader<'_, 'd> {
    /// Instantiates `tree` depth first with an explicit stack, parents before children and each
    /// SubTree expanded where it is referenced, as BT.CPP does.
    fn instantiate(&mut self, tree: BehaviorTree<'d>) -> Result<(), Stop> {
        // The siblings left at each level with their scope, innermost last: memory grows with the
        // depth, not the width.
        let mut stack: Vec<(NodeRun<'d>, ScopeId)> =
            tree.top().map(|n| (n.alone(), ScopeId::MAIN)).into_iter().collect();
        while let Some((run, scope)) = stack.last_mut() {
            let scope = *scope;
            let Some(node) = run.next() else {
                stack.pop();
                continue;
            };
            if let Some(budget) = &mut self.budget {
                if *budget == 0 {
                    self.out.push(Diagnostic::new(
                        Code::TooLarge,
                        node.span(),
                        format!("expanding the SubTrees creates more than {EXTRA_NODE_BUDGET} extra nodes; refusing to continue"),
                    ));
                    return Err(Stop);
                }
                *budget -= 1;
            }
            let manifest = manifest_of(&node, self.registry);
            if !node_checks(&node, manifest, self.out) {
                return Err(Stop);
            }
            let Some(manifest) = manifest else {
                // Only a SubTree has no manifest here: stage 5 guarantees every other node type.
                debug_assert_eq!(node.form(), NodeForm::Explicit(NodeKind::SubTree));
                if self.budget.is_none() {
                    let document_nodes: usize = self.doc.trees().map(|t| t.walk().count()).sum();
                    self.budget = Some(document_nodes + EXTRA_NODE_BUDGET);
                }
                let (target, child_scope) = self.subtree(&node, scope)?;
                if let Some(top) = target.top() {
                    stack.push((top.alone(), child_scope));
                }
                continue;
            };
            self.type_blackboard(&node, manifest, scope)?;
            tick::node_warnings(&node, manifest, self.out);
            stack.push((node.nodes(), scope));
        }
        Ok(())
    }

    /// Reads a SubTree's remapping (checked against its model), finds its target and opens the
    /// target's blackboard scope.
    fn subtree(&mut self, node: &Node<'d>, parent: ScopeId) -> Result<(BehaviorTree<'d>, ScopeId), Stop> {
        let model: Vec<ModelPort<'_>> = self.registered.models.get(node.id()).map_or_else(Vec::new, |ports| {
            ports.iter().map(|p| ModelPort { name: &p.name, default: p.default.as_deref() }).collect()
        });
        let call = match SubtreeCall::parse(node, &model) {
            Ok(call) => call,
            Err(error) => {
                let diagnostic = match &error {
                    SubtreeError::BadAutoremap(attribute) => {
                        Diagnostic::new(Code::BadPortValue, attribute.value_span, error.to_string())
                    }
                    SubtreeError::UnmappedPort { port, .. } => {
                        Diagnostic::new(Code::SubtreeModel, node.span(), error.to_string())
                            .with_help(format!("add {port}=\"{{…}}\" or _autoremap=\"true\""))
                    }
                };
                self.out.push(diagnostic);
                return Err(Stop);
            }
        };
        let Some(target) = self.trees.get(node.id()) else {
            self.out.push(Diagnostic::new(
                Code::UnknownTree,
                node.id_span(),
                format!("Can't find a tree with name: {}", node.id()),
            ));
            return Err(Stop);
        };
        match self.blackboards.enter(parent, node.id(), &call, |_| PortType::Any) {
            Ok(scope) => Ok((target, scope)),
            Err(_) => {
                self.out.push(
                    Diagnostic::new(
                        Code::SubtreeCycle,
                        node.id_span(),
                        format!("Recursive behavior tree cycle detected: tree '{}' references itself (directly or indirectly)", node.id()),
                    )
                    .with_help("BehaviorTree.CPP 4.8.2 recurses until it crashes on this tree"),
                );
                Err(Stop)
            }
        }
    }

    /// Creates the blackboard entries of `node`'s referenced ports and checks their types agree.
    fn type_blackboard(&mut self, node: &Node, manifest: &NodeManifest, scope: ScopeId) -> Result<(), Stop> {
        for port in &manifest.ports {
            let Some(attribute) = node.attributes().named(&port.name) else { continue };
            let Some(key) = port_key(&port.name, attribute.value) else { continue };
            match self.blackboards.get(scope, key).copied() {
                Some(earlier) => {
                    if earlier.is_strong() && port.ty.is_strong() && earlier != port.ty && earlier != PortType::String {
                        self.out.push(Diagnostic::new(
                            Code::BlackboardType,
                            attribute.value_span,
                            format!(
                                "The creation of the tree failed because the port [{key}] was initially created with type [{}] and, later type [{}] was used somewhere else.",
                                earlier.cpp_name(),
                                port.ty.cpp_name()
                            ),
                        ));
                        return Err(Stop);
                    }
                }
                None => self.blackboards.insert(scope, key, port.ty),
            }
        }
        Ok(())
    }
}

/// The manifest BT.CPP instantiates `node` from: none for a SubTree (its ID names a tree).
fn manifest_of<'r>(node: &Node, registry: &'r Registry) -> Option<&'r NodeManifest> {
    match node.form() {
        NodeForm::Explicit(NodeKind::SubTree) => None,
        _ => node.manifest(registry),
    }
}

/// The per-node checks of BT.CPP's `createNodeFromXML` and the node constructors, in BT.CPP's
/// order: an `ID` on a compact node, each attribute in source order (undeclared port, value
/// conversion), constructor-required ports, then script syntax. Returns `false` after the first
/// error, as BT.CPP throws there.
pub fn node_checks(node: &Node, manifest: Option<&NodeManifest>, out: &mut Findings) -> bool {
    if node.form() == NodeForm::Compact {
        if node.id() == "BehaviorTree" {
            out.push(
                Diagnostic::new(Code::UnknownNode, node.id_span(), "BehaviorTree is not a registered node")
                    .with_help("a <BehaviorTree> belongs directly under <root>; reference it with <SubTree ID=\"…\"/>"),
            );
            return false;
        }
        if let Some(id) = node.attributes().named("ID") {
            out.push(
                Diagnostic::new(
                    Code::MissingId,
                    id.name_span,
                    format!("Attribute [ID] is not allowed in <{}>", node.id()),
                )
                .with_help(format!("write <Action ID=\"{}\" …> or drop the ID", id.value)),
            );
            return false;
        }
    }
    for attribute in node.attributes() {
        if attribute.name == "__shared_blackboard" {
            out.push(
                Diagnostic::new(
                    Code::IgnoredAttribute,
                    attribute.name_span,
                    "__shared_blackboard is a v3 attribute that BT.CPP 4 ignores",
                )
                .with_help("use _autoremap=\"true\" to share the blackboard in v4"),
            );
        }
        let Some(manifest) = manifest else { continue };
        if !is_port_name(attribute.name) {
            continue;
        }
        let Some(port) = manifest.port(attribute.name) else {
            out.push(
                Diagnostic::new(
                    Code::UndeclaredPort,
                    attribute.name_span,
                    format!(
                        "a port with name [{}] is found in the XML (<{}>) but not in the providedPorts() of its registered node type.",
                        attribute.name,
                        node.tag()
                    ),
                )
                .with_help(suggest::undeclared_port(attribute.name, manifest)),
            );
            return false;
        };
        if port.ty.is_strong() && !skips_conversion(attribute.value) && !convert::converts(attribute.value, port.ty) {
            out.push(Diagnostic::new(
                Code::BadPortValue,
                attribute.value_span,
                format!(
                    "The port with name \"{}\" and value \"{}\" can not be converted to {}",
                    port.name,
                    attribute.value,
                    port.ty.cpp_name()
                ),
            ));
            return false;
        }
    }
    if let Some(manifest) = manifest {
        for port in manifest.ports.iter().filter(|p| p.required == Requirement::AtLoad) {
            match node.attributes().named(&port.name) {
                None => {
                    let code = if port.script { Code::MissingLoadPort } else { Code::MissingEntryPort };
                    out.push(Diagnostic::new(
                        code,
                        node.span(),
                        format!("Missing port [{}] in {}", port.name, node.id()),
                    ));
                    return false;
                }
                // An empty Script/Precondition code loads (BT.CPP skips it); blanks do not.
                Some(a) if port.script && !a.value.is_empty() && !skips_conversion(a.value) => {
                    if let Err(reason) = script::check(a.value) {
                        out.push(Diagnostic::new(
                            Code::Script,
                            a.value_span,
                            format!("Error in the script \"{}\": {reason}", a.value),
                        ));
                        return false;
                    }
                }
                Some(_) => {}
            }
        }
    }
    // Every hook starts with `_`: most nodes have no such attribute to look for.
    let hooked = node.attributes().any(|a| a.name.starts_with('_'));
    for hook in SCRIPT_HOOKS.iter().filter(|_| hooked) {
        if let Some(a) = node.attributes().named(hook)
            && let Err(reason) = script::check(a.value)
        {
            out.push(Diagnostic::new(
                Code::Script,
                a.value_span,
                format!("Error in the script \"{}\" of {hook}: {reason}", a.value),
            ));
            return false;
        }
    }
    true
}
