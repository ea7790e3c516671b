//! RMSNorm (Llama/Qwen `w·x̂` and Gemma `(1+w)·x̂`) and LayerNorm, all computed in f32.

use burn::tensor::Tensor;

use crate::error::Result;
use crate::fused::{fused_for_training, rms_norm};
use crate::loading::Weights;
use crate::nn::to_vec;

/// Which RMSNorm convention a checkpoint uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RmsNormKind {
    /// `w · x / rms(x)` (Llama, Qwen).
    Scale,
    /// `(1 + w) · x / rms(x)`; checkpoints store `w` centred on 0 (Gemma).
    OnePlusScale,
}

/// Root-mean-square normalisation over the last dimension.
#[derive(Debug, Clone)]
pub struct RmsNorm {
    scale: Tensor<1>,
    /// `scale` on the host, for one-row decode steps.
    scale_row: Vec<f32>,
    eps: f64,
}

impl RmsNorm {
    /// Loads `{prefix}.weight` of length `dim`.
    pub fn load(w: &Weights, prefix: &str, dim: usize, eps: f64, kind: RmsNormKind) -> Result<Self> {
        let weight = w.tensor::<1>(&format!("{prefix}.weight"), [dim])?;
        let scale = match kind {
            RmsNormKind::Scale => weight,
            RmsNormKind::OnePlusScale => weight.add_scalar(1.0),
        };
        Ok(RmsNorm { scale_row: to_vec(scale.clone())?, scale, eps })
    }

    /// Normalises the last dimension. Training (autodiff) on flex runs [`rms_norm`] (the scale
    /// is frozen).
    pub fn forward<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        if fused_for_training(&x) && !self.scale.is_autodiff() {
            let dims = x.dims();
            let n = dims[D - 1];
            let rows = dims[..D - 1].iter().product();
            return rms_norm(x.reshape([rows, n]), self.scale.clone(), self.eps).reshape(dims);
        }
        let inv_rms = x.clone().powi_scalar(2).mean_dim(D - 1).add_scalar(self.eps).sqrt().recip();
        let mut shape = [1usize; D];
        shape[D - 1] = self.scale.dims()[0];
        x * inv_rms * self.scale.clone().reshape(shape)
    }

    /// Normalises one row on the host into `out` (a decode step's hidden state).
    pub fn forward_row(&self, x: &[f32], out: &mut [f32]) {
        let mean_square = x.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>() / x.len() as f64;
        let inv_rms = (1.0 / (mean_square + self.eps).sqrt()) as f32;
        for ((o, &v), &w) in out.iter_mut().zip(x).zip(&self.scale_row) {
            *o = v * inv_rms * w;
        }
    }
}

/// Layer normalisation (biased variance) over the last dimension.
#[derive(Debug, Clone)]
pub struct LayerNorm {
    weight: Tensor<1>,
    bias: Tensor<1>,
    eps: f64,
}

impl LayerNorm {
    /// Loads `{prefix}.weight` and `{prefix}.bias` of length `dim`.
    pub fn load(w: &Weights, prefix: &str, dim: usize, eps: f64) -> Result<Self> {
        Ok(LayerNorm {
            weight: w.tensor::<1>(&format!("{prefix}.weight"), [dim])?,
            bias: w.tensor::<1>(&format!("{prefix}.bias"), [dim])?,
            eps,
        })
    }

    /// Normalises the last dimension of `[batch, len, dim]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let mean = x.clone().mean_dim(2);
        let centred = x - mean;
        let var = centred.clone().powi_scalar(2).mean_dim(2);
        let dim = self.weight.dims()[0];
        centred / var.add_scalar(self.eps).sqrt() * self.weight.clone().reshape([1, 1, dim])
            + self.bias.clone().reshape([1, 1, dim])
    }
}
