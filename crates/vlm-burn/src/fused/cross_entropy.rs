//! The summed cross-entropy of a few hundred rows of logits over a whole vocabulary, as one
//! operation with its own backward pass.
//!
//! Composed from tensor operations (`log_softmax`, `gather`, `sum`), each row of ~50k logits is
//! read and written about ten times forward and back, and the gather's backward scatters into a
//! fresh zero matrix. Here the forward pass keeps one log-sum-exp per row, and the backward pass
//! writes `g · (softmax − one_hot)` in one pass.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind, unary};
use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::tensor::{FloatTensor, IntTensor};
use burn::backend::{Autodiff, AutodiffBackend, Backend, Dispatch, Flex, backend_extension};
use burn::tensor::{Bytes, DType, Int, Shape, Tensor, TensorData};
use rayon::prelude::*;

use crate::nn::vector_exp::{LANES, exp_nonpositive};

/// Backends that compute a summed cross-entropy with a fused backward pass.
#[backend_extension(Flex, Autodiff)]
pub trait CrossEntropyOps: Backend {
    /// `Σ_i (logsumexp(logits[i]) − logits[i, targets[i]])` for `logits [n, vocab]` and i64
    /// `targets [n]`; returns the sum `[1]` and each row's log-sum-exp `[n]`.
    fn cross_entropy_sum(logits: FloatTensor<Self>, targets: IntTensor<Self>)
    -> (FloatTensor<Self>, FloatTensor<Self>);

    /// The gradient of the logits, `grad · (softmax(logits) − one_hot(targets))`, from the
    /// sum's gradient `grad [1]` and the log-sum-exp [`Self::cross_entropy_sum`] returned.
    fn cross_entropy_sum_backward(
        logits: FloatTensor<Self>,
        targets: IntTensor<Self>,
        lse: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> FloatTensor<Self>;
}

/// `−Σ_i log softmax(logits[i])[targets[i]]` as a one-element tensor, differentiable in
/// `logits [n, vocab]`; every target must be below `vocab`.
pub fn cross_entropy_sum(logits: Tensor<2>, targets: &[u32]) -> Tensor<1> {
    let device = logits.device().inner();
    let ids: Vec<i64> = targets.iter().map(|&t| i64::from(t)).collect();
    let n = ids.len();
    let targets = Tensor::<1, Int>::from_data(TensorData::new(ids, [n]), (&device, DType::I64));
    let (sum, _lse) = <Dispatch as CrossEntropyOps>::cross_entropy_sum(logits.into_dispatch(), targets.into_dispatch());
    Tensor::from_dispatch(sum)
}

fn flex_f32(values: Vec<f32>, shape: Shape) -> FlexTensor {
    FlexTensor::new(Bytes::from_elems(values), Layout::contiguous(shape), DType::F32)
}

/// Rows and vocabulary of `logits`, checked against `targets`.
fn sizes(logits: &FlexTensor, targets: &FlexTensor) -> (usize, usize) {
    let [n, vocab] = logits.layout().shape().dims::<2>();
    assert_eq!(targets.layout().shape().num_elements(), n, "one target per row of logits");
    assert_eq!(targets.dtype(), DType::I64, "targets are i64");
    (n, vocab)
}

fn target(targets: &[i64], i: usize, vocab: usize) -> usize {
    let t = targets[i];
    assert!((0..vocab as i64).contains(&t), "target {t} outside the vocabulary of {vocab}");
    t as usize
}

impl CrossEntropyOps for Flex {
    fn cross_entropy_sum(logits: FlexTensor, targets: FlexTensor) -> (FlexTensor, FlexTensor) {
        let (n, vocab) = sizes(&logits, &targets);
        let (logits, targets) = (logits.to_contiguous(), targets.to_contiguous());
        let (x, t) = (logits.storage::<f32>(), targets.storage::<i64>());
        let lse: Vec<f32> = x
            .par_chunks(vocab.max(1))
            .take(n)
            .map(|row| {
                // Summed in f64: ~50k terms added one by one in f32 drift by about 1e-4.
                let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                let mut lanes = [0.0f64; LANES];
                let mut chunks = row.chunks_exact(LANES);
                for chunk in &mut chunks {
                    for l in 0..LANES {
                        lanes[l] += f64::from(exp_nonpositive::<false>(chunk[l] - max));
                    }
                }
                let rest: f64 = chunks.remainder().iter().map(|&v| f64::from(exp_nonpositive::<false>(v - max))).sum();
                let sum = lanes.iter().sum::<f64>() + rest;
                (f64::from(max) + sum.ln()) as f32
            })
            .collect();
        let total: f64 = lse.iter().enumerate().map(|(i, &l)| f64::from(l - x[i * vocab + target(t, i, vocab)])).sum();
        (flex_f32(vec![total as f32], Shape::new([1])), flex_f32(lse, Shape::new([n])))
    }

    fn cross_entropy_sum_backward(
        logits: FlexTensor,
        targets: FlexTensor,
        lse: FlexTensor,
        grad: FlexTensor,
    ) -> FlexTensor {
        let (n, vocab) = sizes(&logits, &targets);
        let (logits, targets, lse) = (logits.to_contiguous(), targets.to_contiguous(), lse.to_contiguous());
        let (x, t, lse) = (logits.storage::<f32>(), targets.storage::<i64>(), lse.storage::<f32>());
        let g = grad.to_contiguous().storage::<f32>()[0];
        let mut out = vec![0.0f32; n * vocab];
        out.par_chunks_mut(vocab.max(1)).zip(x.par_chunks(vocab.max(1))).enumerate().for_each(|(i, (o, row))| {
            let l = lse[i];
            // `l` is at least the row's maximum, so every argument is ≤ 0.
            o.iter_mut().zip(row).for_each(|(o, &v)| *o = g * exp_nonpositive::<false>(v - l));
            o[target(t, i, vocab)] -= g;
        });
        flex_f32(out, Shape::new([n, vocab]))
    }
}

#[derive(Debug)]
struct CrossEntropyBackward;

impl<B: CrossEntropyOps> Backward<B, 1> for CrossEntropyBackward {
    /// The logits, the targets and each row's log-sum-exp.
    type State = (FloatTensor<B>, IntTensor<B>, FloatTensor<B>);

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let (logits, targets, lse) = ops.state;
        unary::<B, _>(ops.parents, ops.node, grads, |grad| B::cross_entropy_sum_backward(logits, targets, lse, grad));
    }
}

impl<B: CrossEntropyOps, C: CheckpointStrategy> CrossEntropyOps for Autodiff<B, C> {
    fn cross_entropy_sum(
        logits: FloatTensor<Self>,
        targets: IntTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>) {
        match CrossEntropyBackward.prepare::<C>([logits.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let logits = logits.into_primitive();
                let (sum, lse) = B::cross_entropy_sum(logits.clone(), targets.clone());
                let sum = prep.finish((logits, targets, lse.clone()), sum);
                (sum, <Self as AutodiffBackend>::from_inner(lse))
            }
            OpsKind::UnTracked(prep) => {
                let (sum, lse) = B::cross_entropy_sum(logits.into_primitive(), targets);
                (prep.finish(sum), <Self as AutodiffBackend>::from_inner(lse))
            }
        }
    }

    fn cross_entropy_sum_backward(
        logits: FloatTensor<Self>,
        targets: IntTensor<Self>,
        lse: FloatTensor<Self>,
        grad: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        <Self as AutodiffBackend>::from_inner(B::cross_entropy_sum_backward(
            logits.into_primitive(),
            targets,
            lse.into_primitive(),
            grad.into_primitive(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::activation::log_softmax;

    use burn::tensor::Device;

    use super::*;

    #[test]
    fn loss_and_gradient_match_log_softmax_and_gather() {
        let (n, vocab) = (5, 300);
        let values: Vec<f32> = (0..n * vocab).map(|i| ((i as f32) * 0.173).sin() * 9.0).collect();
        let logits = Tensor::<2>::from_data(TensorData::new(values, [n, vocab]), &Device::flex());
        let targets = [0u32, 299, 17, 17, 150];
        let run = |fused: bool| {
            let x = logits.clone().autodiff().require_grad();
            let loss = if fused {
                cross_entropy_sum(x.clone(), &targets)
            } else {
                let ids: Vec<i64> = targets.iter().map(|&t| i64::from(t)).collect();
                let idx = Tensor::<2, Int>::from_data(TensorData::new(ids, [n, 1]), &Device::flex());
                log_softmax(x.clone(), 1).gather(1, idx).sum().neg()
            };
            let grads = loss.clone().mul_scalar(0.25).backward();
            let grad = x.grad(&grads).unwrap().into_data().convert::<f32>().try_into_vec::<f32>().unwrap();
            (loss.inner().into_scalar::<f32>(), grad)
        };
        let ((loss, grad), (want_loss, want_grad)) = (run(true), run(false));
        assert!((loss - want_loss).abs() <= 1e-6 * want_loss.abs(), "{loss} vs {want_loss}");
        for (i, (g, w)) in grad.iter().zip(&want_grad).enumerate() {
            assert!((g - w).abs() <= 1e-6, "grad[{i}]: {g} vs {w}");
        }
    }
}
