//! Gemma-3 with vision (transformers `models/gemma3/modeling_gemma3.py`, configuration in
//! `configuration_gemma3.py`): a SigLIP tower, a projector (average pool → Gemma RMSNorm → a raw
//! `[vision, text]` matrix) and the Gemma-3 decoder — embeddings scaled by `√hidden`, sandwich
//! norms `(1 + w)`, q/k-norm before RoPE, `query_pre_attn_scalar` attention scale, sliding and
//! global layers with their own RoPE, bidirectional attention inside each image's soft-token
//! block during the prefill, and an `lm_head` tied to the embedding.

use std::ops::Range;

use burn::tensor::{Device, Int, Tensor, TensorData};
use serde_json::Value;

use super::siglip::{SiglipConfig, SiglipVision};
use super::{VlmInput, splice_features};
use crate::config::{AttentionShape, Bound, ConfigObject, JsonFile, rope_settings};
use crate::error::{Result, VlmError};
use crate::generate::CausalModel;
use crate::loading::Weights;
use crate::nn::rope::inverse_frequencies;
use crate::nn::{
    Activation, AttentionMask, GatedMlp, KvCache, LayerCache, Linear, RmsNorm, RmsNormKind, RopeAngles, attend,
};
use crate::nn::{merge_heads, split_heads};

/// RoPE base of the global layers when the config names none (transformers' default).
const DEFAULT_GLOBAL_THETA: f64 = 1_000_000.0;
/// RoPE base of the sliding layers when the config names none.
const DEFAULT_LOCAL_THETA: f64 = 10_000.0;
/// Legacy `sliding_window_pattern` default: every sixth layer is global.
const DEFAULT_SLIDING_PATTERN: usize = 6;

/// The attention kind of one decoder layer (`layer_types[i]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LayerKind {
    /// `sliding_attention`: keys within `sliding_window` positions, local RoPE.
    Sliding,
    /// `full_attention`: every earlier key, global RoPE.
    Full,
}

impl LayerKind {
    fn parse(name: &str) -> Option<Self> {
        match name {
            "sliding_attention" => Some(LayerKind::Sliding),
            "full_attention" => Some(LayerKind::Full),
            _ => None,
        }
    }

    /// The key transformers 5 uses for this kind in `rope_parameters`.
    pub fn key(self) -> &'static str {
        match self {
            LayerKind::Sliding => "sliding_attention",
            LayerKind::Full => "full_attention",
        }
    }
}

/// RoPE settings of one layer kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LayerRope {
    /// Base `θ`.
    pub theta: f64,
    /// Linear scaling factor (positions divided by it; 1 = none).
    pub linear_factor: f64,
}

/// Hyper-parameters of the Gemma-3 decoder (`text_config`).
#[derive(Debug, Clone, PartialEq)]
pub struct Gemma3TextConfig {
    /// Vocabulary size.
    pub vocab_size: usize,
    /// Model width.
    pub hidden_size: usize,
    /// MLP inner width.
    pub intermediate_size: usize,
    /// Query heads.
    pub num_heads: usize,
    /// Key/value heads.
    pub num_kv_heads: usize,
    /// Per-head width (explicit; `heads·head_dim` need not equal `hidden_size`).
    pub head_dim: usize,
    /// Attention scores are scaled by `query_pre_attn_scalar^-½`.
    pub query_pre_attn_scalar: f64,
    /// RMSNorm epsilon.
    pub rms_norm_eps: f64,
    /// Window of the sliding layers, in tokens.
    pub sliding_window: usize,
    /// One entry per decoder layer.
    pub layer_types: Vec<LayerKind>,
    /// RoPE of the sliding layers.
    pub rope_sliding: LayerRope,
    /// RoPE of the global layers.
    pub rope_full: LayerRope,
    /// MLP activation (`hidden_activation`).
    pub activation: Activation,
    /// Context length the model was trained for.
    pub max_position_embeddings: usize,
}

impl Gemma3TextConfig {
    /// Reads a `text_config` in the transformers-5 layout (`layer_types`, `rope_parameters` keyed
    /// by layer type) or the Hub/4.x one (`sliding_window_pattern`, `rope_theta`,
    /// `rope_local_base_freq`, `rope_scaling` for the global layers only).
    pub fn from_hf(cfg: &ConfigObject<'_>) -> Result<Self> {
        reject_unsupported(cfg)?;
        let AttentionShape { hidden_size, num_heads, num_kv_heads, head_dim } = cfg.attention_shape()?;
        let num_layers = cfg.size("num_hidden_layers", Bound::Layers)?;
        let (rope_sliding, rope_full) = layer_ropes(cfg)?;
        Ok(Gemma3TextConfig {
            vocab_size: cfg.size("vocab_size", Bound::Vocab)?,
            hidden_size,
            intermediate_size: cfg.size("intermediate_size", Bound::Width)?,
            num_heads,
            num_kv_heads,
            head_dim,
            query_pre_attn_scalar: cfg.f64_or("query_pre_attn_scalar", 256.0)?,
            rms_norm_eps: cfg.f64_or("rms_norm_eps", 1e-6)?,
            sliding_window: cfg.opt_size("sliding_window", Bound::Positions)?.unwrap_or(4096),
            layer_types: layer_types(cfg, num_layers)?,
            rope_sliding,
            rope_full,
            activation: Activation::parse(cfg.opt_str("hidden_activation")?.unwrap_or("gelu_pytorch_tanh"))?,
            max_position_embeddings: cfg.opt_size("max_position_embeddings", Bound::Positions)?.unwrap_or(131_072),
        })
    }

    /// The RoPE settings of a layer kind.
    pub fn rope(&self, kind: LayerKind) -> LayerRope {
        match kind {
            LayerKind::Sliding => self.rope_sliding,
            LayerKind::Full => self.rope_full,
        }
    }
}

/// Settings this implementation does not reproduce are refused rather than ignored.
fn reject_unsupported(cfg: &ConfigObject<'_>) -> Result<()> {
    if cfg.opt_f64("attn_logit_softcapping")?.is_some() {
        return Err(VlmError::Unsupported("Gemma-3 `attn_logit_softcapping` (null in every Gemma-3 release)".into()));
    }
    if cfg.bool_or("use_bidirectional_attention", false)? {
        return Err(VlmError::Unsupported("Gemma-3 `use_bidirectional_attention` (embedding models)".into()));
    }
    Ok(())
}

/// `layer_types`, or the legacy pattern: layer `i` is global iff `(i + 1) % pattern == 0`.
fn layer_types(cfg: &ConfigObject<'_>, num_layers: usize) -> Result<Vec<LayerKind>> {
    let kinds = match cfg.get("layer_types") {
        Some(Value::Array(list)) => {
            list.iter().map(|v| v.as_str().and_then(LayerKind::parse)).collect::<Option<Vec<_>>>().ok_or_else(|| {
                cfg.error("layer_types", "holds a value other than `sliding_attention` / `full_attention`")
            })?
        }
        Some(_) => return Err(cfg.error("layer_types", "is not a list")),
        None => {
            let pattern = match cfg.opt_size("sliding_window_pattern", Bound::Layers)? {
                Some(p) => p,
                None => cfg.opt_size("_sliding_window_pattern", Bound::Layers)?.unwrap_or(DEFAULT_SLIDING_PATTERN),
            };
            let kind = |i: usize| if (i + 1).is_multiple_of(pattern) { LayerKind::Full } else { LayerKind::Sliding };
            (0..num_layers).map(kind).collect()
        }
    };
    if kinds.len() != num_layers {
        return Err(cfg.error("layer_types", &format!("has {} entries for {num_layers} layers", kinds.len())));
    }
    Ok(kinds)
}

/// `(sliding, full)` RoPE settings. In the legacy layout `rope_theta` and `rope_scaling` belong
/// to the global layers and `rope_local_base_freq` (unscaled) to the sliding ones.
fn layer_ropes(cfg: &ConfigObject<'_>) -> Result<(LayerRope, LayerRope)> {
    let rope = |(theta, linear_factor): (f64, f64)| LayerRope { theta, linear_factor };
    if cfg.get("rope_parameters").is_some() {
        let sliding = rope_settings(cfg, Some(LayerKind::Sliding.key()), DEFAULT_LOCAL_THETA)?;
        let full = rope_settings(cfg, Some(LayerKind::Full.key()), DEFAULT_GLOBAL_THETA)?;
        return Ok((rope(sliding), rope(full)));
    }
    let full = rope_settings(cfg, None, DEFAULT_GLOBAL_THETA)?;
    let local = cfg.f64_or("rope_local_base_freq", DEFAULT_LOCAL_THETA)?;
    Ok((LayerRope { theta: local, linear_factor: 1.0 }, rope(full)))
}

/// Gemma-3 hyper-parameters (`config.json`, `model_type: "gemma3"`).
#[derive(Debug, Clone, PartialEq)]
pub struct Gemma3Config {
    /// The SigLIP tower.
    pub vision: SiglipConfig,
    /// The decoder.
    pub text: Gemma3TextConfig,
    /// Soft tokens per image (a square number).
    pub mm_tokens_per_image: usize,
    /// `<start_of_image>`.
    pub boi_token_id: u32,
    /// `<end_of_image>`.
    pub eoi_token_id: u32,
    /// `<image_soft_token>`, the positions that receive image features.
    pub image_token_id: u32,
}

impl Gemma3Config {
    /// Reads `config.json` in either layout.
    pub fn from_file(file: &JsonFile) -> Result<Self> {
        let root = file.root();
        let vision_cfg = root.nested("vision_config")?;
        if vision_cfg.bool_or("vision_use_head", false)? {
            return Err(VlmError::Unsupported("Gemma-3 `vision_use_head` (a SigLIP pooling head)".into()));
        }
        let config = Gemma3Config {
            vision: SiglipConfig::from_hf(&vision_cfg)?,
            text: Gemma3TextConfig::from_hf(&root.nested("text_config")?)?,
            mm_tokens_per_image: root.opt_size("mm_tokens_per_image", Bound::Width)?.unwrap_or(256),
            boi_token_id: token_id(&root, "boi_token_index", 255_999)?,
            eoi_token_id: token_id(&root, "eoi_token_index", 256_000)?,
            image_token_id: token_id(&root, "image_token_index", 262_144)?,
        };
        config.check_pooling().map_err(|m| root.error("mm_tokens_per_image", &m))?;
        Ok(config)
    }

    /// Soft tokens per image side, `√mm_tokens_per_image`.
    pub fn tokens_per_side(&self) -> usize {
        (self.mm_tokens_per_image as f64).sqrt().round() as usize
    }

    /// The projector's average-pool kernel: patches per side / tokens per side.
    pub fn pool_kernel(&self) -> usize {
        self.vision.patches_per_side() / self.tokens_per_side().max(1)
    }

    fn check_pooling(&self) -> std::result::Result<(), String> {
        let (t, side) = (self.tokens_per_side(), self.vision.patches_per_side());
        if t == 0 || t * t != self.mm_tokens_per_image || side % t != 0 {
            return Err(format!(
                "({}) must be a square whose root divides the {side} patches per side",
                self.mm_tokens_per_image
            ));
        }
        Ok(())
    }
}

fn token_id(root: &ConfigObject<'_>, key: &str, default: usize) -> Result<u32> {
    Ok(root.opt_usize(key)?.unwrap_or(default) as u32)
}

struct DecoderLayer {
    kind: LayerKind,
    input_norm: RmsNorm,
    q: Linear,
    k: Linear,
    v: Linear,
    o: Linear,
    q_norm: RmsNorm,
    k_norm: RmsNorm,
    post_attention_norm: RmsNorm,
    pre_feedforward_norm: RmsNorm,
    post_feedforward_norm: RmsNorm,
    mlp: GatedMlp,
}

impl DecoderLayer {
    fn load(w: &Weights, p: &str, kind: LayerKind, c: &Gemma3TextConfig) -> Result<Self> {
        let norm = |name: &str, dim: usize| {
            RmsNorm::load(w, &format!("{p}.{name}"), dim, c.rms_norm_eps, RmsNormKind::OnePlusScale)
        };
        let (q_dim, kv_dim) = (c.num_heads * c.head_dim, c.num_kv_heads * c.head_dim);
        let linear = |name: &str, d_in: usize, d_out: usize| {
            Linear::load(w, &format!("{p}.self_attn.{name}"), d_in, d_out, false)
        };
        Ok(DecoderLayer {
            kind,
            input_norm: norm("input_layernorm", c.hidden_size)?,
            q: linear("q_proj", c.hidden_size, q_dim)?,
            k: linear("k_proj", c.hidden_size, kv_dim)?,
            v: linear("v_proj", c.hidden_size, kv_dim)?,
            o: linear("o_proj", q_dim, c.hidden_size)?,
            q_norm: norm("self_attn.q_norm", c.head_dim)?,
            k_norm: norm("self_attn.k_norm", c.head_dim)?,
            post_attention_norm: norm("post_attention_layernorm", c.hidden_size)?,
            pre_feedforward_norm: norm("pre_feedforward_layernorm", c.hidden_size)?,
            post_feedforward_norm: norm("post_feedforward_layernorm", c.hidden_size)?,
            mlp: GatedMlp::load(w, &format!("{p}.mlp"), c.hidden_size, c.intermediate_size, false, c.activation)?,
        })
    }

    fn forward(&self, x: Tensor<3>, ctx: &LayerContext, cache: &mut LayerCache, c: &Gemma3TextConfig) -> Tensor<3> {
        let (rope, mask) = ctx.for_kind(self.kind);
        let h = self.input_norm.forward(x.clone());
        let q = rope.apply(self.q_norm.forward(split_heads(self.q.forward(h.clone()), c.num_heads, c.head_dim)));
        let k = rope.apply(self.k_norm.forward(split_heads(self.k.forward(h.clone()), c.num_kv_heads, c.head_dim)));
        let v = split_heads(self.v.forward(h), c.num_kv_heads, c.head_dim);
        let (k, v) = cache.append(k, v);
        let attn = attend(q, k, v, mask, c.query_pre_attn_scalar.powf(-0.5));
        let x = x + self.post_attention_norm.forward(self.o.forward(merge_heads(attn)));
        let mlp = self.mlp.forward(self.pre_feedforward_norm.forward(x.clone()));
        x + self.post_feedforward_norm.forward(mlp)
    }
}

/// RoPE tables and masks of one forward call, per layer kind.
struct LayerContext {
    rope_sliding: RopeAngles,
    rope_full: RopeAngles,
    mask_sliding: AttentionMask,
    mask_full: AttentionMask,
}

impl LayerContext {
    fn for_kind(&self, kind: LayerKind) -> (&RopeAngles, &AttentionMask) {
        match kind {
            LayerKind::Sliding => (&self.rope_sliding, &self.mask_sliding),
            LayerKind::Full => (&self.rope_full, &self.mask_full),
        }
    }
}

/// Image-block membership of absolute positions: `Some(b)` for the soft tokens of the `b`-th
/// contiguous run of image tokens, `None` for text (transformers' `block_sequence_ids`).
pub fn image_blocks(ids: &[u32], image_token: u32) -> Vec<Option<usize>> {
    let mut next = 0;
    let mut previous_image = false;
    ids.iter()
        .map(|&t| {
            let image = t == image_token;
            let block = image.then(|| {
                if !previous_image {
                    next += 1;
                }
                next - 1
            });
            previous_image = image;
            block
        })
        .collect()
}

/// Masks for a call at `start..start + len`. With image blocks, a query also sees every key of
/// its own block: global layers `causal ∨ same-block`, sliding layers
/// `(causal ∨ same-block) ∧ window` (transformers' `create_masks_for_vision_model`).
fn masks(
    start: usize,
    len: usize,
    window: usize,
    blocks: Option<&[Option<usize>]>,
    device: &Device,
) -> (AttentionMask, AttentionMask) {
    let Some(blocks) = blocks.filter(|b| b.iter().any(Option::is_some)) else {
        return (AttentionMask::SlidingCausal { window }, AttentionMask::Causal);
    };
    let same_block =
        |q: usize, k: usize| matches!((blocks.get(q), blocks.get(k)), (Some(Some(a)), Some(Some(b))) if a == b);
    let total = start + len;
    let full = AttentionMask::from_rule(start, len, total, device, |q, k| k <= q || same_block(q, k));
    let sliding =
        AttentionMask::from_rule(start, len, total, device, |q, k| (k <= q || same_block(q, k)) && k + window > q);
    (AttentionMask::Explicit(sliding), AttentionMask::Explicit(full))
}

/// A loaded Gemma-3 decoder.
pub struct Gemma3Text {
    /// The hyper-parameters it was built with.
    pub config: Gemma3TextConfig,
    embed: Tensor<2>,
    layers: Vec<DecoderLayer>,
    norm: RmsNorm,
    lm_head: Linear,
    inv_freq_sliding: Vec<f64>,
    inv_freq_full: Vec<f64>,
    device: Device,
}

impl Gemma3Text {
    /// Loads the decoder whose tensors start with `prefix` (`language_model.model.` on disk,
    /// `model.language_model.` in memory); a top-level `lm_head.weight` is used when present,
    /// the embedding otherwise.
    pub fn load(w: &Weights, prefix: &str, config: Gemma3TextConfig) -> Result<Self> {
        let c = &config;
        let embed = w.tensor::<2>(&format!("{prefix}embed_tokens.weight"), [c.vocab_size, c.hidden_size])?;
        let layers = c
            .layer_types
            .iter()
            .enumerate()
            .map(|(i, &kind)| DecoderLayer::load(w, &format!("{prefix}layers.{i}"), kind, c))
            .collect::<Result<Vec<_>>>()?;
        let norm =
            RmsNorm::load(w, &format!("{prefix}norm"), c.hidden_size, c.rms_norm_eps, RmsNormKind::OnePlusScale)?;
        let lm_head = if w.contains("lm_head.weight") {
            Linear::load(w, "lm_head", c.hidden_size, c.vocab_size, false)?
        } else {
            Linear::from_weight(embed.clone(), None)
        };
        let inv = |r: LayerRope| inverse_frequencies(c.head_dim, r.theta, r.linear_factor);
        let (inv_freq_sliding, inv_freq_full) = (inv(c.rope_sliding), inv(c.rope_full));
        let device = w.device().clone();
        Ok(Gemma3Text { config, embed, layers, norm, lm_head, inv_freq_sliding, inv_freq_full, device })
    }

    /// The device the weights live on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// A fresh cache for one generation.
    pub fn new_cache(&self) -> KvCache {
        KvCache::new(self.layers.len())
    }

    /// Token embeddings scaled by `√hidden` (rounded to f32), `[1, len, hidden]`. Ids outside
    /// the vocabulary (an image token past it) look up row 0, as transformers does.
    pub fn embed(&self, ids: &[u32]) -> Tensor<3> {
        let vocab = self.config.vocab_size;
        let rows: Vec<i64> = ids.iter().map(|&i| if (i as usize) < vocab { i as i64 } else { 0 }).collect();
        let idx = Tensor::<1, Int>::from_data(TensorData::new(rows, [ids.len()]), &self.device);
        let scale = (self.config.hidden_size as f64).sqrt() as f32;
        self.embed.clone().select(0, idx).mul_scalar(scale).unsqueeze()
    }

    /// Runs the decoder on `[1, len, hidden]` embeddings that continue `cache`, returning the
    /// final-normed hidden states. `blocks` ([`image_blocks`] of every absolute position up to
    /// the end of this call) makes image soft tokens attend bidirectionally within their image;
    /// `None` is plain causal attention (decode steps, text prompts).
    pub fn forward_hidden(&self, mut x: Tensor<3>, cache: &mut KvCache, blocks: Option<&[Option<usize>]>) -> Tensor<3> {
        let start = cache.len();
        let len = x.dims()[1];
        let device = x.device();
        let (mask_sliding, mask_full) = masks(start, len, self.config.sliding_window, blocks, &device);
        let ctx = LayerContext {
            rope_sliding: RopeAngles::for_positions(&self.inv_freq_sliding, start, len, &device),
            rope_full: RopeAngles::for_positions(&self.inv_freq_full, start, len, &device),
            mask_sliding,
            mask_full,
        };
        for (layer, layer_cache) in self.layers.iter().zip(cache.layers.iter_mut()) {
            x = layer.forward(x, &ctx, layer_cache, &self.config);
        }
        self.norm.forward(x)
    }

    /// Logits `[rows, vocab]` of `[1, rows, hidden]` hidden states.
    pub fn logits(&self, hidden: Tensor<3>) -> Tensor<2> {
        self.lm_head.forward_rows(hidden)
    }

    /// Logits of the last position, on the host.
    pub fn last_logits(&self, hidden: Tensor<3>) -> Result<Vec<f32>> {
        self.lm_head.forward_last(hidden)
    }

    /// Feeds one token; returns the next-token logits.
    pub fn step(&self, token: u32, cache: &mut KvCache) -> Result<Vec<f32>> {
        let hidden = self.forward_hidden(self.embed(&[token]), cache, None);
        self.last_logits(hidden)
    }
}

/// `avg_pool → Gemma RMSNorm → x·W` with `W` stored `[vision_hidden, text_hidden]`.
struct Projector {
    norm: RmsNorm,
    weight: Tensor<2>,
    side: usize,
    kernel: usize,
}

impl Projector {
    fn load(w: &Weights, prefix: &str, c: &Gemma3Config) -> Result<Self> {
        let d = c.vision.hidden_size;
        Ok(Projector {
            norm: RmsNorm::load(
                w,
                &format!("{prefix}mm_soft_emb_norm"),
                d,
                c.vision.layer_norm_eps,
                RmsNormKind::OnePlusScale,
            )?,
            weight: w.tensor::<2>(&format!("{prefix}mm_input_projection_weight"), [d, c.text.hidden_size])?,
            side: c.vision.patches_per_side(),
            kernel: c.pool_kernel(),
        })
    }

    /// `[images, side², D]` (patches row-major) → `[images, t², D]`, `t = side / kernel`.
    fn pool(&self, x: Tensor<3>) -> Tensor<3> {
        let [n, _, d] = x.dims();
        let (k, t) = (self.kernel, self.side / self.kernel);
        x.reshape([n, t, k, t, k, d]).mean_dim(4).mean_dim(2).reshape([n, t * t, d])
    }

    /// `[images, side², D]` → `[images · t², text_hidden]`.
    fn forward(&self, vision: Tensor<3>) -> Tensor<2> {
        let pooled = self.norm.forward(self.pool(vision));
        let [n, tokens, d] = pooled.dims();
        pooled.reshape([n * tokens, d]).matmul(self.weight.clone())
    }
}

/// Where the three parts live in a checkpoint: the Hub keeps SigLIP's `vision_model.` level,
/// transformers 5 saves without it, and the in-memory module tree starts with `model.`.
const VISION_PREFIXES: [&str; 4] =
    ["vision_tower.vision_model.", "vision_tower.", "model.vision_tower.vision_model.", "model.vision_tower."];
const TEXT_PREFIXES: [&str; 2] = ["language_model.model.", "model.language_model."];
const PROJECTOR_PREFIXES: [&str; 2] = ["multi_modal_projector.", "model.multi_modal_projector."];

/// The first of `prefixes` under which `probe` exists (a missing-tensor error names the first).
fn find_prefix<'a>(w: &Weights, prefixes: &[&'a str], probe: &str) -> Result<&'a str> {
    let names: Vec<String> = prefixes.iter().map(|p| format!("{p}{probe}")).collect();
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let found = w.first_present(&refs)?;
    Ok(prefixes[refs.iter().position(|n| *n == found).unwrap_or(0)])
}

/// A loaded Gemma-3 vision-language model.
pub struct Gemma3 {
    /// Its hyper-parameters.
    pub config: Gemma3Config,
    /// The SigLIP tower.
    pub vision: SiglipVision,
    projector: Projector,
    /// The decoder.
    pub text: Gemma3Text,
}

impl Gemma3 {
    /// Loads the tower, projector and decoder under any of the accepted tensor-name layouts.
    pub fn load(w: &Weights, config: Gemma3Config) -> Result<Self> {
        let vision_prefix = find_prefix(w, &VISION_PREFIXES, "embeddings.patch_embedding.weight")?;
        let text_prefix = find_prefix(w, &TEXT_PREFIXES, "embed_tokens.weight")?;
        let projector_prefix = find_prefix(w, &PROJECTOR_PREFIXES, "mm_input_projection_weight")?;
        let vision = SiglipVision::load(w, vision_prefix, config.vision.clone())?;
        let projector = Projector::load(w, projector_prefix, &config)?;
        let text = Gemma3Text::load(w, text_prefix, config.text.clone())?;
        Ok(Gemma3 { config, vision, projector, text })
    }

    /// The device the weights live on.
    pub fn device(&self) -> &Device {
        self.text.device()
    }

    /// Features of preprocessed images `[images, 3, S, S]`: `[images · mm_tokens_per_image,
    /// text_hidden]` (not scaled by `√hidden`).
    pub fn image_features(&self, pixels: Tensor<4>) -> Tensor<2> {
        let (vision, _) = self.vision.forward(pixels, false);
        self.projector.forward(vision)
    }

    /// Decoder input embeddings: scaled token embeddings with the soft-token rows replaced by
    /// the image features, in order (the counts must match).
    pub fn input_embeds(&self, input: &VlmInput) -> Result<Tensor<3>> {
        let embeds = self.text.embed(&input.ids);
        let features = input.pixels.as_ref().map(|p| self.image_features(p.clone()));
        splice_features(embeds, &input.ids, self.config.image_token_id, features)
    }

    /// Runs a whole prompt into `cache` (image blocks bidirectional), returning the final-normed
    /// hidden states `[1, len, hidden]`.
    pub fn prefill_hidden(&self, input: &VlmInput, cache: &mut KvCache) -> Result<Tensor<3>> {
        let embeds = self.input_embeds(input)?;
        let start = cache.len();
        let mut blocks = vec![None; start];
        blocks.extend(image_blocks(&input.ids, self.config.image_token_id));
        Ok(self.text.forward_hidden(embeds, cache, Some(&blocks)))
    }

    /// Logits of every prompt position, `[len, vocab]` (scoring, parity checks).
    pub fn prompt_logits(&self, input: &VlmInput) -> Result<Tensor<2>> {
        let mut cache = self.text.new_cache();
        Ok(self.text.logits(self.prefill_hidden(input, &mut cache)?))
    }
}

impl CausalModel for Gemma3 {
    type Input = VlmInput;
    type State = KvCache;

    fn prefill(&self, input: &VlmInput) -> Result<(KvCache, Vec<f32>)> {
        let mut cache = self.text.new_cache();
        let hidden = self.prefill_hidden(input, &mut cache)?;
        Ok((cache, self.text.last_logits(hidden)?))
    }

    fn step(&self, token: u32, cache: &mut KvCache) -> Result<Vec<f32>> {
        self.text.step(token, cache)
    }

    fn sequence_logits(&self, input: &VlmInput, rows: Range<usize>) -> Result<Tensor<2>> {
        let mut cache = self.text.new_cache();
        let hidden = self.prefill_hidden(input, &mut cache)?;
        Ok(self.text.logits(hidden.narrow(1, rows.start, rows.len())))
    }

    fn prompt_len(&self, input: &VlmInput) -> usize {
        input.ids.len()
    }

    fn context_len(&self) -> usize {
        self.text.config.max_position_embeddings
    }
}
