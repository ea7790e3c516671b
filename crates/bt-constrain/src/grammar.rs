//! The Lark grammar (llguidance's dialect) of the required output, derived from a checked
//! [`ConstraintSpec`] and the registry: primitive parameters and decorator ports come from
//! `bt_core`, not from tables here.
//!
//! Design: every repetition and every free-text field is bounded (children per control, nesting
//! depth, decorators per node, characters per string, whitespace runs, one comment per node), so
//! each accepted output is finite and a sampler that keeps to the mask always ends, even one
//! that never chooses the end-of-sequence token on its own. Whitespace between elements is
//! explicit (newlines and indentation as the dataset writes them, no more than 48 characters
//! in a run). A comment may stand only right before a node, one per node, as every answer of
//! the dataset writes them (`<!-- Grasp cup -->` above `<Action ID="GRASP" …/>`): a model
//! cannot fill its budget with comments, because each one costs a node and nodes are bounded.

use crate::error::Result;
use crate::spec::{ConstraintSpec, ObjectList, TreeFormat};
use bt_core::extract::SCENE_FIELDS;
use bt_core::manifest::{NodeManifest, Requirement};
use bt_core::prompt::Signature;
use bt_core::{PortType, Registry};
use std::fmt::Write;

/// Characters of a quoted scene-analysis name (`target`, `destination`, or one item of a list).
pub const MAX_NAME_STRING: usize = 200;
/// Characters of a quoted scene-analysis sentence.
pub const MAX_PROSE: usize = 600;
/// Items of a `target: [..]` or `destination: [..]` list.
pub const MAX_NAMES: usize = 8;
/// Characters of an XML comment's text.
pub const MAX_COMMENT: usize = 120;

/// The main tree's ID, in both layouts.
const MAIN_TREE: &str = "MainTree";

/// Text characters the grammar lets through: no quotes, backslashes, angle brackets or control
/// characters, so strings need no escaping and no `<root` can hide in them.
const TEXT_CHAR: &str = r#"[^"\\<>\x00-\x1f\x7f\x{FFFE}\x{FFFF}]"#;
/// Comment characters: as text, and never `--`.
const COMMENT_CHAR: &str = r#"[^\-<>\x00-\x1f\x7f\x{FFFE}\x{FFFF}]"#;

/// The Lark grammar of outputs that satisfy `spec`, after checking `spec` against `registry`.
pub fn lark(spec: &ConstraintSpec, registry: &Registry) -> Result<String> {
    spec.check(registry)?;
    let mut g = String::from("%llguidance {}\n\n");
    if spec.require_scene_analysis {
        g.push_str("start: scene_analysis PLAN tree\n");
        scene_analysis(&mut g);
    } else {
        g.push_str("start: tree\n");
    }
    tree(&mut g, spec, registry);
    Ok(g)
}

/// Texts that move an unfinished output toward its end, most closing first: what
/// [`crate::TokenConstraint::finish`] tries when the grammar forces nothing.
pub fn closing_texts(spec: &ConstraintSpec, registry: &Registry) -> Vec<String> {
    let mut texts: Vec<String> = ["\"", "]", "-->", "/>", ">", "</"].map(String::from).into();
    texts.extend(root_opens(spec.tree_format));
    texts.push(format!("<BehaviorTree ID=\"{MAIN_TREE}\">"));
    let fewest_params = spec.allowed_actions.iter().min_by_key(|id| match spec.declaration(id) {
        Some(signature) => signature.param_names().len(),
        None => registry.get(id).map_or(0, |m| required_ports(m).count()),
    });
    texts.extend(fewest_params.map(|id| format!("<Action ID=\"{id}\"")));
    texts.push(format!("<{}>", spec.structure.controls[0]));
    texts.push(match &spec.objects {
        Some(list) => list.names[0].clone(),
        None => "a".into(),
    });
    texts.extend(["1", "true"].map(String::from));
    texts
}

fn scene_analysis(g: &mut String) {
    g.push_str("scene_analysis: SA_TARGET names");
    for (i, field) in SCENE_FIELDS.iter().enumerate().skip(1) {
        let value = if i == 1 { "names" } else { "PROSE" };
        write!(g, " SA_{} {value}", field.to_uppercase()).unwrap();
    }
    g.push('\n');
    writeln!(g, "SA_TARGET: {}", quote(&format!("scene_analysis:\n  {}: ", SCENE_FIELDS[0]))).unwrap();
    for field in &SCENE_FIELDS[1..] {
        writeln!(g, "SA_{}: {}", field.to_uppercase(), quote(&format!("\n  {field}: "))).unwrap();
    }
    writeln!(g, "names: NAME_STRING | \"[\" NAME_STRING (LIST_SEP NAME_STRING){{0,{}}} \"]\"", MAX_NAMES - 1).unwrap();
    g.push_str("LIST_SEP: /, ?/\n");
    writeln!(g, "NAME_STRING: /\"{TEXT_CHAR}{{0,{MAX_NAME_STRING}}}\"/").unwrap();
    writeln!(g, "PROSE: /\"{TEXT_CHAR}{{0,{MAX_PROSE}}}\"/").unwrap();
    g.push_str("PLAN: \"\\nPlan:\\n\"\n");
}

fn root_opens(format: TreeFormat) -> Vec<String> {
    let v3 = format!("<root main_tree_to_execute=\"{MAIN_TREE}\">");
    let v4 = format!("<root BTCPP_format=\"4\" main_tree_to_execute=\"{MAIN_TREE}\">");
    match format {
        TreeFormat::V3 => vec![v3],
        TreeFormat::V4 => vec![v4],
        TreeFormat::Either => vec![v3, v4],
    }
}

fn tree(g: &mut String, spec: &ConstraintSpec, registry: &Registry) {
    let opens: Vec<String> = root_opens(spec.tree_format).iter().map(|o| quote(o)).collect();
    let subtrees = &spec.structure.subtrees;
    let definitions: String = (0..subtrees.len()).map(|i| format!(" lead? subtree_{i}")).collect();
    writeln!(g, "tree: ROOT_OPEN lead? main_tree{definitions} gap? ROOT_CLOSE").unwrap();
    writeln!(g, "ROOT_OPEN: {}", opens.join(" | ")).unwrap();
    g.push_str("ROOT_CLOSE: /<\\/root>\\n?/\n");
    let main = quote(&format!("<BehaviorTree ID=\"{MAIN_TREE}\">"));
    writeln!(g, "main_tree: {main} lead? control_1 gap? \"</BehaviorTree>\"").unwrap();
    // `lead` stands before a node and may hold its comment; `gap` is whitespace only.
    g.push_str("lead: WS | WS? COMMENT WS?\n");
    g.push_str("gap: WS\n");
    g.push_str("WS: /[ \\t\\r\\n]{1,48}/\n");
    writeln!(g, "COMMENT: /<!--(?:{COMMENT_CHAR}|-{COMMENT_CHAR}){{0,{MAX_COMMENT}}}-->/").unwrap();
    if subtrees.is_empty() {
        nodes(g, spec, "", "leaf");
    } else {
        // The main tree may reference every listed subtree; their definitions may not, so no
        // tree can recurse.
        nodes(g, spec, "", "leaf | SUBTREE");
        nodes(g, spec, "_def", "leaf");
        let refs: Vec<String> = subtrees.iter().map(|id| quote(&format!("<SubTree ID=\"{id}\""))).collect();
        writeln!(g, "SUBTREE: ({}) SELF_CLOSE", refs.join(" | ")).unwrap();
        for (i, id) in subtrees.iter().enumerate() {
            let open = quote(&format!("<BehaviorTree ID=\"{id}\">"));
            writeln!(g, "subtree_{i}: {open} lead? control_1_def gap? \"</BehaviorTree>\"").unwrap();
        }
    }
    decorator_terminals(g, spec, registry);
    leaves(g, spec, registry);
}

/// Rules by nesting level, named with `family`: `control_c` is a control at depth `c`;
/// `node_l` is a child of a depth `l - 1` control, `deco_l_k` the `k`-th decorator around such a
/// child; `leaf` is what a node may be besides those.
fn nodes(g: &mut String, spec: &ConstraintSpec, family: &str, leaf: &str) {
    let structure = &spec.structure;
    let depth = structure.max_depth;
    for c in 1..=depth {
        let tags: Vec<String> = structure
            .controls
            .iter()
            .map(|id| format!("{} children_{c}{family} {}", quote(&format!("<{id}>")), quote(&format!("</{id}>"))))
            .collect();
        writeln!(g, "control_{c}{family}: {}", tags.join(" | ")).unwrap();
        let max = if c == 1 { structure.max_children } else { structure.max_nested_children };
        writeln!(g, "children_{c}{family}: child_{c}{family}{{1,{max}}} gap?").unwrap();
        writeln!(g, "child_{c}{family}: lead? node_{}{family}", c + 1).unwrap();
    }
    for l in 2..=depth + 1 {
        let item = if l <= depth { format!("{leaf} | control_{l}{family}") } else { leaf.to_owned() };
        writeln!(g, "item_{l}{family}: {item}").unwrap();
        if !decorated(spec) {
            writeln!(g, "node_{l}{family}: item_{l}{family}").unwrap();
            continue;
        }
        writeln!(g, "node_{l}{family}: item_{l}{family} | deco_{l}_1{family}").unwrap();
        for k in 1..=structure.max_decorators {
            let inner = if k < structure.max_decorators {
                format!("(item_{l}{family} | deco_{l}_{}{family})", k + 1)
            } else {
                format!("item_{l}{family}")
            };
            let wraps: Vec<String> = (0..structure.decorators.len())
                .map(|i| format!("DECORATOR_{i}_OPEN lead? {inner} gap? DECORATOR_{i}_CLOSE"))
                .collect();
            writeln!(g, "deco_{l}_{k}{family}: {}", wraps.join(" | ")).unwrap();
        }
    }
}

fn decorated(spec: &ConstraintSpec) -> bool {
    !spec.structure.decorators.is_empty() && spec.structure.max_decorators > 0
}

fn decorator_terminals(g: &mut String, spec: &ConstraintSpec, registry: &Registry) {
    if !decorated(spec) {
        return;
    }
    for (i, id) in spec.structure.decorators.iter().enumerate() {
        let manifest = registry.get(id).expect("checked: the decorator is registered");
        writeln!(g, "DECORATOR_{i}_OPEN: {} {}\">\"", quote(&format!("<{id}")), attributes(manifest)).unwrap();
        writeln!(g, "DECORATOR_{i}_CLOSE: {}", quote(&format!("</{id}>"))).unwrap();
    }
}

fn leaves(g: &mut String, spec: &ConstraintSpec, registry: &Registry) {
    let mut kinds = vec![("Action", &spec.allowed_actions)];
    if !spec.allowed_conditions.is_empty() {
        kinds.push(("Condition", &spec.allowed_conditions));
    }
    let names: Vec<&str> = kinds.iter().map(|(tag, _)| if *tag == "Action" { "ACTION" } else { "CONDITION" }).collect();
    writeln!(g, "leaf: {}", names.join(" | ")).unwrap();
    for ((tag, ids), name) in kinds.iter().zip(&names) {
        let elements: Vec<String> = ids
            .iter()
            .map(|id| {
                let attributes = match spec.declaration(id).filter(|_| *tag == "Action") {
                    Some(signature) => declared_attributes(signature),
                    None => attributes(registry.get(id).expect("checked: the primitive is registered")),
                };
                format!("{} {attributes}SELF_CLOSE", quote(&format!("<{tag} ID=\"{id}\"")))
            })
            .collect();
        writeln!(g, "{name}: {}", elements.join(" | ")).unwrap();
    }
    g.push_str("SELF_CLOSE: / ?\\/>/\n");
    writeln!(g, "OBJECT: {}", object_terminal(spec.objects.as_ref())).unwrap();
}

fn required_ports(manifest: &NodeManifest) -> impl Iterator<Item = &bt_core::manifest::PortSpec> {
    manifest.ports.iter().filter(|p| p.required != Requirement::Optional)
}

/// ` name="VALUE"` for every required port, in declaration order, as terminal parts.
fn attributes(manifest: &NodeManifest) -> String {
    required_ports(manifest)
        .map(|port| format!("{} {} \"\\\"\" ", quote(&format!(" {}=\"", port.name)), value_terminal(port.ty)))
        .collect()
}

/// ` param="OBJECT"` for every parameter of a declared signature, in order.
fn declared_attributes(signature: &Signature) -> String {
    signature.param_names().iter().map(|p| format!("{} OBJECT \"\\\"\" ", quote(&format!(" {p}=\"")))).collect()
}

/// Well-typed values. Integers are positive (BehaviorTree.CPP reads `num_attempts="-1"` as
/// "forever" and `0` as "never", neither a plan step); strings name objects.
fn value_terminal(ty: PortType) -> &'static str {
    match ty {
        PortType::Int | PortType::Unsigned => "/[1-9][0-9]{0,6}/",
        PortType::Bool => "(\"true\" | \"false\")",
        PortType::Double => "/[0-9]{1,6}(\\.[0-9]{1,6})?/",
        _ => "OBJECT",
    }
}

fn object_terminal(objects: Option<&ObjectList>) -> String {
    let Some(list) = objects else {
        return "/[a-z0-9][a-z0-9_]{0,63}/".into();
    };
    let mut names: Vec<&str> = list.names.iter().map(String::as_str).collect();
    names.sort_unstable();
    names.dedup();
    let (numbered, plain): (Vec<&str>, Vec<&str>) = names.into_iter().partition(|n| is_numbered(n));
    let alternatives = |names: &[&str]| names.iter().map(|n| quote(n)).collect::<Vec<_>>().join(" | ");
    match (list.numbered_instances, plain.is_empty(), numbered.is_empty()) {
        (false, _, _) | (true, true, _) => format!("({})", alternatives(&[plain, numbered].concat())),
        (true, false, true) => format!("({}) /(_[1-9][0-9]?)?/", alternatives(&plain)),
        (true, false, false) => format!("({}) /(_[1-9][0-9]?)?/ | {}", alternatives(&plain), alternatives(&numbered)),
    }
}

/// Whether `name` already names one instance (`plate_2`, `cabinet.n.01_1`): it gets no suffix.
fn is_numbered(name: &str) -> bool {
    name.rsplit_once('_').is_some_and(|(_, n)| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
}

/// A Lark string literal.
fn quote(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 2);
    out.push('"');
    for c in text.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}
