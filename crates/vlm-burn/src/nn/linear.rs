//! `y = x Wᵀ + b (+ scaling · (x Aᵀ) Bᵀ)` with `W` dense (kept in PyTorch's `[out, in]`
//! layout), packed NF4 or in a GGUF file's quantised blocks, and LoRA adapters applied beside it.

use burn::tensor::{Device, Tensor, TensorData};

use crate::error::Result;
use crate::loading::Weights;
use crate::loading::huge_pages::onto_huge_pages;
use crate::lora::{LayerLora, LoraSlot};
use crate::nn::to_vec;
use crate::quant::dense::{dense_gemv_available, dense_gemv_tensor};
use crate::quant::ggml::GgmlMatrix;
use crate::quant::ggml_op::GgmlTensor;
use crate::quant::{Nf4Matrix, Nf4Tensor};

/// A layer's frozen weight.
#[derive(Debug, Clone)]
#[allow(
    clippy::large_enum_variant,
    reason = "one weight per layer; boxing would only add an indirection on the hot path"
)]
enum Weight {
    /// `Wᵀ`, shape `[in, out]` (a transposed view of the stored `[out, in]` matrix, which flex
    /// multiplies without a copy).
    Dense(Tensor<2>),
    /// Packed NF4 codes (bitsandbytes order) and the f32 absmax of every block.
    Nf4(Nf4Tensor),
    /// Q4_0, Q4_1 or Q8_0 blocks as a GGUF file stores them.
    Ggml(GgmlTensor),
}

/// A linear layer, with its adapters when a LoRA plan gave it some.
#[derive(Debug, Clone)]
pub struct Linear {
    weight: Weight,
    bias: Option<Tensor<1>>,
    lora: Vec<LoraSlot>,
}

impl Linear {
    /// Loads `{prefix}.weight` `[out, in]` and, when `bias`, `{prefix}.bias` `[out]`. A weight
    /// stored in bitsandbytes NF4 stays NF4; a float one becomes NF4 when the weights say so,
    /// except `lm_head`.
    /// The LoRA plan decides whether an adapter is applied beside the weight or merged into it
    /// (an NF4 weight is then dequantised, merged and quantised again, as PEFT does).
    pub fn load(w: &Weights, prefix: &str, d_in: usize, d_out: usize, bias: bool) -> Result<Self> {
        let lora = w.lora_for(prefix, d_in, d_out)?;
        let stored = w.bnb_nf4(prefix, d_in, d_out)?;
        let merge = match &lora {
            LayerLora::Merge(delta) => Some(delta),
            _ => None,
        };
        // As bitsandbytes does, the output head stays float (a tied head follows its embedding).
        let quantize = w.quantization().filter(|_| prefix != "lm_head");
        // GGUF blocks multiplied as stored, unless an adapter is folded in.
        let blocks = if stored.is_none() && merge.is_none() { w.stored_blocks(prefix, d_in, d_out)? } else { None };
        let weight = match (stored, merge, quantize, blocks) {
            (_, _, _, Some(blocks)) => Weight::Ggml(GgmlTensor::new(&blocks, w.device())),
            (Some(nf4), None, _, _) => {
                w.note_stored_nf4();
                Weight::Nf4(Nf4Tensor::new(&nf4, w.device()))
            }
            (stored, merge, quantize, None) => {
                let mut values = match stored {
                    Some(nf4) => nf4.dequantize(),
                    None => w.raw(&format!("{prefix}.weight"), &[d_out, d_in])?.data,
                };
                if let Some(delta) = merge {
                    values.iter_mut().zip(delta).for_each(|(v, d)| *v += d);
                }
                match quantize {
                    Some(params) => {
                        w.note_quantized(prefix);
                        Weight::Nf4(Nf4Tensor::new(&Nf4Matrix::quantize(&values, d_out, d_in, params)?, w.device()))
                    }
                    None => Weight::dense(values, d_out, d_in, w.device()),
                }
            }
        };
        let bias = if bias { Some(w.tensor::<1>(&format!("{prefix}.bias"), [d_out])?) } else { None };
        let lora = match lora {
            LayerLora::Slot(slot) => vec![slot],
            LayerLora::None | LayerLora::Merge(_) => Vec::new(),
        };
        Ok(Linear { weight, bias, lora })
    }

    /// Builds a layer from a `[out, in]` matrix (for weights that need rearranging first).
    pub fn from_weight(weight: Tensor<2>, bias: Option<Tensor<1>>) -> Self {
        Linear { weight: Weight::Dense(weight.transpose()), bias, lora: Vec::new() }
    }

    /// Builds a layer from a matrix in a block format.
    pub fn from_ggml(weight: &GgmlMatrix, device: &Device) -> Self {
        Linear { weight: Weight::Ggml(GgmlTensor::new(weight, device)), bias: None, lora: Vec::new() }
    }

    /// Builds a layer from an NF4 matrix.
    pub fn from_nf4(weight: &Nf4Matrix, bias: Option<Tensor<1>>, device: &Device) -> Self {
        Linear { weight: Weight::Nf4(Nf4Tensor::new(weight, device)), bias, lora: Vec::new() }
    }

    /// One layer computing several layers' outputs side by side (`[a | b | …]` along the last
    /// dimension): one matrix-vector product instead of several in decode. Each part keeps its
    /// adapter on its own output columns. NF4 parts are fused when every part holds whole
    /// blocks (true for all the models here); otherwise they are dequantised first.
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
        let weights: Vec<Weight> = parts.into_iter().map(|p| p.weight).collect();
        Linear { weight: Weight::concat(weights), bias: biases.map(|b| Tensor::cat(b, 0)), lora }
    }

    /// Moves the weights of `layers`, dense and NF4, into one mapping on transparent huge pages
    /// ([`crate::loading::huge_pages`]), where a decode step streams them without a page walk
    /// every 4 KiB; GGUF blocks, and every weight when one of them is off the CPU, stay where
    /// they are.
    pub fn place_on_huge_pages(layers: &mut [&mut Linear]) {
        let flex = Device::flex();
        let on_cpu = layers.iter().all(|l| match &l.weight {
            Weight::Dense(w_t) => w_t.device() == flex,
            Weight::Nf4(w) => w.device() == flex,
            Weight::Ggml(_) => true,
        });
        if !on_cpu {
            return;
        }
        let mut parts = Vec::new();
        for l in layers.iter() {
            match &l.weight {
                // The stored `[out, in]` matrix (the transposed view's source: no copy reorders).
                Weight::Dense(w_t) => parts.push(w_t.clone().transpose().into_data()),
                Weight::Nf4(w) => parts.extend(w.data()),
                Weight::Ggml(_) => {}
            }
        }
        let mut placed = onto_huge_pages(parts).into_iter();
        let mut next = || placed.next().expect("one placed part per part");
        for l in layers.iter_mut() {
            match &mut l.weight {
                Weight::Dense(w_t) => *w_t = Tensor::<2>::from_data(next(), &flex).transpose(),
                Weight::Nf4(w) => *w = w.with_data([next(), next()]),
                Weight::Ggml(_) => {}
            }
        }
    }

    /// Bytes that [`Self::place_on_huge_pages`] moves for this layer (none for GGUF blocks).
    pub fn placeable_bytes(&self) -> usize {
        match &self.weight {
            Weight::Dense(w_t) => w_t.shape().num_elements() * 4,
            Weight::Nf4(w) => w.bytes(),
            Weight::Ggml(_) => 0,
        }
    }

    /// Output features.
    pub fn d_out(&self) -> usize {
        match &self.weight {
            Weight::Dense(w_t) => w_t.dims()[1],
            Weight::Nf4(w) => w.shape().rows,
            Weight::Ggml(w) => w.rows(),
        }
    }

    /// Whether the weight is packed NF4.
    pub fn is_nf4(&self) -> bool {
        matches!(self.weight, Weight::Nf4(_))
    }

    /// Applies the layer over the last dimension of `[batch, len, in]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let [b, l, d] = x.dims();
        let y = self.forward_2d(x.reshape([b * l, d]));
        let out = y.dims()[1];
        y.reshape([b, l, out])
    }

    /// Applies the layer to every position of one sequence, `[1, rows, in]` → `[rows, out]` (an
    /// output head's logits).
    pub fn forward_rows(&self, hidden: Tensor<3>) -> Tensor<2> {
        let [_, rows, d] = hidden.dims();
        self.forward_2d(hidden.reshape([rows, d]))
    }

    /// Applies the layer to the last position of `[1, len, in]` and brings the row to the host
    /// (a decode step's logits).
    pub fn forward_last(&self, hidden: Tensor<3>) -> Result<Vec<f32>> {
        let len = hidden.dims()[1];
        to_vec(self.forward_rows(hidden.narrow(1, len - 1, 1)))
    }

    /// Applies the layer to one row on the host (a decode step), on `device`'s kernels; a dense
    /// weight on plain flex goes through the f32 GEMV where the CPU has it.
    pub fn forward_row(&self, x: &[f32], device: &Device) -> Result<Vec<f32>> {
        let x = Tensor::from_data(TensorData::new(x.to_vec(), [1, x.len()]), device);
        match &self.weight {
            Weight::Dense(w_t)
                if self.bias.is_none()
                    && self.lora.is_empty()
                    && dense_gemv_available()
                    && *device == Device::flex() =>
            {
                to_vec(dense_gemv_tensor(x, w_t.clone()))
            }
            _ => to_vec(self.forward_2d(x)),
        }
    }

    /// Applies the layer to `[rows, in]`.
    pub fn forward_2d(&self, x: Tensor<2>) -> Tensor<2> {
        let mut y = match &self.weight {
            Weight::Dense(w_t) => x.clone().matmul(w_t.clone()),
            Weight::Nf4(w) => w.matmul_t(x.clone()),
            Weight::Ggml(w) => w.matmul_t(x.clone()),
        };
        if let Some(b) = &self.bias {
            y = y + b.clone().unsqueeze();
        }
        if !self.lora.is_empty() {
            let deltas = self.lora.iter().map(|slot| (slot.offset, slot.delta(x.clone()))).collect();
            y = y + place_columns(deltas, self.d_out());
        }
        y
    }
}

impl Weight {
    fn dense(values: Vec<f32>, d_out: usize, d_in: usize, device: &Device) -> Self {
        Weight::Dense(Tensor::<2>::from_data(TensorData::new(values, [d_out, d_in]), device).transpose())
    }

    /// Stacks weights along the output dimension (in their packed format when all share one).
    fn concat(parts: Vec<Weight>) -> Weight {
        let nf4: Option<Vec<Nf4Tensor>> = parts
            .iter()
            .map(|p| match p {
                Weight::Nf4(w) => Some(w.clone()),
                _ => None,
            })
            .collect();
        if let Some(stacked) = nf4.as_deref().and_then(Nf4Tensor::stack_rows) {
            return Weight::Nf4(stacked);
        }
        let blocks: Option<Vec<(GgmlMatrix, burn::tensor::Device)>> = parts
            .iter()
            .map(|p| match p {
                Weight::Ggml(w) => Some((w.to_matrix(), w.device())),
                _ => None,
            })
            .collect();
        if let Some(blocks) = blocks {
            let matrices: Vec<&GgmlMatrix> = blocks.iter().map(|(m, _)| m).collect();
            if let Some(stacked) = GgmlMatrix::stack_rows(&matrices) {
                return Weight::Ggml(GgmlTensor::new(&stacked, &blocks[0].1));
            }
        }
        // Stack the `[out, in]` matrices and view the result transposed, so the product keeps
        // the `x·Wᵀ` layout that flex multiplies fastest.
        let dense: Vec<Tensor<2>> = parts.into_iter().map(|p| p.dense_t().transpose()).collect();
        Weight::Dense(Tensor::cat(dense, 0).transpose())
    }

    /// `Wᵀ` as a dense tensor (dequantising an NF4 weight).
    fn dense_t(self) -> Tensor<2> {
        match self {
            Weight::Dense(w_t) => w_t,
            Weight::Nf4(w) => {
                let m = w.to_matrix();
                let device = w.device();
                Tensor::<2>::from_data(TensorData::new(m.dequantize(), [m.rows, m.cols]), &device).transpose()
            }
            Weight::Ggml(w) => {
                let m = w.to_matrix();
                Tensor::<2>::from_data(TensorData::new(m.dequantize(), [m.rows, m.cols]), &w.device()).transpose()
            }
        }
    }
}

/// `[rows, n_i]` blocks placed at columns `offset_i..offset_i + n_i` of a zero `[rows, width]`
/// matrix (the blocks do not overlap): one concatenation, so that a layer of several adapted
/// parts adds its updates in one pass.
fn place_columns(mut parts: Vec<(usize, Tensor<2>)>, width: usize) -> Tensor<2> {
    parts.sort_by_key(|(offset, _)| *offset);
    let rows = parts[0].1.dims()[0];
    let device = parts[0].1.device();
    let mut blocks = Vec::with_capacity(2 * parts.len() + 1);
    let mut end = 0;
    for (offset, block) in parts {
        if offset > end {
            blocks.push(Tensor::zeros([rows, offset - end], &device));
        }
        end = offset + block.dims()[1];
        blocks.push(block);
    }
    if end < width {
        blocks.push(Tensor::zeros([rows, width - end], &device));
    }
    if blocks.len() == 1 { blocks.remove(0) } else { Tensor::cat(blocks, 1) }
}
