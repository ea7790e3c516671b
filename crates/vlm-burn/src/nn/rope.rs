//! Rotary position embeddings in Hugging Face's rotate-half form: the angle vector of a position
//! is its `d/2` angles repeated twice, and `x' = x·cos + rotate_half(x)·sin` with
//! `rotate_half([a, b]) = [−b, a]` over the two halves. burn-nn's `RotaryEncoding` rotates
//! interleaved pairs, which is a different function.

use burn::tensor::{Device, Tensor, TensorData};

/// `inv_freq[i] = theta^(−2i/d) / factor` for `i < d/2` (`factor` is linear RoPE scaling).
pub fn inverse_frequencies(head_dim: usize, theta: f64, linear_factor: f64) -> Vec<f64> {
    (0..head_dim / 2).map(|i| theta.powf(-((2 * i) as f64) / head_dim as f64) / linear_factor).collect()
}

/// cos/sin tables for a run of positions, shaped `[1, 1, len, head_dim]`.
#[derive(Debug, Clone)]
pub struct RopeAngles {
    cos: Tensor<4>,
    sin: Tensor<4>,
}

impl RopeAngles {
    /// Tables from per-position half angle vectors (`len` rows of `head_dim/2` angles).
    pub fn from_half_angles(half: &[f64], len: usize, device: &Device) -> Self {
        let d2 = half.len() / len.max(1);
        let mut cos = Vec::with_capacity(len * d2 * 2);
        let mut sin = Vec::with_capacity(len * d2 * 2);
        for row in half.chunks_exact(d2.max(1)) {
            for _ in 0..2 {
                cos.extend(row.iter().map(|a| a.cos() as f32));
                sin.extend(row.iter().map(|a| a.sin() as f32));
            }
        }
        let shape = [1, 1, len, 2 * d2];
        RopeAngles {
            cos: Tensor::from_data(TensorData::new(cos, shape), device),
            sin: Tensor::from_data(TensorData::new(sin, shape), device),
        }
    }

    /// Tables for the 1-D positions `start..start+len`.
    pub fn for_positions(inv_freq: &[f64], start: usize, len: usize, device: &Device) -> Self {
        let half: Vec<f64> = (start..start + len).flat_map(|p| inv_freq.iter().map(move |f| p as f64 * f)).collect();
        Self::from_half_angles(&half, len, device)
    }

    /// Rotates `[batch, heads, len, head_dim]`.
    pub fn apply(&self, x: Tensor<4>) -> Tensor<4> {
        let d = x.dims()[3];
        let first = x.clone().narrow(3, 0, d / 2);
        let second = x.clone().narrow(3, d / 2, d / 2);
        let rotated = Tensor::cat(vec![second.neg(), first], 3);
        x * self.cos.clone() + rotated * self.sin.clone()
    }
}
