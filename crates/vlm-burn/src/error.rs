//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong loading or running a model.
#[derive(Debug, thiserror::Error)]
pub enum VlmError {
    /// A file could not be read. The cause is part of the message and deliberately not the
    /// error's `source()`, so that an error chain does not print it twice.
    #[error("cannot read {path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// A weights file is malformed or truncated.
    #[error("{path}: {message}")]
    BadWeights {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A tensor the model needs is not in the weights.
    #[error("tensor `{name}` is missing from {path}")]
    MissingTensor {
        /// The tensor name (the first name tried, when several layouts are accepted).
        name: String,
        /// The weights file or directory.
        path: PathBuf,
    },
    /// A tensor has the wrong shape.
    #[error("tensor `{name}` in {path} has shape {found:?}, expected {expected:?}")]
    ShapeMismatch {
        /// The tensor name.
        name: String,
        /// The weights file.
        path: PathBuf,
        /// The shape on disk.
        found: Vec<usize>,
        /// The shape the config implies.
        expected: Vec<usize>,
    },
    /// A tensor is stored in a dtype we cannot read.
    #[error("tensor `{name}` in {path} has unsupported dtype {dtype}")]
    UnsupportedDtype {
        /// The tensor name.
        name: String,
        /// The weights file.
        path: PathBuf,
        /// The dtype as the file names it.
        dtype: String,
    },
    /// config.json (or GGUF metadata) is unusable.
    #[error("{path}: {message}")]
    BadConfig {
        /// The config file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The tokenizer or chat template could not be loaded or applied.
    #[error("tokenizer: {0}")]
    Tokenizer(String),
    /// The chat template failed to render.
    #[error("chat template: {0}")]
    Template(String),
    /// An image could not be decoded or is unusable.
    #[error("image: {0}")]
    Image(String),
    /// The prompt does not fit the request (too long, wrong image count, ...).
    #[error("prompt: {0}")]
    Prompt(String),
    /// A logits filter (grammar constraint) refused to continue.
    #[error("logits filter: {0}")]
    Filter(String),
    /// A model, layer or setting the crate does not implement.
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// A tensor operation failed at run time.
    #[error("tensor backend: {0}")]
    Backend(String),
    /// NF4 quantisation or a bitsandbytes 4-bit tensor set is unusable (non-finite weight,
    /// inconsistent sizes, foreign code book, ...).
    #[error("nf4: {0}")]
    Quant(String),
}

/// Shorthand for results of this crate.
pub type Result<T, E = VlmError> = std::result::Result<T, E>;

impl VlmError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        VlmError::Io { path: path.into(), cause: source }
    }
    pub(crate) fn bad_weights(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        VlmError::BadWeights { path: path.into(), message: message.into() }
    }
    pub(crate) fn bad_config(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        VlmError::BadConfig { path: path.into(), message: message.into() }
    }
}
