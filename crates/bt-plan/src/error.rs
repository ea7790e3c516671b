//! Why a plan could not be made. Problems *in* a generated tree are data (a
//! [`Verdict`](crate::verify::Verdict)), never an error.

/// Everything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The request itself is unusable (empty action list, unknown primitive, bad object name,
    /// zero samples, unknown task); the message says what to change.
    #[error("{0}")]
    BadRequest(String),
    /// A scene description could not be read.
    #[error("scene description: {0}")]
    Scene(String),
    /// The grammar constraint could not be built or followed.
    #[error("constraint: {0}")]
    Constraint(#[from] bt_constrain::ConstrainError),
    /// The model failed (prompt too long for its context, an image it cannot take, …).
    #[error("model: {0}")]
    Model(#[from] vlm_burn::VlmError),
    /// The caller's progress callback asked to stop.
    #[error("generation cancelled")]
    Cancelled,
}

/// This crate's result type.
pub type Result<T, E = PlanError> = std::result::Result<T, E>;
