//! `y = x Wᵀ + b (+ scaling · (x Aᵀ) Bᵀ)` with `W` kept in PyTorch's `[out, in]` layout and
//! LoRA adapters applied beside it.

use burn::tensor::{Tensor, TensorData};

use crate::error::Result;
use crate::loading::Weights;
use crate::lora::{LayerLora, LoraSlot};

/// A dense layer, with its adapters when a LoRA plan gave it some.
#[derive(Debug, Clone)]
pub struct Linear {
    /// `Wᵀ`, shape `[in, out]` (a transposed view of the stored `[out, in]` matrix, which flex
    /// multiplies without a copy).
    weight_t: Tensor<2>,
    bias: Option<Tensor<1>>,
    lora: Vec<LoraSlot>,
}

impl Linear {
    /// Loads `{prefix}.weight` `[out, in]` and, when `bias`, `{prefix}.bias` `[out]`; the
    /// weights' LoRA plan decides whether an adapter is applied or merged.
    pub fn load(w: &Weights, prefix: &str, d_in: usize, d_out: usize, bias: bool) -> Result<Self> {
        let lora = w.lora_for(prefix, d_in, d_out)?;
        let mut raw = w.raw(&format!("{prefix}.weight"), &[d_out, d_in])?;
        if let LayerLora::Merge(delta) = &lora {
            raw.data.iter_mut().zip(delta).for_each(|(v, d)| *v += d);
        }
        let weight = Tensor::<2>::from_data(TensorData::new(raw.data, [d_out, d_in]), w.device());
        let bias = if bias { Some(w.tensor::<1>(&format!("{prefix}.bias"), [d_out])?) } else { None };
        let lora = match lora {
            LayerLora::Slot(slot) => vec![slot],
            LayerLora::None | LayerLora::Merge(_) => Vec::new(),
        };
        Ok(Linear { weight_t: weight.transpose(), bias, lora })
    }

    /// Builds a layer from a `[out, in]` matrix (for weights that need rearranging first).
    pub fn from_weight(weight: Tensor<2>, bias: Option<Tensor<1>>) -> Self {
        Linear { weight_t: weight.transpose(), bias, lora: Vec::new() }
    }

    /// One layer computing several layers' outputs side by side (`[a | b | …]` along the last
    /// dimension): one matrix-vector product instead of several in decode. Each part keeps its
    /// adapter on its own output columns.
    pub fn concat(parts: Vec<Linear>) -> Self {
        let biases: Option<Vec<Tensor<1>>> = if parts.iter().all(|p| p.bias.is_some()) {
            Some(parts.iter().map(|p| p.bias.clone().expect("checked")).collect())
        } else {
            None
        };
        let mut lora = Vec::new();
        let mut offset = 0;
        for part in &parts {
            lora.extend(part.lora.iter().cloned().map(|mut s| {
                s.offset += offset;
                s
            }));
            offset += part.d_out();
        }
        // Stack the `[out, in]` matrices and view the result transposed, so the product keeps the
        // `x·Wᵀ` layout that flex multiplies fastest.
        let weight = Tensor::cat(parts.into_iter().map(|p| p.weight_t.transpose()).collect(), 0);
        Linear { weight_t: weight.transpose(), bias: biases.map(|b| Tensor::cat(b, 0)), lora }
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
        let mut y = x.clone().matmul(self.weight_t.clone());
        if let Some(b) = &self.bias {
            y = y + b.clone().unsqueeze();
        }
        let d_out = self.d_out();
        for slot in &self.lora {
            let delta = slot.delta(x.clone());
            y = y + pad_columns(delta, slot.offset, d_out);
        }
        y
    }
}

/// `[rows, n]` placed at columns `offset..offset + n` of a zero `[rows, width]` matrix.
fn pad_columns(x: Tensor<2>, offset: usize, width: usize) -> Tensor<2> {
    let [rows, n] = x.dims();
    if n == width {
        return x;
    }
    let device = x.device();
    let mut parts = Vec::with_capacity(3);
    if offset > 0 {
        parts.push(Tensor::zeros([rows, offset], &device));
    }
    parts.push(x);
    if offset + n < width {
        parts.push(Tensor::zeros([rows, width - offset - n], &device));
    }
    Tensor::cat(parts, 1)
}
