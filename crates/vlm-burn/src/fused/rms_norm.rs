//! RMSNorm with a frozen scale, `w · x / rms(x)` over the last dimension, as one training
//! operation with its own backward pass.
//!
//! Composed, it is seven tensor operations forward (square, mean, add, root, reciprocal, two
//! products) and about twice as many back, each a pass over the activations. Here each row is
//! read twice forward and three times back; the mean square is accumulated in f64.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind, unary};
use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, AutodiffBackend, Backend, Dispatch, Flex, backend_extension};
use burn::tensor::{Bytes, DType, Shape, Tensor};
use rayon::prelude::*;

/// Rows per rayon task.
const ROWS: usize = 16;

/// Backends that run RMSNorm with a fused backward pass.
#[backend_extension(Flex, Autodiff)]
pub trait RmsNormOps: Backend {
    /// `w · x / sqrt(mean(x²) + eps)` over the rows of `x [rows, n]`, `w [n]`.
    fn rms_norm(x: FloatTensor<Self>, w: FloatTensor<Self>, eps: f64) -> FloatTensor<Self>;

    /// The gradient of `x` from the output's gradient `grad [rows, n]` (`w` is a constant).
    fn rms_norm_backward(
        x: FloatTensor<Self>,
        w: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        eps: f64,
    ) -> FloatTensor<Self>;
}

/// `w · x / rms(x)` over the last dimension of `x [rows, n]`, differentiable in `x`; `w [n]` is
/// treated as a constant (the norms are frozen).
pub fn rms_norm(x: Tensor<2>, w: Tensor<1>, eps: f64) -> Tensor<2> {
    Tensor::from_dispatch(<Dispatch as RmsNormOps>::rms_norm(x.into_dispatch(), w.into_dispatch(), eps))
}

/// `1 / sqrt(mean(x²) + eps)` of one row.
fn inv_rms(row: &[f32], eps: f64) -> f32 {
    let mean_square = row.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>() / row.len() as f64;
    (1.0 / (mean_square + eps).sqrt()) as f32
}

/// Rows and width of `x`, checked against `w`.
fn sizes(x: &FlexTensor, w: &FlexTensor) -> (usize, usize) {
    let [rows, n] = x.layout().shape().dims::<2>();
    assert_eq!(w.layout().shape().num_elements(), n, "one scale per column");
    (rows, n)
}

fn flex_f32(values: Vec<f32>, rows: usize, n: usize) -> FlexTensor {
    FlexTensor::new(Bytes::from_elems(values), Layout::contiguous(Shape::new([rows, n])), DType::F32)
}

impl RmsNormOps for Flex {
    fn rms_norm(x: FlexTensor, w: FlexTensor, eps: f64) -> FlexTensor {
        let (rows, n) = sizes(&x, &w);
        let (x, w) = (x.to_contiguous(), w.to_contiguous());
        let w = w.storage::<f32>();
        let mut out = vec![0.0f32; rows * n];
        if n > 0 {
            out.par_chunks_mut(ROWS * n).zip(x.storage::<f32>().par_chunks(ROWS * n)).for_each(|(o, x)| {
                for (o, x) in o.chunks_exact_mut(n).zip(x.chunks_exact(n)) {
                    let r = inv_rms(x, eps);
                    o.iter_mut().zip(x).zip(w).for_each(|((o, &x), &w)| *o = x * r * w);
                }
            });
        }
        flex_f32(out, rows, n)
    }

    fn rms_norm_backward(x: FlexTensor, w: FlexTensor, grad: FlexTensor, eps: f64) -> FlexTensor {
        let (rows, n) = sizes(&x, &w);
        let (x, w, grad) = (x.to_contiguous(), w.to_contiguous(), grad.to_contiguous());
        let w = w.storage::<f32>();
        let mut out = vec![0.0f32; rows * n];
        if n > 0 {
            let inputs = x.storage::<f32>().par_chunks(ROWS * n).zip(grad.storage::<f32>().par_chunks(ROWS * n));
            out.par_chunks_mut(ROWS * n).zip(inputs).for_each(|(o, (x, g))| {
                for ((o, x), g) in o.chunks_exact_mut(n).zip(x.chunks_exact(n)).zip(g.chunks_exact(n)) {
                    // y = x·r·w with r = (mean(x²) + eps)^(-1/2):
                    // dx = r·(g·w) − x · r³ · mean(g·w·x).
                    let r = inv_rms(x, eps);
                    let dot = g.iter().zip(w).zip(x).map(|((&g, &w), &x)| f64::from(g * w) * f64::from(x)).sum::<f64>();
                    let c = (dot / n as f64) as f32 * r * r * r;
                    o.iter_mut().zip(g).zip(w).zip(x).for_each(|(((o, &g), &w), &x)| *o = r * g * w - c * x);
                }
            });
        }
        flex_f32(out, rows, n)
    }
}

#[derive(Debug)]
struct RmsNormBackward;

impl<B: RmsNormOps> Backward<B, 1> for RmsNormBackward {
    /// The input, the scale and epsilon.
    type State = (FloatTensor<B>, FloatTensor<B>, f64);

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let (x, w, eps) = ops.state;
        unary::<B, _>(ops.parents, ops.node, grads, |grad| B::rms_norm_backward(x, w, grad, eps));
    }
}

impl<B: RmsNormOps, C: CheckpointStrategy> RmsNormOps for Autodiff<B, C> {
    fn rms_norm(x: FloatTensor<Self>, w: FloatTensor<Self>, eps: f64) -> FloatTensor<Self> {
        let w = w.into_primitive();
        match RmsNormBackward.prepare::<C>([x.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let x = x.into_primitive();
                let out = B::rms_norm(x.clone(), w.clone(), eps);
                prep.finish((x, w, eps), out)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::rms_norm(x.into_primitive(), w, eps)),
        }
    }

    fn rms_norm_backward(
        x: FloatTensor<Self>,
        w: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        eps: f64,
    ) -> FloatTensor<Self> {
        <Self as AutodiffBackend>::from_inner(B::rms_norm_backward(
            x.into_primitive(),
            w.into_primitive(),
            grad.into_primitive(),
            eps,
        ))
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, TensorData};

    use super::*;
    use crate::fused::assert_close;

    #[test]
    fn output_and_gradient_match_the_composed_norm() {
        let (rows, n, eps) = (35, 24, 1e-5);
        let device = Device::flex();
        let values: Vec<f32> = (0..rows * n).map(|i| ((i as f32) * 0.37).sin() * (1.0 + (i % 7) as f32)).collect();
        let x = Tensor::<2>::from_data(TensorData::new(values, [rows, n]), &device);
        let w: Vec<f32> = (0..n).map(|i| 0.5 + (i as f32 * 0.3).cos()).collect();
        let w = Tensor::<1>::from_data(TensorData::new(w, [n]), &device);
        let weights: Vec<f32> = (0..rows * n).map(|i| ((i as f32) * 0.11).cos()).collect();
        let weights = Tensor::<2>::from_data(TensorData::new(weights, [rows, n]), &device);
        let host = |t: Tensor<2>| t.into_data().convert::<f32>().try_into_vec::<f32>().unwrap();
        let run = |fused: bool| {
            let x = x.clone().autodiff().require_grad();
            let out = if fused {
                rms_norm(x.clone(), w.clone(), eps)
            } else {
                let inv = x.clone().powi_scalar(2).mean_dim(1).add_scalar(eps).sqrt().recip();
                x.clone() * inv * w.clone().reshape([1, n])
            };
            let grads = (out.clone() * weights.clone().autodiff()).sum().backward();
            (host(out.inner()), host(x.grad(&grads).unwrap()))
        };
        let (got, want) = (run(true), run(false));
        assert_close(&got.0, &want.0, "output");
        assert_close(&got.1, &want.1, "gradient");
    }
}
