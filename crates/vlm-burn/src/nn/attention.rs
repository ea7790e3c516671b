//! Scaled dot-product attention with grouped key/value heads and the masks the families need.

use burn::tensor::activation::softmax;
use burn::tensor::module::attention;
use burn::tensor::ops::AttentionModuleOptions;
use burn::tensor::{Bool, Device, Tensor, TensorData};
use rayon::prelude::*;

use super::kv_cache::KvRows;
use crate::quant::kernel::dot;

/// Scores read (query heads × cached positions × head width) above which a one-position
/// attention splits its heads over threads.
const PARALLEL_ROW_WORK: usize = 1 << 16;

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
pub fn attend(q: Tensor<4>, k: Tensor<4>, v: Tensor<4>, mask: &AttentionMask, scale: f64) -> Tensor<4> {
    let [batch, heads, len_q, head_dim] = q.dims();
    let [_, kv_heads, len_k, _] = k.dims();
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

/// `softmax(q kᵀ · scale) v` on the host for the single query position of a decode step, over
/// every cached position (a causal query sees them all): `q` holds `heads` query heads of
/// `head_dim`, query head `h` reads key/value head `h / (heads / kv.heads)`; `out` receives the
/// `heads` results side by side (as [`merge_heads`](super::merge_heads) lays them out).
pub fn attend_row(q: &[f32], kv: KvRows<'_>, heads: usize, scale: f32, out: &mut [f32]) {
    let d = kv.head_dim;
    let groups = heads / kv.heads;
    let one_head = |(h, out): (usize, &mut [f32])| {
        let base = (h / groups) * kv.capacity * d;
        let (keys, values) = (&kv.keys[base..base + kv.len * d], &kv.values[base..base + kv.len * d]);
        let query = &q[h * d..(h + 1) * d];
        let mut scores: Vec<f32> = keys.chunks_exact(d).map(|k| dot(query, k) * scale).collect();
        let max = scores.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let mut sum = 0.0;
        for s in &mut scores {
            *s = (*s - max).exp();
            sum += *s;
        }
        out.fill(0.0);
        for (p, v) in scores.iter().zip(values.chunks_exact(d)) {
            let weight = p / sum;
            out.iter_mut().zip(v).for_each(|(o, &x)| *o += weight * x);
        }
    };
    if heads * kv.len * d >= PARALLEL_ROW_WORK {
        out.par_chunks_mut(d).enumerate().for_each(one_head);
    } else {
        out.chunks_mut(d).enumerate().for_each(one_head);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::LayerCache;
    use crate::nn::to_vec;

    fn ramp(n: usize, seed: f32) -> Vec<f32> {
        (0..n).map(|i| ((i as f32 + seed) * 0.731).sin()).collect()
    }

    /// The host path equals the tensor path, below and above the threshold that splits heads.
    #[test]
    fn the_host_attention_is_the_tensor_attention() {
        let device = Device::flex();
        let (heads, kv_heads, d) = (6, 2, 16);
        for len in [3, 700] {
            let mut cache = LayerCache::default();
            let keys = ramp(kv_heads * len * d, 1.0);
            let values = ramp(kv_heads * len * d, 2.0);
            let shape = [1, kv_heads, len, d];
            let k = Tensor::<4>::from_data(TensorData::new(keys.clone(), shape), &device);
            let v = Tensor::<4>::from_data(TensorData::new(values.clone(), shape), &device);
            cache.append(k.clone(), v.clone());
            let new_k = ramp(kv_heads * d, 3.0);
            let new_v = ramp(kv_heads * d, 4.0);
            let q = ramp(heads * d, 5.0);
            let rows = cache.append_row(&new_k, &new_v, kv_heads, d).unwrap();
            let mut got = vec![0.0; heads * d];
            attend_row(&q, rows, heads, 0.25, &mut got);

            let row = |x: Vec<f32>| Tensor::<4>::from_data(TensorData::new(x, [1, kv_heads, 1, d]), &device);
            let k = Tensor::cat(vec![k, row(new_k)], 2);
            let v = Tensor::cat(vec![v, row(new_v)], 2);
            let q = Tensor::<4>::from_data(TensorData::new(q, [1, heads, 1, d]), &device);
            let want = to_vec(attend(q, k, v, &AttentionMask::Causal, 0.25)).unwrap();
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 1e-5, "len {len}: {g} vs {w}");
            }
        }
    }
}
