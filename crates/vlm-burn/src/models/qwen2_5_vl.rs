//! Qwen2.5-VL (transformers `models/qwen2_5_vl/modeling_qwen2_5_vl.py` and
//! `configuration_qwen2_5_vl.py`): a windowed vision transformer over `C·T·P·P` patch rows
//! (bias-free patch linear, 2-D rotate-half RoPE, tokens permuted into windows in whole merge
//! units, full attention only in `fullatt_block_indexes`), a patch merger (RMSNorm, `m²` rows
//! concatenated, Linear → erf-GELU → Linear) whose output is put back in merge-block order, and
//! a Qwen2 decoder (q/k/v with bias) rotated by multimodal RoPE whose position ids come from
//! `get_rope_index`; decoding continues at `cache length + rope_deltas`.

use std::ops::Range;

use burn::tensor::{Device, Int, Tensor, TensorData};

use super::llama::{merge_heads, split_heads, to_vec};
use super::splice_features;
use crate::config::{AttentionShape, Bound, ConfigObject, JsonFile, rope_settings};
use crate::error::{Result, VlmError};
use crate::generate::CausalModel;
use crate::loading::Weights;
use crate::nn::mrope::{MropePosition, MropeSection};
use crate::nn::rope::inverse_frequencies;
use crate::nn::{Activation, AttentionMask, GatedMlp, KvCache, Linear, RmsNorm, RmsNormKind, RopeAngles, attend};
use crate::processing::qwen_image::QwenImage;

/// The vision blocks' and the merger's RMSNorm epsilon (hard-coded in transformers).
const VISION_NORM_EPS: f64 = 1e-6;

/// Vision tower hyper-parameters (`vision_config`).
#[derive(Debug, Clone, PartialEq)]
pub struct QwenVisionConfig {
    /// Blocks.
    pub depth: usize,
    /// Width `D`.
    pub hidden_size: usize,
    /// MLP inner width.
    pub intermediate_size: usize,
    /// Attention heads.
    pub num_heads: usize,
    /// Image channels.
    pub in_channels: usize,
    /// Patch side `P` in pixels.
    pub patch_size: usize,
    /// Merge factor `m`.
    pub spatial_merge_size: usize,
    /// Frames per temporal patch `T`.
    pub temporal_patch_size: usize,
    /// Attention window side in pixels.
    pub window_size: usize,
    /// Blocks that attend over the whole image instead of one window.
    pub fullatt_block_indexes: Vec<usize>,
    /// Width of the merger output (the decoder's width).
    pub out_hidden_size: usize,
    /// MLP activation.
    pub activation: Activation,
    /// Base of the 2-D RoPE.
    pub rope_theta: f64,
}

impl QwenVisionConfig {
    /// Reads a `vision_config` object (transformers 5 or Hub keys).
    pub fn from_hf(cfg: &ConfigObject<'_>) -> Result<Self> {
        let rope_theta = match cfg.get("rope_parameters") {
            Some(_) => cfg.nested("rope_parameters")?.f64_or("rope_theta", 10_000.0)?,
            None => 10_000.0,
        };
        let config = QwenVisionConfig {
            depth: cfg.size("depth", Bound::Layers)?,
            hidden_size: cfg.size("hidden_size", Bound::Width)?,
            intermediate_size: cfg.size("intermediate_size", Bound::Width)?,
            num_heads: cfg.size("num_heads", Bound::Heads)?,
            in_channels: first_size(cfg, &["in_channels", "in_chans"], 3)?,
            patch_size: first_size(cfg, &["patch_size", "spatial_patch_size"], 14)?,
            spatial_merge_size: cfg.opt_size("spatial_merge_size", Bound::Factor)?.unwrap_or(2),
            temporal_patch_size: cfg.opt_size("temporal_patch_size", Bound::Factor)?.unwrap_or(2),
            window_size: cfg.opt_size("window_size", Bound::Width)?.unwrap_or(112),
            fullatt_block_indexes: cfg.opt_usizes("fullatt_block_indexes")?.unwrap_or_default(),
            out_hidden_size: cfg.size("out_hidden_size", Bound::Width)?,
            activation: Activation::parse(cfg.opt_str("hidden_act")?.unwrap_or("silu"))?,
            rope_theta,
        };
        // The 2-D RoPE splits each head into four quarters (two axes, rotate-half each).
        if !config.hidden_size.is_multiple_of(4 * config.num_heads) {
            return Err(cfg.error("hidden_size", "must be a multiple of 4 · num_heads"));
        }
        if config.window_units() == 0 {
            return Err(cfg.error("window_size", "must be at least spatial_merge_size · patch_size"));
        }
        Ok(config)
    }

    /// Per-head width.
    pub fn head_dim(&self) -> usize {
        self.hidden_size / self.num_heads
    }

    /// Values per patch row: `C·T·P·P`.
    pub fn row_len(&self) -> usize {
        self.in_channels * self.temporal_patch_size * self.patch_size * self.patch_size
    }

    /// Patches per merge unit (`m²`).
    pub fn merge_unit(&self) -> usize {
        self.spatial_merge_size * self.spatial_merge_size
    }

    /// Window side in merge units.
    pub fn window_units(&self) -> usize {
        self.window_size / self.spatial_merge_size / self.patch_size
    }
}

/// The first of `keys` that is present (a patch or channel factor), else `default`.
fn first_size(cfg: &ConfigObject<'_>, keys: &[&str], default: usize) -> Result<usize> {
    for key in keys {
        if let Some(v) = cfg.opt_size(key, Bound::Factor)? {
            return Ok(v);
        }
    }
    Ok(default)
}

/// Decoder hyper-parameters (`text_config`, or the top level of a flat Hub config).
#[derive(Debug, Clone, PartialEq)]
pub struct QwenTextConfig {
    /// Vocabulary size.
    pub vocab_size: usize,
    /// Model width.
    pub hidden_size: usize,
    /// MLP inner width.
    pub intermediate_size: usize,
    /// Decoder layers.
    pub num_layers: usize,
    /// Query heads.
    pub num_heads: usize,
    /// Key/value heads.
    pub num_kv_heads: usize,
    /// Per-head width.
    pub head_dim: usize,
    /// RMSNorm epsilon.
    pub rms_norm_eps: f64,
    /// RoPE base.
    pub rope_theta: f64,
    /// Frequencies per M-RoPE axis (temporal, height, width); sums to `head_dim / 2`.
    pub mrope_section: Vec<usize>,
    /// MLP activation.
    pub activation: Activation,
    /// Whether `lm_head` is the embedding matrix.
    pub tie_word_embeddings: bool,
    /// Context length the model was trained for.
    pub max_position_embeddings: usize,
}

impl QwenTextConfig {
    /// Reads the decoder keys; `mrope_section` comes from `rope_parameters` (transformers 5) or
    /// `rope_scaling` (Hub).
    pub fn from_hf(cfg: &ConfigObject<'_>, tie_default: bool) -> Result<Self> {
        if cfg.bool_or("use_sliding_window", false)? {
            return Err(VlmError::Unsupported("Qwen2.5-VL with `use_sliding_window: true`".into()));
        }
        let AttentionShape { hidden_size, num_heads, num_kv_heads, head_dim } = cfg.attention_shape()?;
        let (rope_theta, _) = rope_settings(cfg, None, 1_000_000.0)?;
        let rope_key = if cfg.get("rope_parameters").is_some() { "rope_parameters" } else { "rope_scaling" };
        let mrope_section = cfg
            .nested(rope_key)?
            .opt_usizes("mrope_section")?
            .ok_or_else(|| cfg.error(rope_key, "has no `mrope_section`"))?;
        let config = QwenTextConfig {
            vocab_size: cfg.size("vocab_size", Bound::Vocab)?,
            hidden_size,
            intermediate_size: cfg.size("intermediate_size", Bound::Width)?,
            num_layers: cfg.size("num_hidden_layers", Bound::Layers)?,
            num_heads,
            num_kv_heads,
            head_dim,
            rms_norm_eps: cfg.f64_or("rms_norm_eps", 1e-6)?,
            rope_theta,
            mrope_section,
            activation: Activation::parse(cfg.opt_str("hidden_act")?.unwrap_or("silu"))?,
            tie_word_embeddings: cfg.bool_or("tie_word_embeddings", tie_default)?,
            max_position_embeddings: cfg.opt_size("max_position_embeddings", Bound::Positions)?.unwrap_or(32_768),
        };
        MropeSection::new(&config.mrope_section, config.head_dim / 2)
            .map_err(|e| cfg.error(rope_key, &format!("has a bad `mrope_section`: {e}")))?;
        Ok(config)
    }
}

/// Qwen2.5-VL hyper-parameters (`config.json`).
#[derive(Debug, Clone, PartialEq)]
pub struct QwenVlConfig {
    /// The vision tower.
    pub vision: QwenVisionConfig,
    /// The decoder.
    pub text: QwenTextConfig,
    /// Id of `<|image_pad|>`.
    pub image_token_id: u32,
    /// Id of `<|vision_start|>`.
    pub vision_start_token_id: u32,
    /// Id of `<|vision_end|>`.
    pub vision_end_token_id: u32,
}

impl QwenVlConfig {
    /// Reads `config.json`: the transformers-5 layout (`text_config`) or the flat Hub layout.
    pub fn from_file(file: &JsonFile) -> Result<Self> {
        let root = file.root();
        if let Some(kind) = root.opt_str("model_type")?
            && kind != "qwen2_5_vl"
        {
            return Err(root.error("model_type", &format!("is `{kind}`, expected `qwen2_5_vl`")));
        }
        let tie = root.bool_or("tie_word_embeddings", false)?;
        let id = |key: &str| -> Result<u32> { Ok(root.usize(key)? as u32) };
        Ok(QwenVlConfig {
            vision: QwenVisionConfig::from_hf(&root.nested("vision_config")?)?,
            text: QwenTextConfig::from_hf(&root.nested_or_self("text_config"), tie)?,
            image_token_id: id("image_token_id")?,
            vision_start_token_id: id("vision_start_token_id")?,
            vision_end_token_id: id("vision_end_token_id")?,
        })
    }
}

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

/// Where the tokens of a batch of images go in the vision tower.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WindowLayout {
    /// Merge units in window order (`window_index`): entry `k` is the merge-block-order index
    /// of the unit placed `k`-th.
    pub window_index: Vec<usize>,
    /// Window boundaries in patches, window order (`cu_window_seqlens`, empty windows dropped).
    pub window_bounds: Vec<usize>,
    /// Frame boundaries in patches (the segments of full-attention blocks).
    pub frame_bounds: Vec<usize>,
    /// `(row, col)` on the patch grid of each patch, merge-block order.
    pub positions: Vec<[usize; 2]>,
}

impl WindowLayout {
    /// The layout of images with patch grids `grids`, merge factor `m` and windows of `ws×ws`
    /// merge units.
    pub fn new(grids: &[[usize; 3]], m: usize, ws: usize) -> Result<Self> {
        let mut layout = WindowLayout {
            window_index: Vec::new(),
            window_bounds: vec![0],
            frame_bounds: vec![0],
            positions: Vec::new(),
        };
        let mut offset = 0;
        for &[t, gh, gw] in grids {
            if !gh.is_multiple_of(m) || !gw.is_multiple_of(m) || t == 0 || gh == 0 || gw == 0 {
                return Err(VlmError::Image(format!("image grid {t}×{gh}×{gw} is not a positive multiple of {m}")));
            }
            let (lh, lw) = (gh / m, gw / m);
            for frame in 0..t {
                layout.push_windows(offset + frame * lh * lw, lh, lw, m, ws);
                layout.frame_bounds.push(layout.frame_bounds.last().copied().unwrap_or(0) + gh * gw);
                layout.push_positions(lh, lw, m);
            }
            offset += t * lh * lw;
        }
        Ok(layout)
    }

    /// Windows of one frame, row-major over windows and inside each window.
    fn push_windows(&mut self, offset: usize, lh: usize, lw: usize, m: usize, ws: usize) {
        for wy in 0..lh / ws + 1 {
            for wx in 0..lw / ws + 1 {
                let before = self.window_index.len();
                for y in wy * ws..((wy + 1) * ws).min(lh) {
                    for x in wx * ws..((wx + 1) * ws).min(lw) {
                        self.window_index.push(offset + y * lw + x);
                    }
                }
                let units = self.window_index.len() - before;
                if units > 0 {
                    let last = self.window_bounds.last().copied().unwrap_or(0);
                    self.window_bounds.push(last + units * m * m);
                }
            }
        }
    }

    /// Patch-grid coordinates of one frame in merge-block order.
    fn push_positions(&mut self, lh: usize, lw: usize, m: usize) {
        for by in 0..lh {
            for bx in 0..lw {
                for i in 0..m {
                    for j in 0..m {
                        self.positions.push([by * m + i, bx * m + j]);
                    }
                }
            }
        }
    }

    /// Patch permutation into window order (each unit's `unit` patches stay together).
    pub fn patch_order(&self, unit: usize) -> Vec<usize> {
        self.window_index.iter().flat_map(|&u| u * unit..(u + 1) * unit).collect()
    }

    /// The inverse of `window_index`: where each merge-block-order unit sits in window order.
    pub fn restore_order(&self) -> Vec<usize> {
        let mut inverse = vec![0; self.window_index.len()];
        for (k, &u) in self.window_index.iter().enumerate() {
            inverse[u] = k;
        }
        inverse
    }
}

/// An index tensor on `device`.
fn index_tensor(indices: &[usize], device: &Device) -> Tensor<1, Int> {
    Tensor::from_data(TensorData::new(indices.iter().map(|&i| i as i64).collect(), [indices.len()]), device)
}

struct VisionBlock {
    norm1: RmsNorm,
    qkv: Linear,
    proj: Linear,
    norm2: RmsNorm,
    mlp: GatedMlp,
}

impl VisionBlock {
    fn load(w: &Weights, p: &str, c: &QwenVisionConfig) -> Result<Self> {
        let d = c.hidden_size;
        Ok(VisionBlock {
            norm1: RmsNorm::load(w, &format!("{p}.norm1"), d, VISION_NORM_EPS, RmsNormKind::Scale)?,
            qkv: Linear::load(w, &format!("{p}.attn.qkv"), d, 3 * d, true)?,
            proj: Linear::load(w, &format!("{p}.attn.proj"), d, d, true)?,
            norm2: RmsNorm::load(w, &format!("{p}.norm2"), d, VISION_NORM_EPS, RmsNormKind::Scale)?,
            mlp: GatedMlp::load(w, &format!("{p}.mlp"), d, c.intermediate_size, true, c.activation)?,
        })
    }

    /// `x += attn(norm1 x)` attending only inside each `[bounds[i], bounds[i+1])` segment;
    /// `x += mlp(norm2 x)`. `x` is `[1, n, D]` in window order.
    fn forward(&self, x: Tensor<3>, rope: &RopeAngles, bounds: &[usize], c: &QwenVisionConfig) -> Tensor<3> {
        let [_, n, d] = x.dims();
        let (heads, hd) = (c.num_heads, c.head_dim());
        let qkv = self.qkv.forward(self.norm1.forward(x.clone())).reshape([1, n, 3, d]);
        let part = |i: usize| split_heads(qkv.clone().narrow(2, i, 1).reshape([1, n, d]), heads, hd);
        let (q, k, v) = (rope.apply(part(0)), rope.apply(part(1)), part(2));
        let scale = (hd as f64).powf(-0.5);
        let segments: Vec<Tensor<4>> = bounds
            .windows(2)
            .map(|s| {
                let (start, len) = (s[0], s[1] - s[0]);
                let slice = |t: &Tensor<4>| t.clone().narrow(2, start, len);
                attend(slice(&q), slice(&k), slice(&v), &AttentionMask::Full, scale)
            })
            .collect();
        let x = x + self.proj.forward(merge_heads(Tensor::cat(segments, 2)));
        let mlp = self.mlp.forward(self.norm2.forward(x.clone()));
        x + mlp
    }
}

/// The vision tower and patch merger (`visual.*`).
pub struct QwenVision {
    /// Its hyper-parameters.
    pub config: QwenVisionConfig,
    patch_embed: Linear,
    blocks: Vec<VisionBlock>,
    ln_q: RmsNorm,
    merger_fc1: Linear,
    merger_fc2: Linear,
    inv_freq: Vec<f64>,
}

/// What the vision tower computed for a batch of images.
#[derive(Debug, Clone)]
pub struct VisionOutput {
    /// Merger output `[Σ t·h·w / m², out_hidden]` in merge-block order (the image features).
    pub features: Tensor<2>,
    /// When asked for: the patch embeddings and each block's output, `[n, D]` in window order.
    pub hidden_states: Vec<Tensor<2>>,
    /// The token layout used.
    pub layout: WindowLayout,
}

impl QwenVision {
    /// Loads the tower whose tensors start with `prefix` (`visual.`).
    pub fn load(w: &Weights, prefix: &str, config: QwenVisionConfig) -> Result<Self> {
        let c = &config;
        let (d, p, t) = (c.hidden_size, c.patch_size, c.temporal_patch_size);
        let conv = w.tensor::<5>(&format!("{prefix}patch_embed.proj.weight"), [d, c.in_channels, t, p, p])?;
        let patch_embed = Linear::from_weight(conv.reshape([d, c.row_len()]), None);
        let blocks = (0..c.depth)
            .map(|i| VisionBlock::load(w, &format!("{prefix}blocks.{i}"), c))
            .collect::<Result<Vec<_>>>()?;
        let merged = d * c.merge_unit();
        let ln_q = RmsNorm::load(w, &format!("{prefix}merger.ln_q"), d, VISION_NORM_EPS, RmsNormKind::Scale)?;
        let merger_fc1 = Linear::load(w, &format!("{prefix}merger.mlp.0"), merged, merged, true)?;
        let merger_fc2 = Linear::load(w, &format!("{prefix}merger.mlp.2"), merged, c.out_hidden_size, true)?;
        let inv_freq = inverse_frequencies(c.head_dim() / 2, c.rope_theta, 1.0);
        Ok(QwenVision { config, patch_embed, blocks, ln_q, merger_fc1, merger_fc2, inv_freq })
    }

    /// Runs the tower on preprocessed images; `keep_hidden` also returns per-block states.
    pub fn forward(&self, pixels: &QwenPixels, keep_hidden: bool) -> Result<VisionOutput> {
        let c = &self.config;
        let layout = WindowLayout::new(&pixels.grids, c.spatial_merge_size, c.window_units())?;
        let [n, row_len] = pixels.rows.dims();
        if row_len != c.row_len() || n != layout.positions.len() {
            return Err(VlmError::Image(format!(
                "pixel rows are {n}×{row_len}, the grids {:?} need {}×{}",
                pixels.grids,
                layout.positions.len(),
                c.row_len()
            )));
        }
        let device = pixels.rows.device();
        let order = layout.patch_order(c.merge_unit());
        let x = self.patch_embed.forward_2d(pixels.rows.clone()).select(0, index_tensor(&order, &device));
        let rope = self.rope(&layout, &order, &device);
        let mut x: Tensor<3> = x.unsqueeze();
        let mut hidden_states = Vec::new();
        for (i, block) in self.blocks.iter().enumerate() {
            if keep_hidden {
                hidden_states.push(x.clone().reshape([n, c.hidden_size]));
            }
            let full = c.fullatt_block_indexes.contains(&i);
            x = block.forward(x, &rope, if full { &layout.frame_bounds } else { &layout.window_bounds }, c);
        }
        if keep_hidden {
            hidden_states.push(x.clone().reshape([n, c.hidden_size]));
        }
        let features = self.merge(x).select(0, index_tensor(&layout.restore_order(), &device));
        Ok(VisionOutput { features, hidden_states, layout })
    }

    /// 2-D RoPE tables of the patches in window order: `[row·inv_freq, col·inv_freq]`.
    fn rope(&self, layout: &WindowLayout, order: &[usize], device: &Device) -> RopeAngles {
        let half: Vec<f64> = order
            .iter()
            .flat_map(|&p| {
                let [row, col] = layout.positions[p];
                let rows = self.inv_freq.iter().map(move |f| row as f64 * f);
                rows.chain(self.inv_freq.iter().map(move |f| col as f64 * f))
            })
            .collect();
        RopeAngles::from_half_angles(&half, order.len(), device)
    }

    /// The patch merger: RMSNorm, `m²` consecutive rows concatenated, Linear → GELU → Linear.
    fn merge(&self, x: Tensor<3>) -> Tensor<2> {
        let [_, n, d] = x.dims();
        let unit = self.config.merge_unit();
        let h = self.ln_q.forward(x).reshape([n / unit, d * unit]);
        self.merger_fc2.forward_2d(Activation::Gelu.apply(self.merger_fc1.forward_2d(h)))
    }
}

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
        let [_, rows, d] = hidden.dims();
        self.lm_head.forward_2d(hidden.reshape([rows, d]))
    }

    /// Logits of the last row, as a vector.
    fn last_logits(&self, hidden: Tensor<3>) -> Result<Vec<f32>> {
        let len = hidden.dims()[1];
        to_vec(self.logits(hidden.narrow(1, len - 1, 1)))
    }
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
