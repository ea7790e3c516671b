//! Layers shared by the model families: linear maps, norms, rotary embeddings, attention and
//! its key/value cache, MLPs. Plain structs holding burn tensors, built from [`Weights`]. Each
//! layer also has a one-row form (`forward_row`, [`attend_row`], [`RowAngles`]) that a decode
//! step on the CPU runs on host vectors: one position needs a few hundred floats per operation,
//! and a tensor operation's dispatch costs more than its arithmetic there.
//!
//! [`Weights`]: crate::loading::Weights

pub mod attention;
pub mod heads;
pub mod kv_cache;
pub mod linear;
pub mod mlp;
pub mod mrope;
pub mod norm;
pub mod rope;
pub mod row_attention;
pub(crate) mod vector_exp;

pub use attention::{AttentionMask, attend};
pub use heads::{merge_heads, split_heads, to_vec};
pub use kv_cache::{KvCache, KvRows, LayerCache};
pub use linear::Linear;
pub use mlp::{Activation, GatedMlp, PlainMlp};
pub use norm::{LayerNorm, RmsNorm, RmsNormKind};
pub use rope::{RopeAngles, RowAngles};
pub use row_attention::attend_row;
