//! Qwen2.5-VL's hyper-parameters, read from `config.json` with every size checked.

use crate::config::{AttentionShape, Bound, ConfigObject, JsonFile, rope_settings};
use crate::error::{Result, VlmError};
use crate::nn::Activation;
use crate::nn::mrope::MropeSection;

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
