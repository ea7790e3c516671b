//! Feed-forward blocks: gated (`down(act(gate x) · up x)`) and plain (`fc2(act(fc1 x))`).

use burn::tensor::activation::{gelu, gelu_approximate, silu};
use burn::tensor::{Device, Tensor, TensorData};

use super::Linear;
use super::vector_exp::exp_nonpositive;
use crate::error::{Result, VlmError};
use crate::fused::{fused_for_training, gated_silu};
use crate::loading::Weights;
use crate::nn::to_vec;

/// The activations the supported configs name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activation {
    /// `x·sigmoid(x)` (`silu`).
    Silu,
    /// The tanh approximation (`gelu_pytorch_tanh`).
    GeluTanh,
    /// The exact erf form (`gelu`).
    Gelu,
}

impl Activation {
    /// Parses a config's `hidden_act` / `hidden_activation`.
    pub fn parse(name: &str) -> Result<Self, VlmError> {
        match name {
            "silu" | "swish" => Ok(Activation::Silu),
            "gelu_pytorch_tanh" | "gelu_new" | "gelu_fast" => Ok(Activation::GeluTanh),
            "gelu" => Ok(Activation::Gelu),
            other => Err(VlmError::Unsupported(format!("activation `{other}`"))),
        }
    }

    /// Applies the activation.
    pub fn apply<const D: usize>(self, x: Tensor<D>) -> Tensor<D> {
        match self {
            Activation::Silu => silu(x),
            Activation::GeluTanh => gelu_approximate(x),
            Activation::Gelu => gelu(x),
        }
    }

    /// Applies the activation to one row on the host. SiLU and the tanh form are computed here in
    /// the order burn computes them; the erf form goes through `device` (Rust's `std` has no `erf`).
    pub fn apply_row(self, x: &mut [f32], device: &Device) -> Result<()> {
        match self {
            Activation::Silu => x.iter_mut().for_each(|v| *v *= sigmoid(*v)),
            Activation::GeluTanh => x.iter_mut().for_each(|v| {
                let sqrt_2_over_pi = (std::f64::consts::FRAC_2_SQRT_PI * std::f64::consts::FRAC_1_SQRT_2) as f32;
                let inner = (*v + v.powf(3.0) * 0.044715) * sqrt_2_over_pi;
                *v = *v * (inner.tanh() + 1.0) * 0.5;
            }),
            Activation::Gelu => {
                let t = Tensor::<1>::from_data(TensorData::new(x.to_vec(), [x.len()]), device);
                x.copy_from_slice(&to_vec(gelu(t))?);
            }
        }
        Ok(())
    }
}

/// The logistic function from `e = exp(−|x|)`, `1 / (1 + e)` or `e / (1 + e)` by sign, so that
/// nothing overflows (as burn's flex backend), with the vectorising exponential.
pub(crate) fn sigmoid(x: f32) -> f32 {
    let e = exp_nonpositive::<false>(-x.abs());
    let s = 1.0 / (1.0 + e);
    if x >= 0.0 { s } else { e * s }
}

/// `down(act(gate(x)) · up(x))`.
#[derive(Debug, Clone)]
pub struct GatedMlp {
    /// `[gate | up]` in one matrix.
    gate_up: Linear,
    inner: usize,
    down: Linear,
    act: Activation,
}

impl GatedMlp {
    /// Loads `{prefix}.{gate,up,down}_proj`.
    pub fn load(w: &Weights, prefix: &str, hidden: usize, inner: usize, bias: bool, act: Activation) -> Result<Self> {
        let gate = Linear::load(w, &format!("{prefix}.gate_proj"), hidden, inner, bias)?;
        let up = Linear::load(w, &format!("{prefix}.up_proj"), hidden, inner, bias)?;
        Ok(GatedMlp {
            gate_up: Linear::concat(vec![gate, up]),
            inner,
            down: Linear::load(w, &format!("{prefix}.down_proj"), inner, hidden, bias)?,
            act,
        })
    }

    /// Applies the block to `[batch, len, hidden]`. Training (autodiff) on flex runs the
    /// SiLU-gated product as [`gated_silu`].
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let gate_up = self.gate_up.forward(x);
        if self.act == Activation::Silu && fused_for_training(&gate_up) {
            let [b, len, width] = gate_up.dims();
            let gated = gated_silu(gate_up.reshape([b * len, width]));
            return self.down.forward(gated.reshape([b, len, self.inner]));
        }
        let gate = gate_up.clone().narrow(2, 0, self.inner);
        let up = gate_up.narrow(2, self.inner, self.inner);
        self.down.forward(self.act.apply(gate) * up)
    }

    /// Applies the block to one row on the host (a decode step).
    pub fn forward_row(&self, x: &[f32], device: &Device) -> Result<Vec<f32>> {
        let mut gate_up = self.gate_up.forward_row(x, device)?;
        let (gate, up) = gate_up.split_at_mut(self.inner);
        self.act.apply_row(gate, device)?;
        gate.iter_mut().zip(up.iter()).for_each(|(g, &u)| *g *= u);
        self.down.forward_row(gate, device)
    }

    /// The block's two linear layers, `[gate | up]` and `down`.
    pub fn linears(&self) -> [&Linear; 2] {
        [&self.gate_up, &self.down]
    }

    /// [`Self::linears`], to replace their weights' storage.
    pub fn linears_mut(&mut self) -> [&mut Linear; 2] {
        [&mut self.gate_up, &mut self.down]
    }
}

/// `fc2(act(fc1(x)))` (SigLIP).
#[derive(Debug, Clone)]
pub struct PlainMlp {
    fc1: Linear,
    fc2: Linear,
    act: Activation,
}

impl PlainMlp {
    /// Loads `{prefix}.fc1` and `{prefix}.fc2` with biases.
    pub fn load(w: &Weights, prefix: &str, hidden: usize, inner: usize, act: Activation) -> Result<Self> {
        Ok(PlainMlp {
            fc1: Linear::load(w, &format!("{prefix}.fc1"), hidden, inner, true)?,
            fc2: Linear::load(w, &format!("{prefix}.fc2"), inner, hidden, true)?,
            act,
        })
    }

    /// Applies the block to `[batch, len, hidden]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        self.fc2.forward(self.act.apply(self.fc1.forward(x)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn host_activations_are_the_tensor_activations() {
        let device = Device::flex();
        let values: Vec<f32> = (-40..40).map(|i| i as f32 * 0.37).chain([-200.0, 200.0]).collect();
        for act in [Activation::Silu, Activation::GeluTanh, Activation::Gelu] {
            let t = Tensor::<1>::from_data(TensorData::new(values.clone(), [values.len()]), &device);
            let want = to_vec(act.apply(t)).unwrap();
            let mut got = values.clone();
            act.apply_row(&mut got, &device).unwrap();
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() <= 1e-6 * w.abs().max(1.0), "{act:?}: {g} vs {w}");
            }
        }
    }
}
