//! The grammar constraint (bt-constrain) of a prompt, as vlm-burn's logits filter.

use bt_constrain::{ConstraintSpec, Finish, ObjectList, TokenConstraint};
use bt_judge::PromptSpec;
use vlm_burn::VlmError;
use vlm_burn::generate::LogitsFilter;

/// The grammar constraint's spec for answers to `prompt` (`None` for a raw prompt and one that
/// is not [`PromptSpec::constrainable`]).
pub fn constraint_spec(prompt: &PromptSpec) -> Option<ConstraintSpec> {
    if prompt.is_raw() || !prompt.constrainable {
        return None;
    }
    let mut spec = ConstraintSpec::new(prompt.actions.iter().cloned());
    spec.declared = prompt.declared.clone();
    spec.allowed_conditions = prompt.conditions.clone();
    if !prompt.objects.is_empty() {
        spec.objects = Some(ObjectList::new(prompt.objects.iter().cloned(), prompt.numbered_instances));
    }
    Some(spec)
}

/// A per-generation grammar state that masks logits.
pub(crate) struct Constrained(pub(crate) TokenConstraint);

impl Constrained {
    /// Completes the answer when the token budget ran out mid-tree, inside that budget: after
    /// `generated` tokens, at most `budget` in all. `None` when it is complete already or when
    /// even the shortest complete answer does not fit.
    pub(crate) fn complete(&mut self, generated: usize, budget: usize) -> bt_constrain::Result<Option<Finish>> {
        if self.0.is_finished() || self.0.is_accepting() {
            return Ok(None);
        }
        self.0.finish_within(generated, budget)
    }
}

fn filter_error(e: impl std::fmt::Display) -> VlmError {
    VlmError::Filter(e.to_string())
}

impl LogitsFilter for Constrained {
    fn apply(&mut self, logits: &mut [f32]) -> vlm_burn::Result<()> {
        self.0.apply(logits).map_err(filter_error)
    }

    fn commit(&mut self, token: u32) -> vlm_burn::Result<()> {
        self.0.commit(token).map_err(filter_error)
    }

    fn is_finished(&self) -> bool {
        self.0.is_finished()
    }
}
