//! The Qwen2 decoder with multimodal RoPE.

use burn::tensor::{Device, Tensor};

use super::QwenTextConfig;
use super::vision::index_tensor;
use crate::error::{Result, VlmError};
use crate::loading::Weights;
use crate::nn::mrope::{MropePosition, MropeSection};
use crate::nn::rope::inverse_frequencies;
use crate::nn::{AttentionMask, GatedMlp, KvCache, Linear, RmsNorm, RmsNormKind, RopeAngles, attend};
use crate::nn::{merge_heads, split_heads};

struct TextLayer {
    input_norm: RmsNorm,
    q: Linear,
    k: Linear,
    v: Linear,
    o: Linear,
    post_norm: RmsNorm,
    mlp: GatedMlp,
}

impl TextLayer {
    fn load(w: &Weights, p: &str, c: &QwenTextConfig) -> Result<Self> {
        let (d, q_dim, kv_dim) = (c.hidden_size, c.num_heads * c.head_dim, c.num_kv_heads * c.head_dim);
        let norm = |name: &str| RmsNorm::load(w, &format!("{p}.{name}"), d, c.rms_norm_eps, RmsNormKind::Scale);
        Ok(TextLayer {
            input_norm: norm("input_layernorm")?,
            q: Linear::load(w, &format!("{p}.self_attn.q_proj"), d, q_dim, true)?,
            k: Linear::load(w, &format!("{p}.self_attn.k_proj"), d, kv_dim, true)?,
            v: Linear::load(w, &format!("{p}.self_attn.v_proj"), d, kv_dim, true)?,
            o: Linear::load(w, &format!("{p}.self_attn.o_proj"), q_dim, d, false)?,
            post_norm: norm("post_attention_layernorm")?,
            mlp: GatedMlp::load(w, &format!("{p}.mlp"), d, c.intermediate_size, false, c.activation)?,
        })
    }

    fn forward(
        &self,
        x: Tensor<3>,
        rope: &RopeAngles,
        cache: &mut crate::nn::LayerCache,
        c: &QwenTextConfig,
    ) -> Tensor<3> {
        let h = self.input_norm.forward(x.clone());
        let q = rope.apply(split_heads(self.q.forward(h.clone()), c.num_heads, c.head_dim));
        let k = rope.apply(split_heads(self.k.forward(h.clone()), c.num_kv_heads, c.head_dim));
        let v = split_heads(self.v.forward(h), c.num_kv_heads, c.head_dim);
        let (k, v) = cache.append(k, v);
        let attn = attend(q, k, v, &AttentionMask::Causal, (c.head_dim as f64).powf(-0.5));
        let x = x + self.o.forward(merge_heads(attn));
        let mlp = self.mlp.forward(self.post_norm.forward(x.clone()));
        x + mlp
    }
}

/// The Qwen2 decoder with multimodal RoPE.
pub struct QwenText {
    /// Its hyper-parameters.
    pub config: QwenTextConfig,
    embed: Tensor<2>,
    layers: Vec<TextLayer>,
    norm: RmsNorm,
    lm_head: Linear,
    inv_freq: Vec<f64>,
    section: MropeSection,
}

impl QwenText {
    /// Loads the decoder whose tensors start with `prefix` (`model.`); `lm_head.weight` is
    /// taken from the top level, or the embedding when it is absent (tied).
    pub fn load(w: &Weights, prefix: &str, config: QwenTextConfig) -> Result<Self> {
        let c = &config;
        let embed = w.tensor::<2>(&format!("{prefix}embed_tokens.weight"), [c.vocab_size, c.hidden_size])?;
        let layers = (0..c.num_layers)
            .map(|i| TextLayer::load(w, &format!("{prefix}layers.{i}"), c))
            .collect::<Result<Vec<_>>>()?;
        let norm = RmsNorm::load(w, &format!("{prefix}norm"), c.hidden_size, c.rms_norm_eps, RmsNormKind::Scale)?;
        let lm_head = if w.contains("lm_head.weight") {
            Linear::load(w, "lm_head", c.hidden_size, c.vocab_size, false)?
        } else {
            Linear::from_weight(embed.clone(), None)
        };
        let inv_freq = inverse_frequencies(c.head_dim, c.rope_theta, 1.0);
        let section = MropeSection::new(&c.mrope_section, c.head_dim / 2)?;
        Ok(QwenText { config, embed, layers, norm, lm_head, inv_freq, section })
    }

    /// The device the weights live on.
    pub fn device(&self) -> Device {
        self.embed.device()
    }

    /// Token embeddings `[1, len, hidden]`; ids outside the vocabulary are an error.
    pub fn embed(&self, ids: &[u32]) -> Result<Tensor<3>> {
        let vocab = self.config.vocab_size;
        if let Some(&bad) = ids.iter().find(|&&i| i as usize >= vocab) {
            return Err(VlmError::Prompt(format!("token id {bad} is outside the vocabulary of {vocab}")));
        }
        let indices: Vec<usize> = ids.iter().map(|&i| i as usize).collect();
        Ok(self.embed.clone().select(0, index_tensor(&indices, &self.embed.device())).unsqueeze())
    }

    /// Runs the decoder on `[1, len, hidden]` embeddings at the given M-RoPE positions,
    /// continuing `cache`; returns the final-normed hidden states and, when `keep_hidden`, the
    /// input of every layer followed by the last layer's output (before the final norm).
    pub fn forward_hidden(
        &self,
        mut x: Tensor<3>,
        positions: &[MropePosition],
        cache: &mut KvCache,
        keep_hidden: bool,
    ) -> (Tensor<3>, Vec<Tensor<3>>) {
        let rope = self.section.angles(&self.inv_freq, positions, &x.device());
        let mut hidden = Vec::new();
        for (layer, layer_cache) in self.layers.iter().zip(cache.layers.iter_mut()) {
            if keep_hidden {
                hidden.push(x.clone());
            }
            x = layer.forward(x, &rope, layer_cache, &self.config);
        }
        if keep_hidden {
            hidden.push(x.clone());
        }
        (self.norm.forward(x), hidden)
    }

    /// Logits `[rows, vocab]` of `[1, rows, hidden]` hidden states.
    pub fn logits(&self, hidden: Tensor<3>) -> Tensor<2> {
        self.lm_head.forward_rows(hidden)
    }

    /// Logits of the last row, as a vector.
    pub(super) fn last_logits(&self, hidden: Tensor<3>) -> Result<Vec<f32>> {
        self.lm_head.forward_last(hidden)
    }
}
