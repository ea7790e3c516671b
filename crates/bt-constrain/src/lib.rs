//! # bt-constrain
//!
//! Grammar-constrained decoding for behaviour-tree generation: at each step only the tokens
//! that keep the output a prefix of the required format are allowed — the `scene_analysis:`
//! block with its five keys, `Plan:`, then a BehaviorTree.CPP tree whose actions are the allowed
//! ones, whose `obj` values are listed objects, whose decorators carry well-typed attributes and
//! which closes properly.
//!
//! The engine is [llguidance](https://crates.io/crates/llguidance) (Earley parser over a
//! Lark grammar, token masks from a token trie). This crate builds the grammar from a
//! [`ConstraintSpec`] and the primitive library ([`grammar::lark`]), maps any Hugging Face
//! tokenizer to token bytes ([`Vocabulary`]) and exposes a tokenizer-agnostic step API
//! ([`TokenConstraint`]) that a generation loop calls; it knows nothing about models.
//!
//! ```no_run
//! use bt_constrain::{ConstraintFactory, ConstraintSpec, Vocabulary};
//! # fn run(tokenizer: &tokenizers::Tokenizer, mut next_logits: impl FnMut(&[u32]) -> Vec<f32>) -> bt_constrain::Result<()> {
//! let vocabulary = Vocabulary::new(tokenizer, &[2], None)?;
//! let factory = ConstraintFactory::new(vocabulary, bt_core::Registry::pal_v1())?; // once per model
//! let mut constraint = factory.constraint(&ConstraintSpec::new(["NAVIGATE_TO", "GRASP"]))?;
//! let mut output = Vec::new();
//! while !constraint.is_finished() && output.len() < 1024 {
//!     let mut logits = next_logits(&output);
//!     constraint.apply(&mut logits)?;
//!     let token = (0..logits.len()).max_by(|&a, &b| logits[a].total_cmp(&logits[b])).unwrap() as u32;
//!     constraint.commit(token)?;
//!     output.push(token);
//! }
//! output.extend(constraint.finish()?); // closes the tree if the budget ran out
//! # Ok(()) }
//! ```

mod constraint;
mod error;
pub mod grammar;
mod prompt;
mod spec;
mod vocab;

pub use constraint::{CompiledConstraint, ConstraintFactory, Finish, MAX_FINISH_BYTES, TokenConstraint};
pub use error::{ConstrainError, Result};
pub use spec::{ConstraintSpec, ObjectList, Structure, TreeFormat};
pub use vocab::Vocabulary;
