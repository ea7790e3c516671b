//! The grammar constraint (bt-constrain) as vlm-burn's logits filter.

use bt_constrain::TokenConstraint;
use vlm_burn::VlmError;
use vlm_burn::generate::LogitsFilter;

/// A per-generation grammar state that masks logits.
pub(crate) struct Constrained(pub(crate) TokenConstraint);

impl Constrained {
    /// Completes the answer when the token budget ran out mid-tree: the tokens appended (already
    /// accepted by the grammar), or none when it is complete.
    pub(crate) fn complete(&mut self) -> bt_constrain::Result<Vec<u32>> {
        if self.0.is_finished() || self.0.is_accepting() {
            return Ok(Vec::new());
        }
        self.0.finish()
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
