//! What several mmbt binaries share on the command line, declared once: which model to load and
//! how ([`ModelArgs`]: `--model`, `--adapter`, `--merge-adapter`, `--nf4`, `--device`), how it
//! generates ([`DecodeArgs`]: token budget, sampling, constraint, candidates, repair), the
//! simulator's `--rules` and `--mode` (`RulesArg`, `ModeArg`, with the `sim` feature), reading a file or `-`
//! ([`input`]) and the exit status ([`Exit`], [`finish`]). bt-gen, `bt-gen serve`, bt-eval,
//! bt-sim and bt-lint use these, so a flag or a status means the same everywhere.
//!
//! The declarations are burn-free; the `model` feature adds the conversions to a loaded
//! [`vlm_burn::chat_model::ChatModel`] and to [`bt_plan::planner::Settings`].

mod decode;
mod exit;
pub mod input;
mod model;
#[cfg(feature = "sim")]
mod sim;

pub use decode::DecodeArgs;
pub use exit::{Exit, finish};
pub use model::{DeviceArg, ModelArgs};
#[cfg(feature = "sim")]
pub use sim::{ModeArg, RulesArg};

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
