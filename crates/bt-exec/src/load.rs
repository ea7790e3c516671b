//! Loading: a [`Document`] becomes a flat [`Program`] for one [`ExecMode`], `SubTree`s expanded.
//!
//! Which tags load is data: [`REFERENCE_BUILTINS`] and [`REFERENCE_PRIMITIVES`] for the authors'
//! executor; for BtCpp mode bt-core's registry (BT.CPP's builtin table and the primitive library)
//! gives each node's category, and every registered action or condition loads as a leaf. Main
//! tree, SubTree expansion, blackboard scopes and `{key}` syntax follow
//! [`bt_core::instantiate`] in BtCpp mode; Reference mode keeps the authors' simpler rules. The
//! program is stored in preorder, so every subtree is the contiguous range `i..end`, which lets
//! the ticker reset or halt a subtree with a loop.
//!
//! Ports are read here, once (the blackboard is static, see the module docs of [`super`]):
//!
//! | node | Reference mode | BtCpp mode |
//! |---|---|---|
//! | `RetryUntilSuccessful` | `num_attempts`, missing or ≤ 0 = unbounded | `num_attempts` required, -1 = forever, other negatives fail at once |
//! | `Repeat` | — (load failure) | `num_cycles` required, -1 = forever |
//! | `Parallel` | `success_threshold`, default 0 | `success_count` (-1), `failure_count` (1), negatives count from the number of children as in BT.CPP |
//! | `Timeout` | pass-through, attributes ignored | `msec` required; 0 never times out |
//! | `Delay` / `Sleep` | — | `delay_msec` / `msec` required |
//!
//! Where BT.CPP only throws at tick time (a missing required port, a `Parallel` threshold above
//! the number of children) the loader rejects the tree instead, since every value is known here.

use super::{ExecMode, LeafKind};
use bt_core::builtins::builtin;
use bt_core::instantiate::syntax::port_key;
use bt_core::instantiate::{Blackboards, MainTreeError, Remap, ScopeId, SubtreeCall, Trees};
use bt_core::tree::{BehaviorTree, Document, Node, NodeForm, ParseError};
use bt_core::xml::XmlNode;
use bt_core::{NodeKind, Registry, Text};
use std::sync::{Arc, OnceLock};

/// The largest program the loader builds (nodes after `SubTree` expansion).
pub const MAX_PROGRAM_NODES: usize = 100_000;

/// The deepest nesting the loader builds, `SubTree` expansions counted.
pub const MAX_PROGRAM_DEPTH: usize = 4096;

/// Total blackboard entries created by `SubTree` expansions.
const MAX_ENV_ENTRIES: usize = 1_000_000;

/// Total bytes of node types, paths, parameters and blackboard values a program may hold (a
/// large attribute inside a `SubTree` used many times would otherwise be copied without bound).
pub const MAX_PROGRAM_BYTES: usize = 64 << 20;

/// The 15 primitive IDs the reference executor accepts as tags (docs/simulator.md, "Primitives").
pub const REFERENCE_PRIMITIVES: [&str; 15] = [
    "NAVIGATE_TO",
    "GRASP",
    "RELEASE",
    "PLACE_ON_TOP",
    "PLACE_INSIDE",
    "PLACE_NEXT_TO",
    "OPEN",
    "CLOSE",
    "TOGGLE_ON",
    "TOGGLE_OFF",
    "SOAK_UNDER",
    "SOAK_INSIDE",
    "WIPE",
    "CUT",
    "PLACE_NEAR_HEATING_ELEMENT",
];

/// The builtin tags of the reference executor (besides `Action` and `SubTree`).
pub const REFERENCE_BUILTINS: [&str; 5] = ["Sequence", "Fallback", "Parallel", "RetryUntilSuccessful", "Timeout"];

/// Registered by the reference executor but impossible to construct (docs/simulator.md, "Executor").
const REFERENCE_BROKEN: [&str; 3] = ["Inverter", "ForceSuccess", "ForceFailure"];

/// Why a tree did not load. Every variant that concerns a node carries its path (see
/// [`super::LeafCall::path`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LoadError {
    /// BtCpp mode: a `<SubTree>` element BT.CPP refuses to expand (an `_autoremap` that is not a bool).
    #[error("SubTree '{id}' at {path}: {reason}")]
    BadSubTree {
        /// The SubTree's ID.
        id: Text,
        /// Where.
        path: Text,
        /// BT.CPP's reason.
        reason: String,
    },
    /// The text is not XML.
    #[error("XML parse error: {0}")]
    Xml(ParseError),
    /// Reference mode: non-blank text outside the root element (Python's XML parser rejects it).
    #[error("text outside the root element: {0:?}")]
    TextOutsideRoot(Text),
    /// Reference mode: a second top-level element.
    #[error("junk after the document element: <{0}>")]
    ExtraRootElement(Text),
    /// The root element is not `<root>`.
    #[error("the root element is <{0}>, not <root>")]
    RootTag(Text),
    /// No `<BehaviorTree>` with the main tree's ID.
    #[error("no <BehaviorTree ID=\"{0}\">")]
    NoMainTree(Text),
    /// BtCpp mode: several trees and no `main_tree_to_execute`.
    #[error("several <BehaviorTree>s and no main_tree_to_execute")]
    NoMainTreeChosen,
    /// A `<BehaviorTree>` without the node(s) it needs.
    #[error("<BehaviorTree ID=\"{tree}\"> has {found} nodes, expected {expected}")]
    TreeChildren {
        /// The tree's ID.
        tree: Text,
        /// How many it has.
        found: usize,
        /// What the mode requires.
        expected: &'static str,
    },
    /// Reference mode: a tag the authors' executor does not know.
    #[error("unrecognised tag <{tag}> at {path}")]
    Unrecognised {
        /// The tag.
        tag: Text,
        /// Where.
        path: Text,
    },
    /// Reference mode: `Inverter`, `ForceSuccess`, `ForceFailure` (broken constructor).
    #[error("<{tag}> at {path} cannot be constructed by the reference executor")]
    BrokenInReference {
        /// The tag.
        tag: Text,
        /// Where.
        path: Text,
    },
    /// BtCpp mode: a node type nobody registered.
    #[error("unknown node type '{id}' at {path}")]
    UnknownNode {
        /// The node type.
        id: Text,
        /// Where.
        path: Text,
    },
    /// BtCpp mode: a registered node type (or feature) this executor does not implement.
    #[error("'{id}' at {path} is not supported: {what}")]
    Unsupported {
        /// The node type.
        id: Text,
        /// Where.
        path: Text,
        /// What is missing.
        what: &'static str,
    },
    /// A `SubTree` whose ID names no tree.
    #[error("SubTree '{id}' at {path} is not defined")]
    UndefinedSubTree {
        /// The ID.
        id: Text,
        /// Where.
        path: Text,
    },
    /// A `SubTree` that expands (directly or not) inside itself.
    #[error("SubTree cycle: {0}")]
    SubTreeCycle(String),
    /// Wrong number of children.
    #[error("'{id}' at {path} has {found} children, expected {expected}")]
    Children {
        /// The node type.
        id: Text,
        /// Where.
        path: Text,
        /// How many it has.
        found: usize,
        /// What it needs.
        expected: &'static str,
    },
    /// A required port without a value.
    #[error("'{id}' at {path} requires port '{port}'")]
    MissingPort {
        /// The node type.
        id: Text,
        /// Where.
        path: Text,
        /// The port.
        port: &'static str,
    },
    /// A port value that does not convert, or is out of range.
    #[error("'{id}' at {path}: invalid value {value:?} for port '{port}'")]
    BadPort {
        /// The node type.
        id: Text,
        /// Where.
        path: Text,
        /// The port.
        port: &'static str,
        /// The value after substitution.
        value: Text,
    },
    /// Expansion past [`MAX_PROGRAM_NODES`] nodes, [`MAX_PROGRAM_DEPTH`] levels or
    /// [`MAX_PROGRAM_BYTES`] bytes.
    #[error("the expanded tree is too large (limit {0})")]
    TooLarge(&'static str),
}

/// What a loaded node does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum NodeType {
    Sequence,
    SequenceWithMemory,
    Fallback,
    ReactiveSequence,
    ReactiveFallback,
    /// BT.CPP's Parallel with thresholds already resolved against the child count.
    Parallel {
        success: usize,
        failure: usize,
    },
    /// The reference Parallel: succeed iff at least `threshold` children succeeded.
    ReferenceParallel {
        threshold: usize,
    },
    /// `None`: unbounded.
    Retry {
        attempts: Option<u64>,
    },
    /// `None`: unbounded.
    Repeat {
        cycles: Option<u64>,
    },
    /// `None` or `Some(0)`: never fires.
    Timeout {
        msec: Option<u64>,
    },
    Delay {
        msec: u64,
    },
    Inverter,
    ForceSuccess,
    ForceFailure,
    KeepRunningUntilFailure,
    AlwaysSuccess,
    AlwaysFailure,
    Sleep {
        msec: u64,
    },
    Leaf(LeafKind),
}

/// One loaded node.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ProgramNode {
    pub(crate) kind: NodeType,
    /// Node type as written (`Sequence`, `GRASP`).
    pub(crate) id: Text,
    /// Leaf parameters after substitution (empty for non-leaves), shared with the trace.
    pub(crate) params: Arc<[(Text, Text)]>,
    pub(crate) path: Arc<str>,
    pub(crate) children: Vec<usize>,
    /// One past the last node of this subtree.
    pub(crate) end: usize,
}

/// A loaded tree: nodes in preorder, the main tree's top node first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Program {
    pub(crate) nodes: Vec<ProgramNode>,
    mode: ExecMode,
}

impl Program {
    /// Number of nodes after expansion.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the program is empty (never, for a loaded program).
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The mode it was loaded for.
    pub fn mode(&self) -> ExecMode {
        self.mode
    }

    /// Node type and path of node `i`.
    pub fn node(&self, i: usize) -> Option<(&str, &str)> {
        self.nodes.get(i).map(|n| (n.id.as_str(), &*n.path))
    }
}

fn registry() -> &'static Registry {
    static REGISTRY: OnceLock<Registry> = OnceLock::new();
    REGISTRY.get_or_init(Registry::pal_v1)
}

/// Parses `text` (PAL v1 registry) and loads it. In Reference mode, non-blank text or a second
/// element at the top level is also a failure, as for Python's XML parser.
pub fn load_text(text: &str, mode: ExecMode) -> Result<Program, LoadError> {
    let xml = bt_core::xml::parse(text).map_err(ParseError::from)?;
    if mode == ExecMode::Reference {
        let mut elements = 0;
        for node in xml.nodes() {
            match node {
                XmlNode::Text { text, .. } if !text.trim().is_empty() => {
                    let shown: String = text.trim().chars().take(40).collect();
                    return Err(LoadError::TextOutsideRoot(shown.into()));
                }
                XmlNode::Element(e) => {
                    elements += 1;
                    if elements > 1 {
                        return Err(LoadError::ExtraRootElement(e.name.into()));
                    }
                }
                _ => {}
            }
        }
    }
    let doc = Document::from_xml(xml, registry())?;
    load(&doc, mode)
}

/// Loads `doc` for `mode`: picks the main tree, classifies every node, expands `SubTree`s.
pub fn load(doc: &Document, mode: ExecMode) -> Result<Program, LoadError> {
    if doc.root_tag() != "root" {
        return Err(LoadError::RootTag(doc.root_tag().into()));
    }
    let trees = Trees::new(doc);
    let (main, tree) = match mode {
        ExecMode::Reference => {
            let id = doc.main_tree_to_execute().unwrap_or("MainTree");
            (id.into(), doc.tree(id).ok_or_else(|| LoadError::NoMainTree(id.into()))?)
        }
        ExecMode::BtCpp => trees.main(doc).map_err(|error| match error {
            MainTreeError::NotFound(id) => LoadError::NoMainTree(id.into()),
            MainTreeError::NotSpecified => LoadError::NoMainTreeChosen,
        })?,
    };
    let top = tree_top(&tree, mode)?;
    Loader {
        doc,
        trees,
        mode,
        nodes: Vec::new(),
        blackboards: Blackboards::new(main),
        env_entries: 0,
        expansions: 0,
        bytes: 0,
    }
    .build(top)
}

/// The node a tree runs: the first node (Reference) or its only node (BtCpp).
fn tree_top<'d>(tree: &BehaviorTree<'d>, mode: ExecMode) -> Result<Node<'d>, LoadError> {
    let name = || tree.id.unwrap_or_default().into();
    match mode {
        ExecMode::Reference => tree.nodes().next().ok_or_else(|| LoadError::TreeChildren {
            tree: name(),
            found: 0,
            expected: "at least 1",
        }),
        ExecMode::BtCpp => tree.top().ok_or_else(|| LoadError::TreeChildren {
            tree: name(),
            found: tree.nodes().count(),
            expected: "exactly 1",
        }),
    }
}

/// A node waiting to be built.
struct Work<'d> {
    node: Node<'d>,
    parent: Option<usize>,
    path: Text,
    /// The blackboard of the tree instance the node belongs to.
    scope: ScopeId,
    depth: usize,
}

/// How a source node is to be built: a SubTree to expand, or a node with its behaviour and the
/// category that decides how many children it takes.
enum Class {
    SubTree,
    Node(NodeType, NodeKind),
}

struct Loader<'d> {
    doc: &'d Document<'d>,
    trees: Trees<'d>,
    mode: ExecMode,
    nodes: Vec<ProgramNode>,
    /// One scope per tree instance; the entries are the literal values SubTrees pass down.
    blackboards: Blackboards<'d, Text>,
    env_entries: usize,
    expansions: usize,
    /// Bytes copied so far (see [`MAX_PROGRAM_BYTES`]).
    bytes: usize,
}

impl<'d> Loader<'d> {
    fn build(mut self, top: Node<'d>) -> Result<Program, LoadError> {
        let mut stack = vec![Work { node: top, parent: None, path: Text::from("0"), scope: ScopeId::MAIN, depth: 0 }];
        while let Some(work) = stack.pop() {
            if work.depth >= MAX_PROGRAM_DEPTH {
                return Err(LoadError::TooLarge("4096 levels"));
            }
            match self.classify(&work.node, &work.path)? {
                Class::SubTree => stack.push(self.expand(work)?),
                Class::Node(kind, category) => {
                    if self.nodes.len() >= MAX_PROGRAM_NODES {
                        return Err(LoadError::TooLarge("100000 nodes"));
                    }
                    let children: Vec<Node<'d>> = work.node.nodes().collect();
                    let take = self.check_arity(&work.node, &work.path, category, children.len())?;
                    let kind = self.resolve_ports(&work.node, &work.path, kind, work.scope, take)?;
                    let params = match kind {
                        NodeType::Leaf(_) => self.params(&work.node, work.scope),
                        _ => Vec::new(),
                    };
                    let params_bytes: usize = params.iter().map(|(k, v)| k.len() + v.len()).sum();
                    self.account(work.node.id().len() + work.path.len() + params_bytes)?;
                    let index = self.nodes.len();
                    self.nodes.push(ProgramNode {
                        kind,
                        id: work.node.id().into(),
                        params: params.into(),
                        path: Arc::from(work.path.as_str()),
                        children: Vec::new(),
                        end: index + 1,
                    });
                    if let Some(parent) = work.parent {
                        self.nodes[parent].children.push(index);
                    }
                    for (i, child) in children.into_iter().enumerate().take(take).rev() {
                        stack.push(Work {
                            node: child,
                            parent: Some(index),
                            path: format!("{}/{i}", work.path).into(),
                            scope: work.scope,
                            depth: work.depth + 1,
                        });
                    }
                }
            }
        }
        for i in (0..self.nodes.len()).rev() {
            if let Some(&last) = self.nodes[i].children.last() {
                self.nodes[i].end = self.nodes[last].end;
            }
        }
        Ok(Program { nodes: self.nodes, mode: self.mode })
    }

    /// Counts `bytes` against [`MAX_PROGRAM_BYTES`].
    fn account(&mut self, bytes: usize) -> Result<(), LoadError> {
        self.bytes = self.bytes.saturating_add(bytes);
        if self.bytes > MAX_PROGRAM_BYTES { Err(LoadError::TooLarge("64 MiB")) } else { Ok(()) }
    }

    fn classify(&self, node: &Node, path: &str) -> Result<Class, LoadError> {
        match self.mode {
            ExecMode::Reference => classify_reference(node, path),
            ExecMode::BtCpp => classify_btcpp(node, path),
        }
    }

    /// How many children to build; errors when the count is wrong for the mode.
    fn check_arity(&self, node: &Node, path: &str, category: NodeKind, found: usize) -> Result<usize, LoadError> {
        let error = |expected| LoadError::Children { id: node.id().into(), path: path.into(), found, expected };
        match (category, self.mode) {
            (NodeKind::Action | NodeKind::Condition | NodeKind::SubTree, _) => Ok(0),
            (NodeKind::Decorator, ExecMode::Reference) if found >= 1 => Ok(1),
            (NodeKind::Decorator, ExecMode::Reference) => Err(error("at least 1")),
            (NodeKind::Decorator, ExecMode::BtCpp) if found == 1 => Ok(1),
            (NodeKind::Decorator, ExecMode::BtCpp) => Err(error("exactly 1")),
            (NodeKind::Control, ExecMode::BtCpp) if found == 0 => Err(error("at least 1")),
            (NodeKind::Control, _) => Ok(found),
        }
    }

    /// The value port `port` written `value` has in `scope`: a reference to an entry is replaced
    /// by the entry's value, anything else (an unresolved reference too) stays as written.
    /// BtCpp mode reads references as BT.CPP does (`{key}` with outer spaces dropped, `{=}` or `=`
    /// for the port's own name); Reference mode only takes the exact `{key}`.
    fn resolve(&self, port: &str, value: &str, scope: ScopeId) -> Text {
        let key = match self.mode {
            ExecMode::Reference => value.strip_prefix('{').and_then(|v| v.strip_suffix('}')),
            ExecMode::BtCpp => port_key(port, value),
        };
        key.and_then(|key| self.blackboards.get(scope, key)).cloned().unwrap_or_else(|| value.into())
    }

    fn value(&self, node: &Node, name: &str, scope: ScopeId) -> Option<Text> {
        node.attribute(name).map(|v| self.resolve(name, v, scope))
    }

    fn resolve_ports(
        &self,
        node: &Node,
        path: &str,
        kind: NodeType,
        scope: ScopeId,
        children: usize,
    ) -> Result<NodeType, LoadError> {
        let bad = |port: &'static str, value: Text| LoadError::BadPort {
            id: node.id().into(),
            path: path.into(),
            port,
            value,
        };
        let missing = |port: &'static str| LoadError::MissingPort { id: node.id().into(), path: path.into(), port };
        let int = |port: &'static str| -> Result<Option<i64>, LoadError> {
            match self.value(node, port, scope) {
                None => Ok(None),
                Some(v) => v.trim().parse::<i64>().map(Some).map_err(|_| bad(port, v.clone())),
            }
        };
        let unsigned = |port: &'static str| -> Result<u64, LoadError> {
            let v = self.value(node, port, scope).ok_or_else(|| missing(port))?;
            v.trim().parse::<u64>().map_err(|_| bad(port, v.clone()))
        };
        let counter = |n: i64| if n == -1 { None } else { Some(u64::try_from(n).unwrap_or(0)) };
        Ok(match (self.mode, kind) {
            (ExecMode::Reference, NodeType::Retry { .. }) => NodeType::Retry {
                attempts: int("num_attempts")?.and_then(|k| u64::try_from(k).ok()).filter(|&k| k > 0),
            },
            (ExecMode::Reference, NodeType::Parallel { .. }) => {
                let threshold = int("success_threshold")?.unwrap_or(0).max(0);
                NodeType::ReferenceParallel { threshold: usize::try_from(threshold).unwrap_or(usize::MAX) }
            }
            (ExecMode::Reference, NodeType::Timeout { .. }) => NodeType::Timeout { msec: None },
            (ExecMode::BtCpp, NodeType::Retry { .. }) => {
                NodeType::Retry { attempts: counter(int("num_attempts")?.ok_or_else(|| missing("num_attempts"))?) }
            }
            (ExecMode::BtCpp, NodeType::Repeat { .. }) => {
                NodeType::Repeat { cycles: counter(int("num_cycles")?.ok_or_else(|| missing("num_cycles"))?) }
            }
            (ExecMode::BtCpp, NodeType::Parallel { .. }) => {
                let n = i64::try_from(children).unwrap_or(i64::MAX);
                let threshold = |port: &'static str, default: i64| -> Result<usize, LoadError> {
                    let t = int(port)?.unwrap_or(default);
                    let required = if t < 0 { n.saturating_add(t).saturating_add(1).max(0) } else { t };
                    if required > n {
                        return Err(bad(port, t.to_string().into()));
                    }
                    Ok(usize::try_from(required).unwrap_or(0))
                };
                NodeType::Parallel { success: threshold("success_count", -1)?, failure: threshold("failure_count", 1)? }
            }
            (ExecMode::BtCpp, NodeType::Timeout { .. }) => NodeType::Timeout { msec: Some(unsigned("msec")?) },
            (ExecMode::BtCpp, NodeType::Delay { .. }) => NodeType::Delay { msec: unsigned("delay_msec")? },
            (ExecMode::BtCpp, NodeType::Sleep { .. }) => NodeType::Sleep { msec: unsigned("msec")? },
            (_, other) => other,
        })
    }

    fn params(&self, node: &Node, scope: ScopeId) -> Vec<(Text, Text)> {
        let skip: &[&str] = match self.mode {
            ExecMode::Reference => &["ID", "name"],
            ExecMode::BtCpp => &bt_core::builtins::RESERVED_ATTRIBUTES,
        };
        node.attributes()
            .filter(|a| !skip.contains(&a.name))
            .map(|a| (a.name.into(), self.resolve(a.name, a.value, scope)))
            .collect()
    }

    /// Replaces a `SubTree` by the top node of the tree it names, in a new blackboard scope. BtCpp
    /// mode remaps as BT.CPP does ([`SubtreeCall::parse`]; `TreeNodesModel` defaults are not
    /// applied); Reference mode copies every attribute's value into the new scope.
    fn expand(&mut self, work: Work<'d>) -> Result<Work<'d>, LoadError> {
        let id = work.node.id();
        let (call, tree) = match self.mode {
            ExecMode::Reference => {
                let remapping = work
                    .node
                    .attributes()
                    .map(|a| (a.name.into(), Remap::Literal(self.resolve(a.name, a.value, work.scope))));
                (SubtreeCall { autoremap: false, remapping: remapping.collect() }, self.doc.tree(id))
            }
            ExecMode::BtCpp => {
                let call = SubtreeCall::parse(&work.node, &[]).map_err(|error| LoadError::BadSubTree {
                    id: id.into(),
                    path: work.path.clone(),
                    reason: error.to_string(),
                })?;
                (call, self.trees.get(id))
            }
        };
        let tree = tree.ok_or_else(|| LoadError::UndefinedSubTree { id: id.into(), path: work.path.clone() })?;
        self.expansions += 1;
        if self.expansions > MAX_PROGRAM_NODES {
            return Err(LoadError::TooLarge("100000 SubTree expansions"));
        }
        let top = tree_top(&tree, self.mode)?;
        self.env_entries += call.remapping.len();
        if self.env_entries > MAX_ENV_ENTRIES {
            return Err(LoadError::TooLarge("1000000 blackboard entries"));
        }
        let bytes = call.remapping.iter().map(|(port, remap)| match remap {
            Remap::Key(value) | Remap::Literal(value) => port.len() + value.len(),
        });
        self.account(bytes.sum())?;
        let scope = self
            .blackboards
            .enter(work.scope, id, &call, |value: &str| Text::from(value))
            .map_err(|cycle| LoadError::SubTreeCycle(cycle.trees.join(" -> ")))?;
        Ok(Work {
            node: top,
            parent: work.parent,
            path: format!("{}:{id}", work.path).into(),
            scope,
            depth: work.depth + 1,
        })
    }
}

/// What builtin `id` does, for the BT.CPP builtins the executor implements.
fn behaviour(id: &str) -> Option<NodeType> {
    Some(match id {
        "Sequence" => NodeType::Sequence,
        "SequenceWithMemory" => NodeType::SequenceWithMemory,
        "Fallback" => NodeType::Fallback,
        "ReactiveSequence" => NodeType::ReactiveSequence,
        "ReactiveFallback" => NodeType::ReactiveFallback,
        "Parallel" => NodeType::Parallel { success: 0, failure: 0 },
        "RetryUntilSuccessful" => NodeType::Retry { attempts: None },
        "Repeat" => NodeType::Repeat { cycles: None },
        "Timeout" => NodeType::Timeout { msec: None },
        "Delay" => NodeType::Delay { msec: 0 },
        "Inverter" => NodeType::Inverter,
        "ForceSuccess" => NodeType::ForceSuccess,
        "ForceFailure" => NodeType::ForceFailure,
        "KeepRunningUntilFailure" => NodeType::KeepRunningUntilFailure,
        "AlwaysSuccess" => NodeType::AlwaysSuccess,
        "AlwaysFailure" => NodeType::AlwaysFailure,
        "Sleep" => NodeType::Sleep { msec: 0 },
        _ => return None,
    })
}

/// The reference executor dispatches on the tag; a builtin's category is its BT.CPP one.
fn classify_reference(node: &Node, path: &str) -> Result<Class, LoadError> {
    let tag = node.tag();
    let unrecognised = || LoadError::Unrecognised { tag: tag.into(), path: path.into() };
    match node.form() {
        NodeForm::Explicit(NodeKind::Action) => Ok(Class::Node(NodeType::Leaf(LeafKind::Action), NodeKind::Action)),
        NodeForm::Explicit(NodeKind::SubTree) => Ok(Class::SubTree),
        NodeForm::Explicit(_) => Err(unrecognised()),
        NodeForm::Compact => {
            if REFERENCE_BUILTINS.contains(&tag) {
                let category = builtin(tag).map(|m| m.kind).ok_or_else(unrecognised)?;
                Ok(Class::Node(behaviour(tag).ok_or_else(unrecognised)?, category))
            } else if REFERENCE_PRIMITIVES.contains(&tag) {
                Ok(Class::Node(NodeType::Leaf(LeafKind::Action), NodeKind::Action))
            } else if REFERENCE_BROKEN.contains(&tag) {
                Err(LoadError::BrokenInReference { tag: tag.into(), path: path.into() })
            } else {
                Err(unrecognised())
            }
        }
    }
}

/// BT.CPP dispatches on the registered node type: bt-core's builtin table, then the category the
/// document's registry gave the node.
fn classify_btcpp(node: &Node, path: &str) -> Result<Class, LoadError> {
    let unsupported = |what| LoadError::Unsupported { id: node.id().into(), path: path.into(), what };
    if node.kind() == Some(NodeKind::SubTree) {
        return Ok(Class::SubTree);
    }
    if node.attributes().any(|a| bt_core::builtins::SCRIPT_HOOKS.contains(&a.name)) {
        return Err(unsupported("script hooks (_skipIf, _while, …)"));
    }
    if let Some(manifest) = builtin(node.id()) {
        return match (behaviour(node.id()), manifest.kind) {
            (Some(kind), category) => Ok(Class::Node(kind, category)),
            (None, NodeKind::Action | NodeKind::Condition) => {
                Err(unsupported("needs a runtime blackboard or scripting"))
            }
            (None, _) => Err(unsupported("builtin not implemented by the symbolic executor")),
        };
    }
    match node.kind() {
        Some(NodeKind::Action) => Ok(Class::Node(NodeType::Leaf(LeafKind::Action), NodeKind::Action)),
        Some(NodeKind::Condition) => Ok(Class::Node(NodeType::Leaf(LeafKind::Condition), NodeKind::Condition)),
        Some(_) => Err(unsupported("builtin not implemented by the symbolic executor")),
        None => Err(LoadError::UnknownNode { id: node.id().into(), path: path.into() }),
    }
}

// The cause is part of the message, so it is not also the error's `source()` (an error chain
// would print it twice).
impl From<ParseError> for LoadError {
    fn from(e: ParseError) -> Self {
        LoadError::Xml(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ref_load(xml: &str) -> Result<Program, LoadError> {
        load_text(xml, ExecMode::Reference)
    }

    fn tree(body: &str) -> String {
        format!(r#"<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree">{body}</BehaviorTree></root>"#)
    }

    #[test]
    fn programs_are_preorder_with_contiguous_subtrees() {
        let p =
            ref_load(&tree("<Sequence><Fallback><GRASP obj='a'/><OPEN obj='b'/></Fallback><CUT obj='c'/></Sequence>"))
                .unwrap();
        let ids: Vec<_> = p.nodes.iter().map(|n| (n.id.as_str(), &*n.path, n.end)).collect();
        assert_eq!(
            ids,
            [
                ("Sequence", "0", 5),
                ("Fallback", "0/0", 4),
                ("GRASP", "0/0/0", 3),
                ("OPEN", "0/0/1", 4),
                ("CUT", "0/1", 5)
            ]
        );
        assert_eq!(p.nodes[0].children, [1, 4]);
    }

    #[test]
    fn reference_mode_rejects_what_the_authors_executor_rejects() {
        for (body, want) in [
            ("<Sequence><Condition ID='IS_OPEN' obj='x'/></Sequence>", "unrecognised tag <Condition>"),
            ("<ReactiveSequence><GRASP obj='x'/></ReactiveSequence>", "unrecognised tag <ReactiveSequence>"),
            ("<Inverter><GRASP obj='x'/></Inverter>", "cannot be constructed"),
            ("<Sequence><AlwaysSuccess/></Sequence>", "unrecognised tag <AlwaysSuccess>"),
            ("<Sequence><PUSH obj='x'/></Sequence>", "unrecognised tag <PUSH>"),
            ("<Sequence><FLIP obj='x'/></Sequence>", "unrecognised tag <FLIP>"),
            ("<Repeat num_cycles='2'><GRASP obj='x'/></Repeat>", "unrecognised tag <Repeat>"),
            ("<Control ID='Sequence'><GRASP obj='x'/></Control>", "unrecognised tag <Control>"),
            ("<RetryUntilSuccessful num_attempts='x'><GRASP/></RetryUntilSuccessful>", "invalid value"),
            ("<Timeout/>", "has 0 children"),
        ] {
            let error = ref_load(&tree(body)).unwrap_err().to_string();
            assert!(error.contains(want), "{body}: {error}");
        }
        assert!(matches!(
            ref_load("<root><BehaviorTree ID='Main'><GRASP/></BehaviorTree></root>"),
            Err(LoadError::NoMainTree(_))
        ));
        assert!(matches!(
            ref_load("<Root><BehaviorTree ID='MainTree'><GRASP/></BehaviorTree></Root>"),
            Err(LoadError::RootTag(_))
        ));
        assert!(matches!(ref_load("<root><Sequence/></root>"), Err(LoadError::NoMainTree(_))));
        assert!(matches!(ref_load(&format!("plan: {}", tree("<GRASP/>"))), Err(LoadError::TextOutsideRoot(_))));
        assert!(matches!(ref_load(&format!("{}<root/>", tree("<GRASP/>"))), Err(LoadError::ExtraRootElement(_))));
        assert!(matches!(ref_load("<root><BehaviorTree ID='MainTree'></Sequence></root>"), Err(LoadError::Xml(_))));
        // Unknown IDs in the explicit form load: the primitive layer fails them at run time.
        assert!(ref_load(&tree("<Sequence><Action ID='GO_TO' obj='x'/><Action/></Sequence>")).is_ok());
        // The tree's first node runs; comments and later nodes are ignored.
        assert_eq!(ref_load(&tree("<!-- c --><GRASP obj='a'/><CUT obj='b'/>")).unwrap().len(), 1);
    }

    #[test]
    fn reference_ports() {
        let kind = |body: &str| ref_load(&tree(body)).unwrap().nodes[0].kind;
        assert_eq!(kind("<RetryUntilSuccessful><GRASP/></RetryUntilSuccessful>"), NodeType::Retry { attempts: None });
        assert_eq!(
            kind("<RetryUntilSuccessful num_attempts='-1'><GRASP/></RetryUntilSuccessful>"),
            NodeType::Retry { attempts: None }
        );
        assert_eq!(
            kind("<RetryUntilSuccessful num_attempts='0'><GRASP/></RetryUntilSuccessful>"),
            NodeType::Retry { attempts: None }
        );
        assert_eq!(
            kind("<RetryUntilSuccessful num_attempts=' 3'><GRASP/></RetryUntilSuccessful>"),
            NodeType::Retry { attempts: Some(3) }
        );
        assert_eq!(kind("<Timeout msec='1'><GRASP/></Timeout>"), NodeType::Timeout { msec: None });
        assert_eq!(kind("<Parallel><GRASP/></Parallel>"), NodeType::ReferenceParallel { threshold: 0 });
        assert_eq!(
            kind("<Parallel success_threshold='2'><GRASP/></Parallel>"),
            NodeType::ReferenceParallel { threshold: 2 }
        );
    }

    #[test]
    fn subtrees_expand_with_substitution() {
        let xml = r#"<root main_tree_to_execute="MainTree">
            <BehaviorTree ID="MainTree"><Sequence><SubTree ID="Pick" target="cup" name="n"/><SubTree ID="Pick" target="mug"/></Sequence></BehaviorTree>
            <BehaviorTree ID="Pick"><Sequence><GRASP obj="{target}"/><SubTree ID="Put" where="{target}"/><OPEN obj="{missing}"/></Sequence></BehaviorTree>
            <BehaviorTree ID="Put"><PLACE_ON_TOP obj="{where}" name="x"/></BehaviorTree></root>"#;
        let p = ref_load(xml).unwrap();
        let leaves: Vec<_> = p
            .nodes
            .iter()
            .filter(|n| matches!(n.kind, NodeType::Leaf(_)))
            .map(|n| (n.id.as_str(), &*n.path, n.params[0].1.as_str(), n.params.len()))
            .collect();
        assert_eq!(
            leaves,
            [
                ("GRASP", "0/0:Pick/0", "cup", 1),
                ("PLACE_ON_TOP", "0/0:Pick/1:Put", "cup", 1),
                ("OPEN", "0/0:Pick/2", "{missing}", 1),
                ("GRASP", "0/1:Pick/0", "mug", 1),
                ("PLACE_ON_TOP", "0/1:Pick/1:Put", "mug", 1),
                ("OPEN", "0/1:Pick/2", "{missing}", 1),
            ]
        );
        assert!(matches!(ref_load(&tree("<SubTree ID='Nope'/>")), Err(LoadError::UndefinedSubTree { .. })));
    }

    #[test]
    fn subtree_cycles_and_blowups_are_load_failures() {
        let cycle = r#"<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><SubTree ID="A"/></BehaviorTree>
            <BehaviorTree ID="A"><Sequence><GRASP/><SubTree ID="B"/></Sequence></BehaviorTree>
            <BehaviorTree ID="B"><SubTree ID="A"/></BehaviorTree></root>"#;
        for mode in [ExecMode::Reference, ExecMode::BtCpp] {
            let error = load_text(cycle, mode).unwrap_err();
            assert_eq!(error, LoadError::SubTreeCycle("A -> B -> A".into()), "{mode:?}");
        }
        let self_cycle = r#"<root><BehaviorTree ID="MainTree"><SubTree ID="MainTree"/></BehaviorTree></root>"#;
        assert!(matches!(ref_load(self_cycle), Err(LoadError::SubTreeCycle(_))));
        // 2^20 leaves through 20 levels of doubling: refused, not built.
        let mut xml = String::from(r#"<root><BehaviorTree ID="MainTree"><SubTree ID="T0"/></BehaviorTree>"#);
        for i in 0..20 {
            xml += &format!(
                r#"<BehaviorTree ID="T{i}"><Sequence><SubTree ID="T{0}"/><SubTree ID="T{0}"/></Sequence></BehaviorTree>"#,
                i + 1
            );
        }
        xml += r#"<BehaviorTree ID="T20"><GRASP/></BehaviorTree></root>"#;
        assert!(matches!(ref_load(&xml), Err(LoadError::TooLarge(_))));
        // A 900 KiB parameter copied 2^7 times passes 64 MiB: refused.
        let mut xml = String::from(r#"<root><BehaviorTree ID="MainTree"><SubTree ID="T0"/></BehaviorTree>"#);
        for i in 0..7 {
            xml += &format!(
                r#"<BehaviorTree ID="T{i}"><Sequence><SubTree ID="T{0}"/><SubTree ID="T{0}"/></Sequence></BehaviorTree>"#,
                i + 1
            );
        }
        xml += &format!(r#"<BehaviorTree ID="T7"><GRASP obj="{}"/></BehaviorTree></root>"#, "x".repeat(900 << 10));
        assert_eq!(ref_load(&xml), Err(LoadError::TooLarge("64 MiB")));
        assert!(ref_load(&xml.replace("T0\"/></BehaviorTree>", "T1\"/></BehaviorTree>")).is_ok(), "2^6 copies fit");
    }

    #[test]
    fn btcpp_mode_loads_builtins_and_checks_ports() {
        let bt = |body: &str| load_text(&tree(body), ExecMode::BtCpp);
        assert!(bt("<ReactiveSequence><Condition ID='IS_OPEN' obj='x'/><Inverter><AlwaysFailure/></Inverter></ReactiveSequence>").is_ok());
        let p = bt("<Parallel success_count='-1' failure_count='-1'><GRASP/><GRASP/><GRASP/></Parallel>").unwrap();
        assert_eq!(p.nodes[0].kind, NodeType::Parallel { success: 3, failure: 3 });
        assert!(matches!(bt("<Parallel success_count='4'><GRASP/></Parallel>"), Err(LoadError::BadPort { .. })));
        assert!(matches!(
            bt("<RetryUntilSuccessful><GRASP/></RetryUntilSuccessful>"),
            Err(LoadError::MissingPort { .. })
        ));
        assert!(matches!(bt("<Timeout><GRASP/></Timeout>"), Err(LoadError::MissingPort { .. })));
        assert!(matches!(bt("<Sequence/>"), Err(LoadError::Children { .. })));
        assert!(matches!(bt("<Inverter><GRASP/><GRASP/></Inverter>"), Err(LoadError::Children { .. })));
        assert!(matches!(bt("<GO_TO obj='x'/>"), Err(LoadError::UnknownNode { .. })));
        assert!(matches!(bt("<SetBlackboard value='1' output_key='k'/>"), Err(LoadError::Unsupported { .. })));
        assert!(matches!(bt("<IfThenElse><GRASP/><GRASP/></IfThenElse>"), Err(LoadError::Unsupported { .. })));
        assert!(matches!(bt("<GRASP obj='x' _skipIf='true'/>"), Err(LoadError::Unsupported { .. })));
        let two =
            "<root><BehaviorTree ID='A'><GRASP/></BehaviorTree><BehaviorTree ID='B'><GRASP/></BehaviorTree></root>";
        assert_eq!(load_text(two, ExecMode::BtCpp), Err(LoadError::NoMainTreeChosen));
        assert!(matches!(
            load_text("<root><BehaviorTree><GRASP/><GRASP/></BehaviorTree></root>", ExecMode::BtCpp),
            Err(LoadError::TreeChildren { .. })
        ));
    }

    #[test]
    fn btcpp_subtree_remapping() {
        let xml = r#"<root main_tree_to_execute="Main">
            <BehaviorTree ID="Main"><SubTree ID="Outer" obj="cup" n="3"/></BehaviorTree>
            <BehaviorTree ID="Outer"><SubTree ID="Inner" thing="{obj}" count="{n}" _autoremap="true"/></BehaviorTree>
            <BehaviorTree ID="Inner"><RetryUntilSuccessful num_attempts="{count}"><Sequence><GRASP obj="{thing}"/><OPEN obj="{obj}"/><CUT obj="{nope}"/></Sequence></RetryUntilSuccessful></BehaviorTree></root>"#;
        let p = load_text(xml, ExecMode::BtCpp).unwrap();
        assert_eq!(p.nodes[0].kind, NodeType::Retry { attempts: Some(3) });
        let params: Vec<_> = p.nodes[2..].iter().map(|n| n.params[0].1.as_str()).collect();
        assert_eq!(params, ["cup", "cup", "{nope}"]);
        let unresolved = xml.replace("count=\"{n}\"", "");
        assert!(matches!(load_text(&unresolved, ExecMode::BtCpp), Err(LoadError::BadPort { .. })));
    }

    #[test]
    fn btcpp_subtree_ports_follow_btcpp_4_8_2() {
        // The cases of bt-core's remap_values goldens, observed through a leaf's parameter.
        let xml = |sub: &str, leaf: &str| {
            format!(
                r#"<root main_tree_to_execute="Main">
                <BehaviorTree ID="Main"><SubTree ID="Mid" target="cup" other="mug"/></BehaviorTree>
                <BehaviorTree ID="Mid"><SubTree ID="Sub"{sub}/></BehaviorTree>
                <BehaviorTree ID="Sub">{leaf}</BehaviorTree></root>"#
            )
        };
        let param = |mode, sub: &str, leaf: &str| {
            load_text(&xml(sub, leaf), mode).map(|p| p.nodes[0].params[0].1.to_string()).map_err(|e| e.to_string())
        };
        let bt = |sub: &str, leaf: &str| param(ExecMode::BtCpp, sub, leaf);
        let grasp = r#"<GRASP obj="{target}"/>"#;
        assert_eq!(bt(r#" target="{=}""#, grasp).as_deref(), Ok("cup"));
        assert_eq!(bt(r#" target="=""#, grasp).as_deref(), Ok("="), "a bare = on a SubTree is a literal");
        assert_eq!(bt(r#" target=" {=} ""#, grasp).as_deref(), Ok("{target}"), "key \"=\" has no entry");
        assert_eq!(bt(r#" target=" {target} ""#, grasp).as_deref(), Ok("cup"));
        assert_eq!(bt(r#" thing="{ target }""#, r#"<GRASP obj="{thing}"/>"#).as_deref(), Ok("{thing}"));
        for on in ["true", "True", "TRUE", "1"] {
            assert_eq!(bt(&format!(r#" _autoremap="{on}""#), grasp).as_deref(), Ok("cup"), "{on}");
        }
        for off in ["false", "False", "FALSE", "0"] {
            assert_eq!(bt(&format!(r#" _autoremap="{off}""#), grasp).as_deref(), Ok("{target}"), "{off}");
        }
        for bad in [" true", "yes", ""] {
            let error = bt(&format!(r#" _autoremap="{bad}""#), grasp).unwrap_err();
            assert!(error.contains("invalid bool conversion"), "{bad:?}: {error}");
        }
        // A node's own port: {=}, a bare = and outer spaces read the entry.
        let auto = r#" _autoremap="true""#;
        for value in ["{=}", "=", " {target} "] {
            assert_eq!(bt(auto, &format!(r#"<GRASP target="{value}"/>"#)).as_deref(), Ok("cup"), "{value:?}");
        }
        // Reference mode keeps the authors' rules: only an exact {key} is replaced.
        let reference = |sub: &str| param(ExecMode::Reference, sub, grasp);
        assert_eq!(reference(r#" target="{=}""#).as_deref(), Ok("{=}"));
        assert_eq!(reference(r#" target=" {target} ""#).as_deref(), Ok(" {target} "));
        assert_eq!(reference(r#" target="{target}" _autoremap="True""#).as_deref(), Ok("cup"));
    }
}
