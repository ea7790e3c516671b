//! Scaled dot-product attention with grouped key/value heads and the masks the families need.

use burn::tensor::activation::softmax;
use burn::tensor::module::attention;
use burn::tensor::ops::AttentionModuleOptions;
use burn::tensor::{Bool, Device, Tensor, TensorData};

use crate::fused::{causal_attention, fused_for_training};

/// Which keys each query may see. Query `i` of a call sits at absolute position `offset + i`;
/// keys are the absolute positions `0..offset + len` (cache plus the new ones).
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant, reason = "a few masks live per forward pass; boxing would only add an allocation")]
pub enum AttentionMask {
    /// Every query sees every key (vision encoders, one decode step without a window).
    Full,
    /// Query at `p` sees keys `≤ p`.
    Causal,
    /// Query at `p` sees keys `k` with `p − window < k ≤ p`.
    SlidingCausal {
        /// Window length in tokens.
        window: usize,
    },
    /// An explicit mask `[1, 1, len_q, len_k]`, `true` = hidden.
    Explicit(Tensor<4, Bool>),
}

impl AttentionMask {
    /// Builds a `[1, 1, len_q, len_k]` hidden-mask from a visibility rule on absolute positions.
    pub fn from_rule(
        offset: usize,
        len_q: usize,
        len_k: usize,
        device: &Device,
        visible: impl Fn(usize, usize) -> bool,
    ) -> Tensor<4, Bool> {
        let data: Vec<bool> =
            (0..len_q).flat_map(|i| (0..len_k).map(move |k| (i, k))).map(|(i, k)| !visible(offset + i, k)).collect();
        Tensor::from_data(TensorData::new(data, [1, 1, len_q, len_k]), device)
    }

    fn tensor(&self, offset: usize, len_q: usize, len_k: usize, device: &Device) -> Option<Tensor<4, Bool>> {
        match self {
            AttentionMask::Full => None,
            AttentionMask::Causal if len_q == 1 => None,
            AttentionMask::Causal => Some(Self::from_rule(offset, len_q, len_k, device, |q, k| k <= q)),
            AttentionMask::SlidingCausal { window } => {
                let w = *window;
                if len_q == 1 && len_k <= w {
                    None
                } else {
                    Some(Self::from_rule(offset, len_q, len_k, device, move |q, k| k <= q && k + w > q))
                }
            }
            AttentionMask::Explicit(m) => Some(m.clone()),
        }
    }
}

/// `softmax(q kᵀ · scale + mask) v` for `q [b, heads, len_q, d]`, `k, v [b, kv_heads, len_k, d]`.
///
/// Grouped heads share their keys without copies: the queries of the `heads / kv_heads` heads
/// that use one key/value head are stacked along the sequence (`[b, kv_heads, groups·len_q, d]`,
/// head `h` using kv head `h / groups`), so the cached keys and values are read as they are
/// instead of being repeated per query head on every step. A single query (a decode step) is
/// answered with two matmuls over the keys and values as given, which read strided views (the
/// cache's filled prefix) without copying them; longer queries go to burn's fused attention.
/// Training (autodiff) on flex with a causal mask and no cache runs [`causal_attention`], whose
/// backward pass is written out.
pub fn attend(q: Tensor<4>, k: Tensor<4>, v: Tensor<4>, mask: &AttentionMask, scale: f64) -> Tensor<4> {
    let [batch, heads, len_q, head_dim] = q.dims();
    let [_, kv_heads, len_k, _] = k.dims();
    if len_q == len_k && matches!(mask, AttentionMask::Causal) && fused_for_training(&q) {
        return causal_attention(q, k, v, scale);
    }
    let val_dim = v.dims()[3];
    let groups = heads / kv_heads;
    let offset = len_k - len_q;
    let rows = groups * len_q;
    let mask = mask.tensor(offset, len_q, len_k, &q.device()).map(|m| {
        // Row `g·len_q + i` is query `i` of the `g`-th head in its group.
        let m = if groups == 1 { m } else { m.repeat_dim(2, groups) };
        m.expand([batch, kv_heads, rows, len_k])
    });
    let q = q.reshape([batch, kv_heads, rows, head_dim]);
    if len_q == 1 {
        return attend_one(q, k, v, mask, scale).reshape([batch, heads, 1, val_dim]);
    }
    let options = AttentionModuleOptions { scale: Some(scale), softcap: None, is_causal: false };
    attention(q, k, v, mask, None, options).reshape([batch, heads, len_q, val_dim])
}

/// `softmax(q kᵀ · scale + mask) v` as matmuls, for grouped queries `[b, kv_heads, groups, d]`.
fn attend_one(q: Tensor<4>, k: Tensor<4>, v: Tensor<4>, mask: Option<Tensor<4, Bool>>, scale: f64) -> Tensor<4> {
    let scores = q.matmul(k.swap_dims(2, 3)) * scale;
    let scores = match mask {
        Some(hidden) => scores.mask_fill(hidden, f32::NEG_INFINITY),
        None => scores,
    };
    softmax(scores, 3).matmul(v)
}
