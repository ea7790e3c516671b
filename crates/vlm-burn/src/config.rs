//! Reading `config.json` in both the Hub (transformers 4.x) and transformers-5 layouts.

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
        VlmError::bad_config(self.path, format!("`{}{key}` {what}", self.prefix))
    }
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
        let text = std::fs::read_to_string(path).map_err(|e| VlmError::io(path, e))?;
        let value =
            serde_json::from_str(&text).map_err(|e| VlmError::bad_config(path, format!("invalid JSON: {e}")))?;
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
    if let (Some(p), Some(t)) = (params, layer_type) {
        if let Some(inner) = p.get(t) {
            params = Some(inner);
        }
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
