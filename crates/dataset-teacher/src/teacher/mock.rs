//! A mock teacher: an OpenAI-compatible endpoint that answers with the recorded corpus outputs,
//! matched by the instruction in the request, and injects faults at a configurable rate.

use crate::corpus::{CorpusRecord, normalize_instruction};
use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// The faults the mock injects, chosen uniformly (non-conforming XML on Architect calls only).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// HTTP 429 with `Retry-After: 0`.
    RateLimit,
    /// HTTP 500.
    ServerError,
    /// The answer comes after [`MockOptions::stall`], past the client's timeout.
    Timeout,
    /// HTTP 200 with a body that is not JSON.
    MalformedJson,
    /// A tree with an Action that is not a primitive.
    NonConforming,
}

const FAULTS: [Fault; 5] =
    [Fault::RateLimit, Fault::ServerError, Fault::Timeout, Fault::MalformedJson, Fault::NonConforming];

/// How the mock behaves.
#[derive(Debug, Clone)]
pub struct MockOptions {
    /// Probability that a request gets a fault.
    pub fault_rate: f64,
    /// Seed of the fault draws.
    pub seed: u64,
    /// How long a `Timeout` fault stalls.
    pub stall: Duration,
    /// Delay before every answer.
    pub latency: Duration,
}

impl Default for MockOptions {
    fn default() -> Self {
        Self { fault_rate: 0.0, seed: 0, stall: Duration::from_secs(30), latency: Duration::ZERO }
    }
}

/// The recorded outputs and the fault generator.
pub struct MockTeacher {
    by_instruction: HashMap<String, CorpusRecord>,
    options: MockOptions,
    rng: Mutex<ChaCha8Rng>,
    requests: AtomicU64,
    faults: [AtomicU64; 5],
}

/// The first line of the Architect prompt, which tells the two calls apart.
const ARCHITECT_MARKER: &str = "# Architect";

impl MockTeacher {
    /// A mock answering from `corpus`; for an instruction recorded several times, the first
    /// record answers.
    pub fn new(corpus: Vec<CorpusRecord>, options: MockOptions) -> Self {
        let mut by_instruction = HashMap::new();
        for record in corpus {
            by_instruction.entry(normalize_instruction(&record.instruction)).or_insert(record);
        }
        let rng = Mutex::new(ChaCha8Rng::seed_from_u64(options.seed));
        Self { by_instruction, options, rng, requests: AtomicU64::new(0), faults: Default::default() }
    }

    /// Requests answered so far.
    pub fn requests(&self) -> u64 {
        self.requests.load(Ordering::Relaxed)
    }

    /// Faults injected so far, by kind.
    pub fn faults(&self) -> Vec<(Fault, u64)> {
        FAULTS.iter().zip(&self.faults).map(|(f, n)| (*f, n.load(Ordering::Relaxed))).collect()
    }

    fn draw_fault(&self, architect: bool) -> Option<Fault> {
        let mut rng = self.rng.lock().expect("fault generator lock");
        if !rng.random_bool(self.options.fault_rate.clamp(0.0, 1.0)) {
            return None;
        }
        let kinds = if architect { FAULTS.len() } else { FAULTS.len() - 1 };
        Some(FAULTS[rng.random_range(0..kinds)])
    }

    async fn answer(&self, body: serde_json::Value) -> Response {
        self.requests.fetch_add(1, Ordering::Relaxed);
        tokio::time::sleep(self.options.latency).await;
        let text = user_text(&body);
        let architect = text.trim_start().starts_with(ARCHITECT_MARKER);
        let Some(record) = instruction_of(&text).and_then(|i| self.by_instruction.get(&normalize_instruction(i)))
        else {
            return error(StatusCode::BAD_REQUEST, "no recorded output for this instruction");
        };
        let fault = self.draw_fault(architect);
        if let Some(fault) = fault {
            self.faults[FAULTS.iter().position(|f| *f == fault).expect("a listed fault")]
                .fetch_add(1, Ordering::Relaxed);
        }
        let content = if architect { record.architect_xml.clone() } else { record.scene_analysis.clone() };
        match fault {
            Some(Fault::RateLimit) => {
                let mut response = error(StatusCode::TOO_MANY_REQUESTS, "rate limited (injected)");
                response.headers_mut().insert("retry-after", "0".parse().expect("a valid header"));
                response
            }
            Some(Fault::ServerError) => error(StatusCode::INTERNAL_SERVER_ERROR, "server error (injected)"),
            Some(Fault::MalformedJson) => (StatusCode::OK, "{\"choices\": [{\"message\": ").into_response(),
            Some(Fault::Timeout) => {
                tokio::time::sleep(self.options.stall).await;
                completion(&body, &text, content)
            }
            Some(Fault::NonConforming) => {
                completion(&body, &text, content.replacen("<Action ID=\"", "<Action ID=\"TELEPORT_", 1))
            }
            None => completion(&body, &text, content),
        }
    }
}

/// The text parts of the last user message.
fn user_text(body: &serde_json::Value) -> String {
    let Some(messages) = body["messages"].as_array() else { return String::new() };
    let Some(user) = messages.iter().rev().find(|m| m["role"] == "user") else { return String::new() };
    match &user["content"] {
        serde_json::Value::String(text) => text.clone(),
        serde_json::Value::Array(parts) => parts
            .iter()
            .filter(|p| p["type"] == "text")
            .filter_map(|p| p["text"].as_str())
            .collect::<Vec<_>>()
            .join("\n"),
        _ => String::new(),
    }
}

/// The instruction: the rest of the first line that starts with `Instruction:`.
fn instruction_of(text: &str) -> Option<&str> {
    text.lines().find_map(|line| line.trim_start().strip_prefix("Instruction:")).map(str::trim)
}

fn completion(request: &serde_json::Value, prompt: &str, content: String) -> Response {
    // Roughly four characters a token, plus a flat cost for the image.
    let prompt_tokens = prompt.len() as u64 / 4 + 800;
    let completion_tokens = content.len() as u64 / 4;
    Json(serde_json::json!({
        "id": "chatcmpl-mock",
        "object": "chat.completion",
        "model": request["model"],
        "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}],
        "usage": {"prompt_tokens": prompt_tokens, "completion_tokens": completion_tokens,
            "total_tokens": prompt_tokens + completion_tokens},
    }))
    .into_response()
}

fn error(status: StatusCode, message: &str) -> Response {
    (status, Json(serde_json::json!({"error": {"message": message, "type": "mock"}}))).into_response()
}

async fn chat_completions(State(teacher): State<Arc<MockTeacher>>, Json(body): Json<serde_json::Value>) -> Response {
    teacher.answer(body).await
}

/// The mock's routes: `POST /v1/chat/completions` and `POST /chat/completions`.
pub fn router(teacher: Arc<MockTeacher>) -> axum::Router {
    axum::Router::new()
        .route("/v1/chat/completions", axum::routing::post(chat_completions))
        .route("/chat/completions", axum::routing::post(chat_completions))
        .with_state(teacher)
}

/// Serves `teacher` on `listener` until the task is dropped.
pub async fn serve(listener: tokio::net::TcpListener, teacher: Arc<MockTeacher>) -> std::io::Result<()> {
    axum::serve(listener, router(teacher)).await
}

/// A mock running on its own thread, for tests and demos; stops when dropped.
pub struct MockServer {
    /// Where it listens.
    pub addr: std::net::SocketAddr,
    /// The mock, for its counters.
    pub teacher: Arc<MockTeacher>,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl MockServer {
    /// Binds `addr` (`127.0.0.1:0` for any free port) and serves `teacher` there.
    pub fn start(addr: &str, teacher: MockTeacher) -> std::io::Result<Self> {
        let listener = std::net::TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        let teacher = Arc::new(teacher);
        let (shutdown, stopped) = tokio::sync::oneshot::channel::<()>();
        let served = teacher.clone();
        let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
        let thread = std::thread::spawn(move || {
            runtime.block_on(async move {
                let listener = tokio::net::TcpListener::from_std(listener).expect("a bound listener");
                let server = axum::serve(listener, router(served)).with_graceful_shutdown(async {
                    let _ = stopped.await;
                });
                if let Err(e) = server.await {
                    tracing::error!("mock teacher stopped: {e}");
                }
            });
        });
        Ok(Self { addr, teacher, shutdown: Some(shutdown), thread: Some(thread) })
    }

    /// The base URL to give a client: `http://<addr>/v1`.
    pub fn base_url(&self) -> String {
        format!("http://{}/v1", self.addr)
    }
}

impl Drop for MockServer {
    fn drop(&mut self) {
        if let Some(shutdown) = self.shutdown.take() {
            let _ = shutdown.send(());
        }
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}
