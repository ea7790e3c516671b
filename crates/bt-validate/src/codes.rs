//! The diagnostic codes: one table of code, name, family, default severity and the verdict it
//! affects. **Invariant:** a published code keeps its meaning; new rules get new codes.

// The summaries double as doc comments and mention tags such as <root> in plain text.
#![allow(rustdoc::invalid_html_tags)]

use serde::Serialize;

/// How bad a finding is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    /// Worth knowing; changes no verdict.
    Info,
    /// Loads, but likely wrong (fails at tick, or strict XML would reject it).
    Warning,
    /// Fails a verdict.
    Error,
}

/// Which verdict a code's errors fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// `xml_valid`: strict XML 1.0 well-formedness.
    Xml,
    /// `btcpp_valid`: BehaviorTree.CPP 4.8.2 would load the tree.
    Btcpp,
    /// `conformant`: only allowed primitives, with their required parameters.
    Conformance,
}

macro_rules! codes {
    ($($variant:ident = $code:literal, $name:literal, $family:literal, $severity:ident, $verdict:ident, $summary:literal;)*) => {
        /// A diagnostic code.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum Code {
            $(#[doc = $summary] $variant,)*
        }

        impl Code {
            /// Every code, in table order.
            pub const ALL: &'static [Code] = &[$(Code::$variant,)*];

            /// The stable code (`E013`).
            pub fn as_str(self) -> &'static str {
                match self { $(Code::$variant => $code,)* }
            }

            /// A kebab-case name (`unknown-node`).
            pub fn name(self) -> &'static str {
                match self { $(Code::$variant => $name,)* }
            }

            /// The BT.CPP error family (docs/btcpp-rules.md, "Error families"), compared with the oracle's.
            pub fn family(self) -> &'static str {
                match self { $(Code::$variant => $family,)* }
            }

            /// Severity of findings with this code.
            pub fn severity(self) -> Severity {
                match self { $(Code::$variant => Severity::$severity,)* }
            }

            /// The verdict an error of this code fails.
            pub fn verdict(self) -> Verdict {
                match self { $(Code::$variant => Verdict::$verdict,)* }
            }

            /// One line on what the code means.
            pub fn summary(self) -> &'static str {
                match self { $(Code::$variant => $summary,)* }
            }
        }
    };
}

codes! {
    NotWellFormed = "X001", "not-well-formed", "xml", Warning, Xml, "The text is not well-formed XML 1.0, although BT.CPP's parser (tinyxml2) accepts it.";
    InvalidUtf8 = "X002", "invalid-utf8", "xml", Warning, Xml, "The input is not valid UTF-8.";
    XmlParse = "E001", "xml-parse", "xml-parse", Error, Btcpp, "tinyxml2, and so BT.CPP, cannot parse the XML.";
    MissingRoot = "E002", "missing-root", "xml-parse", Error, Btcpp, "The document has no element at all.";
    RootName = "E003", "root-name", "root-name", Error, Btcpp, "The first element is not called <root>.";
    Include = "E004", "include", "include", Error, Btcpp, "<include> loads other files; generated trees must be self-contained.";
    MultipleModels = "E005", "multiple-models", "other", Error, Btcpp, "More than one <TreeNodesModel>.";
    MissingId = "E006", "missing-id", "missing-id", Error, Btcpp, "An explicit tag or <BehaviorTree> lacks its ID, or a compact node has one.";
    ReservedId = "E007", "reserved-id", "reserved-id", Error, Btcpp, "A <BehaviorTree> or <SubTree> ID is the name of a registered node.";
    ChildCount = "E008", "child-count", "child-count", Error, Btcpp, "A node has the wrong number of children for its category.";
    UnknownNode = "E009", "unknown-node", "unknown-node", Error, Btcpp, "A node type that is not registered (neither builtin nor in the primitive library).";
    MainTree = "E010", "main-tree", "main-tree", Error, Btcpp, "The main tree cannot be chosen or does not exist.";
    UnknownTree = "E011", "unknown-tree", "main-tree", Error, Btcpp, "A <SubTree> refers to a tree that does not exist.";
    UndeclaredPort = "E012", "undeclared-port", "undeclared-port", Error, Btcpp, "An attribute that is not a port of the node type.";
    BadPortValue = "E013", "bad-port-value", "bad-port-value", Error, Btcpp, "A typed port's value cannot be converted to its type.";
    BlackboardType = "E014", "blackboard-type", "blackboard-type", Error, Btcpp, "One blackboard key used with two different port types.";
    Script = "E015", "script", "script", Error, Btcpp, "Script code that BT.CPP's script parser rejects.";
    MissingLoadPort = "E016", "missing-script-port", "script", Error, Btcpp, "The script port a node's constructor requires at load (Script.code, Precondition.if).";
    SubtreeModel = "E017", "subtree-model", "subtree-model", Error, Btcpp, "A <TreeNodesModel> SubTree entry is malformed or its mandatory port is not remapped.";
    SubtreeCycle = "E018", "subtree-cycle", "subtree-cycle", Error, Btcpp, "A tree reaches itself through SubTrees (BT.CPP 4.8.2 crashes).";
    TooLarge = "E019", "too-large", "other", Error, Btcpp, "Expanding the SubTrees would create more nodes than the validator's limit.";
    MissingEntryPort = "E020", "missing-entry-port", "other", Error, Btcpp, "The `entry` port WasEntryUpdated, SkipUnlessUpdated and WaitValueUpdate require at load.";
    ModelWithoutId = "E021", "model-without-id", "other", Error, Btcpp, "A <TreeNodesModel> <SubTree> entry without ID (BT.CPP 4.8.2 fails with an internal error).";
    NoTree = "E022", "no-tree", "xml-parse", Error, Btcpp, "A model output that contains no tree (no <root> and no <BehaviorTree>).";
    MissingFormat = "W001", "missing-format", "warning", Info, Btcpp, "<root> lacks BTCPP_format=\"4\"; BT.CPP prints a warning and loads.";
    DuplicateTree = "W002", "duplicate-tree", "warning", Warning, Btcpp, "Two <BehaviorTree>s share an ID; the later one silently replaces the earlier.";
    TickMissingPort = "W003", "tick-missing-port", "warning", Warning, Btcpp, "Loads, but fails at the first tick: a required port is missing.";
    TickChildCount = "W004", "tick-child-count", "warning", Warning, Btcpp, "Loads, but fails at the first tick: wrong number of children.";
    TickBadValue = "W005", "tick-bad-value", "warning", Warning, Btcpp, "Loads, but fails at the first tick: a NodeStatus value is not a status name.";
    IgnoredAttribute = "W006", "ignored-attribute", "warning", Warning, Btcpp, "v3's __shared_blackboard, which BT.CPP 4 ignores silently (no blackboard is shared).";
    UnusedTree = "W007", "unused-tree", "warning", Warning, Btcpp, "A problem in a tree the main tree never reaches; BT.CPP does not check it at load.";
    NotAllowed = "C001", "not-allowed", "conformance", Error, Conformance, "A leaf that is not one of the allowed primitives.";
    MissingParam = "C002", "missing-param", "conformance", Error, Conformance, "A required parameter of a primitive is absent.";
    UnknownParam = "C003", "unknown-param", "conformance", Error, Conformance, "An attribute that is not a parameter of the primitive.";
    EmptyParam = "C004", "empty-param", "conformance", Error, Conformance, "A parameter whose value is empty.";
    CategoryMismatch = "C005", "category-mismatch", "conformance", Error, Conformance, "An explicit tag whose category differs from the node's (<Condition ID=\"GRASP\">).";
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn codes_and_names_are_unique() {
        let codes: HashSet<_> = Code::ALL.iter().map(|c| c.as_str()).collect();
        let names: HashSet<_> = Code::ALL.iter().map(|c| c.name()).collect();
        assert_eq!(codes.len(), Code::ALL.len());
        assert_eq!(names.len(), Code::ALL.len());
    }
}
