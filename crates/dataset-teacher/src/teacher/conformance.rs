//! The Conformance Validator: bt-validate's verdicts plus the linear shape the Architect is asked
//! for. It passes or rejects; it never edits a tree.

use bt_core::{NodeKind, Registry};
use bt_validate::{Options, Validator};

/// Control and decorator nodes a linear teacher tree must not contain.
pub const FORBIDDEN: [&str; 6] = ["Fallback", "RetryUntilSuccessful", "Timeout", "SubTree", "Condition", "Parallel"];

/// Checks teacher trees against a primitive library.
#[derive(Debug, Clone)]
pub struct Conformance {
    validator: Validator,
    linear: bool,
}

impl Conformance {
    /// The base-dataset check: PAL v1, any of its primitives, linear trees only.
    pub fn linear_pal_v1() -> Self {
        Self { validator: Validator::new(Registry::pal_v1(), Options::default()), linear: true }
    }

    /// The augmented-dataset check: PAL v1 with decorators, conditions and subtrees allowed.
    pub fn decorated_pal_v1() -> Self {
        Self { validator: Validator::new(Registry::pal_v1(), Options::default()), linear: false }
    }

    /// `Err(reason)` when `xml` is not well-formed, would not load in BehaviorTree.CPP, uses
    /// something but the library's primitives with their parameters, or (linear check) is not one
    /// Sequence of Actions.
    pub fn check(&self, xml: &str) -> Result<(), String> {
        let report = self.validator.validate(xml);
        if let Some(d) = report.diagnostics.iter().find(|d| d.is_error()) {
            return Err(format!("{}: {} (line {})", d.code.as_str(), d.message, d.line));
        }
        if !(report.xml_valid && report.btcpp_valid && report.conformant) {
            return Err("rejected by the validator".into());
        }
        if self.linear {
            let document = bt_core::parse(xml, self.validator.registry()).map_err(|e| e.to_string())?;
            for tree in document.trees() {
                for node in tree.walk() {
                    if FORBIDDEN.contains(&node.id()) {
                        return Err(format!("forbidden_tag: {} in a linear tree", node.id()));
                    }
                    if node.kind() != Some(NodeKind::Action) && node.id() != "Sequence" {
                        return Err(format!("not_linear: {} is neither Sequence nor an Action", node.id()));
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LINEAR: &str = r#"<root main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <!-- Navigate to cup -->
      <Action ID="NAVIGATE_TO" obj="cup"/>
      <!-- Release -->
      <Action ID="RELEASE"/>
    </Sequence>
  </BehaviorTree>
</root>"#;

    #[test]
    fn linear_trees_pass_and_decorators_or_unknown_actions_fail() {
        let check = Conformance::linear_pal_v1();
        assert_eq!(check.check(LINEAR), Ok(()));
        let retry = LINEAR.replace(
            "<Action ID=\"RELEASE\"/>",
            "<RetryUntilSuccessful num_attempts=\"3\"><Action ID=\"RELEASE\"/></RetryUntilSuccessful>",
        );
        assert_eq!(check.check(&retry).unwrap_err(), "forbidden_tag: RetryUntilSuccessful in a linear tree");
        assert_eq!(Conformance::decorated_pal_v1().check(&retry), Ok(()));
        let unknown = LINEAR.replace("NAVIGATE_TO", "TELEPORT_TO");
        assert!(check.check(&unknown).unwrap_err().contains("TELEPORT_TO"), "{:?}", check.check(&unknown));
        assert!(check.check("<root><BehaviorTree").is_err());
    }
}
