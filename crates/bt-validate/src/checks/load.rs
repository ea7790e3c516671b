//! Stage 8 of BT.CPP's loader: choosing the main tree and instantiating it, SubTrees expanded
//! where referenced. Only what the main tree reaches is checked (unused trees get warnings):
//! attribute classes, undeclared ports, load-time value conversion, blackboard port types,
//! constructor-required ports, script syntax, SubTree remapping and models, cycles.

use super::structure::Registered;
use super::tick;
use crate::codes::Code;
use crate::convert;
use crate::diagnostic::Diagnostic;
use crate::script;
use crate::suggest;
use bt_core::builtins::{RESERVED_ATTRIBUTES, SCRIPT_HOOKS};
use bt_core::manifest::{NodeManifest, Requirement};
use bt_core::tree::{BehaviorTree, Document, Node, NodeForm};
use bt_core::{NodeKind, PortType, Registry};
use std::collections::{HashMap, HashSet};

/// Nodes the validator instantiates beyond the document's own before it gives up on a tree whose
/// SubTrees multiply (BT.CPP would instantiate them all, slowly).
const EXTRA_NODE_BUDGET: usize = 1_000_000;

/// Whether BT.CPP treats `name` as a port (first character an ASCII letter, not reserved).
pub fn is_port_candidate(name: &str) -> bool {
    // Of the reserved names only `name` and `ID` start with a letter.
    debug_assert!(RESERVED_ATTRIBUTES.iter().all(|r| r.starts_with('_') || *r == "name" || *r == "ID"));
    name.as_bytes().first().is_some_and(u8::is_ascii_alphabetic) && name != "name" && name != "ID"
}

/// The conversion check's notion of a blackboard reference: `{…}`, at least 3 characters, no trimming.
fn is_reference_literal(value: &str) -> bool {
    value.len() >= 3 && value.starts_with('{') && value.ends_with('}')
}

/// The blackboard key a port value refers to (`{key}` with spaces trimmed, `{=}` or `=` for the
/// port's own name), if it is a reference.
fn remapped_key<'v>(port: &'v str, value: &'v str) -> Option<&'v str> {
    if value == "{=}" || value == "=" {
        return Some(port);
    }
    let trimmed = value.trim_matches(' ');
    (value.len() >= 3 && trimmed.len() >= 3 && trimmed.starts_with('{') && trimmed.ends_with('}'))
        .then(|| &trimmed[1..trimmed.len() - 1])
}

/// Runs stage 8 on the main tree. Errors and warnings go to `out`.
pub fn check(doc: &Document, registry: &Registry, registered: &Registered<'_>, out: &mut Vec<Diagnostic>) {
    let main = match doc.main_tree_to_execute() {
        Some(name) => match registered.trees.get(name) {
            Some(tree) => (name, *tree),
            None => {
                let attribute = doc.root_attributes.iter().find(|a| a.name == "main_tree_to_execute");
                let span = attribute.map_or(doc.root_span, |a| a.value_span);
                let mut names: Vec<_> = registered.trees.keys().map(AsRef::as_ref).collect();
                names.sort_unstable();
                let help = if names.is_empty() {
                    format!("there is no <BehaviorTree>: put the nodes inside <BehaviorTree ID=\"{name}\">")
                } else {
                    format!("the trees are: {}", names.join(", "))
                };
                out.push(
                    Diagnostic::new(Code::MainTree, span, format!("Can't find a tree with name: {name}"))
                        .with_help(help),
                );
                return;
            }
        },
        None if registered.trees.len() == 1 => {
            let (name, tree) = registered.trees.iter().next().expect("one tree");
            (name.as_ref(), *tree)
        }
        None => {
            let help = if registered.trees.is_empty() {
                "there is no <BehaviorTree>: put the nodes inside <BehaviorTree ID=\"MainTree\">"
            } else {
                "with several trees, say which one runs: <root main_tree_to_execute=\"…\">"
            };
            out.push(
                Diagnostic::new(Code::MainTree, doc.root_span, "[main_tree_to_execute] was not specified correctly")
                    .with_help(help),
            );
            return;
        }
    };
    let mut loader = Loader { doc, registry, registered, out, scopes: vec![Scope::new(main.0, None)], budget: None };
    if loader.instantiate(main.1).is_err() || registered.trees.len() == 1 {
        return;
    }
    // Unused trees: BT.CPP never instantiates them, so their problems are only warnings.
    let reached: HashSet<&str> = loader.scopes.iter().map(|s| s.tree).collect();
    for (name, tree) in &registered.trees {
        if !reached.contains(name.as_ref()) {
            for node in tree.walk() {
                let mut problems = Vec::new();
                node_checks(node, manifest_of(node, registry), &mut problems);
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
}

/// One blackboard: a tree instance's, with its SubTree remapping into the parent.
struct Scope<'a> {
    tree: &'a str,
    parent: Option<usize>,
    entries: HashMap<String, PortType>,
    remap: HashMap<String, String>,
    autoremap: bool,
}

impl<'a> Scope<'a> {
    fn new(tree: &'a str, parent: Option<usize>) -> Self {
        Self { tree, parent, entries: HashMap::new(), remap: HashMap::new(), autoremap: false }
    }
}

/// The instantiation stopped at a load error.
struct Stop;

struct Loader<'a, 'd> {
    doc: &'a Document,
    registry: &'a Registry,
    registered: &'a Registered<'d>,
    out: &'a mut Vec<Diagnostic>,
    scopes: Vec<Scope<'a>>,
    /// Nodes left to instantiate; set when the first SubTree is expanded (before that, every node
    /// instantiated is one of the document's own).
    budget: Option<usize>,
}

impl<'d> Loader<'_, 'd> {
    /// Instantiates `tree` depth first with an explicit stack, parents before children and each
    /// SubTree expanded where it is referenced, as BT.CPP does.
    fn instantiate(&mut self, tree: &'d BehaviorTree) -> Result<(), Stop> {
        let mut stack: Vec<(&'d Node, usize)> = tree.top().map(|n| (n, 0)).into_iter().collect();
        while let Some((node, scope)) = stack.pop() {
            if let Some(budget) = &mut self.budget {
                if *budget == 0 {
                    self.out.push(Diagnostic::new(
                        Code::TooLarge,
                        node.span,
                        format!("expanding the SubTrees creates more than {EXTRA_NODE_BUDGET} extra nodes; refusing to continue"),
                    ));
                    return Err(Stop);
                }
                *budget -= 1;
            }
            let manifest = manifest_of(node, self.registry);
            if !node_checks(node, manifest, self.out) {
                return Err(Stop);
            }
            let Some(manifest) = manifest else {
                // Only a SubTree has no manifest here: stage 5 guarantees every other node type.
                debug_assert_eq!(node.form, NodeForm::Explicit(NodeKind::SubTree));
                if self.budget.is_none() {
                    let document_nodes: usize = self.doc.trees().map(|t| t.walk().count()).sum();
                    self.budget = Some(document_nodes + EXTRA_NODE_BUDGET);
                }
                let (target, child_scope) = self.subtree(node, scope)?;
                if let Some(top) = target.top() {
                    stack.push((top, child_scope));
                }
                continue;
            };
            self.type_blackboard(node, manifest, scope)?;
            tick::node_warnings(node, manifest, self.out);
            let before = stack.len();
            stack.extend(node.nodes().map(|child| (child, scope)));
            stack[before..].reverse();
        }
        Ok(())
    }

    /// Remaps a SubTree's blackboard, checks its model and target, and returns the target tree
    /// with the new scope.
    fn subtree(&mut self, node: &'d Node, parent: usize) -> Result<(&'d BehaviorTree, usize), Stop> {
        let mut autoremap = false;
        let mut remapping: Vec<(String, String)> = Vec::new();
        for attribute in &node.attributes {
            let value =
                if attribute.value == "{=}" { format!("{{{}}}", attribute.name) } else { attribute.value.to_string() };
            if attribute.name == "_autoremap" {
                match convert::boolean(&value) {
                    Some(b) => autoremap = b,
                    None => {
                        self.out.push(Diagnostic::new(
                            Code::BadPortValue,
                            attribute.value_span,
                            format!("convertFromString(): invalid bool conversion of _autoremap=\"{value}\""),
                        ));
                        return Err(Stop);
                    }
                }
            } else if is_port_candidate(&attribute.name) {
                remapping.push((attribute.name.to_string(), value));
            }
        }
        if let Some(model) = self.registered.models.get(node.id.as_str()) {
            for port in model {
                if autoremap || remapping.iter().any(|(name, _)| *name == port.name) {
                    continue;
                }
                match port.default.as_deref().filter(|d| !d.is_empty()) {
                    Some(default) => remapping.push((port.name.clone(), default.to_owned())),
                    None => {
                        self.out.push(
                            Diagnostic::new(
                                Code::SubtreeModel,
                                node.span,
                                format!(
                                    "In the <TreeNodesModel> the <Subtree ID=\"{}\"> is defining a mandatory port called [{}], but you are not remapping it",
                                    node.id, port.name
                                ),
                            )
                            .with_help(format!("add {}=\"{{…}}\" or _autoremap=\"true\"", port.name)),
                        );
                        return Err(Stop);
                    }
                }
            }
        }
        let Some(target) = self.registered.trees.get(node.id.as_str()).copied() else {
            self.out.push(Diagnostic::new(
                Code::UnknownTree,
                node.id_span,
                format!("Can't find a tree with name: {}", node.id),
            ));
            return Err(Stop);
        };
        let mut ancestor = Some(parent);
        while let Some(index) = ancestor {
            if self.scopes[index].tree == node.id {
                self.out.push(
                    Diagnostic::new(
                        Code::SubtreeCycle,
                        node.id_span,
                        format!("Recursive behavior tree cycle detected: tree '{}' references itself (directly or indirectly)", node.id),
                    )
                    .with_help("BehaviorTree.CPP 4.8.2 recurses until it crashes on this tree"),
                );
                return Err(Stop);
            }
            ancestor = self.scopes[index].parent;
        }
        let mut scope = Scope::new(&node.id, Some(parent));
        scope.autoremap = autoremap;
        for (name, value) in remapping {
            match remapped_key(&name, &value) {
                Some(key) => {
                    scope.remap.insert(name.clone(), key.to_owned());
                }
                // A literal is stored as an untyped string entry of the SubTree's own blackboard.
                None => {
                    scope.entries.insert(name, PortType::Any);
                }
            }
        }
        self.scopes.push(scope);
        Ok((target, self.scopes.len() - 1))
    }

    /// Creates the blackboard entries of `node`'s referenced ports and checks their types agree.
    fn type_blackboard(&mut self, node: &Node, manifest: &NodeManifest, scope: usize) -> Result<(), Stop> {
        for port in &manifest.ports {
            let Some(attribute) = node.attributes.iter().find(|a| a.name == port.name) else { continue };
            let Some(key) = remapped_key(&port.name, &attribute.value) else { continue };
            match self.entry(scope, key) {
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
                None => self.create_entry(scope, key, port.ty),
            }
        }
        Ok(())
    }

    /// Follows `key` through remapping to the scope that owns it.
    fn owner(&self, mut scope: usize, key: &str) -> (usize, String) {
        if let Some(root_key) = key.strip_prefix('@') {
            return (0, root_key.to_owned());
        }
        let mut key = key.to_owned();
        loop {
            let s = &self.scopes[scope];
            if s.entries.contains_key(&key) {
                return (scope, key);
            }
            let Some(parent) = s.parent else { return (scope, key) };
            if let Some(mapped) = s.remap.get(&key) {
                key = mapped.clone();
            } else if !s.autoremap || key.starts_with('_') {
                // Not remapped, and autoremapping skips private `_` keys: the entry is local.
                return (scope, key);
            }
            scope = parent;
        }
    }

    fn entry(&self, scope: usize, key: &str) -> Option<PortType> {
        let (owner, key) = self.owner(scope, key);
        self.scopes[owner].entries.get(&key).copied()
    }

    fn create_entry(&mut self, scope: usize, key: &str, ty: PortType) {
        let (owner, key) = self.owner(scope, key);
        self.scopes[owner].entries.insert(key, ty);
    }
}

/// The manifest BT.CPP instantiates `node` from: none for a SubTree (its ID names a tree).
fn manifest_of<'r>(node: &Node, registry: &'r Registry) -> Option<&'r NodeManifest> {
    match node.form {
        NodeForm::Explicit(NodeKind::SubTree) => None,
        _ => registry.get(&node.id),
    }
}

/// The per-node checks of BT.CPP's `createNodeFromXML` and the node constructors, in BT.CPP's
/// order: an `ID` on a compact node, each attribute in source order (undeclared port, value
/// conversion), constructor-required ports, then script syntax. Returns `false` after the first
/// error, as BT.CPP throws there.
pub fn node_checks(node: &Node, manifest: Option<&NodeManifest>, out: &mut Vec<Diagnostic>) -> bool {
    if node.form == NodeForm::Compact {
        if node.id == "BehaviorTree" {
            out.push(
                Diagnostic::new(Code::UnknownNode, node.id_span, "BehaviorTree is not a registered node")
                    .with_help("a <BehaviorTree> belongs directly under <root>; reference it with <SubTree ID=\"…\"/>"),
            );
            return false;
        }
        if let Some(id) = node.attributes.iter().find(|a| a.name == "ID") {
            out.push(
                Diagnostic::new(
                    Code::MissingId,
                    id.name_span,
                    format!("Attribute [ID] is not allowed in <{}>", node.id),
                )
                .with_help(format!("write <Action ID=\"{}\" …> or drop the ID", id.value)),
            );
            return false;
        }
    }
    for attribute in &node.attributes {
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
        if !is_port_candidate(&attribute.name) {
            continue;
        }
        let Some(port) = manifest.port(&attribute.name) else {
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
                .with_help(suggest::undeclared_port(&attribute.name, manifest)),
            );
            return false;
        };
        if port.ty.is_strong()
            && !is_reference_literal(&attribute.value)
            && !convert::converts(&attribute.value, port.ty)
        {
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
            match node.attributes.iter().find(|a| a.name == port.name) {
                None => {
                    let code = if port.script { Code::MissingLoadPort } else { Code::MissingEntryPort };
                    out.push(Diagnostic::new(code, node.span, format!("Missing port [{}] in {}", port.name, node.id)));
                    return false;
                }
                // An empty Script/Precondition code loads (BT.CPP skips it); blanks do not.
                Some(a) if port.script && !a.value.is_empty() && !is_reference_literal(&a.value) => {
                    if let Err(reason) = script::check(&a.value) {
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
    for hook in SCRIPT_HOOKS {
        if let Some(a) = node.attributes.iter().find(|a| a.name.starts_with('_') && a.name == hook)
            && let Err(reason) = script::check(&a.value)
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
