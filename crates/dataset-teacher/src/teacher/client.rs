//! An OpenAI-compatible Chat Completions client: images as base64 data URLs, retries with
//! backoff on 429, 5xx, timeouts, connection errors and unreadable answers, token accounting.
//! Errors that no retry can cure (a rejected key, a missing endpoint, a bad URL, a host that does
//! not resolve) are not retried; answers are read up to [`MAX_RESPONSE_BYTES`]; the API key is
//! replaced by `<redacted>` in everything the server sends back.

use base64::Engine;
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// The paper's teacher model.
pub const DEFAULT_MODEL: &str = "gpt-5-mini";

/// The largest answer read (a completion of a few thousand tokens is some kilobytes).
pub const MAX_RESPONSE_BYTES: usize = 4 << 20;

/// What stands for the API key in text the server sent.
pub const REDACTED: &str = "<redacted>";

/// An API key. Its `Debug` and `Display` never show it, so it cannot reach logs or errors.
#[derive(Clone, Default)]
pub struct ApiKey(Option<String>);

impl ApiKey {
    /// A key (an empty string means none).
    pub fn new(key: Option<String>) -> Self {
        Self(key.filter(|k| !k.is_empty()))
    }

    /// Whether a key is set.
    pub fn is_set(&self) -> bool {
        self.0.is_some()
    }

    /// `text` with every occurrence of the key replaced by [`REDACTED`].
    pub fn scrub(&self, text: &str) -> String {
        match &self.0 {
            Some(key) => text.replace(key.as_str(), REDACTED),
            None => text.to_owned(),
        }
    }
}

impl std::fmt::Debug for ApiKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.is_set() { "ApiKey(<redacted>)" } else { "ApiKey(none)" })
    }
}

/// How to reach the teacher and how patiently.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClientConfig {
    /// Base URL up to and including `/v1` (`https://api.openai.com/v1`).
    pub base_url: String,
    /// Model name.
    pub model: String,
    /// `max_completion_tokens` (gpt-5 and o-series) or `max_tokens` (others).
    pub max_completion_tokens: u32,
    /// `reasoning_effort` for gpt-5 and o-series models; `None` sends none.
    pub reasoning_effort: Option<String>,
    /// Temperature for other models.
    pub temperature: f32,
    /// Per-request timeout in seconds.
    pub timeout_s: f64,
    /// Extra attempts after a retryable failure.
    pub max_retries: u32,
    /// Backoff base in seconds: attempt `a` sleeps `min(max, max(base·2^a, Retry-After))` plus jitter.
    pub retry_base_sleep_s: f64,
    /// Backoff cap in seconds.
    pub retry_max_sleep_s: f64,
    /// Price of a million prompt tokens, in dollars.
    pub usd_per_million_prompt_tokens: f64,
    /// Price of a million completion tokens, in dollars.
    pub usd_per_million_completion_tokens: f64,
    /// The API key; from the environment (`OPENAI_API_KEY`), never from a file.
    #[serde(skip)]
    pub api_key: ApiKey,
}

impl Default for ClientConfig {
    fn default() -> Self {
        Self {
            base_url: "https://api.openai.com/v1".into(),
            model: DEFAULT_MODEL.into(),
            max_completion_tokens: 1600,
            reasoning_effort: Some("low".into()),
            temperature: 0.2,
            timeout_s: 900.0,
            max_retries: 2,
            retry_base_sleep_s: 1.5,
            retry_max_sleep_s: 15.0,
            usd_per_million_prompt_tokens: 0.25,
            usd_per_million_completion_tokens: 2.0,
            api_key: ApiKey::default(),
        }
    }
}

/// Tokens used.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Usage {
    /// Requests sent (failed attempts included).
    pub requests: u64,
    /// Prompt tokens billed.
    pub prompt_tokens: u64,
    /// Completion tokens billed.
    pub completion_tokens: u64,
}

impl Usage {
    /// Adds `other` to `self`.
    pub fn add(&mut self, other: Usage) {
        self.requests += other.requests;
        self.prompt_tokens += other.prompt_tokens;
        self.completion_tokens += other.completion_tokens;
    }

    /// The cost in dollars at `config`'s prices.
    pub fn cost_usd(&self, config: &ClientConfig) -> f64 {
        (self.prompt_tokens as f64 * config.usd_per_million_prompt_tokens
            + self.completion_tokens as f64 * config.usd_per_million_completion_tokens)
            / 1e6
    }
}

/// Why a completion failed after its retries.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ClientError {
    /// The server answered with an HTTP error.
    #[error("HTTP {status} after {attempts} attempt(s): {message}")]
    Http {
        /// The status code.
        status: u16,
        /// Attempts made.
        attempts: u32,
        /// The server's message, shortened.
        message: String,
    },
    /// The request timed out or the connection failed.
    #[error("transport error after {attempts} attempt(s): {message}")]
    Transport {
        /// Attempts made.
        attempts: u32,
        /// What happened.
        message: String,
    },
    /// The answer is not a Chat Completions response.
    #[error("malformed response after {attempts} attempt(s): {message}")]
    Malformed {
        /// Attempts made.
        attempts: u32,
        /// What is wrong.
        message: String,
    },
    /// A setting is out of range (a negative or infinite timeout or backoff).
    #[error("teacher settings: {0}")]
    Settings(String),
    /// No request can reach the endpoint: the base URL is unusable or its host does not resolve.
    #[error("the teacher cannot be reached: {message}")]
    Unreachable {
        /// Why.
        message: String,
    },
}

impl ClientError {
    /// Whether every later request would fail the same way: the key is rejected (401, 403), the
    /// endpoint or model does not exist (404), or the endpoint cannot be reached at all. A build
    /// stops on such an error instead of failing episode after episode.
    pub fn is_permanent(&self) -> bool {
        matches!(self, ClientError::Unreachable { .. } | ClientError::Http { status: 401 | 403 | 404, .. })
    }

    fn scrubbed(self, key: &ApiKey) -> Self {
        match self {
            ClientError::Http { status, attempts, message } => {
                ClientError::Http { status, attempts, message: key.scrub(&message) }
            }
            ClientError::Transport { attempts, message } => {
                ClientError::Transport { attempts, message: key.scrub(&message) }
            }
            ClientError::Malformed { attempts, message } => {
                ClientError::Malformed { attempts, message: key.scrub(&message) }
            }
            ClientError::Unreachable { message } => ClientError::Unreachable { message: key.scrub(&message) },
            ClientError::Settings(message) => ClientError::Settings(message),
        }
    }
}

/// One answer and what it cost (retries included).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Completion {
    /// `choices[0].message.content`.
    pub content: String,
    /// Tokens used over all attempts.
    pub usage: Usage,
}

/// A Chat Completions client; cheap to clone and share.
#[derive(Debug, Clone)]
pub struct ChatClient {
    http: reqwest::Client,
    config: ClientConfig,
}

#[derive(Deserialize)]
struct Response {
    choices: Vec<Choice>,
    #[serde(default)]
    usage: Option<ResponseUsage>,
}

#[derive(Deserialize)]
struct Choice {
    message: Message,
}

#[derive(Deserialize)]
struct Message {
    #[serde(default)]
    content: Option<String>,
}

#[derive(Deserialize)]
struct ResponseUsage {
    #[serde(default)]
    prompt_tokens: u64,
    #[serde(default)]
    completion_tokens: u64,
}

/// One failed attempt: whether to retry, the `Retry-After` hint, and what went wrong.
struct Failure {
    retryable: bool,
    retry_after: Option<f64>,
    kind: FailureKind,
    message: String,
}

enum FailureKind {
    Http(u16),
    Transport,
    Malformed,
    Unreachable,
}

impl Failure {
    fn into_error(self, attempts: u32) -> ClientError {
        let message = self.message;
        match self.kind {
            FailureKind::Http(status) => ClientError::Http { status, attempts, message },
            FailureKind::Transport => ClientError::Transport { attempts, message },
            FailureKind::Malformed => ClientError::Malformed { attempts, message },
            FailureKind::Unreachable => ClientError::Unreachable { message },
        }
    }
}

impl ChatClient {
    /// A client for `config`; the base URL must be an `http` or `https` URL with a host.
    pub fn new(config: ClientConfig) -> Result<Self, ClientError> {
        let unusable = |why: String| ClientError::Unreachable {
            message: format!("the base URL {:?} is not usable: {why}", config.base_url),
        };
        let url = reqwest::Url::parse(&config.base_url).map_err(|e| unusable(e.to_string()))?;
        if !matches!(url.scheme(), "http" | "https") {
            return Err(unusable(format!("the scheme is {:?}, not http or https", url.scheme())));
        }
        if url.host_str().is_none_or(str::is_empty) {
            return Err(unusable("it names no host".into()));
        }
        let timeout = Duration::try_from_secs_f64(config.timeout_s).ok().filter(|t| !t.is_zero()).ok_or_else(|| {
            ClientError::Settings(format!("timeout_s = {} is not a positive number", config.timeout_s))
        })?;
        for (name, value) in
            [("retry_base_sleep_s", config.retry_base_sleep_s), ("retry_max_sleep_s", config.retry_max_sleep_s)]
        {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ClientError::Settings(format!("{name} = {value} is not a finite number, 0 or more")));
            }
        }
        let http = reqwest::Client::builder()
            .timeout(timeout)
            .build()
            .map_err(|e| ClientError::Transport { attempts: 0, message: e.to_string() })?;
        Ok(Self { http, config })
    }

    /// The configuration.
    pub fn config(&self) -> &ClientConfig {
        &self.config
    }

    /// The request body: one user message with the text, then the image as a data URL.
    pub fn request_body(&self, prompt: &str, jpeg: Option<&[u8]>, system: Option<&str>) -> serde_json::Value {
        let user = match jpeg {
            Some(bytes) => serde_json::json!([
                {"type": "text", "text": prompt},
                {"type": "image_url", "image_url": {"url": format!("data:image/jpeg;base64,{}",
                    base64::engine::general_purpose::STANDARD.encode(bytes))}},
            ]),
            None => serde_json::Value::String(prompt.to_owned()),
        };
        let mut messages = Vec::new();
        if let Some(system) = system {
            messages.push(serde_json::json!({"role": "system", "content": system}));
        }
        messages.push(serde_json::json!({"role": "user", "content": user}));
        let mut body = serde_json::json!({"model": self.config.model, "messages": messages});
        let reasoning = self.config.model.starts_with("gpt-5") || self.config.model.starts_with('o');
        if reasoning {
            body["max_completion_tokens"] = self.config.max_completion_tokens.into();
            if let Some(effort) = &self.config.reasoning_effort {
                body["reasoning_effort"] = effort.clone().into();
            }
        } else {
            body["max_tokens"] = self.config.max_completion_tokens.into();
            body["temperature"] = self.config.temperature.into();
        }
        body
    }

    /// Sends one completion request, retrying retryable failures.
    pub async fn complete(
        &self,
        prompt: &str,
        jpeg: Option<&[u8]>,
        system: Option<&str>,
    ) -> Result<Completion, ClientError> {
        let body = self.request_body(prompt, jpeg, system);
        let url = format!("{}/chat/completions", self.config.base_url.trim_end_matches('/'));
        let mut usage = Usage::default();
        let mut attempt = 0u32;
        loop {
            usage.requests += 1;
            let failure = match self.attempt(&url, &body).await {
                Ok((content, used)) => {
                    usage.prompt_tokens += used.prompt_tokens;
                    usage.completion_tokens += used.completion_tokens;
                    return Ok(Completion { content, usage });
                }
                Err(failure) => failure,
            };
            attempt += 1;
            if !failure.retryable || attempt > self.config.max_retries {
                return Err(failure.into_error(attempt).scrubbed(&self.config.api_key));
            }
            let sleep = self.backoff(attempt - 1, failure.retry_after);
            tracing::debug!(attempt, sleep, "teacher request failed; retrying");
            tokio::time::sleep(Duration::from_secs_f64(sleep)).await;
        }
    }

    /// `min(max, max(base·2^attempt, retry_after))` plus jitter in `[0, min(0.5, 0.1·sleep)]`.
    fn backoff(&self, attempt: u32, retry_after: Option<f64>) -> f64 {
        let exponential = self.config.retry_base_sleep_s * 2f64.powi(attempt as i32);
        let sleep = exponential.max(retry_after.unwrap_or(0.0)).min(self.config.retry_max_sleep_s);
        let jitter = (0.5f64).min(0.1 * sleep);
        sleep + if jitter > 0.0 { rand::rng().random_range(0.0..=jitter) } else { 0.0 }
    }

    async fn attempt(&self, url: &str, body: &serde_json::Value) -> Result<(String, Usage), Failure> {
        let mut request = self.http.post(url).json(body);
        if let Some(key) = &self.config.api_key.0 {
            request = request.bearer_auth(key);
        }
        let transport = |e: reqwest::Error| {
            let unreachable = e.is_builder() || resolution_failed(&e);
            Failure {
                retryable: !unreachable,
                retry_after: None,
                kind: if unreachable { FailureKind::Unreachable } else { FailureKind::Transport },
                message: describe_transport(&e),
            }
        };
        let mut response = request.send().await.map_err(transport)?;
        let status = response.status();
        let retry_after = response
            .headers()
            .get(reqwest::header::RETRY_AFTER)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.trim().parse::<f64>().ok());
        let mut body = Vec::new();
        let mut over_cap = response.content_length().is_some_and(|n| n > MAX_RESPONSE_BYTES as u64);
        while !over_cap && let Some(chunk) = response.chunk().await.map_err(transport)? {
            over_cap = body.len() + chunk.len() > MAX_RESPONSE_BYTES;
            let room = MAX_RESPONSE_BYTES - body.len();
            body.extend_from_slice(&chunk[..chunk.len().min(room)]);
        }
        let text = String::from_utf8_lossy(&body);
        if !status.is_success() {
            return Err(Failure {
                retryable: status.as_u16() == 429 || status.is_server_error() || status.as_u16() == 408,
                retry_after,
                kind: FailureKind::Http(status.as_u16()),
                message: shorten(&self.config.api_key.scrub(&text)),
            });
        }
        if over_cap {
            return Err(Failure {
                retryable: false,
                retry_after: None,
                kind: FailureKind::Malformed,
                message: format!("the answer is longer than {MAX_RESPONSE_BYTES} bytes"),
            });
        }
        let malformed =
            |message: String| Failure { retryable: true, retry_after: None, kind: FailureKind::Malformed, message };
        let parsed: Response = serde_json::from_str(&text).map_err(|e| malformed(e.to_string()))?;
        let content = parsed
            .choices
            .into_iter()
            .next()
            .and_then(|c| c.message.content)
            .ok_or_else(|| malformed("no choices[0].message.content".into()))?;
        let content = self.config.api_key.scrub(&content);
        let used = parsed.usage.map_or(Usage::default(), |u| Usage {
            requests: 0,
            prompt_tokens: u.prompt_tokens,
            completion_tokens: u.completion_tokens,
        });
        Ok((content, used))
    }
}

/// A transport error without the URL (which is configuration, not news) or anything secret:
/// its kind, then every cause in the chain.
fn describe_transport(error: &reqwest::Error) -> String {
    let kind = if error.is_builder() {
        "the request could not be built"
    } else if error.is_timeout() {
        "timed out"
    } else if error.is_connect() {
        "connection failed"
    } else if error.is_body() || error.is_decode() {
        "reading the answer failed"
    } else {
        "request failed"
    };
    let mut text = kind.to_owned();
    let mut cause = std::error::Error::source(error);
    while let Some(source) = cause {
        text.push_str(&format!(": {source}"));
        cause = source.source();
    }
    text
}

/// Whether the host name did not resolve (hyper's connector names that cause `dns error`).
fn resolution_failed(error: &reqwest::Error) -> bool {
    let mut cause = std::error::Error::source(error);
    while let Some(source) = cause {
        if source.to_string() == "dns error" {
            return true;
        }
        cause = source.source();
    }
    false
}

/// The first 200 characters of a server message.
fn shorten(text: &str) -> String {
    let mut short: String = text.chars().take(200).collect();
    if short.len() < text.len() {
        short.push('…');
    }
    short
}
