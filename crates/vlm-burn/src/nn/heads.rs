//! Tensor reshapes and host copies every model family uses.

use burn::tensor::Tensor;

use crate::error::{Result, VlmError};

/// Splits `[1, len, heads·d]` into `[1, heads, len, d]`.
pub fn split_heads(x: Tensor<3>, heads: usize, head_dim: usize) -> Tensor<4> {
    let [b, l, _] = x.dims();
    x.reshape([b, l, heads, head_dim]).swap_dims(1, 2)
}

/// Joins `[1, heads, len, d]` into `[1, len, heads·d]`.
pub fn merge_heads(x: Tensor<4>) -> Tensor<3> {
    let [b, h, l, d] = x.dims();
    x.swap_dims(1, 2).reshape([b, l, h * d])
}

/// Copies a float tensor to the host.
pub fn to_vec<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>> {
    t.into_data().try_into_vec::<f32>().map_err(|e| VlmError::Backend(format!("{e:?}")))
}
