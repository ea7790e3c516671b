//! The SiLU-gated product of a gated MLP, `silu(gate) · up` over the two halves of the joint
//! `[gate | up]` projection, as one operation with its own backward pass.
//!
//! Composed from tensor operations it is two narrowed views, a SiLU and a product forward, and
//! back a SiLU gradient, two products and two zero-padded copies of the halves' gradients joined
//! by an addition. Here each pass reads its inputs once and writes its result once.

use crate::nn::mlp::sigmoid;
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

/// Backends that run the SiLU-gated product with a fused backward pass.
#[backend_extension(Flex, Autodiff)]
pub trait GatedSiluOps: Backend {
    /// `silu(x[:, ..n]) · x[:, n..]` for `x [rows, 2n]` → `[rows, n]`.
    fn gated_silu(x: FloatTensor<Self>) -> FloatTensor<Self>;

    /// The gradient of `x [rows, 2n]` from the output's gradient `grad [rows, n]`.
    fn gated_silu_backward(x: FloatTensor<Self>, grad: FloatTensor<Self>) -> FloatTensor<Self>;
}

/// `silu(gate) · up` for `x = [gate | up]` of shape `[rows, 2n]`, differentiable in `x`.
pub fn gated_silu(x: Tensor<2>) -> Tensor<2> {
    Tensor::from_dispatch(<Dispatch as GatedSiluOps>::gated_silu(x.into_dispatch()))
}

fn flex_f32(values: Vec<f32>, rows: usize, cols: usize) -> FlexTensor {
    FlexTensor::new(Bytes::from_elems(values), Layout::contiguous(Shape::new([rows, cols])), DType::F32)
}

/// Rows and half width of `x [rows, 2n]`.
fn sizes(x: &FlexTensor) -> (usize, usize) {
    let [rows, width] = x.layout().shape().dims::<2>();
    assert!(width % 2 == 0, "the gated product needs an even width, not {width}");
    (rows, width / 2)
}

impl GatedSiluOps for Flex {
    fn gated_silu(x: FlexTensor) -> FlexTensor {
        let (rows, n) = sizes(&x);
        let x = x.to_contiguous();
        let mut out = vec![0.0f32; rows * n];
        if n > 0 {
            out.par_chunks_mut(ROWS * n).zip(x.storage::<f32>().par_chunks(ROWS * 2 * n)).for_each(|(o, x)| {
                for (o, x) in o.chunks_exact_mut(n).zip(x.chunks_exact(2 * n)) {
                    let (gate, up) = x.split_at(n);
                    for ((o, &g), &u) in o.iter_mut().zip(gate).zip(up) {
                        *o = g * sigmoid(g) * u;
                    }
                }
            });
        }
        flex_f32(out, rows, n)
    }

    fn gated_silu_backward(x: FlexTensor, grad: FlexTensor) -> FlexTensor {
        let (rows, n) = sizes(&x);
        let (x, grad) = (x.to_contiguous(), grad.to_contiguous());
        let mut out = vec![0.0f32; rows * 2 * n];
        if n > 0 {
            let inputs = x.storage::<f32>().par_chunks(ROWS * 2 * n).zip(grad.storage::<f32>().par_chunks(ROWS * n));
            out.par_chunks_mut(ROWS * 2 * n).zip(inputs).for_each(|(o, (x, g))| {
                for ((o, x), g) in o.chunks_exact_mut(2 * n).zip(x.chunks_exact(2 * n)).zip(g.chunks_exact(n)) {
                    let (gate, up) = x.split_at(n);
                    let (d_gate, d_up) = o.split_at_mut(n);
                    for i in 0..n {
                        let s = sigmoid(gate[i]);
                        let silu = gate[i] * s;
                        d_gate[i] = g[i] * up[i] * (s + silu * (1.0 - s));
                        d_up[i] = g[i] * silu;
                    }
                }
            });
        }
        flex_f32(out, rows, 2 * n)
    }
}

#[derive(Debug)]
struct GatedSiluBackward;

impl<B: GatedSiluOps> Backward<B, 1> for GatedSiluBackward {
    /// The input.
    type State = FloatTensor<B>;

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let x = ops.state;
        unary::<B, _>(ops.parents, ops.node, grads, |grad| B::gated_silu_backward(x, grad));
    }
}

impl<B: GatedSiluOps, C: CheckpointStrategy> GatedSiluOps for Autodiff<B, C> {
    fn gated_silu(x: FloatTensor<Self>) -> FloatTensor<Self> {
        match GatedSiluBackward.prepare::<C>([x.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let x = x.into_primitive();
                let out = B::gated_silu(x.clone());
                prep.finish(x, out)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::gated_silu(x.into_primitive())),
        }
    }

    fn gated_silu_backward(x: FloatTensor<Self>, grad: FloatTensor<Self>) -> FloatTensor<Self> {
        <Self as AutodiffBackend>::from_inner(B::gated_silu_backward(x.into_primitive(), grad.into_primitive()))
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::TensorData;
    use burn::tensor::activation::silu;

    use burn::tensor::Device;

    use super::*;
    use crate::fused::assert_close;

    #[test]
    fn output_and_gradient_match_the_composed_product() {
        // More rows than one task holds, values far out on both sides of the logistic.
        let (rows, n) = (37, 9);
        let values: Vec<f32> = (0..rows * 2 * n).map(|i| ((i as f32) * 0.37).sin() * 12.0).collect();
        let x = Tensor::<2>::from_data(TensorData::new(values, [rows, 2 * n]), &Device::flex());
        let weights: Vec<f32> = (0..rows * n).map(|i| ((i as f32) * 0.11).cos()).collect();
        let weights = Tensor::<2>::from_data(TensorData::new(weights, [rows, n]), &Device::flex());
        let host = |t: Tensor<2>| t.into_data().convert::<f32>().try_into_vec::<f32>().unwrap();
        let run = |fused: bool| {
            let x = x.clone().autodiff().require_grad();
            let out =
                if fused { gated_silu(x.clone()) } else { silu(x.clone().narrow(1, 0, n)) * x.clone().narrow(1, n, n) };
            let grads = (out.clone() * weights.clone().autodiff()).sum().backward();
            (host(out.inner()), host(x.grad(&grads).unwrap()))
        };
        let (got, want) = (run(true), run(false));
        assert_close(&got.0, &want.0, "output");
        assert_close(&got.1, &want.1, "gradient");
    }
}
