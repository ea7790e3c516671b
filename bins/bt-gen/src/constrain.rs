//! The grammar constraint (bt-constrain) as vlm-burn's logits filter.

use std::sync::Arc;

use anyhow::Result;
use bt_constrain::{ConstraintFactory, ConstraintSpec, ObjectList, TokenConstraint, Vocabulary};
use bt_core::Registry;
use vlm_burn::checkpoint::ChatModel;
use vlm_burn::generate::LogitsFilter;
use vlm_burn::VlmError;

/// A per-generation grammar state that masks logits.
pub struct Constrained(pub TokenConstraint);

impl Constrained {
    /// The constraint for `actions`, `conditions` and (when given) `objects`, over the model's
    /// tokenizer.
    pub fn new(model: &ChatModel, actions: &[String], conditions: &[String], objects: &[String]) -> Result<Self> {
        let vocabulary =
            Vocabulary::new(model.tokenizer.inner(), &model.stop_tokens, Some(model.network.vocab_size()))?;
        let factory = ConstraintFactory::new(vocabulary, Registry::pal_v1())?;
        let mut spec = ConstraintSpec::new(actions.iter().cloned());
        spec.allowed_conditions = conditions.to_vec();
        if !objects.is_empty() {
            spec.objects = Some(ObjectList::new(objects.iter().cloned(), true));
        }
        Ok(Constrained(Arc::clone(&factory).constraint(&spec)?))
    }

    /// Completes the answer when the token budget ran out mid-tree: the tokens appended (already
    /// accepted by the grammar), or none when it is complete.
    pub fn complete(&mut self) -> Result<Vec<u32>> {
        if self.0.is_finished() || self.0.is_accepting() {
            return Ok(Vec::new());
        }
        Ok(self.0.finish()?)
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
