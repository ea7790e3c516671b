//! What the structural metrics look at in a tree: its element tags and its distinct primitives.
//!
//! A tree is read only when it is **well-formed XML 1.0** (bt-validate's `xml_valid`; the
//! reference parsed with Python's `xml.etree`, which is strict). Text that is not gives no
//! [`TreeShape`]: the metrics then treat it as the reference treats an unparsable tree.
//!
//! * **Decorator-tag set** ([`TreeShape::decorators`]): which of the tags of a [`TagSet`] occur
//!   anywhere in the document (any tree, any depth). By default the paper's five,
//!   [`PAPER_TAGS`] = {RetryUntilSuccessful, Fallback, Condition, Timeout, SubTree}; the
//!   reference code's `DECORATOR_TAGS` adds Repeat, Inverter, ForceSuccess and ForceFailure
//!   ([`REFERENCE_TAGS`], [`TagSet::Reference`]).
//! * **Action set** ([`TreeShape::actions`]): the distinct primitives, as the reference's
//!   benchmark extracts them: an `<Action ID="X">` contributes `X`; any other element whose tag is
//!   not one of BehaviorTree.CPP's structural tags ([`STRUCTURAL_TAGS`]: root, BehaviorTree,
//!   TreeNodesModel, the controls, decorators, Action, Condition, SubTree, Script, SetBlackboard, …)
//!   contributes its tag (`<GRASP obj="cup"/>` → `GRASP`). Condition and SubTree IDs never count;
//!   an `Action` without an `ID` (or with an empty one) contributes nothing. Actions inside
//!   SubTree definitions count, once each like every other.
//! * **The reference's BT-CPP shape** ([`TreeShape::reference_btcpp`]): the reference benchmark's
//!   `validate_btcpp_format` accepts a well-formed document with at least one `<BehaviorTree>`
//!   element (the document element included) where every one has an `ID` attribute (any value)
//!   and exactly one child element (comments and text do not count). Unknown node types, ports
//!   and the main tree are not checked; bt-validate's BT-CPP verdict is the strict reading.
//!
//! ```
//! use metrics::structure::{TagSet, TreeShape, jaccard};
//!
//! let tree = TreeShape::from_xml(r#"<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree">
//!   <Sequence><RetryUntilSuccessful num_attempts="3"><Action ID="GRASP" obj="cup"/></RetryUntilSuccessful>
//!   <Inverter><PLACE_ON_TOP obj="table"/></Inverter><Condition ID="IS_HOLDING" obj="cup"/></Sequence>
//! </BehaviorTree></root>"#).expect("well-formed");
//! assert_eq!(tree.decorators(TagSet::Paper).into_iter().collect::<Vec<_>>(), ["Condition", "RetryUntilSuccessful"]);
//! assert_eq!(tree.decorators(TagSet::Reference).len(), 3); // + Inverter
//! assert_eq!(tree.actions.iter().map(String::as_str).collect::<Vec<_>>(), ["GRASP", "PLACE_ON_TOP"]);
//! assert!(tree.reference_btcpp);
//! assert!(TreeShape::from_xml("<root><BehaviorTree ID=\"M\">").is_none());
//! assert_eq!(jaccard(&tree.actions, &["GRASP".to_owned()].into()), 0.5);
//! ```

use bt_core::xml::{Nodes, XmlDocument};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;

/// The paper's decorator tags (its text lists five).
pub const PAPER_TAGS: [&str; 5] = ["RetryUntilSuccessful", "Fallback", "Condition", "Timeout", "SubTree"];

/// The reference benchmark's `DECORATOR_TAGS` (scripts/benchmark_utils.py): the paper's five and
/// four more.
pub const REFERENCE_TAGS: [&str; 9] = [
    "RetryUntilSuccessful",
    "Fallback",
    "Condition",
    "Timeout",
    "SubTree",
    "Repeat",
    "Inverter",
    "ForceSuccess",
    "ForceFailure",
];

/// BehaviorTree.CPP's structural tags as the reference benchmark lists them: an element with one
/// of these tags is never a primitive.
pub const STRUCTURAL_TAGS: [&str; 30] = [
    "root",
    "BehaviorTree",
    "TreeNodesModel",
    "Sequence",
    "ReactiveSequence",
    "SequenceWithMemory",
    "Fallback",
    "ReactiveFallback",
    "FallbackWithMemory",
    "Parallel",
    "ParallelAll",
    "RetryUntilSuccessful",
    "Repeat",
    "Timeout",
    "Inverter",
    "ForceSuccess",
    "ForceFailure",
    "Delay",
    "KeepRunningUntilFailure",
    "Action",
    "Condition",
    "SubTree",
    "SubTreePlus",
    "Script",
    "ScriptCondition",
    "SetBlackboard",
    "BlackboardCheckInt",
    "BlackboardCheckDouble",
    "BlackboardCheckString",
    "BlackboardCheckBool",
];

/// Which decorator tags structural compliance compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TagSet {
    /// The paper's five ([`PAPER_TAGS`]), the default.
    #[default]
    Paper,
    /// The reference code's nine ([`REFERENCE_TAGS`]).
    Reference,
}

impl TagSet {
    /// The tags.
    pub fn tags(self) -> &'static [&'static str] {
        match self {
            TagSet::Paper => &PAPER_TAGS,
            TagSet::Reference => &REFERENCE_TAGS,
        }
    }
}

/// The tags and the distinct primitives of one well-formed document.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct TreeShape {
    /// Every element tag that occurs.
    pub tags: BTreeSet<String>,
    /// The distinct primitives (see the [module docs](self)).
    pub actions: BTreeSet<String>,
    /// The reference's BT-CPP format check passes (see the [module docs](self)).
    pub reference_btcpp: bool,
}

impl TreeShape {
    /// The shape of `xml`, or `None` unless it is well-formed XML 1.0.
    pub fn from_xml(xml: &str) -> Option<TreeShape> {
        let parsed = bt_core::xml::parse(xml).ok()?;
        if bt_validate::checks::strict::check(xml, Some(&parsed)).is_some() {
            return None;
        }
        Some(Self::from_document(&parsed))
    }

    fn from_document(doc: &XmlDocument) -> TreeShape {
        let mut shape = TreeShape::default();
        let (mut trees, mut well_shaped) = (0usize, true);
        // An explicit stack: documents may nest thousands of levels.
        let mut stack: Vec<Nodes> = vec![doc.nodes()];
        while let Some(level) = stack.last_mut() {
            let Some(node) = level.next() else {
                stack.pop();
                continue;
            };
            let Some(element) = node.as_element() else { continue };
            let tag = element.name;
            if tag == "BehaviorTree" {
                trees += 1;
                let children = element.child_elements().count();
                well_shaped &= element.attribute("ID").is_some() && children == 1;
            }
            if tag == "Action" {
                if let Some(id) = element.attribute("ID").map(str::trim).filter(|id| !id.is_empty()) {
                    shape.actions.insert(id.to_owned());
                }
            } else if !STRUCTURAL_TAGS.contains(&tag) && !REFERENCE_TAGS.contains(&tag) {
                shape.actions.insert(tag.to_owned());
            }
            shape.tags.insert(tag.to_owned());
            stack.push(element.children());
        }
        shape.reference_btcpp = trees > 0 && well_shaped;
        shape
    }

    /// The tags of `set` that occur in the document.
    pub fn decorators(&self, set: TagSet) -> BTreeSet<&'static str> {
        set.tags().iter().copied().filter(|t| self.tags.contains(*t)).collect()
    }
}

/// Jaccard similarity |A ∩ B| / |A ∪ B|; **0 when both sets are empty** (the reference's
/// convention: two trees without a single primitive do not agree on anything).
pub fn jaccard<T: Ord>(a: &BTreeSet<T>, b: &BTreeSet<T>) -> f64 {
    let intersection = a.intersection(b).count();
    let union = a.len() + b.len() - intersection;
    if union == 0 { 0.0 } else { intersection as f64 / union as f64 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(items: &[&str]) -> BTreeSet<String> {
        items.iter().map(|s| (*s).to_owned()).collect()
    }

    #[test]
    fn jaccard_by_hand() {
        assert_eq!(jaccard(&set(&["A", "B", "C"]), &set(&["B", "C", "D"])), 0.5); // 2 / 4
        assert_eq!(jaccard(&set(&["A"]), &set(&["A"])), 1.0);
        assert_eq!(jaccard(&set(&["A"]), &set(&[])), 0.0);
        assert_eq!(jaccard(&set(&[]), &set(&[])), 0.0);
        assert!((jaccard(&set(&["A", "B", "C"]), &set(&["A"])) - 1.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn shapes_of_linear_and_decorated_trees() {
        let linear = TreeShape::from_xml(
            r#"<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>
            <!-- Navigate to cup --><Action ID="NAVIGATE_TO" obj="cup"/><Action ID="GRASP" obj="cup"/>
            <Action ID="NAVIGATE_TO" obj="table"/><Action obj="x"/><Action ID=" "/></Sequence></BehaviorTree></root>"#,
        )
        .expect("well-formed");
        assert!(linear.decorators(TagSet::Reference).is_empty());
        assert_eq!(linear.actions, set(&["GRASP", "NAVIGATE_TO"]));

        let decorated = TreeShape::from_xml(
            r#"<root BTCPP_format="4" main_tree_to_execute="Main">
              <BehaviorTree ID="Main"><Fallback><Timeout msec="5000"><SubTree ID="Pick" target="cup"/></Timeout>
                <ForceFailure><Repeat num_cycles="2"><RELEASE/></Repeat></ForceFailure></Fallback></BehaviorTree>
              <BehaviorTree ID="Pick"><Sequence><Condition ID="IS_VISIBLE" obj="{target}"/>
                <Action ID="GRASP" obj="{target}"/><SetBlackboard key="a" value="1"/></Sequence></BehaviorTree>
              <TreeNodesModel/></root>"#,
        )
        .expect("well-formed");
        assert_eq!(
            decorated.decorators(TagSet::Paper).into_iter().collect::<Vec<_>>(),
            ["Condition", "Fallback", "SubTree", "Timeout"]
        );
        assert_eq!(
            decorated.decorators(TagSet::Reference).into_iter().collect::<Vec<_>>(),
            ["Condition", "Fallback", "ForceFailure", "Repeat", "SubTree", "Timeout"]
        );
        // Condition and SubTree IDs are not primitives; RELEASE as a tag is.
        assert_eq!(decorated.actions, set(&["GRASP", "RELEASE"]));
    }

    #[test]
    fn only_well_formed_xml_has_a_shape() {
        // tinyxml2 (and so BT.CPP) accepts a raw `<` in an attribute value; XML 1.0 does not.
        assert!(
            TreeShape::from_xml(r#"<root><BehaviorTree ID="M"><Action ID="A" obj="a<b"/></BehaviorTree></root>"#)
                .is_none()
        );
        assert!(TreeShape::from_xml("").is_none());
        assert!(TreeShape::from_xml("<root></Root>").is_none());
        assert!(TreeShape::from_xml("<root/>").is_some());
    }

    #[test]
    fn trees_in_model_text() {
        let answer = "scene_analysis:\n  target: cup\nPlan:\n```xml\n<root><BehaviorTree ID=\"M\"><GRASP obj=\"cup\"/></BehaviorTree></root>\n```\n";
        let tree = bt_core::extract::tree_text(answer).expect("a tree");
        assert!(tree.starts_with("<root>") && tree.ends_with("</root>"), "{tree}");
        assert_eq!(TreeShape::from_xml(&tree).expect("well-formed").actions, set(&["GRASP"]));
    }

    #[test]
    fn deep_documents_do_not_overflow() {
        let depth = 5_000;
        let xml = format!("{}{}", "<Sequence>".repeat(depth), "</Sequence>".repeat(depth));
        let shape = TreeShape::from_xml(&xml);
        // tinyxml2 refuses documents deeper than its limit; either way no stack overflow.
        if let Some(shape) = shape {
            assert_eq!(shape.tags, set(&["Sequence"]));
        }
    }

    #[test]
    fn the_reference_btcpp_shape() {
        let shaped = |xml: &str| TreeShape::from_xml(xml).expect("well-formed").reference_btcpp;
        assert!(shaped(r#"<root><BehaviorTree ID="M"><!-- c --> text <GRAB/></BehaviorTree></root>"#));
        // Unknown nodes, no main tree, an empty ID: all accepted.
        assert!(shaped(r#"<root main_tree_to_execute="X"><BehaviorTree ID=""><Foo/></BehaviorTree></root>"#));
        assert!(shaped(r#"<BehaviorTree ID="M"><Sequence/></BehaviorTree>"#));
        assert!(!shaped("<root/>"));
        assert!(!shaped(r#"<root><BehaviorTree><Sequence/></BehaviorTree></root>"#));
        assert!(!shaped(r#"<root><BehaviorTree ID="M"/></root>"#));
        assert!(!shaped(r#"<root><BehaviorTree ID="M"><A/><B/></BehaviorTree></root>"#));
        // Every tree counts, nested ones too.
        assert!(!shaped(
            r#"<root><BehaviorTree ID="M"><Sequence/></BehaviorTree><BehaviorTree ID="S"><A/><B/></BehaviorTree></root>"#
        ));
        assert!(!shaped(r#"<root><BehaviorTree ID="M"><Sequence><BehaviorTree/></Sequence></BehaviorTree></root>"#));
    }
}
