//! The SigLIP vision encoder shared by SmolVLM2 (Idefics3) and Gemma-3 (transformers
//! `models/siglip/modeling_siglip.py`, `idefics3/modeling_idefics3.py`): a patch embedding
//! (a strided convolution, computed here as a linear map over flattened patches), learned
//! position embeddings, pre-LN encoder layers and a final LayerNorm.

use burn::tensor::{Int, Tensor, TensorData};

use crate::config::{Bound, ConfigObject};
use crate::error::Result;
use crate::loading::Weights;
use crate::nn::{Activation, AttentionMask, LayerNorm, Linear, PlainMlp, attend};
use crate::nn::{merge_heads, split_heads};

/// SigLIP hyper-parameters (`vision_config`).
#[derive(Debug, Clone, PartialEq)]
pub struct SiglipConfig {
    /// Width.
    pub hidden_size: usize,
    /// MLP inner width.
    pub intermediate_size: usize,
    /// Encoder layers.
    pub num_layers: usize,
    /// Attention heads.
    pub num_heads: usize,
    /// Input side in pixels (the position table covers `(image_size / patch_size)²` patches).
    pub image_size: usize,
    /// Patch side in pixels.
    pub patch_size: usize,
    /// LayerNorm epsilon.
    pub layer_norm_eps: f64,
    /// MLP activation.
    pub activation: Activation,
}

impl SiglipConfig {
    /// Reads a `vision_config` object.
    pub fn from_hf(cfg: &ConfigObject<'_>) -> Result<Self> {
        let hidden_size = cfg.size("hidden_size", Bound::Width)?;
        let num_heads = cfg.size("num_attention_heads", Bound::Heads)?;
        let heads = ("num_attention_heads", num_heads);
        cfg.sizes().attention(("hidden_size", hidden_size), heads, heads, None, false)?;
        let image_size = cfg.size("image_size", Bound::Width)?;
        let patch_size = cfg.size("patch_size", Bound::Factor)?;
        cfg.sizes().multiple(("image_size", image_size), ("patch_size", patch_size))?;
        Ok(SiglipConfig {
            hidden_size,
            intermediate_size: cfg.size("intermediate_size", Bound::Width)?,
            num_layers: cfg.size("num_hidden_layers", Bound::Layers)?,
            num_heads,
            image_size,
            patch_size,
            layer_norm_eps: cfg.f64_or("layer_norm_eps", 1e-6)?,
            activation: Activation::parse(cfg.opt_str("hidden_act")?.unwrap_or("gelu_pytorch_tanh"))?,
        })
    }

    /// Patches per side of a full image.
    pub fn patches_per_side(&self) -> usize {
        self.image_size / self.patch_size
    }
}

struct EncoderLayer {
    norm1: LayerNorm,
    q: Linear,
    k: Linear,
    v: Linear,
    out: Linear,
    norm2: LayerNorm,
    mlp: PlainMlp,
}

/// A loaded SigLIP encoder.
pub struct SiglipVision {
    /// Its hyper-parameters.
    pub config: SiglipConfig,
    patch_embed: Linear,
    position_embedding: Tensor<2>,
    layers: Vec<EncoderLayer>,
    post_norm: LayerNorm,
}

impl SiglipVision {
    /// Loads the tower whose tensors start with `prefix` (e.g. `model.vision_model.`).
    pub fn load(w: &Weights, prefix: &str, config: SiglipConfig) -> Result<Self> {
        let c = &config;
        let (d, p) = (c.hidden_size, c.patch_size);
        let conv = w.tensor::<4>(&format!("{prefix}embeddings.patch_embedding.weight"), [d, 3, p, p])?;
        let conv_bias = w.tensor::<1>(&format!("{prefix}embeddings.patch_embedding.bias"), [d])?;
        let patch_embed = Linear::from_weight(conv.reshape([d, 3 * p * p]), Some(conv_bias));
        let n = c.patches_per_side() * c.patches_per_side();
        let position_embedding = w.tensor::<2>(&format!("{prefix}embeddings.position_embedding.weight"), [n, d])?;
        let mut layers = Vec::with_capacity(c.num_layers);
        for i in 0..c.num_layers {
            let l = format!("{prefix}encoder.layers.{i}");
            layers.push(EncoderLayer {
                norm1: LayerNorm::load(w, &format!("{l}.layer_norm1"), d, c.layer_norm_eps)?,
                q: Linear::load(w, &format!("{l}.self_attn.q_proj"), d, d, true)?,
                k: Linear::load(w, &format!("{l}.self_attn.k_proj"), d, d, true)?,
                v: Linear::load(w, &format!("{l}.self_attn.v_proj"), d, d, true)?,
                out: Linear::load(w, &format!("{l}.self_attn.out_proj"), d, d, true)?,
                norm2: LayerNorm::load(w, &format!("{l}.layer_norm2"), d, c.layer_norm_eps)?,
                mlp: PlainMlp::load(w, &format!("{l}.mlp"), d, c.intermediate_size, c.activation)?,
            });
        }
        let post_norm = LayerNorm::load(w, &format!("{prefix}post_layernorm"), d, c.layer_norm_eps)?;
        Ok(SiglipVision { config, patch_embed, position_embedding, layers, post_norm })
    }

    /// Encodes full `[tiles, 3, S, S]` pixel tiles (every patch valid): returns
    /// `[tiles, (S/P)², hidden]` after the final LayerNorm, and every layer's input
    /// (`hidden_states[0]` is the embedding output) when `keep_hidden`.
    pub fn forward(&self, pixels: Tensor<4>, keep_hidden: bool) -> (Tensor<3>, Vec<Tensor<3>>) {
        let patches = patchify(pixels, self.config.patch_size);
        let n = patches.dims()[1];
        let device = patches.device();
        let ids = Tensor::<1, Int>::from_data(TensorData::new((0..n as i64).collect::<Vec<_>>(), [n]), &device);
        let pos = self.position_embedding.clone().select(0, ids).unsqueeze::<3>();
        let mut x = self.patch_embed.forward(patches) + pos;
        let mut hidden = Vec::new();
        for layer in &self.layers {
            if keep_hidden {
                hidden.push(x.clone());
            }
            x = layer.forward(x, self.config.num_heads);
        }
        if keep_hidden {
            hidden.push(x.clone());
        }
        (self.post_norm.forward(x), hidden)
    }
}

impl EncoderLayer {
    fn forward(&self, x: Tensor<3>, heads: usize) -> Tensor<3> {
        let d = x.dims()[2];
        let head_dim = d / heads;
        let h = self.norm1.forward(x.clone());
        let q = split_heads(self.q.forward(h.clone()), heads, head_dim);
        let k = split_heads(self.k.forward(h.clone()), heads, head_dim);
        let v = split_heads(self.v.forward(h), heads, head_dim);
        let attn = attend(q, k, v, &AttentionMask::Full, (head_dim as f64).powf(-0.5));
        let x = x + self.out.forward(merge_heads(attn));
        let mlp = self.mlp.forward(self.norm2.forward(x.clone()));
        x + mlp
    }
}

/// `[tiles, C, H, W]` → `[tiles, (H/P)·(W/P), C·P·P]`, patches row-major, each flattened in the
/// convolution weight's `(c, y, x)` order.
pub fn patchify(pixels: Tensor<4>, p: usize) -> Tensor<3> {
    let [t, c, h, w] = pixels.dims();
    let (gh, gw) = (h / p, w / p);
    pixels.reshape([t, c, gh, p, gw, p]).permute([0, 2, 4, 1, 3, 5]).reshape([t, gh * gw, c * p * p])
}
