//! What every request passes before a handler sees it: the Host and Origin checks that keep a web
//! page in the user's browser from driving a loopback server (DNS rebinding, cross-site requests),
//! JSON-only bodies, CORS for the origins the operator allows (`--allow-origin`), and a body read
//! in full within the size and time limits. Refusals are the API's JSON errors.

use std::net::IpAddr;
use std::sync::Arc;
use std::time::Duration;

use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::header::{
    ACCESS_CONTROL_ALLOW_HEADERS, ACCESS_CONTROL_ALLOW_METHODS, ACCESS_CONTROL_ALLOW_ORIGIN, CONTENT_LENGTH,
    CONTENT_TYPE, HOST, ORIGIN, VARY,
};
use axum::http::{HeaderValue, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use http_body_util::BodyExt;

use crate::AppState;
use crate::error::ApiError;

/// Which clients the server answers.
#[derive(Debug, Clone, Default)]
pub struct Access {
    /// Answer any `Host` (the server was told to listen beyond loopback); otherwise only
    /// loopback names (`localhost`, `127.0.0.1`, `[::1]`) are answered.
    pub any_host: bool,
    /// Origins besides the server's own whose pages may call it, e.g. `http://localhost:3000`;
    /// `*` allows every origin.
    pub allowed_origins: Vec<String>,
}

impl Access {
    fn allows_origin(&self, origin: &str) -> bool {
        self.allowed_origins.iter().any(|o| o == "*" || o.eq_ignore_ascii_case(origin))
    }
}

/// The middleware: refuses, answers a CORS preflight, or buffers the body and runs `next`.
pub async fn check(State(state): State<Arc<AppState>>, request: Request, next: Next) -> Response {
    let access = &state.access;
    let host = match request.headers().get(HOST).map(HeaderValue::to_str) {
        Some(Ok(host)) => host.to_owned(),
        _ => return ApiError::bad_request("the request has no readable Host header").into_response(),
    };
    if !access.any_host && !is_loopback_host(&host) {
        return forbidden(format!(
            "the Host header `{host}` is not a loopback name: this server answers localhost only \
             (a page on another site may be trying to reach it; start it with --allow-remote to serve other hosts)"
        ));
    }
    // A browser names the page's origin; the server's own page has the origin of its Host.
    let origin = match request.headers().get(ORIGIN).map(HeaderValue::to_str) {
        None => None,
        Some(Ok(origin)) if same_origin(origin, &host) => None,
        Some(Ok(origin)) if access.allows_origin(origin) => Some(origin.to_owned()),
        Some(origin) => {
            let origin = origin.unwrap_or("(unreadable)");
            return forbidden(format!(
                "requests from pages at `{origin}` are refused (start the server with --allow-origin {origin} to allow them)"
            ));
        }
    };
    if request.method() == Method::OPTIONS {
        return match origin {
            Some(origin) => with_cors(StatusCode::NO_CONTENT.into_response(), &origin),
            None => ApiError {
                status: StatusCode::METHOD_NOT_ALLOWED,
                ..ApiError::bad_request("OPTIONS is answered only for origins allowed with --allow-origin")
            }
            .into_response(),
        };
    }
    if request.method() == Method::POST && !is_json(request.headers().get(CONTENT_TYPE)) {
        return ApiError {
            status: StatusCode::UNSUPPORTED_MEDIA_TYPE,
            ..ApiError::bad_request("the request body must be JSON, sent with `Content-Type: application/json`")
        }
        .into_response();
    }
    let request = match buffer_body(request, state.limits.max_body_bytes, state.limits.read_timeout).await {
        Ok(request) => request,
        Err(e) => return e.into_response(),
    };
    let response = next.run(request).await;
    match origin {
        Some(origin) => with_cors(response, &origin),
        None => response,
    }
}

/// Reads the whole body within `limit` bytes and `timeout`, so that no handler waits on a slow
/// client or holds more than the limit. A body over the limit is still read, and dropped, up to
/// twice the limit before the 413: a client that is still sending when the server closes would
/// otherwise see its connection reset instead of the answer.
async fn buffer_body(request: Request, limit: usize, timeout: Duration) -> Result<Request, ApiError> {
    let too_large = || ApiError {
        status: StatusCode::PAYLOAD_TOO_LARGE,
        ..ApiError::bad_request(format!("the request body is larger than the server's {limit}-byte limit"))
    };
    let drain_cap = limit.saturating_mul(2);
    let declared = request.headers().get(CONTENT_LENGTH).and_then(|v| v.to_str().ok()?.parse::<u64>().ok());
    if declared.is_some_and(|n| n > drain_cap as u64) {
        return Err(too_large());
    }
    let (parts, mut body) = request.into_parts();
    let mut bytes = Vec::with_capacity(declared.map_or(0, |n| n.min(limit as u64) as usize));
    let mut seen = 0usize;
    let read = async {
        while seen <= drain_cap {
            let Some(frame) = body.frame().await else { break };
            let frame = frame.map_err(|e| ApiError::bad_request(format!("the request body could not be read: {e}")))?;
            if let Some(data) = frame.data_ref() {
                seen += data.len();
                if seen <= limit {
                    bytes.extend_from_slice(data);
                }
            }
        }
        Ok::<_, ApiError>(())
    };
    tokio::time::timeout(timeout, read).await.map_err(|_| ApiError {
        status: StatusCode::REQUEST_TIMEOUT,
        ..ApiError::bad_request(format!("the request body did not arrive within {} s", timeout.as_secs_f32()))
    })??;
    if seen > limit {
        return Err(too_large());
    }
    Ok(Request::from_parts(parts, Body::from(bytes)))
}

fn forbidden(message: String) -> Response {
    ApiError { status: StatusCode::FORBIDDEN, kind: "permission_error", ..ApiError::bad_request(message) }
        .into_response()
}

fn with_cors(mut response: Response, origin: &str) -> Response {
    let headers = response.headers_mut();
    if let Ok(origin) = HeaderValue::from_str(origin) {
        headers.insert(ACCESS_CONTROL_ALLOW_ORIGIN, origin);
    }
    headers.insert(ACCESS_CONTROL_ALLOW_METHODS, HeaderValue::from_static("GET, POST"));
    headers.insert(ACCESS_CONTROL_ALLOW_HEADERS, HeaderValue::from_static("content-type"));
    headers.insert(VARY, HeaderValue::from_static("origin"));
    response
}

/// `Content-Type: application/json`, parameters (`; charset=utf-8`) allowed.
fn is_json(value: Option<&HeaderValue>) -> bool {
    let Some(Ok(value)) = value.map(HeaderValue::to_str) else { return false };
    value.split(';').next().is_some_and(|essence| essence.trim().eq_ignore_ascii_case("application/json"))
}

/// Whether a `Host` header (`name[:port]`) names this machine's loopback interface.
pub fn is_loopback_host(host: &str) -> bool {
    let name = match host.strip_prefix('[') {
        Some(rest) => rest.split_once(']').map_or(rest, |(name, _)| name),
        None => {
            host.rsplit_once(':').filter(|(_, port)| port.bytes().all(|b| b.is_ascii_digit())).map_or(host, |(n, _)| n)
        }
    };
    name.eq_ignore_ascii_case("localhost") || name.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// Whether `origin` (`scheme://host[:port]`) is the page the server itself serves at `host`.
fn same_origin(origin: &str, host: &str) -> bool {
    origin.strip_prefix("http://").is_some_and(|o| o.eq_ignore_ascii_case(host))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_hosts() {
        for host in [
            "localhost",
            "localhost:8080",
            "127.0.0.1",
            "127.0.0.1:80",
            "127.1.2.3:9",
            "[::1]",
            "[::1]:8080",
            "LOCALHOST:1",
        ] {
            assert!(is_loopback_host(host), "{host}");
        }
        for host in [
            "evil.example",
            "evil.example:8080",
            "10.0.0.1:8080",
            "[2001:db8::1]:80",
            "localhost.evil.example",
            "",
            "127.0.0.1.nip.io",
        ] {
            assert!(!is_loopback_host(host), "{host}");
        }
    }

    #[test]
    fn json_content_types() {
        let json = |v: &'static str| is_json(Some(&HeaderValue::from_static(v)));
        assert!(json("application/json") && json("Application/JSON; charset=utf-8"));
        assert!(!json("text/plain") && !json("application/x-www-form-urlencoded") && !json("application/jsonx"));
        assert!(!is_json(None));
    }

    #[test]
    fn origins() {
        assert!(same_origin("http://127.0.0.1:8080", "127.0.0.1:8080"));
        assert!(!same_origin("http://127.0.0.1:8081", "127.0.0.1:8080"));
        assert!(!same_origin("https://127.0.0.1:8080", "127.0.0.1:8080"));
        let access = Access { any_host: false, allowed_origins: vec!["http://localhost:3000".into()] };
        assert!(access.allows_origin("http://localhost:3000") && !access.allows_origin("http://evil.example"));
        assert!(Access { allowed_origins: vec!["*".into()], ..access }.allows_origin("http://evil.example"));
    }
}
