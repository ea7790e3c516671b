//! What a registered node type declares: its category and its ports.

use crate::kind::{NodeKind, PortDirection, PortType};
use std::ops::RangeInclusive;

/// When BT.CPP insists that a port is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Requirement {
    /// Never required.
    Optional,
    /// The node's constructor throws while the tree loads.
    AtLoad,
    /// The node throws on its first tick.
    AtTick,
}

/// One declared port of a node type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PortSpec {
    /// Port name, matched case-sensitively against attribute names.
    pub name: String,
    /// Direction.
    pub direction: PortDirection,
    /// Type, which decides the load-time conversion check.
    pub ty: PortType,
    /// Default value, if the port has one.
    pub default: Option<String>,
    /// When the port must be given.
    pub required: Requirement,
    /// The value is BT.CPP script code, parsed at load (`Script.code`, `Precondition.if`).
    pub script: bool,
}

impl PortSpec {
    /// An optional input port without default.
    pub fn input(name: &str, ty: PortType) -> Self {
        Self {
            name: name.to_owned(),
            direction: PortDirection::Input,
            ty,
            default: None,
            required: Requirement::Optional,
            script: false,
        }
    }

    /// This port with direction `direction`.
    pub fn direction(mut self, direction: PortDirection) -> Self {
        self.direction = direction;
        self
    }

    /// This port with a default value.
    pub fn default(mut self, value: &str) -> Self {
        self.default = Some(value.to_owned());
        self
    }

    /// This port required at `when`.
    pub fn required(mut self, when: Requirement) -> Self {
        self.required = when;
        self
    }

    /// This port holding script code.
    pub fn script(mut self) -> Self {
        self.script = true;
        self
    }
}

/// A registered node type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeManifest {
    /// Registration ID (`Sequence`, `GRASP`).
    pub id: String,
    /// Category.
    pub kind: NodeKind,
    /// Declared ports.
    pub ports: Vec<PortSpec>,
    /// Registered by BT.CPP itself, not by a primitive library.
    pub builtin: bool,
    /// Number of children the node accepts when ticked, where that is narrower than its category's
    /// load-time rule (`IfThenElse`: 2..=3; `Switch2`: exactly 3).
    pub tick_children: Option<RangeInclusive<usize>>,
}

impl NodeManifest {
    /// The port called `name`, if declared.
    pub fn port(&self, name: &str) -> Option<&PortSpec> {
        self.ports.iter().find(|p| p.name == name)
    }
}
