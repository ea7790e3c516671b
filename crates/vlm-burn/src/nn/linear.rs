//! `y = x Wᵀ + b` with `W` kept in PyTorch's `[out, in]` layout.

use burn::tensor::Tensor;

use crate::error::Result;
use crate::loading::Weights;

/// A dense layer.
#[derive(Debug, Clone)]
pub struct Linear {
    /// `Wᵀ`, shape `[in, out]` (a transposed view of the stored `[out, in]` matrix, which flex
    /// multiplies without a copy).
    weight_t: Tensor<2>,
    bias: Option<Tensor<1>>,
}

impl Linear {
    /// Loads `{prefix}.weight` `[out, in]` and, when `bias`, `{prefix}.bias` `[out]`.
    pub fn load(w: &Weights, prefix: &str, d_in: usize, d_out: usize, bias: bool) -> Result<Self> {
        let weight = w.tensor::<2>(&format!("{prefix}.weight"), [d_out, d_in])?;
        let bias = if bias { Some(w.tensor::<1>(&format!("{prefix}.bias"), [d_out])?) } else { None };
        Ok(Linear { weight_t: weight.transpose(), bias })
    }

    /// Builds a layer from a `[out, in]` matrix (for weights that need rearranging first).
    pub fn from_weight(weight: Tensor<2>, bias: Option<Tensor<1>>) -> Self {
        Linear { weight_t: weight.transpose(), bias }
    }

    /// One layer computing several layers' outputs side by side (`[a | b | …]` along the last
    /// dimension): one matrix-vector product instead of several in decode.
    pub fn concat(parts: Vec<Linear>) -> Self {
        let biases: Option<Vec<Tensor<1>>> = if parts.iter().all(|p| p.bias.is_some()) {
            Some(parts.iter().map(|p| p.bias.clone().expect("checked")).collect())
        } else {
            None
        };
        // Stack the `[out, in]` matrices and view the result transposed, so the product keeps the
        // `x·Wᵀ` layout that flex multiplies fastest.
        let weight = Tensor::cat(parts.into_iter().map(|p| p.weight_t.transpose()).collect(), 0);
        Linear { weight_t: weight.transpose(), bias: biases.map(|b| Tensor::cat(b, 0)) }
    }

    /// Output features.
    pub fn d_out(&self) -> usize {
        self.weight_t.dims()[1]
    }

    /// Applies the layer over the last dimension of `[batch, len, in]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let [b, l, d] = x.dims();
        let y = self.forward_2d(x.reshape([b * l, d]));
        let out = y.dims()[1];
        y.reshape([b, l, out])
    }

    /// Applies the layer to `[rows, in]`.
    pub fn forward_2d(&self, x: Tensor<2>) -> Tensor<2> {
        let y = x.matmul(self.weight_t.clone());
        match &self.bias {
            Some(b) => y + b.clone().unsqueeze(),
            None => y,
        }
    }
}
