//! Feed-forward blocks: gated (`down(act(gate x) · up x)`) and plain (`fc2(act(fc1 x))`).

use burn::tensor::Tensor;
use burn::tensor::activation::{gelu, gelu_approximate, silu};

use super::Linear;
use crate::error::{Result, VlmError};
use crate::loading::Weights;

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

    /// Applies the block to `[batch, len, hidden]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let gate_up = self.gate_up.forward(x);
        let gate = gate_up.clone().narrow(2, 0, self.inner);
        let up = gate_up.narrow(2, self.inner, self.inner);
        self.down.forward(self.act.apply(gate) * up)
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
