//! Errors: why the server could not start ([`ServeError`]) and what a request gets back when it
//! fails ([`ApiError`], OpenAI's error shape `{"error": {"message", "type", "param", "code"}}`).

use axum::Json;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde_json::json;

/// Why the server could not start or stopped.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// A bind address outside loopback without the explicit opt-in.
    #[error("refusing to listen on {0}: it is not a loopback address (pass --allow-remote to serve other machines)")]
    NotLoopback(std::net::SocketAddr),
    /// The model could not be loaded.
    #[error("cannot load the model: {0}")]
    Model(String),
    /// Binding or serving failed.
    #[error("{0}")]
    Io(std::io::Error),
}

/// A failed request, rendered as OpenAI renders errors.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ApiError {
    /// The HTTP status.
    pub status: StatusCode,
    /// What went wrong.
    pub message: String,
    /// OpenAI's `type`: `invalid_request_error`, `server_error`, `timeout`, `server_busy`.
    pub kind: &'static str,
    /// OpenAI's `param`: the request field at fault, when known.
    pub param: Option<String>,
}

impl ApiError {
    /// A 400 `invalid_request_error`.
    pub fn bad_request(message: impl Into<String>) -> Self {
        ApiError {
            status: StatusCode::BAD_REQUEST,
            message: message.into(),
            kind: "invalid_request_error",
            param: None,
        }
    }

    /// A 400 naming the field at fault.
    pub fn bad_param(param: &str, message: impl Into<String>) -> Self {
        ApiError { param: Some(param.to_owned()), ..Self::bad_request(message) }
    }

    /// A 500 `server_error`.
    pub fn internal(message: impl Into<String>) -> Self {
        ApiError {
            status: StatusCode::INTERNAL_SERVER_ERROR,
            message: message.into(),
            kind: "server_error",
            param: None,
        }
    }

    /// A 504: the request's time limit passed.
    pub fn timeout(limit: std::time::Duration) -> Self {
        ApiError {
            status: StatusCode::GATEWAY_TIMEOUT,
            message: format!("the request did not finish within the server's {} s limit", limit.as_secs()),
            kind: "timeout",
            param: None,
        }
    }

    /// A 503: the queue is full or the worker is gone.
    pub fn busy(message: impl Into<String>) -> Self {
        ApiError { status: StatusCode::SERVICE_UNAVAILABLE, message: message.into(), kind: "server_busy", param: None }
    }

    /// The error object as JSON.
    pub fn body(&self) -> serde_json::Value {
        json!({ "error": { "message": self.message, "type": self.kind, "param": self.param, "code": self.status.as_u16() } })
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (self.status, Json(self.body())).into_response()
    }
}

impl From<bt_judge::JudgeError> for ApiError {
    fn from(e: bt_judge::JudgeError) -> Self {
        ApiError::bad_request(e.to_string())
    }
}

impl From<bt_plan::PlanError> for ApiError {
    fn from(e: bt_plan::PlanError) -> Self {
        use bt_plan::PlanError;
        match e {
            PlanError::BadRequest(_) | PlanError::Scene(_) | PlanError::Constraint(_) => {
                ApiError::bad_request(e.to_string())
            }
            PlanError::Model(v) => v.into(),
            PlanError::Cancelled => ApiError::internal("generation cancelled"),
        }
    }
}

impl From<vlm_burn::VlmError> for ApiError {
    fn from(e: vlm_burn::VlmError) -> Self {
        use vlm_burn::VlmError;
        match e {
            VlmError::Prompt(_) | VlmError::Image(_) | VlmError::Template(_) => ApiError::bad_request(e.to_string()),
            other => ApiError::internal(other.to_string()),
        }
    }
}

// The cause is part of the message, so it is not also the error's `source()` (an error chain
// would print it twice).
impl From<std::io::Error> for ServeError {
    fn from(e: std::io::Error) -> Self {
        ServeError::Io(e)
    }
}
