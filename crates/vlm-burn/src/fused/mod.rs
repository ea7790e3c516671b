//! Training operations fused into one step each, with their backward passes written out: on
//! the CPU, burn's autodiff runs a chain of element-wise tensor operations (each a pass over
//! memory, each recorded and walked back) where one loop does. They run on flex in f32; the
//! layers fall back to the composed operations elsewhere.

use burn::tensor::{DType, Device, Tensor};

pub mod attention;
pub mod cross_entropy;
pub mod gated;
mod gemm;
pub mod rms_norm;
pub mod rope;

pub use attention::causal_attention;
pub use cross_entropy::cross_entropy_sum;
pub use gated::gated_silu;
pub use rms_norm::rms_norm;
pub use rope::rope;

/// Whether the fused operations run on `t`'s device and dtype (flex, f32).
pub fn fused_available<const D: usize>(t: &Tensor<D>) -> bool {
    t.device().inner() == Device::flex() && t.dtype() == DType::F32
}

/// Whether a layer takes a fused operation for `t`: in training (under autodiff), where they
/// run ([`fused_available`]).
pub fn fused_for_training<const D: usize>(t: &Tensor<D>) -> bool {
    t.is_autodiff() && fused_available(t)
}

/// Element by element, `got` is within 1e-5 of `want` (relative, or absolute below 1).
#[cfg(test)]
fn assert_close(got: &[f32], want: &[f32], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= 1e-5 * w.abs().max(1.0), "{what}[{i}]: {g} vs {w}");
    }
}
