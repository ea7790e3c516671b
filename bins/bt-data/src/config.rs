//! The teacher settings shared by `build` and `augment --structural`.

use crate::error::Error;
use dataset_teacher::build::BuildConfig;
use dataset_teacher::teacher::ApiKey;
use std::path::Path;

/// The environment variable the API key is read from (never a flag or a file).
pub const API_KEY_VARIABLE: &str = "OPENAI_API_KEY";

/// The configuration file's settings (defaults without one), the teacher flags over them, and
/// the key from the environment.
pub fn load(path: Option<&Path>, url: Option<String>, model: Option<String>) -> Result<BuildConfig, Error> {
    let mut config = match path {
        Some(path) => BuildConfig::from_path(path)?,
        None => BuildConfig::default(),
    };
    if let Some(url) = url {
        config.teacher.base_url = url;
    }
    if let Some(model) = model {
        config.teacher.model = model;
    }
    config.teacher.api_key = ApiKey::new(std::env::var(API_KEY_VARIABLE).ok());
    Ok(config)
}

/// A `--…-s` flag's value: a finite, non-negative number of seconds.
pub fn seconds(text: &str) -> Result<f64, String> {
    let value: f64 = text.parse().map_err(|e| format!("{e}"))?;
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err("expected a finite number of seconds, 0 or more".into())
    }
}
