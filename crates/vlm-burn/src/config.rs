//! Reading `config.json` in both the Hub (transformers 4.x) and transformers-5 layouts, and the
//! checks every model family applies to its structural sizes (from `config.json` or GGUF
//! metadata) before anything is allocated from them.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::error::{Result, VlmError};

/// A JSON object from a config file, with typed getters whose errors name the file and key.
#[derive(Debug, Clone)]
pub struct ConfigObject<'a> {
    value: &'a Value,
    path: &'a Path,
    /// Dotted location inside the file, for messages (`text_config.`).
    prefix: String,
}

impl<'a> ConfigObject<'a> {
    /// The top level of a parsed file.
    pub fn root(value: &'a Value, path: &'a Path) -> Self {
        ConfigObject { value, path, prefix: String::new() }
    }

    /// A nested object, or this one when the key is absent (flat Hub layouts).
    pub fn nested_or_self(&self, key: &str) -> ConfigObject<'a> {
        match self.value.get(key) {
            Some(v) if v.is_object() => {
                ConfigObject { value: v, path: self.path, prefix: format!("{}{key}.", self.prefix) }
            }
            _ => self.clone(),
        }
    }

    /// A nested object that must exist.
    pub fn nested(&self, key: &str) -> Result<ConfigObject<'a>> {
        match self.value.get(key) {
            Some(v) if v.is_object() => {
                Ok(ConfigObject { value: v, path: self.path, prefix: format!("{}{key}.", self.prefix) })
            }
            _ => Err(self.error(key, "is missing or not an object")),
        }
    }

    /// The raw value of `key`.
    pub fn get(&self, key: &str) -> Option<&'a Value> {
        self.value.get(key).filter(|v| !v.is_null())
    }

    /// A required non-negative integer.
    pub fn usize(&self, key: &str) -> Result<usize> {
        self.opt_usize(key)?.ok_or_else(|| self.error(key, "is missing"))
    }

    /// An optional non-negative integer.
    pub fn opt_usize(&self, key: &str) -> Result<Option<usize>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => {
                v.as_u64().map(|n| Some(n as usize)).ok_or_else(|| self.error(key, "is not a non-negative integer"))
            }
        }
    }

    /// A required structural size (see [`SizeCheck::size`]).
    pub fn size(&self, key: &str, bound: Bound) -> Result<usize> {
        self.opt_size(key, bound)?.ok_or_else(|| self.error(key, "is missing"))
    }

    /// An optional structural size (see [`SizeCheck::size`]).
    pub fn opt_size(&self, key: &str, bound: Bound) -> Result<Option<usize>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => {
                let n = v.as_u64().ok_or_else(|| self.error(key, "is not a non-negative integer"))?;
                self.sizes().size(key, n, bound).map(Some)
            }
        }
    }

    /// The attention shape of a Hugging Face text config — `hidden_size`, `num_attention_heads`,
    /// `num_key_value_heads` (default: the heads) and `head_dim` (default: the width over the
    /// heads, which must be even for RoPE) — checked by [`SizeCheck::attention`].
    pub fn attention_shape(&self) -> Result<AttentionShape> {
        let hidden_size = self.size("hidden_size", Bound::Width)?;
        let num_heads = self.size("num_attention_heads", Bound::Heads)?;
        let num_kv_heads = self.opt_size("num_key_value_heads", Bound::Heads)?.unwrap_or(num_heads);
        let head_dim = self.opt_size("head_dim", Bound::Width)?;
        let head_dim = self.sizes().attention(
            ("hidden_size", hidden_size),
            ("num_attention_heads", num_heads),
            ("num_key_value_heads", num_kv_heads),
            head_dim.map(|d| ("head_dim", d)),
            true,
        )?;
        Ok(AttentionShape { hidden_size, num_heads, num_kv_heads, head_dim })
    }

    /// The size checks of this object, naming its file and keys.
    pub fn sizes(&self) -> SizeCheck<'a> {
        SizeCheck { path: self.path, prefix: self.prefix.clone() }
    }

    /// An optional number.
    pub fn opt_f64(&self, key: &str) -> Result<Option<f64>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => v.as_f64().map(Some).ok_or_else(|| self.error(key, "is not a number")),
        }
    }

    /// A number with a default.
    pub fn f64_or(&self, key: &str, default: f64) -> Result<f64> {
        Ok(self.opt_f64(key)?.unwrap_or(default))
    }

    /// An optional string.
    pub fn opt_str(&self, key: &str) -> Result<Option<&'a str>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => v.as_str().map(Some).ok_or_else(|| self.error(key, "is not a string")),
        }
    }

    /// A boolean with a default.
    pub fn bool_or(&self, key: &str, default: bool) -> Result<bool> {
        match self.get(key) {
            None => Ok(default),
            Some(v) => v.as_bool().ok_or_else(|| self.error(key, "is not a boolean")),
        }
    }

    /// An optional list of non-negative integers.
    pub fn opt_usizes(&self, key: &str) -> Result<Option<Vec<usize>>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => v
                .as_array()
                .and_then(|a| a.iter().map(|x| x.as_u64().map(|n| n as usize)).collect::<Option<Vec<_>>>())
                .map(Some)
                .ok_or_else(|| self.error(key, "is not a list of integers")),
        }
    }

    /// An error about `key` in this object.
    pub fn error(&self, key: &str, what: &str) -> VlmError {
        self.sizes().error(key, what)
    }
}

/// What a structural size counts, which sets the largest value accepted. The bounds lie far
/// above every released model and far below what would exhaust memory, so that a crafted
/// config is refused before anything is allocated from it (docs/limits.md lists them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bound {
    /// Stacked layers or blocks, and layer patterns: at most 1,024.
    Layers,
    /// Attention heads (query or key/value): at most 1,024.
    Heads,
    /// Widths (model, MLP, head, merger output), image sides and token counts per image: at
    /// most 65,536.
    Width,
    /// Vocabulary entries: at most 4 Mi (4,194,304).
    Vocab,
    /// Patch sides, merge and pixel-shuffle factors, frames per patch, image channels: at most 256.
    Factor,
    /// Positions (context length, attention window): at most 16 Mi (16,777,216).
    Positions,
}

impl Bound {
    /// The largest accepted value.
    pub const fn max(self) -> usize {
        match self {
            Bound::Layers | Bound::Heads => 1 << 10,
            Bound::Width => 1 << 16,
            Bound::Vocab => 1 << 22,
            Bound::Factor => 1 << 8,
            Bound::Positions => 1 << 24,
        }
    }

    fn what(self) -> &'static str {
        match self {
            Bound::Layers => "layer counts",
            Bound::Heads => "head counts",
            Bound::Width => "widths",
            Bound::Vocab => "vocabularies",
            Bound::Factor => "patch and merge factors",
            Bound::Positions => "position counts",
        }
    }
}

/// One named size, `(field, value)`, for the relations [`SizeCheck::attention`] checks.
pub type Field<'k> = (&'k str, usize);

/// Checks of structural sizes whose errors name the file and the field: `config.json` keys
/// (with their `text_config.`-style prefix) or GGUF metadata keys.
#[derive(Debug, Clone)]
pub struct SizeCheck<'a> {
    path: &'a Path,
    prefix: String,
}

impl<'a> SizeCheck<'a> {
    /// Checks for fields of `path` named as they are (GGUF metadata keys).
    pub fn new(path: &'a Path) -> Self {
        SizeCheck { path, prefix: String::new() }
    }

    /// `value` of `field` as a size: at least 1 (every size divides or counts something) and at
    /// most `bound.max()`.
    pub fn size(&self, field: &str, value: u64, bound: Bound) -> Result<usize> {
        let max = bound.max();
        match usize::try_from(value) {
            Ok(0) => Err(self.error(field, "is 0; it must be at least 1")),
            Ok(n) if n <= max => Ok(n),
            _ => Err(self.error(field, &format!("is {value}, above the limit of {max} for {}", bound.what()))),
        }
    }

    /// Checks that `value` is a multiple of `divisor`.
    pub fn multiple(&self, (field, value): Field<'_>, (divisor_field, divisor): Field<'_>) -> Result<()> {
        if divisor != 0 && value.is_multiple_of(divisor) {
            return Ok(());
        }
        let divisor_name = format!("{}{divisor_field}", self.prefix);
        Err(self.error(field, &format!("({value}) must be a multiple of `{divisor_name}` ({divisor})")))
    }

    /// Checks an attention layout and returns the head width: the key/value heads divide the
    /// query heads, the heads divide the model width when `head_dim` is not given (it is then
    /// `hidden / heads`), and a head rotated by RoPE (`rotary`) has an even width.
    pub fn attention(
        &self,
        hidden: Field<'_>,
        heads: Field<'_>,
        kv_heads: Field<'_>,
        head_dim: Option<Field<'_>>,
        rotary: bool,
    ) -> Result<usize> {
        self.multiple(heads, kv_heads)?;
        let (dim_field, dim) = match head_dim {
            Some(given) => given,
            None => {
                self.multiple(hidden, heads)?;
                (hidden.0, hidden.1 / heads.1)
            }
        };
        if rotary && !dim.is_multiple_of(2) {
            let what = if head_dim.is_some() { "" } else { " over the heads" };
            return Err(self.error(dim_field, &format!("gives an odd head width {dim}{what}; RoPE needs an even one")));
        }
        Ok(dim)
    }

    /// An error about `field`.
    pub fn error(&self, field: &str, what: &str) -> VlmError {
        VlmError::bad_config(self.path, format!("`{}{field}` {what}", self.prefix))
    }
}

/// The widths and head counts of a text model's attention ([`ConfigObject::attention_shape`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AttentionShape {
    /// Model width.
    pub hidden_size: usize,
    /// Query heads.
    pub num_heads: usize,
    /// Key/value heads.
    pub num_kv_heads: usize,
    /// Per-head width.
    pub head_dim: usize,
}

/// A parsed JSON file and its path.
#[derive(Debug, Clone)]
pub struct JsonFile {
    /// Where it was read from.
    pub path: PathBuf,
    /// Its contents.
    pub value: Value,
}

impl JsonFile {
    /// Reads and parses `path`.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| VlmError::io(path, e))?;
        Self::parse(path, &bytes)
    }

    /// Parses `bytes`, the contents of `path` (which names the file in errors).
    pub fn parse(path: &Path, bytes: &[u8]) -> Result<Self> {
        let value =
            serde_json::from_slice(bytes).map_err(|e| VlmError::bad_config(path, format!("invalid JSON: {e}")))?;
        Ok(JsonFile { path: path.to_path_buf(), value })
    }

    /// The top-level object.
    pub fn root(&self) -> ConfigObject<'_> {
        ConfigObject::root(&self.value, &self.path)
    }
}

/// RoPE base and linear factor for a layer type, from `rope_parameters` (v5, possibly keyed by
/// layer type) or the legacy `rope_theta` / `rope_scaling` keys.
pub fn rope_settings(cfg: &ConfigObject<'_>, layer_type: Option<&str>, default_theta: f64) -> Result<(f64, f64)> {
    let mut params = cfg.get("rope_parameters");
    if let (Some(p), Some(t)) = (params, layer_type)
        && let Some(inner) = p.get(t)
    {
        params = Some(inner);
    }
    let theta_v5 = params.and_then(|p| p.get("rope_theta")).and_then(Value::as_f64);
    let theta = match theta_v5 {
        Some(t) => t,
        None => cfg.f64_or("rope_theta", default_theta)?,
    };
    let scaling = params.or_else(|| cfg.get("rope_scaling"));
    let kind = scaling.and_then(|s| s.get("rope_type").or_else(|| s.get("type"))).and_then(Value::as_str);
    let factor = match kind {
        Some("linear") => scaling.and_then(|s| s.get("factor")).and_then(Value::as_f64).unwrap_or(1.0),
        Some("default") | Some("mrope") | None => 1.0,
        Some(other) => return Err(cfg.error("rope_parameters", &format!("has unsupported rope type `{other}`"))),
    };
    Ok((theta, factor))
}
