//! The flags several mmbt binaries take, declared once: which model to load and how
//! ([`ModelArgs`]: `--model`, `--adapter`, `--merge-adapter`, `--nf4`, `--device`) and how it
//! generates ([`DecodeArgs`]: token budget, sampling, constraint, candidates, repair). bt-gen,
//! `bt-gen serve` and `bt-eval bench --planner vlm` flatten these structs into their own
//! arguments, so a flag means the same everywhere.
//!
//! The declarations are burn-free; the `model` feature adds the conversions to a loaded
//! [`vlm_burn::checkpoint::ChatModel`] and to [`bt_plan::planner::Settings`].

mod decode;
mod model;

pub use decode::DecodeArgs;
pub use model::{DeviceArg, ModelArgs};

/// A flag combination that cannot be carried out.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// `--device wgpu` in a build without the `wgpu` feature.
    #[error("--device wgpu: this binary was built without wgpu; rebuild with `--features wgpu`")]
    NoWgpu,
    /// No `--model` (and no `MMBT_MODEL`).
    #[error("--model is required (a model directory or a .gguf file; or set MMBT_MODEL)")]
    NoModel,
    /// The model failed to load.
    #[cfg(feature = "model")]
    #[error("cannot load the model at {path}")]
    Load {
        /// The `--model` path.
        path: std::path::PathBuf,
        /// Why.
        source: vlm_burn::VlmError,
    },
}
