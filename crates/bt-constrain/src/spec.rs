//! What the output must look like: allowed primitives, objects, layout and tree shape, checked
//! against the primitive library before any grammar is built.

use crate::error::{ConstrainError, Result};
use bt_core::allowed::{check_object_name, check_primitive};
use bt_core::manifest::Requirement;
use bt_core::prompt::Signature;
use bt_core::{NodeKind, PortType, Registry};

/// The required format of one generation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConstraintSpec {
    /// The prompt's "Allowed Actions" (library primitive IDs, or IDs of `declared`); must not
    /// be empty.
    pub allowed_actions: Vec<String>,
    /// Action signatures the prompt declares itself (the lexical synonyms `GRAB(obj)` and
    /// two-parameter forms `PLACE_ON_TOP(obj, surface)` of augmented records): an allowed action
    /// declared here is written with exactly these parameters, each naming an object, in place
    /// of the library's entry; it need not be in the library.
    pub declared: Vec<Signature>,
    /// The prompt's "Allowed Conditions"; empty: no `<Condition>` nodes.
    pub allowed_conditions: Vec<String>,
    /// The prompt's "Available Objects"; `None`: any snake_case name.
    pub objects: Option<ObjectList>,
    /// Whether the `scene_analysis:` block and `Plan:` come before the tree.
    pub require_scene_analysis: bool,
    /// Which `<root>` layouts are accepted.
    pub tree_format: TreeFormat,
    /// Which nodes may appear and how large the tree may grow.
    pub structure: Structure,
}

/// The objects that `obj`-like parameters may name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObjectList {
    /// The names, as the prompt lists them (`table`, `can_of_soda_1`, `cabinet.n.01_1`).
    pub names: Vec<String>,
    /// Whether `name_N` (N = 1..=99) is accepted for every listed `name` that is not already
    /// numbered, as the benchmark prompts ask when several instances of one kind are present.
    pub numbered_instances: bool,
}

/// The `<root>` layouts the grammar accepts. Both name the main tree `MainTree`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TreeFormat {
    /// `<root main_tree_to_execute="MainTree">`: the training data's layout.
    V3,
    /// `<root BTCPP_format="4" main_tree_to_execute="MainTree">`: BehaviorTree.CPP 4's layout.
    V4,
    /// Either of the two.
    Either,
}

/// The node types a tree may use and its size limits. Every limit is at least 1; the limits
/// bound the output, so sampling always ends.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Structure {
    /// Builtin control nodes (`Sequence`, `Fallback`); the tree's top node is one of them.
    pub controls: Vec<String>,
    /// Builtin decorators (`RetryUntilSuccessful`, `Timeout`); their required ports become
    /// typed attributes.
    pub decorators: Vec<String>,
    /// Control nodes nested inside each other, the top one included (1: a flat list).
    pub max_depth: usize,
    /// Children of the top control node.
    pub max_children: usize,
    /// Children of every nested control node.
    pub max_nested_children: usize,
    /// Decorators wrapped around one node.
    pub max_decorators: usize,
    /// Names of subtrees: the main tree may use `<SubTree ID="name"/>` for each, and every one
    /// is defined, in this order, after it (a grammar cannot match a reference to a free
    /// name, so the names are the caller's). Empty: no subtrees.
    pub subtrees: Vec<String>,
}

impl Structure {
    /// A flat `<Sequence>` of actions and conditions: the base dataset's shape.
    pub fn linear() -> Self {
        Self { controls: vec!["Sequence".into()], decorators: Vec::new(), max_depth: 1, ..Self::default() }
    }
}

impl Default for Structure {
    /// The shapes of the augmented dataset: `Sequence` and `Fallback` nested up to four deep,
    /// `RetryUntilSuccessful` and `Timeout` up to three around a node, 32 top-level children.
    fn default() -> Self {
        Self {
            controls: vec!["Sequence".into(), "Fallback".into()],
            decorators: vec!["RetryUntilSuccessful".into(), "Timeout".into()],
            max_depth: 4,
            max_children: 32,
            max_nested_children: 6,
            max_decorators: 3,
            subtrees: Vec::new(),
        }
    }
}

impl ConstraintSpec {
    /// The training format (scene analysis, `Plan:`, v3 tree of the default structure) for
    /// `allowed_actions`, with no conditions and any object names.
    pub fn new<S: Into<String>>(allowed_actions: impl IntoIterator<Item = S>) -> Self {
        Self {
            allowed_actions: allowed_actions.into_iter().map(Into::into).collect(),
            declared: Vec::new(),
            allowed_conditions: Vec::new(),
            objects: None,
            require_scene_analysis: true,
            tree_format: TreeFormat::V3,
            structure: Structure::default(),
        }
    }

    /// Checks the spec against `registry`: every name must exist with the right category, and
    /// every decorator port the grammar writes must have a type it can constrain.
    pub fn check(&self, registry: &Registry) -> Result<()> {
        if self.allowed_actions.is_empty() {
            return Err(ConstrainError::NoActions);
        }
        for signature in &self.declared {
            signature
                .check()
                .map_err(|reason| ConstrainError::InvalidSignature { signature: signature.to_string(), reason })?;
        }
        for name in &self.allowed_actions {
            if self.declaration(name).is_none() {
                check_primitive(registry, name, NodeKind::Action)?;
            }
        }
        for name in &self.allowed_conditions {
            check_primitive(registry, name, NodeKind::Condition)?;
        }
        if let Some(objects) = &self.objects {
            objects.check()?;
        }
        self.structure.check(registry)
    }

    /// The declared signature of action `id`, if the prompt declares one.
    pub fn declaration(&self, id: &str) -> Option<&Signature> {
        self.declared.iter().find(|s| s.id == id)
    }
}

impl ObjectList {
    /// The listed names, each admitting numbered instances when `numbered_instances`.
    pub fn new<S: Into<String>>(names: impl IntoIterator<Item = S>, numbered_instances: bool) -> Self {
        Self { names: names.into_iter().map(Into::into).collect(), numbered_instances }
    }

    fn check(&self) -> Result<()> {
        if self.names.is_empty() {
            return Err(ConstrainError::NoObjects);
        }
        self.names.iter().try_for_each(|name| check_object_name(name).map_err(ConstrainError::from))
    }
}

impl Structure {
    fn check(&self, registry: &Registry) -> Result<()> {
        for (limit, name) in [
            (self.max_depth, "max_depth"),
            (self.max_children, "max_children"),
            (self.max_nested_children, "max_nested_children"),
        ] {
            if limit == 0 {
                return Err(ConstrainError::ZeroLimit(name));
            }
        }
        if self.controls.is_empty() {
            return Err(ConstrainError::ZeroLimit("controls"));
        }
        for id in &self.controls {
            check_builtin(registry, id, NodeKind::Control)?;
        }
        for id in &self.decorators {
            check_builtin(registry, id, NodeKind::Decorator)?;
        }
        for (i, name) in self.subtrees.iter().enumerate() {
            check_subtree_name(registry, name, &self.subtrees[..i])?;
        }
        Ok(())
    }
}

/// A subtree name is an identifier that no node type and no earlier subtree has.
fn check_subtree_name(registry: &Registry, name: &str, earlier: &[String]) -> Result<()> {
    let invalid = |reason| Err(ConstrainError::InvalidSubtree { name: name.to_owned(), reason });
    let identifier = name.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !identifier {
        invalid("a subtree name is a letter followed by letters, digits and '_'")
    } else if name == "MainTree" || earlier.iter().any(|e| e == name) {
        invalid("the name is already a tree of the document")
    } else if registry.contains(name) {
        invalid("the name is a registered node type")
    } else {
        Ok(())
    }
}

/// A builtin of `kind` whose required ports all have scalar types, and no tick-time child count
/// narrower than its category's.
fn check_builtin(registry: &Registry, id: &str, kind: NodeKind) -> Result<()> {
    let role = if kind == NodeKind::Control { "control" } else { "decorator" };
    let unsupported = |reason: String| Err(ConstrainError::UnsupportedNode { id: id.to_owned(), role, reason });
    let Some(manifest) = registry.get(id).filter(|m| m.builtin) else {
        return unsupported("it is not a BehaviorTree.CPP builtin".into());
    };
    if manifest.kind != kind {
        return unsupported(format!("it is a {}", manifest.kind));
    }
    if manifest.tick_children.is_some() {
        return unsupported("it needs a fixed number of children".into());
    }
    let required = manifest.ports.iter().filter(|p| p.required != Requirement::Optional);
    for port in required {
        if !matches!(port.ty, PortType::Int | PortType::Unsigned | PortType::Bool | PortType::Double) {
            return unsupported(format!(
                "its port '{}' has type {}, which no grammar constrains",
                port.name,
                port.ty.cpp_name()
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(spec: &ConstraintSpec) -> String {
        spec.check(&Registry::pal_v1()).unwrap_err().to_string()
    }

    #[test]
    fn bad_input_gets_precise_errors() {
        assert_eq!(err(&ConstraintSpec::new(Vec::<String>::new())), ConstrainError::NoActions.to_string());
        let message = err(&ConstraintSpec::new(["NAVIGATE_TO", "GRAB"]));
        assert!(
            message.contains("action 'GRAB' is not in the primitive library")
                && message.contains("did you mean GRASP?"),
            "{message}"
        );
        assert!(err(&ConstraintSpec::new(["Sequence"])).contains("(it is a control)"));
        let mut spec = ConstraintSpec::new(["GRASP"]);
        spec.allowed_conditions = vec!["GRASP".into()];
        assert!(err(&spec).contains("condition 'GRASP'"), "{}", err(&spec));
    }

    #[test]
    fn declared_signatures_stand_in_for_the_library() {
        let mut spec = ConstraintSpec::new(["GRAB", "PLACE_ON_TOP"]);
        assert!(err(&spec).contains("'GRAB' is not in the primitive library"));
        spec.declared = Signature::parse_list("GRAB(obj), PLACE_ON_TOP(obj, surface)");
        assert!(spec.check(&Registry::pal_v1()).is_ok());
        spec.declared.push(Signature::parse("GO_TO(Obj)"));
        assert!(err(&spec).contains("signature 'GO_TO(Obj)' cannot be written as a node"), "{}", err(&spec));
    }

    #[test]
    fn object_lists_are_checked_name_by_name() {
        let mut spec = ConstraintSpec::new(["GRASP"]);
        spec.objects = Some(ObjectList::new(Vec::<String>::new(), false));
        assert_eq!(err(&spec), ConstrainError::NoObjects.to_string());
        for (name, reason) in
            [("", "empty"), ("_cup", "start with"), ("red cup", "only ASCII"), ("cup\"", "only ASCII")]
        {
            spec.objects = Some(ObjectList::new(["table", name], true));
            assert!(err(&spec).contains(reason), "{name:?}: {}", err(&spec));
        }
        spec.objects = Some(ObjectList::new(["table", "cabinet.n.01_1", "7up_can"], true));
        assert!(spec.check(&Registry::pal_v1()).is_ok());
    }

    #[test]
    fn structure_nodes_must_be_constrainable_builtins() {
        let mut spec = ConstraintSpec::new(["GRASP"]);
        spec.structure.decorators.push("Sequence".into());
        assert!(err(&spec).contains("Sequence cannot be used as a decorator: it is a control"));
        spec.structure = Structure::default();
        spec.structure.decorators.push("Precondition".into());
        assert!(err(&spec).contains("port 'if' has type std::string"), "{}", err(&spec));
        spec.structure = Structure { controls: vec!["IfThenElse".into()], ..Structure::default() };
        assert!(err(&spec).contains("fixed number of children"));
        spec.structure = Structure { max_children: 0, ..Structure::default() };
        assert_eq!(err(&spec), ConstrainError::ZeroLimit("max_children").to_string());
        spec.structure =
            Structure { decorators: vec!["Repeat".into(), "Inverter".into(), "Delay".into()], ..Structure::default() };
        assert!(spec.check(&Registry::pal_v1()).is_ok());
    }
}
