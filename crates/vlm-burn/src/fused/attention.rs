//! Causal self-attention for training as one operation with its own backward pass.
//!
//! Under autodiff, burn composes attention from a dozen tensor operations (scores, mask, max,
//! exp, sum, divide, product) over the full `len × len` square, and its backward pass walks
//! each of them again. Here the forward pass computes, per head and block of query rows, only
//! the keys a row may see, normalises them in place and keeps the probabilities; the backward
//! pass turns them into the three input gradients with four products per block. Grouped
//! key/value heads are read in place (query head `h` uses key/value head `h / (heads /
//! kv_heads)`), so nothing is repeated per query head.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, AutodiffBackend, Backend, Dispatch, Flex, backend_extension};
use burn::tensor::{Bytes, DType, Shape, Tensor};
use rayon::prelude::*;

use super::gemm::{MatRef, gemm_into};
use crate::nn::vector_exp::exp_shifted;

/// Query rows per task: small enough for a few dozen tasks per layer, large enough for the
/// products to run at the kernel's rate.
const BLOCK: usize = 64;

/// Backends that run causal attention with a fused backward pass.
#[backend_extension(Flex, Autodiff)]
pub trait CausalAttentionOps: Backend {
    /// `softmax(q kᵀ · scale + causal mask) v` for `q [b, heads, len, d]`, `k [b, kv_heads, len,
    /// d]`, `v [b, kv_heads, len, dv]`; returns the output `[b, heads, len, dv]` and the
    /// probabilities `[b, heads, len, len]` (zero above the diagonal).
    fn causal_attention(
        q: FloatTensor<Self>,
        k: FloatTensor<Self>,
        v: FloatTensor<Self>,
        scale: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>);

    /// The gradients of `q`, `k` and `v` from the output's gradient `grad`, given the
    /// probabilities [`Self::causal_attention`] returned.
    fn causal_attention_backward(
        q: FloatTensor<Self>,
        k: FloatTensor<Self>,
        v: FloatTensor<Self>,
        probs: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        scale: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);
}

/// `softmax(q kᵀ · scale + causal mask) v` with the shapes of [`CausalAttentionOps::causal_attention`],
/// differentiable in all three inputs. Queries and keys are the same positions (no cache).
pub fn causal_attention(q: Tensor<4>, k: Tensor<4>, v: Tensor<4>, scale: f64) -> Tensor<4> {
    let (out, _probs) = <Dispatch as CausalAttentionOps>::causal_attention(
        q.into_dispatch(),
        k.into_dispatch(),
        v.into_dispatch(),
        scale,
    );
    Tensor::from_dispatch(out)
}

/// The sizes of one attention call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Sizes {
    batch: usize,
    heads: usize,
    kv_heads: usize,
    len: usize,
    head_dim: usize,
    value_dim: usize,
}

impl Sizes {
    fn of(q: &FlexTensor, k: &FlexTensor, v: &FlexTensor) -> Self {
        let [batch, heads, len, head_dim] = q.layout().shape().dims::<4>();
        let [kb, kv_heads, kl, kd] = k.layout().shape().dims::<4>();
        let [vb, vh, vl, value_dim] = v.layout().shape().dims::<4>();
        assert!(
            (kb, kl, kd) == (batch, len, head_dim)
                && (vb, vh, vl) == (batch, kv_heads, len)
                && kv_heads > 0
                && heads % kv_heads == 0,
            "causal attention needs q [b, h, len, d], k [b, kv, len, d], v [b, kv, len, dv] with kv dividing h"
        );
        Sizes { batch, heads, kv_heads, len, head_dim, value_dim }
    }

    /// The key/value head (over the batch) that query head `bh` (over the batch) reads.
    fn kv_of(&self, bh: usize) -> usize {
        let (b, h) = (bh / self.heads, bh % self.heads);
        b * self.kv_heads + h / (self.heads / self.kv_heads)
    }
}

fn flex_f32(values: Vec<f32>, dims: [usize; 4]) -> FlexTensor {
    FlexTensor::new(Bytes::from_elems(values), Layout::contiguous(Shape::new(dims)), DType::F32)
}

/// Normalises the visible part (`..visible`) of one row of scores in place.
fn softmax_row(row: &mut [f32]) {
    let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let sum = exp_shifted::<false>(row, max);
    row.iter_mut().for_each(|x| *x /= sum);
}

/// The forward pass on host slices: `(out, probs)`.
fn forward(q: &[f32], k: &[f32], v: &[f32], s: Sizes, scale: f32) -> (Vec<f32>, Vec<f32>) {
    let Sizes { len, head_dim: d, value_dim: dv, .. } = s;
    let mut out = vec![0.0; s.batch * s.heads * len * dv];
    let mut probs = vec![0.0; s.batch * s.heads * len * len];
    if len == 0 {
        return (out, probs);
    }
    probs.par_chunks_mut(len * len).zip(out.par_chunks_mut(len * dv)).enumerate().for_each(|(bh, (p_head, o_head))| {
        let q_h = &q[bh * len * d..(bh + 1) * len * d];
        let kv = s.kv_of(bh);
        let k_h = &k[kv * len * d..(kv + 1) * len * d];
        let v_h = &v[kv * len * dv..(kv + 1) * len * dv];
        p_head.par_chunks_mut(BLOCK * len).zip(o_head.par_chunks_mut(BLOCK * dv)).enumerate().for_each(
            |(block, (p, o))| {
                let r0 = block * BLOCK;
                let rows = p.len() / len;
                let keys = r0 + rows;
                let scores = MatRef::rows(&q_h[r0 * d..], rows, d, d);
                gemm_into(p, len, scores, MatRef::transposed(k_h, d, keys, d), scale, false);
                for (i, row) in p.chunks_exact_mut(len).enumerate() {
                    let visible = r0 + i + 1;
                    softmax_row(&mut row[..visible]);
                    row[visible..keys].fill(0.0);
                }
                gemm_into(o, dv, MatRef::rows(p, rows, keys, len), MatRef::rows(v_h, keys, dv, dv), 1.0, false);
            },
        );
    });
    (out, probs)
}

/// The backward pass on host slices: `(dq, dk, dv)`. `probs` is overwritten by the score
/// gradients (it is not needed afterwards, and a second `len × len` buffer per head would cost
/// as much memory again).
fn backward(
    q: &[f32],
    k: &[f32],
    v: &[f32],
    probs: &mut [f32],
    grad: &[f32],
    s: Sizes,
    scale: f32,
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let Sizes { len, head_dim: d, value_dim: dv, .. } = s;
    let mut dq = vec![0.0; s.batch * s.heads * len * d];
    let mut dk = vec![0.0; s.batch * s.kv_heads * len * d];
    let mut dvs = vec![0.0; s.batch * s.kv_heads * len * dv];
    if len == 0 {
        return (dq, dk, dvs);
    }
    let group = s.heads / s.kv_heads;
    // Key block `j0..` of kv head `kv` receives from query rows `j0..len` (i ≥ j) of the group's
    // heads: `(bh, offset of (j0, j0) in the per-head squares, rows left)`.
    let group_heads = move |kv: usize, j0: usize| {
        let (b, kh) = (kv / s.kv_heads, kv % s.kv_heads);
        (0..group).map(move |g| {
            let bh = b * s.heads + kh * group + g;
            (bh, bh * len * len + j0 * len + j0, len - j0)
        })
    };
    // `out = Σ scoresᵀ · rhs` over the query heads of each group, by blocks of key rows: the
    // products of the key side, dv = Pᵀ dO and dk = dSᵀ q.
    let key_side = |out: &mut [f32], width: usize, scores: &[f32], rhs: &[f32]| {
        out.par_chunks_mut(len * width).enumerate().for_each(|(kv, head)| {
            head.par_chunks_mut(BLOCK * width).enumerate().for_each(|(block, rows)| {
                let j0 = block * BLOCK;
                let cols = rows.len() / width;
                for (g, (bh, at, queries)) in group_heads(kv, j0).enumerate() {
                    let r = &rhs[(bh * len + j0) * width..(bh + 1) * len * width];
                    let s_t = MatRef::transposed(&scores[at..], cols, queries, len);
                    gemm_into(rows, width, s_t, MatRef::rows(r, queries, width, width), 1.0, g > 0);
                }
            });
        });
    };
    key_side(&mut dvs, dv, probs, grad);
    // The score gradients dS = P ⊙ (dP − rowsum(dO ⊙ O)) · scale with dP = dO vᵀ, written over
    // P, and dq = dS k, by blocks of query rows. rowsum(dO ⊙ O) is rowsum(dP ⊙ P).
    probs.par_chunks_mut(len * len).zip(dq.par_chunks_mut(len * d)).enumerate().for_each(|(bh, (p_head, dq_head))| {
        let kv = s.kv_of(bh);
        let k_h = &k[kv * len * d..(kv + 1) * len * d];
        let v_h = &v[kv * len * dv..(kv + 1) * len * dv];
        let g_h = &grad[bh * len * dv..(bh + 1) * len * dv];
        p_head.par_chunks_mut(BLOCK * len).zip(dq_head.par_chunks_mut(BLOCK * d)).enumerate().for_each_init(
            Vec::new,
            |dp, (block, (p_rows, dq_rows))| {
                let r0 = block * BLOCK;
                let rows = p_rows.len() / len;
                let keys = r0 + rows;
                dp.resize(rows * keys, 0.0);
                let g = MatRef::rows(&g_h[r0 * dv..], rows, dv, dv);
                gemm_into(dp, keys, g, MatRef::transposed(v_h, dv, keys, dv), 1.0, false);
                for (i, (p_row, dp_row)) in p_rows.chunks_exact_mut(len).zip(dp.chunks_exact(keys)).enumerate() {
                    let visible = r0 + i + 1;
                    let (p_row, dp_row) = (&mut p_row[..visible], &dp_row[..visible]);
                    let dot: f32 = dp_row.iter().zip(p_row.iter()).map(|(g, p)| g * p).sum();
                    p_row.iter_mut().zip(dp_row).for_each(|(p, g)| *p = *p * (g - dot) * scale);
                }
                let ds = MatRef::rows(p_rows, rows, keys, len);
                gemm_into(dq_rows, d, ds, MatRef::rows(k_h, keys, d, d), 1.0, false);
            },
        );
    });
    key_side(&mut dk, d, probs, q);
    (dq, dk, dvs)
}

impl CausalAttentionOps for Flex {
    fn causal_attention(q: FlexTensor, k: FlexTensor, v: FlexTensor, scale: f64) -> (FlexTensor, FlexTensor) {
        let s = Sizes::of(&q, &k, &v);
        let (q, k, v) = (q.to_contiguous(), k.to_contiguous(), v.to_contiguous());
        let (out, probs) = forward(q.storage(), k.storage(), v.storage(), s, scale as f32);
        (flex_f32(out, [s.batch, s.heads, s.len, s.value_dim]), flex_f32(probs, [s.batch, s.heads, s.len, s.len]))
    }

    fn causal_attention_backward(
        q: FlexTensor,
        k: FlexTensor,
        v: FlexTensor,
        probs: FlexTensor,
        grad: FlexTensor,
        scale: f64,
    ) -> (FlexTensor, FlexTensor, FlexTensor) {
        let s = Sizes::of(&q, &k, &v);
        let (q, k, v, grad) = (q.to_contiguous(), k.to_contiguous(), v.to_contiguous(), grad.to_contiguous());
        // The forward pass's buffer, owned by this backward step alone: overwritten in place.
        let mut probs = if probs.is_contiguous() { probs } else { probs.to_contiguous() };
        let (dq, dk, dv) =
            backward(q.storage(), k.storage(), v.storage(), probs.storage_mut(), grad.storage(), s, scale as f32);
        (
            flex_f32(dq, [s.batch, s.heads, s.len, s.head_dim]),
            flex_f32(dk, [s.batch, s.kv_heads, s.len, s.head_dim]),
            flex_f32(dv, [s.batch, s.kv_heads, s.len, s.value_dim]),
        )
    }
}

#[derive(Debug)]
struct AttentionBackward;

impl<B: CausalAttentionOps> Backward<B, 3> for AttentionBackward {
    /// `q`, `k`, `v`, the probabilities and the scale.
    type State = (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>, FloatTensor<B>, f64);

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [node_q, node_k, node_v] = ops.parents;
        let grad = grads.consume::<B>(&ops.node);
        let (q, k, v, probs, scale) = ops.state;
        let (dq, dk, dv) = B::causal_attention_backward(q, k, v, probs, grad, scale);
        for (node, g) in [(node_q, dq), (node_k, dk), (node_v, dv)] {
            if let Some(node) = node {
                grads.register::<B>(node.id, g);
            }
        }
    }
}

impl<B: CausalAttentionOps, C: CheckpointStrategy> CausalAttentionOps for Autodiff<B, C> {
    fn causal_attention(
        q: FloatTensor<Self>,
        k: FloatTensor<Self>,
        v: FloatTensor<Self>,
        scale: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>) {
        match AttentionBackward.prepare::<C>([q.node(), k.node(), v.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let (q, k, v) = (q.into_primitive(), k.into_primitive(), v.into_primitive());
                let (out, probs) = B::causal_attention(q.clone(), k.clone(), v.clone(), scale);
                let out = prep.finish((q, k, v, probs.clone(), scale), out);
                (out, <Self as AutodiffBackend>::from_inner(probs))
            }
            OpsKind::UnTracked(prep) => {
                let (out, probs) =
                    B::causal_attention(q.into_primitive(), k.into_primitive(), v.into_primitive(), scale);
                (prep.finish(out), <Self as AutodiffBackend>::from_inner(probs))
            }
        }
    }

    fn causal_attention_backward(
        q: FloatTensor<Self>,
        k: FloatTensor<Self>,
        v: FloatTensor<Self>,
        probs: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        scale: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        let (dq, dk, dv) = B::causal_attention_backward(
            q.into_primitive(),
            k.into_primitive(),
            v.into_primitive(),
            probs.into_primitive(),
            grad.into_primitive(),
            scale,
        );
        (
            <Self as AutodiffBackend>::from_inner(dq),
            <Self as AutodiffBackend>::from_inner(dk),
            <Self as AutodiffBackend>::from_inner(dv),
        )
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::activation::softmax;
    use burn::tensor::{Device, TensorData};

    use super::*;
    use crate::fused::assert_close;

    /// The attention of the composed tensor operations, with the grouped heads repeated.
    fn reference(q: Tensor<4>, k: Tensor<4>, v: Tensor<4>, scale: f64) -> Tensor<4> {
        let [_, heads, len, _] = q.dims();
        let group = heads / k.dims()[1];
        let k = Tensor::cat((0..heads).map(|h| k.clone().narrow(1, h / group, 1)).collect(), 1);
        let v = Tensor::cat((0..heads).map(|h| v.clone().narrow(1, h / group, 1)).collect(), 1);
        let hidden: Vec<bool> = (0..len).flat_map(|i| (0..len).map(move |j| j > i)).collect();
        let mask = Tensor::<4, burn::tensor::Bool>::from_data(TensorData::new(hidden, [1, 1, len, len]), &q.device())
            .expand([q.dims()[0], heads, len, len]);
        let scores = (q.matmul(k.swap_dims(2, 3)) * scale).mask_fill(mask, f32::NEG_INFINITY);
        softmax(scores, 3).matmul(v)
    }

    fn input(dims: [usize; 4], seed: f32) -> Tensor<4> {
        let n: usize = dims.iter().product();
        let values: Vec<f32> = (0..n).map(|i| ((i as f32 + seed) * 0.731).sin()).collect();
        Tensor::from_data(TensorData::new(values, dims), &Device::flex())
    }

    fn host(t: Tensor<4>) -> Vec<f32> {
        t.into_data().convert::<f32>().try_into_vec::<f32>().unwrap()
    }

    #[test]
    fn output_and_gradients_match_the_composed_attention() {
        // Two blocks and a short third one; three query heads per key/value head.
        for (len, heads, kv_heads) in [(150, 6, 2), (7, 2, 2)] {
            let (d, dv, scale) = (8, 5, 0.35);
            let q = input([2, heads, len, d], 0.0);
            let k = input([2, kv_heads, len, d], 1.0);
            let v = input([2, kv_heads, len, dv], 2.0);
            let weights = input([2, heads, len, dv], 3.0);
            let run = |fused: bool| {
                let (q, k, v) = (
                    q.clone().autodiff().require_grad(),
                    k.clone().autodiff().require_grad(),
                    v.clone().autodiff().require_grad(),
                );
                let out = if fused {
                    causal_attention(q.clone(), k.clone(), v.clone(), scale)
                } else {
                    reference(q.clone(), k.clone(), v.clone(), scale)
                };
                let grads = (out.clone() * weights.clone().autodiff()).sum().backward();
                let grad = |t: &Tensor<4>| host(t.grad(&grads).unwrap());
                (host(out.inner()), grad(&q), grad(&k), grad(&v))
            };
            let (got, want) = (run(true), run(false));
            assert_close(&got.0, &want.0, "output");
            assert_close(&got.1, &want.1, "dq");
            assert_close(&got.2, &want.2, "dk");
            assert_close(&got.3, &want.3, "dv");
        }
    }
}
