//! A spec from the prompt the model is given: its `Allowed Actions`, `Allowed Conditions` and
//! `Available Objects` lines, in the formats of the training records and the benchmark prompts.

use crate::error::{ConstrainError, Result};
use crate::spec::{ConstraintSpec, ObjectList};
use bt_core::PrimitiveLibrary;
use bt_core::prompt::Signature;

impl ConstraintSpec {
    /// The training format for `prompt`: actions from `Allowed Actions: [A(obj), B()]` (those
    /// not written as the library writes them are [`ConstraintSpec::declared`]),
    /// conditions from `Allowed Conditions: [C]`, objects from `Available Objects: a, b_1`
    /// (numbered instances allowed when the prompt asks for numbered suffixes). The result
    /// still has to pass [`ConstraintSpec::check`]; no actions line is [`ConstrainError::NoActions`].
    pub fn from_prompt(prompt: &str) -> Result<Self> {
        let actions = bracketed(prompt, "Allowed Actions:").ok_or(ConstrainError::NoActions)?;
        let library = PrimitiveLibrary::pal_v1();
        let mut spec = Self::new(actions.iter().map(|s| s.id.clone()));
        spec.declared = actions.into_iter().filter(|s| !s.is_library_action(&library)).collect();
        spec.allowed_conditions =
            bracketed(prompt, "Allowed Conditions:").unwrap_or_default().into_iter().map(|s| s.id).collect();
        spec.objects = line_after(prompt, "Available Objects:").map(|names| {
            let names = names.split(',').map(str::trim).filter(|n| !n.is_empty());
            ObjectList::new(names, prompt.contains("numbered suffixes"))
        });
        Ok(spec)
    }
}

/// The rest of the last line that starts with `label`.
fn line_after<'a>(prompt: &'a str, label: &str) -> Option<&'a str> {
    prompt.lines().rev().find_map(|line| line.trim_start().strip_prefix(label)).map(str::trim)
}

/// The entries of `label [A(obj), B(), C]`.
fn bracketed(prompt: &str, label: &str) -> Option<Vec<Signature>> {
    let list = line_after(prompt, label)?.trim_start_matches('[').trim_end_matches(']');
    Some(Signature::parse_list(list))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn training_and_benchmark_prompts_give_their_lists() {
        let training = "Instruction: pick\nAllowed Actions: [PLACE_ON_TOP(obj, surface), GRASP(obj), RELEASE()]\nAllowed Conditions: [IS_REACHABLE]\n";
        let spec = ConstraintSpec::from_prompt(training).unwrap();
        assert_eq!(spec.allowed_actions, ["PLACE_ON_TOP", "GRASP", "RELEASE"]);
        assert_eq!(spec.declared, [Signature::parse("PLACE_ON_TOP(obj, surface)")]);
        assert_eq!(spec.allowed_conditions, ["IS_REACHABLE"]);
        assert_eq!(spec.objects, None);
        let benchmark = "5. Multiple Instances: … use numbered suffixes (e.g., object_1)\n\nAllowed Actions: [NAVIGATE_TO(obj), TOGGLE_ON(obj)]\nAvailable Objects: floor, radio_receiver, table\n";
        let spec = ConstraintSpec::from_prompt(benchmark).unwrap();
        assert_eq!(spec.objects, Some(ObjectList::new(["floor", "radio_receiver", "table"], true)));
        assert!(spec.allowed_conditions.is_empty());
        assert_eq!(ConstraintSpec::from_prompt("Instruction: x").unwrap_err(), ConstrainError::NoActions);
        assert!(ConstraintSpec::from_prompt("Allowed Actions: []").unwrap().allowed_actions.is_empty());
    }
}
