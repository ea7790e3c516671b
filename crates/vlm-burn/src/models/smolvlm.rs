//! SmolVLM2 / Idefics3 (transformers `models/smolvlm/modeling_smolvlm.py`): a SigLIP tower per
//! image tile, a pixel-shuffle connector with one bias-free linear map, and a Llama decoder
//! whose `<image>` placeholder embeddings are replaced by the tile features in order.

use std::ops::Range;

use burn::tensor::Tensor;

use super::llama::{Llama, LlamaConfig};
use super::siglip::{SiglipConfig, SiglipVision};
use super::{VlmInput, splice_features};
use crate::config::{Bound, JsonFile};
use crate::error::Result;
use crate::generate::CausalModel;
use crate::loading::Weights;
use crate::nn::{KvCache, Linear};

/// SmolVLM2 hyper-parameters (`config.json`).
#[derive(Debug, Clone, PartialEq)]
pub struct SmolVlmConfig {
    /// The vision tower.
    pub vision: SiglipConfig,
    /// The decoder.
    pub text: LlamaConfig,
    /// Pixel-shuffle factor `s` (an `s×s` block of patches becomes one token).
    pub scale_factor: usize,
    /// Id of the `<image>` placeholder.
    pub image_token_id: u32,
}

impl SmolVlmConfig {
    /// Reads `config.json` (`model_type` `smolvlm` or `idefics3`).
    pub fn from_file(file: &JsonFile) -> Result<Self> {
        let root = file.root();
        let tie = root.bool_or("tie_word_embeddings", false)?;
        let vision = SiglipConfig::from_hf(&root.nested("vision_config")?)?;
        let scale_factor = root.opt_size("scale_factor", Bound::Factor)?.unwrap_or(2);
        let side = vision.patches_per_side();
        if !side.is_multiple_of(scale_factor) {
            return Err(root.error(
                "scale_factor",
                &format!("({scale_factor}) must divide the {side} patches per image side (image_size / patch_size)"),
            ));
        }
        Ok(SmolVlmConfig {
            vision,
            text: LlamaConfig::from_hf(&root.nested("text_config")?, tie)?,
            scale_factor,
            image_token_id: root.usize("image_token_id")? as u32,
        })
    }

    /// Image tokens per tile: `(S/P)² / s²`.
    pub fn tokens_per_tile(&self) -> usize {
        let side = self.vision.patches_per_side();
        side * side / (self.scale_factor * self.scale_factor)
    }
}

/// A loaded SmolVLM2.
pub struct SmolVlm {
    /// Its hyper-parameters.
    pub config: SmolVlmConfig,
    /// The vision tower.
    pub vision: SiglipVision,
    connector: Linear,
    /// The decoder.
    pub text: Llama,
}

impl SmolVlm {
    /// Loads the three parts from Hub/transformers-5 tensor names.
    pub fn load(w: &Weights, config: SmolVlmConfig) -> Result<Self> {
        let vision = SiglipVision::load(w, "model.vision_model.", config.vision.clone())?;
        let s2 = config.scale_factor * config.scale_factor;
        let connector = Linear::load(
            w,
            "model.connector.modality_projection.proj",
            config.vision.hidden_size * s2,
            config.text.hidden_size,
            false,
        )?;
        let text = Llama::load(w, "model.text_model.", config.text.clone())?;
        Ok(SmolVlm { config, vision, connector, text })
    }

    /// The device the weights live on.
    pub fn device(&self) -> &burn::tensor::Device {
        self.text.device()
    }

    /// Pixel shuffle of `[tiles, h·w, D]` → `[tiles, (h/s)·(w/s), D·s²]`: output token `(r/s, c/s)`
    /// holds the `s×s` block row by row, channel `((r%s)·s + c%s)·D + d`.
    pub fn pixel_shuffle(&self, x: Tensor<3>) -> Tensor<3> {
        let [t, n, d] = x.dims();
        let s = self.config.scale_factor;
        let side = (n as f64).sqrt() as usize;
        x.reshape([t, side / s, s, side / s, s, d]).permute([0, 1, 3, 2, 4, 5]).reshape([t, n / (s * s), d * s * s])
    }

    /// Features of preprocessed tiles `[tiles, 3, S, S]`: `[tiles · tokens_per_tile, text_hidden]`.
    pub fn image_features(&self, pixels: Tensor<4>) -> Tensor<2> {
        let (vision, _) = self.vision.forward(pixels, false);
        let projected = self.connector.forward(self.pixel_shuffle(vision));
        let [t, n, h] = projected.dims();
        projected.reshape([t * n, h])
    }

    /// Decoder input embeddings for a prompt.
    pub fn input_embeds(&self, input: &VlmInput) -> Result<Tensor<3>> {
        let embeds = self.text.embed(&input.ids);
        let features = input.pixels.as_ref().map(|p| self.image_features(p.clone()));
        splice_features(embeds, &input.ids, self.config.image_token_id, features)
    }
}

impl CausalModel for SmolVlm {
    type Input = VlmInput;
    type State = KvCache;

    fn prefill(&self, input: &VlmInput) -> Result<(KvCache, Vec<f32>)> {
        let mut cache = self.text.new_cache();
        let hidden = self.text.forward_hidden(self.input_embeds(input)?, &mut cache);
        Ok((cache, self.text.last_logits(hidden)?))
    }

    fn step(&self, token: u32, cache: &mut KvCache) -> Result<Vec<f32>> {
        self.text.step(token, cache)
    }

    fn sequence_logits(&self, input: &VlmInput, rows: Range<usize>) -> Result<Tensor<2>> {
        let mut cache = self.text.new_cache();
        let hidden = self.text.forward_hidden(self.input_embeds(input)?, &mut cache);
        Ok(self.text.logits(hidden.narrow(1, rows.start, rows.len())))
    }

    fn prompt_len(&self, input: &VlmInput) -> usize {
        input.ids.len()
    }

    fn context_len(&self) -> usize {
        self.text.config.max_position_embeddings
    }
}
