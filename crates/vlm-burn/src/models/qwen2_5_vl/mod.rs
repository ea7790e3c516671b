//! Qwen2.5-VL (transformers `models/qwen2_5_vl/modeling_qwen2_5_vl.py` and
//! `configuration_qwen2_5_vl.py`): a windowed vision transformer over `C·T·P·P` patch rows
//! (bias-free patch linear, 2-D rotate-half RoPE, tokens permuted into windows in whole merge
//! units, full attention only in `fullatt_block_indexes`), a patch merger (RMSNorm, `m²` rows
//! concatenated, Linear → erf-GELU → Linear) whose output is put back in merge-block order, and
//! a Qwen2 decoder (q/k/v with bias) rotated by multimodal RoPE whose position ids come from
//! `get_rope_index`; decoding continues at `cache length + rope_deltas`.

mod config;
mod text;
mod vision;

pub use config::{QwenTextConfig, QwenVisionConfig, QwenVlConfig};
pub use text::QwenText;
pub use vision::{QwenVision, VisionOutput, WindowLayout};

use std::ops::Range;

use burn::tensor::{Device, Tensor, TensorData};

use crate::error::{Result, VlmError};
use crate::generate::CausalModel;
use crate::loading::Weights;
use crate::models::splice_features;
use crate::nn::KvCache;
use crate::nn::mrope::MropePosition;
use crate::processing::qwen_image::QwenImage;

/// Preprocessed images as the vision tower takes them: patch rows of all images concatenated,
/// with each image's `image_grid_thw`.
#[derive(Debug, Clone)]
pub struct QwenPixels {
    /// `[Σ t·h·w, C·T·P·P]`.
    pub rows: Tensor<2>,
    /// `(t, h, w)` patch grid per image.
    pub grids: Vec<[usize; 3]>,
}

impl QwenPixels {
    /// Stacks processor outputs on `device`.
    pub fn from_images(images: &[QwenImage], device: &Device) -> Result<Self> {
        let row_len = images.first().map_or(0, |i| i.row_len);
        if row_len == 0 || images.iter().any(|i| i.row_len != row_len || !i.rows.len().is_multiple_of(row_len)) {
            return Err(VlmError::Image("expected one or more images with rows of equal length".into()));
        }
        let values: Vec<f32> = images.iter().flat_map(|i| i.rows.iter().copied()).collect();
        let n = values.len() / row_len;
        Ok(QwenPixels {
            rows: Tensor::from_data(TensorData::new(values, [n, row_len]), device),
            grids: images.iter().map(|i| i.grid).collect(),
        })
    }
}

/// A tokenised prompt (placeholders expanded) and its images.
#[derive(Debug, Clone)]
pub struct QwenVlInput {
    /// Token ids.
    pub ids: Vec<u32>,
    /// The images (`None` for text-only prompts).
    pub images: Option<QwenPixels>,
}

/// Per-generation state: the KV cache and the offset of decode positions.
#[derive(Debug, Clone)]
pub struct QwenVlState {
    /// Keys and values of the processed tokens.
    pub cache: KvCache,
    /// `rope_deltas`: the position id of the next token is `cache.len() + rope_delta`.
    pub rope_delta: i64,
}

/// `get_rope_index` for image prompts: text tokens advance all three ids together; the `t·h·w/m²`
/// placeholders of an image at position `p` get `(p, p + row, p + col)` on its merged grid and
/// the next text token continues at the largest id + 1. Returns the positions and `rope_deltas`
/// (largest id + 1 − length).
pub fn rope_index(ids: &[u32], image_token: u32, grids: &[[usize; 3]], m: usize) -> Result<(Vec<MropePosition>, i64)> {
    let mut positions = Vec::with_capacity(ids.len());
    let mut images = grids.iter();
    let mut next: i64 = 0;
    let mut i = 0;
    while i < ids.len() {
        if ids[i] != image_token {
            positions.push([next; 3]);
            next += 1;
            i += 1;
            continue;
        }
        let &[t, gh, gw] = images.next().ok_or_else(|| {
            VlmError::Prompt(format!("more `<|image_pad|>` tokens than the {} images need", grids.len()))
        })?;
        let (lh, lw) = (gh / m, gw / m);
        let n = t * lh * lw;
        if n == 0 || ids.len() < i + n || ids[i..i + n].iter().any(|&id| id != image_token) {
            return Err(VlmError::Prompt(format!("an image of grid {t}×{gh}×{gw} needs {n} consecutive placeholders")));
        }
        for _ in 0..t {
            for y in 0..lh {
                positions.extend((0..lw).map(|x| [next, next + y as i64, next + x as i64]));
            }
        }
        next += lh.max(lw) as i64;
        i += n;
    }
    if images.next().is_some() {
        return Err(VlmError::Prompt(format!("{} images but fewer placeholder runs in the prompt", grids.len())));
    }
    Ok((positions, next - ids.len() as i64))
}

/// A loaded Qwen2.5-VL.
pub struct QwenVl {
    /// Its hyper-parameters.
    pub config: QwenVlConfig,
    /// The vision tower and merger.
    pub vision: QwenVision,
    /// The decoder.
    pub text: QwenText,
}

/// The result of running a whole prompt.
#[derive(Debug, Clone)]
pub struct PromptOutput {
    /// The state to continue decoding from.
    pub state: QwenVlState,
    /// Final-normed hidden states `[1, len, hidden]`.
    pub hidden: Tensor<3>,
    /// When asked for: every layer's input and the last layer's output.
    pub layer_hidden: Vec<Tensor<3>>,
}

impl QwenVl {
    /// Loads the model from checkpoint names (`visual.*`, `model.*`) or the transformers-5
    /// in-memory names (`model.visual.*`, `model.language_model.*`).
    pub fn load(w: &Weights, config: QwenVlConfig) -> Result<Self> {
        let text_embed = w.first_present(&["model.embed_tokens.weight", "model.language_model.embed_tokens.weight"])?;
        let text_prefix = text_embed.trim_end_matches("embed_tokens.weight");
        let patch = w.first_present(&["visual.patch_embed.proj.weight", "model.visual.patch_embed.proj.weight"])?;
        let vision_prefix = patch.trim_end_matches("patch_embed.proj.weight");
        let vision = QwenVision::load(w, vision_prefix, config.vision.clone())?;
        let text = QwenText::load(w, text_prefix, config.text.clone())?;
        if config.vision.out_hidden_size != config.text.hidden_size {
            return Err(VlmError::Unsupported(format!(
                "vision out_hidden_size {} differs from the decoder width {}",
                config.vision.out_hidden_size, config.text.hidden_size
            )));
        }
        Ok(QwenVl { config, vision, text })
    }

    /// The device the weights live on.
    pub fn device(&self) -> Device {
        self.text.device()
    }

    /// Image features `[Σ tokens, hidden]` in prompt order.
    pub fn image_features(&self, pixels: &QwenPixels) -> Result<Tensor<2>> {
        Ok(self.vision.forward(pixels, false)?.features)
    }

    /// Decoder input embeddings with the image features spliced in.
    pub fn input_embeds(&self, input: &QwenVlInput) -> Result<Tensor<3>> {
        let embeds = self.text.embed(&input.ids)?;
        let features = input.images.as_ref().map(|p| self.image_features(p)).transpose()?;
        splice_features(embeds, &input.ids, self.config.image_token_id, features)
    }

    /// M-RoPE positions and `rope_deltas` of a prompt.
    pub fn positions(&self, input: &QwenVlInput) -> Result<(Vec<MropePosition>, i64)> {
        let grids = input.images.as_ref().map_or(&[][..], |p| &p.grids);
        rope_index(&input.ids, self.config.image_token_id, grids, self.config.vision.spatial_merge_size)
    }

    /// Runs a whole prompt from an empty cache.
    pub fn run_prompt(&self, input: &QwenVlInput, keep_hidden: bool) -> Result<PromptOutput> {
        if input.ids.is_empty() {
            return Err(VlmError::Prompt("the prompt is empty".into()));
        }
        let (positions, rope_delta) = self.positions(input)?;
        let mut cache = KvCache::new(self.config.text.num_layers);
        let (hidden, layer_hidden) =
            self.text.forward_hidden(self.input_embeds(input)?, &positions, &mut cache, keep_hidden);
        Ok(PromptOutput { state: QwenVlState { cache, rope_delta }, hidden, layer_hidden })
    }
}

impl CausalModel for QwenVl {
    type Input = QwenVlInput;
    type State = QwenVlState;

    fn prefill(&self, input: &QwenVlInput) -> Result<(QwenVlState, Vec<f32>)> {
        let out = self.run_prompt(input, false)?;
        Ok((out.state, self.text.last_logits(out.hidden)?))
    }

    fn sequence_logits(&self, input: &QwenVlInput, rows: Range<usize>) -> Result<Tensor<2>> {
        let hidden = self.run_prompt(input, false)?.hidden;
        Ok(self.text.logits(hidden.narrow(1, rows.start, rows.len())))
    }

    fn step(&self, token: u32, state: &mut QwenVlState) -> Result<Vec<f32>> {
        let position = state.cache.len() as i64 + state.rope_delta;
        let (hidden, _) =
            self.text.forward_hidden(self.text.embed(&[token])?, &[[position; 3]], &mut state.cache, false);
        self.text.last_logits(hidden)
    }

    fn prompt_len(&self, input: &QwenVlInput) -> usize {
        input.ids.len()
    }

    fn context_len(&self) -> usize {
        self.config.text.max_position_embeddings
    }
}
