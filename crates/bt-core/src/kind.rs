//! The small closed enums of BehaviorTree.CPP's node taxonomy.

use serde::{Deserialize, Serialize};
use std::fmt;

/// The category a node type is registered under.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeKind {
    /// A leaf that acts (`GRASP`, `AlwaysSuccess`, `Script`).
    Action,
    /// A leaf that checks (`IS_OPEN`, `ScriptCondition`).
    Condition,
    /// One or more children (`Sequence`, `Fallback`, `Parallel`).
    Control,
    /// Exactly one child (`RetryUntilSuccessful`, `Timeout`, `Inverter`).
    Decorator,
    /// A reference to another `<BehaviorTree>`.
    SubTree,
}

impl NodeKind {
    /// The explicit-form tag for this category (`<Action ID="…">`).
    pub fn explicit_tag(self) -> &'static str {
        match self {
            NodeKind::Action => "Action",
            NodeKind::Condition => "Condition",
            NodeKind::Control => "Control",
            NodeKind::Decorator => "Decorator",
            NodeKind::SubTree => "SubTree",
        }
    }

    /// The category whose explicit tag is `tag`, if `tag` is one of the five explicit tags.
    pub fn from_explicit_tag(tag: &str) -> Option<Self> {
        Some(match tag {
            "Action" => NodeKind::Action,
            "Condition" => NodeKind::Condition,
            "Control" => NodeKind::Control,
            "Decorator" => NodeKind::Decorator,
            "SubTree" => NodeKind::SubTree,
            _ => return None,
        })
    }
}

impl fmt::Display for NodeKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            NodeKind::Action => "action",
            NodeKind::Condition => "condition",
            NodeKind::Control => "control",
            NodeKind::Decorator => "decorator",
            NodeKind::SubTree => "subtree",
        })
    }
}

/// The C++ type of a port, as far as load-time checks care.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PortType {
    /// `int`: checked at load.
    Int,
    /// `unsigned`: checked at load.
    Unsigned,
    /// `bool`: checked at load.
    Bool,
    /// `double`: checked at load.
    Double,
    /// `std::string`: any value converts.
    String,
    /// `NodeStatus`: an enum, converted only at tick.
    NodeStatus,
    /// A `SharedQueue<T>` of the given element type, written `a;b;c`.
    Queue(QueueElement),
    /// Untyped (`BT::Any` or no type): never checked.
    Any,
}

/// Element type of a [`PortType::Queue`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QueueElement {
    /// `SharedQueue<int>`.
    Int,
    /// `SharedQueue<bool>`.
    Bool,
    /// `SharedQueue<double>`.
    Double,
    /// `SharedQueue<std::string>`.
    String,
}

impl PortType {
    /// Whether BT.CPP considers the type strong (anything but untyped).
    pub fn is_strong(self) -> bool {
        self != PortType::Any
    }

    /// The C++ spelling BT.CPP prints in its messages.
    pub fn cpp_name(self) -> &'static str {
        match self {
            PortType::Int => "int",
            PortType::Unsigned => "unsigned int",
            PortType::Bool => "bool",
            PortType::Double => "double",
            PortType::String => "std::string",
            PortType::NodeStatus => "BT::NodeStatus",
            PortType::Queue(QueueElement::Int) => "std::shared_ptr<std::deque<int>>",
            PortType::Queue(QueueElement::Bool) => "std::shared_ptr<std::deque<bool>>",
            PortType::Queue(QueueElement::Double) => "std::shared_ptr<std::deque<double>>",
            PortType::Queue(QueueElement::String) => "std::shared_ptr<std::deque<std::string>>",
            PortType::Any => "BT::Any",
        }
    }
}

/// Which way data flows through a port.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PortDirection {
    /// Read by the node.
    Input,
    /// Written by the node.
    Output,
    /// Both.
    InOut,
}
