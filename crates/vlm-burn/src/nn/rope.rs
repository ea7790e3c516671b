//! Rotary position embeddings in Hugging Face's rotate-half form: the angle vector of a position
//! is its `d/2` angles repeated twice, and `x' = x·cos + rotate_half(x)·sin` with
//! `rotate_half([a, b]) = [−b, a]` over the two halves. burn-nn's `RotaryEncoding` rotates
//! interleaved pairs, which is a different function.

use burn::tensor::{Device, Tensor, TensorData};

use crate::fused::{fused_for_training, rope};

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

    /// Rotates `[batch, heads, len, head_dim]`. Training (autodiff) on flex runs [`rope`].
    pub fn apply(&self, x: Tensor<4>) -> Tensor<4> {
        if fused_for_training(&x) {
            let [_, _, len, d] = self.cos.dims();
            return rope(x, self.cos.clone().reshape([len, d]), self.sin.clone().reshape([len, d]));
        }
        let d = x.dims()[3];
        let first = x.clone().narrow(3, 0, d / 2);
        let second = x.clone().narrow(3, d / 2, d / 2);
        let rotated = Tensor::cat(vec![second.neg(), first], 3);
        x * self.cos.clone() + rotated * self.sin.clone()
    }
}

/// cos/sin of one position's half angles on the host, for a decode step's rotations.
#[derive(Debug, Clone)]
pub struct RowAngles {
    cos: Vec<f32>,
    sin: Vec<f32>,
}

impl RowAngles {
    /// The angles of `position`, as [`RopeAngles::for_positions`] computes them.
    pub fn at(position: usize, inv_freq: &[f64]) -> Self {
        let (cos, sin) = inv_freq
            .iter()
            .map(|f| {
                let angle = position as f64 * f;
                (angle.cos() as f32, angle.sin() as f32)
            })
            .unzip();
        RowAngles { cos, sin }
    }

    /// Rotates the heads of one position in place: `x` holds whole heads of twice as many values
    /// as there are angles, rotated as [`RopeAngles::apply`] does.
    pub fn rotate(&self, x: &mut [f32]) {
        let half = self.cos.len();
        for head in x.chunks_exact_mut(2 * half) {
            let (first, second) = head.split_at_mut(half);
            for i in 0..half {
                let (a, b) = (first[i], second[i]);
                first[i] = a * self.cos[i] - b * self.sin[i];
                second[i] = b * self.cos[i] + a * self.sin[i];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_host_rotation_is_the_tensor_rotation() {
        let device = Device::flex();
        let inv_freq = inverse_frequencies(8, 10_000.0, 1.0);
        let values: Vec<f32> = (0..3 * 8).map(|i| (i as f32 * 0.37).sin()).collect();
        let x = Tensor::<4>::from_data(TensorData::new(values.clone(), [1, 3, 1, 8]), &device);
        let want = crate::nn::to_vec(RopeAngles::for_positions(&inv_freq, 57, 1, &device).apply(x)).unwrap();
        let mut got = values;
        RowAngles::at(57, &inv_freq).rotate(&mut got);
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() < 1e-6, "{g} vs {w}");
        }
    }
}
