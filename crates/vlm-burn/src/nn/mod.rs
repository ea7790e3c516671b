//! Layers shared by the model families: linear maps, norms, rotary embeddings, attention and
//! its key/value cache, MLPs. Plain structs holding burn tensors, built from [`Weights`].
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

pub use attention::{AttentionMask, attend};
pub use heads::{merge_heads, split_heads, to_vec};
pub use kv_cache::{KvCache, LayerCache};
pub use linear::Linear;
pub use mlp::{Activation, GatedMlp, PlainMlp};
pub use norm::{LayerNorm, RmsNorm, RmsNormKind};
pub use rope::RopeAngles;
