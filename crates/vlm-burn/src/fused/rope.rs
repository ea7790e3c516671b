//! Rotate-half rotary embeddings, `x·cos + rotate_half(x)·sin` with constant tables, as one
//! training operation with its own backward pass.
//!
//! Composed, the rotation is two narrowed views, a negation, a concatenation, two products and
//! a sum forward, and their gradients back (a slice of each half, a negation, products). Here
//! it is one pass each way; the backward pass is the rotation's transpose,
//! `g·cos + rotate_halfᵀ(g·sin)` with `rotate_halfᵀ([c, d]) = [d, −c]`.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind, unary};
use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, AutodiffBackend, Backend, Dispatch, Flex, backend_extension};
use burn::tensor::{Bytes, DType, Shape, Tensor};
use rayon::prelude::*;

/// Rows (positions of one head) per rayon task.
const ROWS: usize = 64;

/// Backends that run the rotary embedding with a fused backward pass.
#[backend_extension(Flex, Autodiff)]
pub trait RopeOps: Backend {
    /// `x·cos + rotate_half(x)·sin` for `x [b, heads, len, d]` and tables `[len, d]`.
    fn rope(x: FloatTensor<Self>, cos: FloatTensor<Self>, sin: FloatTensor<Self>) -> FloatTensor<Self>;

    /// The gradient of `x` from the output's gradient `grad [b, heads, len, d]`.
    fn rope_backward(grad: FloatTensor<Self>, cos: FloatTensor<Self>, sin: FloatTensor<Self>) -> FloatTensor<Self>;
}

/// Rotates `x [b, heads, len, d]` by the tables `cos, sin [len, d]` (constants),
/// differentiable in `x`.
pub fn rope(x: Tensor<4>, cos: Tensor<2>, sin: Tensor<2>) -> Tensor<4> {
    Tensor::from_dispatch(<Dispatch as RopeOps>::rope(x.into_dispatch(), cos.into_dispatch(), sin.into_dispatch()))
}

/// Rotates every row of `x` (`len` positions after one another, repeating per head) into `out`;
/// `sign` is 1 for the rotation and −1 for its transpose (the backward pass).
fn rotate(x: &FlexTensor, cos: &FlexTensor, sin: &FlexTensor, sign: f32) -> FlexTensor {
    let dims = x.layout().shape().dims::<4>();
    let [_, _, len, d] = dims;
    assert_eq!(cos.layout().shape().dims::<2>(), [len, d], "one table row per position");
    assert_eq!(sin.layout().shape().dims::<2>(), [len, d], "one table row per position");
    assert!(d % 2 == 0, "rotate-half needs an even head width, not {d}");
    let (x, cos, sin) = (x.to_contiguous(), cos.to_contiguous(), sin.to_contiguous());
    let (cos, sin) = (cos.storage::<f32>(), sin.storage::<f32>());
    let half = d / 2;
    let mut out = vec![0.0f32; x.layout().shape().num_elements()];
    if d > 0 && len > 0 {
        out.par_chunks_mut(ROWS * d).zip(x.storage::<f32>().par_chunks(ROWS * d)).enumerate().for_each(
            |(chunk, (o, x))| {
                for (i, (o, x)) in o.chunks_exact_mut(d).zip(x.chunks_exact(d)).enumerate() {
                    let p = (chunk * ROWS + i) % len;
                    let (c, s) = (&cos[p * d..(p + 1) * d], &sin[p * d..(p + 1) * d]);
                    for j in 0..half {
                        let (a, b) = (x[j], x[j + half]);
                        if sign > 0.0 {
                            o[j] = a * c[j] - b * s[j];
                            o[j + half] = b * c[j + half] + a * s[j + half];
                        } else {
                            o[j] = a * c[j] + b * s[j + half];
                            o[j + half] = b * c[j + half] - a * s[j];
                        }
                    }
                }
            },
        );
    }
    FlexTensor::new(Bytes::from_elems(out), Layout::contiguous(Shape::new(dims)), DType::F32)
}

impl RopeOps for Flex {
    fn rope(x: FlexTensor, cos: FlexTensor, sin: FlexTensor) -> FlexTensor {
        rotate(&x, &cos, &sin, 1.0)
    }

    fn rope_backward(grad: FlexTensor, cos: FlexTensor, sin: FlexTensor) -> FlexTensor {
        rotate(&grad, &cos, &sin, -1.0)
    }
}

#[derive(Debug)]
struct RopeBackward;

impl<B: RopeOps> Backward<B, 1> for RopeBackward {
    /// The tables.
    type State = (FloatTensor<B>, FloatTensor<B>);

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let (cos, sin) = ops.state;
        unary::<B, _>(ops.parents, ops.node, grads, |grad| B::rope_backward(grad, cos, sin));
    }
}

impl<B: RopeOps, C: CheckpointStrategy> RopeOps for Autodiff<B, C> {
    fn rope(x: FloatTensor<Self>, cos: FloatTensor<Self>, sin: FloatTensor<Self>) -> FloatTensor<Self> {
        let (cos, sin) = (cos.into_primitive(), sin.into_primitive());
        match RopeBackward.prepare::<C>([x.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let out = B::rope(x.into_primitive(), cos.clone(), sin.clone());
                prep.finish((cos, sin), out)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::rope(x.into_primitive(), cos, sin)),
        }
    }

    fn rope_backward(grad: FloatTensor<Self>, cos: FloatTensor<Self>, sin: FloatTensor<Self>) -> FloatTensor<Self> {
        <Self as AutodiffBackend>::from_inner(B::rope_backward(
            grad.into_primitive(),
            cos.into_primitive(),
            sin.into_primitive(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, TensorData};

    use super::*;

    #[test]
    fn output_and_gradient_match_the_composed_rotation() {
        // More positions than one task holds, and two heads after one another.
        let (heads, len, d) = (2, 70, 8);
        let device = Device::flex();
        let table = |f: fn(f32) -> f32| {
            let v: Vec<f32> = (0..len * d).map(|i| f((i / d) as f32 * 0.1 + (i % (d / 2)) as f32)).collect();
            Tensor::<2>::from_data(TensorData::new(v, [len, d]), &device)
        };
        let (cos, sin) = (table(f32::cos), table(f32::sin));
        let values: Vec<f32> = (0..heads * len * d).map(|i| ((i as f32) * 0.37).sin()).collect();
        let x = Tensor::<4>::from_data(TensorData::new(values, [1, heads, len, d]), &device);
        let weights: Vec<f32> = (0..heads * len * d).map(|i| ((i as f32) * 0.11).cos()).collect();
        let weights = Tensor::<4>::from_data(TensorData::new(weights, [1, heads, len, d]), &device);
        let host = |t: Tensor<4>| t.into_data().convert::<f32>().try_into_vec::<f32>().unwrap();
        let run = |fused: bool| {
            let x = x.clone().autodiff().require_grad();
            let out = if fused {
                rope(x.clone(), cos.clone(), sin.clone())
            } else {
                let rotated =
                    Tensor::cat(vec![x.clone().narrow(3, d / 2, d / 2).neg(), x.clone().narrow(3, 0, d / 2)], 3);
                x.clone() * cos.clone().reshape([1, 1, len, d]) + rotated * sin.clone().reshape([1, 1, len, d])
            };
            let grads = (out.clone() * weights.clone().autodiff()).sum().backward();
            (host(out.inner()), host(x.grad(&grads).unwrap()))
        };
        let (got, want) = (run(true), run(false));
        for (what, g, w) in [("output", &got.0, &want.0), ("gradient", &got.1, &want.1)] {
            for (i, (g, w)) in g.iter().zip(w).enumerate() {
                assert!((g - w).abs() <= 1e-6, "{what}[{i}]: {g} vs {w}");
            }
        }
    }
}
