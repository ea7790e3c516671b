//! Why a plan could not be made. Problems *in* a generated tree are data (a
//! [`Verdict`](bt_judge::Verdict)), never an error.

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
    /// The grammar constraint could not be built or followed (the message includes the cause,
    /// so it is not also given as `source()`, which would print it twice in error chains).
    #[error("constraint: {0}")]
    Constraint(bt_constrain::ConstrainError),
    /// The model failed (prompt too long for its context, an image it cannot take, …).
    #[error("model: {0}")]
    Model(vlm_burn::VlmError),
    /// The caller's progress callback asked to stop.
    #[error("generation cancelled")]
    Cancelled,
}

impl From<bt_judge::JudgeError> for PlanError {
    fn from(e: bt_judge::JudgeError) -> Self {
        match e {
            bt_judge::JudgeError::BadRequest(message) => PlanError::BadRequest(message),
            bt_judge::JudgeError::Scene(message) => PlanError::Scene(message),
        }
    }
}

impl From<bt_constrain::ConstrainError> for PlanError {
    fn from(e: bt_constrain::ConstrainError) -> Self {
        PlanError::Constraint(e)
    }
}

impl From<vlm_burn::VlmError> for PlanError {
    fn from(e: vlm_burn::VlmError) -> Self {
        PlanError::Model(e)
    }
}

/// This crate's result type.
pub type Result<T, E = PlanError> = std::result::Result<T, E>;
