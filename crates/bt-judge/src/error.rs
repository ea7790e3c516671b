//! Why a prompt or a scene cannot be judged against. Problems *in* an answer are data (a
//! [`Verdict`](crate::verify::Verdict)), never an error.

/// Everything that can go wrong in this crate.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum JudgeError {
    /// The request itself is unusable (empty action list, unknown primitive, bad object name,
    /// unknown task); the message says what to change.
    #[error("{0}")]
    BadRequest(String),
    /// A scene description could not be read.
    #[error("scene description: {0}")]
    Scene(String),
}

/// This crate's result type.
pub type Result<T, E = JudgeError> = std::result::Result<T, E>;
