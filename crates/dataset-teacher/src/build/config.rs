//! The build configuration: a TOML file, overridden by command-line flags.

use crate::teacher::ClientConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Settings of a build run (`--config FILE`); the API key comes from `OPENAI_API_KEY` only.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BuildConfig {
    /// The teacher endpoint and its retry, token and price settings (`[teacher]`).
    pub teacher: ClientConfig,
    /// Episodes in flight at once.
    pub concurrency: usize,
    /// Architect attempts per episode.
    pub architect_attempts: u32,
    /// Episodes kept per identical instruction.
    pub max_per_instruction: usize,
    /// Seed of the student prompts' action order.
    pub seed: u64,
    /// A directory with `scene_analysis.md` and `architect.md` replacing the embedded prompts.
    pub prompts_dir: Option<PathBuf>,
}

impl Default for BuildConfig {
    fn default() -> Self {
        Self {
            teacher: ClientConfig::default(),
            concurrency: 4,
            architect_attempts: crate::teacher::DEFAULT_ARCHITECT_ATTEMPTS,
            max_per_instruction: super::plan::DEFAULT_MAX_PER_INSTRUCTION,
            seed: 42,
            prompts_dir: None,
        }
    }
}

/// Why the configuration could not be read.
pub type ConfigError = crate::file_error::FileError;

impl BuildConfig {
    /// Reads a TOML configuration file.
    pub fn from_path(path: &Path) -> Result<Self, ConfigError> {
        toml::from_str(&crate::file_error::read_text(path)?).map_err(|e| ConfigError::invalid(path, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_partial_file_keeps_the_defaults_and_unknown_keys_are_errors() {
        let config: BuildConfig = toml::from_str("concurrency = 8\n[teacher]\nmodel = \"gpt-4o\"\n").unwrap();
        assert_eq!((config.concurrency, config.teacher.model.as_str()), (8, "gpt-4o"));
        assert_eq!(config.teacher.max_retries, 2);
        assert_eq!(config.architect_attempts, 3);
        assert!(toml::from_str::<BuildConfig>("[teacher]\napi_key = \"sk\"\n").is_err());
    }
}
