//! The node types BehaviorTree.CPP 4.8.2 registers by default, with their ports.
//!
//! Source: `src/bt_factory.cpp` and the node headers of BT.CPP 4.8.2 (see
//! `docs/btcpp-rules.md`). v3-only names (`SequenceStar`, `SubTreePlus`, `BlackboardCheck*`) and
//! 4.10 additions (`TryCatch`, `ManualSelector`) are deliberately absent.

use crate::kind::{NodeKind, PortDirection, PortType, QueueElement};
use crate::manifest::{NodeManifest, PortSpec, Requirement};
use std::sync::OnceLock;

fn manifest(id: &str, kind: NodeKind, ports: Vec<PortSpec>) -> NodeManifest {
    NodeManifest { id: id.to_owned(), kind, ports, builtin: true, tick_children: None }
}

fn ticks_with(mut node: NodeManifest, children: std::ops::RangeInclusive<usize>) -> NodeManifest {
    node.tick_children = Some(children);
    node
}

/// Every builtin node type of BT.CPP 4.8.2.
pub fn builtin_manifests() -> Vec<NodeManifest> {
    use NodeKind::*;
    use PortType as T;
    let input = PortSpec::input;
    let at_tick = Requirement::AtTick;
    let at_load = Requirement::AtLoad;
    let mut nodes = Vec::new();

    for id in [
        "Sequence",
        "AsyncSequence",
        "SequenceWithMemory",
        "Fallback",
        "AsyncFallback",
        "ReactiveSequence",
        "ReactiveFallback",
    ] {
        nodes.push(manifest(id, Control, vec![]));
    }
    nodes.push(manifest(
        "Parallel",
        Control,
        vec![input("success_count", T::Int).default("-1"), input("failure_count", T::Int).default("1")],
    ));
    nodes.push(manifest("ParallelAll", Control, vec![input("max_failures", T::Int).default("1")]));
    nodes.push(ticks_with(manifest("IfThenElse", Control, vec![]), 2..=3));
    nodes.push(ticks_with(manifest("WhileDoElse", Control, vec![]), 2..=3));
    for cases in 2..=6 {
        let mut ports = vec![input("variable", T::String)];
        ports.extend((1..=cases).map(|i| input(&format!("case_{i}"), T::String)));
        nodes.push(ticks_with(manifest(&format!("Switch{cases}"), Control, ports), cases + 1..=cases + 1));
    }

    for id in ["Inverter", "ForceSuccess", "ForceFailure", "KeepRunningUntilFailure"] {
        nodes.push(manifest(id, Decorator, vec![]));
    }
    nodes.push(manifest("RetryUntilSuccessful", Decorator, vec![input("num_attempts", T::Int).required(at_tick)]));
    nodes.push(manifest("Repeat", Decorator, vec![input("num_cycles", T::Int).required(at_tick)]));
    nodes.push(manifest("Timeout", Decorator, vec![input("msec", T::Unsigned).required(at_tick)]));
    nodes.push(manifest("Delay", Decorator, vec![input("delay_msec", T::Unsigned).required(at_tick)]));
    nodes.push(manifest("RunOnce", Decorator, vec![input("then_skip", T::Bool).default("true")]));
    nodes.push(manifest(
        "Precondition",
        Decorator,
        vec![input("if", T::String).required(at_load).script(), input("else", T::NodeStatus).default("FAILURE")],
    ));
    for (id, element, value) in [
        ("LoopInt", QueueElement::Int, T::Int),
        ("LoopBool", QueueElement::Bool, T::Bool),
        ("LoopDouble", QueueElement::Double, T::Double),
        ("LoopString", QueueElement::String, T::String),
    ] {
        nodes.push(manifest(
            id,
            Decorator,
            vec![
                input("queue", T::Queue(element)).direction(PortDirection::InOut),
                input("if_empty", T::NodeStatus).default("SUCCESS"),
                input("value", value).direction(PortDirection::Output),
            ],
        ));
    }
    for id in ["SkipUnlessUpdated", "WaitValueUpdate"] {
        nodes.push(manifest(id, Decorator, vec![input("entry", T::Any).required(at_load)]));
    }

    nodes.push(manifest("SubTree", SubTree, vec![input("_autoremap", T::Bool).default("false")]));

    for id in ["AlwaysSuccess", "AlwaysFailure"] {
        nodes.push(manifest(id, Action, vec![]));
    }
    nodes.push(manifest("Script", Action, vec![input("code", T::String).required(at_load).script()]));
    nodes.push(manifest(
        "SetBlackboard",
        Action,
        vec![input("value", T::Any), input("output_key", T::Any).direction(PortDirection::InOut).required(at_tick)],
    ));
    nodes.push(manifest("UnsetBlackboard", Action, vec![input("key", T::String).required(at_tick)]));
    nodes.push(manifest("Sleep", Action, vec![input("msec", T::Unsigned).required(at_tick)]));
    nodes.push(manifest("WasEntryUpdated", Action, vec![input("entry", T::Any).required(at_load)]));
    nodes.push(manifest("ScriptCondition", Condition, vec![input("code", T::Any).required(at_load).script()]));
    nodes
}

/// The builtin node type registered as `id` (case-sensitive), if BT.CPP 4.8.2 has one. A library
/// may not reuse a builtin's name, so this holds whatever library a registry adds.
pub fn builtin(id: &str) -> Option<&'static NodeManifest> {
    static TABLE: OnceLock<Vec<NodeManifest>> = OnceLock::new();
    TABLE.get_or_init(builtin_manifests).iter().find(|m| m.id == id)
}

/// The attributes every node accepts besides its ports: BT.CPP's reserved names and script hooks.
pub const RESERVED_ATTRIBUTES: [&str; 11] = [
    "name",
    "ID",
    "_autoremap",
    "_failureIf",
    "_successIf",
    "_skipIf",
    "_while",
    "_onSuccess",
    "_onFailure",
    "_onHalted",
    "_post",
];

/// The reserved attributes whose value is script code, parsed at load.
pub const SCRIPT_HOOKS: [&str; 8] =
    ["_failureIf", "_successIf", "_skipIf", "_while", "_onSuccess", "_onFailure", "_onHalted", "_post"];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_are_found_by_exact_name() {
        assert_eq!(builtin("Parallel").map(|m| m.kind), Some(NodeKind::Control));
        assert_eq!(builtin("Sleep").map(|m| m.kind), Some(NodeKind::Action));
        assert!(builtin("Sleep").is_some_and(|m| m.builtin && m.port("msec").is_some()));
        assert!(builtin("sequence").is_none() && builtin("GRASP").is_none() && builtin("SequenceStar").is_none());
    }
}
