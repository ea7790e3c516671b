//! # bt-serve
//!
//! An HTTP server over one local model (`bt-gen serve`):
//!
//! * `POST /v1/chat/completions` — OpenAI's Chat Completions: messages with text and `image_url`
//!   parts (`data:` URLs only), `max_tokens`, `temperature` (0: greedy), `top_p`, `seed`, and
//!   vLLM's `min_tokens` (stop tokens masked until then);
//!   `stream: true` answers with server-sent `chat.completion.chunk` events ending in
//!   `data: [DONE]`.
//! * `POST /v1/bt` — a behaviour tree through [`bt_plan::Planner::plan`]: `{instruction, actions,
//!   conditions?, objects?, image?, task?, prompt?, samples?, repair?, constrain?, max_tokens?,
//!   temperature?, top_p?, seed?, stream?}` → `{scene_analysis, xml, raw, validation, verification}`;
//!   `stream: true` answers with server-sent events instead: per candidate `started`
//!   (`{candidate, repair}`), `token` (`{candidate, text}`, the answer as it is generated) and
//!   `verified` (`{candidate, passes, raw}`), then one `result` event carrying the same JSON, or
//!   one `error` event carrying the error body.
//! * `GET /v1/models` — the one model.
//! * `GET /` — the browser playground ([`playground`]): pick a benchmark task or type an
//!   instruction, or paste a tree; see the tree drawn, its diagnostics and its dry run step by
//!   step. Open `http://127.0.0.1:8080/` after `bt-gen serve --model …`. The model-free endpoints
//!   it uses: `GET /v1/tasks`, `POST /v1/lint` (validation and picture of a tree) and
//!   `POST /v1/dryrun` (the strict dry run in a task's scene, step by step).
//!
//! Requests queue for a single model thread ([`worker`]). Every failure is JSON in OpenAI's error
//! shape with a proper status (400 bad request, 403 foreign Host or Origin, 404, 405, 408 body too
//! slow, 413 body too large, 415 not JSON, 503 queue full, 504 time limit); a client that
//! disconnects cancels its generation; nothing a client sends stops the server. It listens on
//! loopback unless told otherwise ([`check_bind`]), answers only loopback Host names and its own
//! page's origin unless told otherwise ([`guard`]), and bounds connections, header and body time,
//! body size, prompt text and image pixels ([`listen`], [`Limits`]).

pub mod api;
pub mod error;
pub mod guard;
pub mod listen;
pub mod playground;
pub mod worker;

use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{DefaultBodyLimit, State};
use axum::http::StatusCode;
use axum::response::sse::{Event as SseEvent, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use bddl_sim::benchmark::Suite;
use bt_judge::{PromptSpec, Prompting, Scene, Verifier, find_task};
use bt_plan::{PlanRequest, Settings};
use serde_json::json;
use tokio::sync::{mpsc, oneshot};
use vlm_burn::chat_model::ChatRequest;
use vlm_burn::generate::{SampleParams, Sampling};

pub use api::InputLimits;
pub use error::{ApiError, ServeError};
pub use guard::Access;
pub use worker::{ModelInfo, Worker};

use crate::api::{BtBody, ChatBody};
use crate::worker::{Cancel, CancelOnDrop, ChatEvent, Job, PlanProgress};

/// Limits of the server.
#[derive(Debug, Clone)]
pub struct Limits {
    /// Largest request body in bytes.
    pub max_body_bytes: usize,
    /// Time one request may take, queueing included.
    pub request_timeout: Duration,
    /// Time a client has to send its request headers, and then its body.
    pub read_timeout: Duration,
    /// Connections served at once.
    pub max_connections: usize,
    /// What one request may carry (prompt text, image pixels), checked before any model work.
    pub input: InputLimits,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_body_bytes: 16 * 1024 * 1024,
            request_timeout: Duration::from_secs(600),
            read_timeout: Duration::from_secs(10),
            max_connections: 256,
            input: InputLimits::default(),
        }
    }
}

/// Refuses a bind address outside loopback unless `allow_remote`.
pub fn check_bind(addr: SocketAddr, allow_remote: bool) -> Result<(), ServeError> {
    if addr.ip().is_loopback() || allow_remote { Ok(()) } else { Err(ServeError::NotLoopback(addr)) }
}

/// What every handler shares.
pub struct AppState {
    worker: Worker,
    limits: Limits,
    access: Access,
    suite: Suite,
    next_id: AtomicU64,
}

impl AppState {
    /// State over a started worker.
    pub fn new(worker: Worker, limits: Limits, access: Access) -> Result<Arc<Self>, ServeError> {
        let suite = Suite::behavior1k().map_err(|e| ServeError::Model(format!("the benchmark suite: {e}")))?;
        Ok(Arc::new(AppState { worker, limits, access, suite, next_id: AtomicU64::new(1) }))
    }

    fn id(&self) -> String {
        format!("chatcmpl-{}", self.next_id.fetch_add(1, Ordering::Relaxed))
    }
}

/// The routes over `state`, behind [`guard::check`].
pub fn router(state: Arc<AppState>) -> Router {
    Router::new()
        .route("/v1/chat/completions", post(chat_completions))
        .route("/v1/bt", post(bt))
        .route("/v1/models", get(models))
        .route("/v1/tasks", get(playground::tasks))
        .route("/v1/lint", post(playground::lint))
        .route("/v1/dryrun", post(playground::dryrun))
        .route("/", get(playground::page))
        .route("/playground.js", get(playground::script))
        .route("/playground.css", get(playground::style))
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
        // The guard has read the body within `max_body_bytes`: no second limit.
        .layer(DefaultBodyLimit::disable())
        .layer(axum::middleware::from_fn_with_state(state.clone(), guard::check))
        .with_state(state)
}

/// Serves `state` on `listener` until `shutdown` resolves.
pub async fn serve(
    listener: tokio::net::TcpListener,
    state: Arc<AppState>,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let limits = listen::ConnectionLimits {
        max_connections: state.limits.max_connections,
        read_timeout: state.limits.read_timeout,
    };
    listen::serve(listener, router(state), limits, shutdown).await
}

async fn not_found() -> ApiError {
    ApiError {
        status: StatusCode::NOT_FOUND,
        ..ApiError::bad_request(
            "no such route (POST /v1/chat/completions, POST /v1/bt, GET /v1/models, GET /v1/tasks, \
             POST /v1/lint, POST /v1/dryrun, GET / for the playground)",
        )
    }
}

async fn method_not_allowed() -> ApiError {
    ApiError { status: StatusCode::METHOD_NOT_ALLOWED, ..ApiError::bad_request("method not allowed on this route") }
}

pub(crate) fn body_bytes(body: Result<Bytes, BytesRejection>) -> Result<Bytes, ApiError> {
    body.map_err(|e| ApiError { status: e.status(), ..ApiError::bad_request(e.body_text()) })
}

fn now_secs() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs())
}

async fn models(State(state): State<Arc<AppState>>) -> Json<serde_json::Value> {
    Json(json!({
        "object": "list",
        "data": [{ "id": state.worker.info.name, "object": "model", "created": 0, "owned_by": "mmbt" }],
    }))
}

async fn chat_completions(State(state): State<Arc<AppState>>, body: Result<Bytes, BytesRejection>) -> Response {
    match chat_inner(state, body).await {
        Ok(response) => response,
        Err(e) => e.into_response(),
    }
}

async fn chat_inner(state: Arc<AppState>, body: Result<Bytes, BytesRejection>) -> Result<Response, ApiError> {
    let body: ChatBody = api::parse_json(&body_bytes(body)?)?;
    let (messages, image) = api::messages(&body.messages, state.worker.info.takes_images, &state.limits.input)?;
    let max_new_tokens = api::max_tokens(body.max_completion_tokens.or(body.max_tokens), 512)?;
    let (temperature, top_p, min_p) = api::sampling_params(body.temperature, body.top_p, body.min_p)?;
    let temperature = temperature.unwrap_or(1.0);
    let sampling = if temperature == 0.0 {
        Sampling::Greedy
    } else {
        Sampling::Sample(SampleParams {
            temperature,
            top_k: body.top_k.unwrap_or(0),
            top_p: top_p.unwrap_or(1.0),
            min_p,
            seed: body.seed.unwrap_or(0),
        })
    };
    let min_tokens = body.min_tokens.unwrap_or(0).min(max_new_tokens);
    let request = ChatRequest { messages, image, max_new_tokens, sampling };
    let (events, mut rx) = mpsc::unbounded_channel();
    let cancel = Cancel::default();
    let guard = CancelOnDrop(cancel.clone());
    let limit = state.limits.request_timeout;
    let deadline = Instant::now() + limit;
    state.worker.submit(Job::Chat { request, min_tokens, events, cancel, deadline, limit })?;
    let (id, created, model) = (state.id(), now_secs(), state.worker.info.name.clone());
    let first = tokio::time::timeout_at(deadline.into(), rx.recv()).await.map_err(|_| ApiError::timeout(limit))?;
    let first = first.ok_or_else(|| ApiError::internal("the model worker failed on this request"))?;
    if !body.stream {
        let mut event = first;
        loop {
            match event {
                ChatEvent::Delta(_) => {}
                ChatEvent::Done(done) => {
                    let done = done?;
                    let value = api::completion(
                        &id,
                        created,
                        &model,
                        &done.text,
                        done.finish_reason,
                        done.prompt_tokens,
                        done.completion_tokens,
                    );
                    drop(guard);
                    return Ok(Json(value).into_response());
                }
            }
            event = tokio::time::timeout_at(deadline.into(), rx.recv())
                .await
                .map_err(|_| ApiError::timeout(limit))?
                .ok_or_else(|| ApiError::internal("the model worker failed on this request"))?;
        }
    }
    // An error before the first token is still a proper status; after it, an error event.
    let first = match first {
        ChatEvent::Done(Err(e)) => return Err(e),
        other => other,
    };
    let role = api::chunk(&id, created, &model, json!({ "role": "assistant", "content": "" }), None);
    let start = futures_util::stream::iter([Ok::<_, Infallible>(SseEvent::default().data(role.to_string()))]);
    struct Stream {
        rx: mpsc::UnboundedReceiver<ChatEvent>,
        pending: Option<ChatEvent>,
        finished: bool,
        _guard: CancelOnDrop,
        id: String,
        created: u64,
        model: String,
    }
    let stream = Stream { rx, pending: Some(first), finished: false, _guard: guard, id, created, model };
    let rest = futures_util::stream::unfold(stream, |mut s| async move {
        if s.finished {
            return None;
        }
        let event = match s.pending.take() {
            Some(e) => Some(e),
            None => s.rx.recv().await,
        };
        let sse = match event {
            Some(ChatEvent::Delta(text)) => {
                api::chunk(&s.id, s.created, &s.model, json!({ "content": text }), None).to_string()
            }
            Some(ChatEvent::Done(Ok(done))) => {
                let last = api::chunk(&s.id, s.created, &s.model, json!({}), Some(done.finish_reason)).to_string();
                s.pending = None;
                s.finished = true;
                // The final chunk, then [DONE].
                return Some((
                    futures_util::stream::iter(vec![
                        Ok(SseEvent::default().data(last)),
                        Ok(SseEvent::default().data("[DONE]")),
                    ]),
                    s,
                ));
            }
            Some(ChatEvent::Done(Err(e))) => {
                s.finished = true;
                e.body().to_string()
            }
            None => {
                s.finished = true;
                ApiError::internal("the model worker failed on this request").body().to_string()
            }
        };
        Some((futures_util::stream::iter(vec![Ok(SseEvent::default().data(sse))]), s))
    });
    use futures_util::StreamExt;
    Ok(Sse::new(start.chain(rest.flatten())).into_response())
}

async fn bt(State(state): State<Arc<AppState>>, body: Result<Bytes, BytesRejection>) -> Response {
    match bt_inner(state, body).await {
        Ok(response) => response,
        Err(e) => e.into_response(),
    }
}

/// The prompt, verifier and settings of a `/v1/bt` body.
pub fn plan_request(
    body: BtBody,
    suite: &Suite,
    takes_images: bool,
    limits: &InputLimits,
) -> Result<(PlanRequest, Verifier), ApiError> {
    let (prompt, scene) = match &body.task {
        Some(name) => {
            if body.instruction.is_some()
                || body.actions.is_some()
                || body.objects.is_some()
                || body.conditions.is_some()
            {
                return Err(ApiError::bad_param(
                    "task",
                    "give either `task` or `instruction`/`actions`/`objects`/`conditions`, not both",
                ));
            }
            let task = find_task(suite, name).map_err(|e| ApiError::bad_param("task", e.to_string()))?;
            let kind = match body.prompt.as_deref() {
                None => Prompting::Cot,
                Some(p) => {
                    Prompting::parse(p).ok_or_else(|| ApiError::bad_param("prompt", "prompt must be `cot` or `zs`"))?
                }
            };
            (PromptSpec::benchmark(task, kind)?, Some(Scene::from_task(task)))
        }
        None => {
            let lists = [&body.actions, &body.conditions, &body.objects];
            let bytes = body.instruction.as_deref().map_or(0, str::len)
                + lists.iter().filter_map(|l| l.as_deref()).flatten().map(String::len).sum::<usize>();
            api::check_prompt_bytes(bytes, limits, "instruction")?;
            if body.prompt.is_some() {
                return Err(ApiError::bad_param(
                    "prompt",
                    "`prompt` selects a benchmark task's prompt: give `task` too",
                ));
            }
            let instruction = body
                .instruction
                .as_deref()
                .ok_or_else(|| ApiError::bad_param("instruction", "instruction is required (or give `task`)"))?;
            let actions = body
                .actions
                .as_deref()
                .ok_or_else(|| ApiError::bad_param("actions", "actions is required (or give `task`)"))?;
            let prompt = PromptSpec::student(
                instruction,
                actions,
                body.conditions.as_deref().unwrap_or_default(),
                body.objects.as_deref().unwrap_or_default(),
            )?;
            (prompt, None)
        }
    };
    let image = match &body.image {
        Some(_) if !takes_images => {
            return Err(ApiError::bad_param("image", "this model is text-only: it takes no image"));
        }
        Some(url) => Some(api::decode_data_url(url, "image", limits.max_image_pixels)?),
        None => None,
    };
    let (temperature, top_p, min_p) = api::sampling_params(body.temperature, body.top_p, body.min_p)?;
    let defaults = Settings::default();
    let settings = Settings {
        samples: body.samples.unwrap_or(1),
        repair: body.repair.unwrap_or(false),
        constrain: body.constrain.unwrap_or(true),
        max_new_tokens: api::max_tokens(body.max_tokens, defaults.max_new_tokens)?,
        temperature,
        top_k: body.top_k.unwrap_or(defaults.top_k),
        top_p: top_p.unwrap_or(defaults.top_p),
        min_p,
        seed: body.seed.unwrap_or(0),
    };
    let verifier = Verifier::new(&prompt, scene);
    Ok((PlanRequest { prompt, image, settings }, verifier))
}

async fn bt_inner(state: Arc<AppState>, body: Result<Bytes, BytesRejection>) -> Result<Response, ApiError> {
    let body: BtBody = api::parse_json(&body_bytes(body)?)?;
    let stream = body.stream;
    let (request, verifier) = plan_request(body, &state.suite, state.worker.info.takes_images, &state.limits.input)?;
    let verifier_scene = verifier.scene().map(|s| s.name.clone());
    let (reply, rx) = oneshot::channel();
    let (progress, progress_rx) = if stream {
        let (tx, rx) = mpsc::unbounded_channel();
        (Some(tx), Some(rx))
    } else {
        (None, None)
    };
    let cancel = Cancel::default();
    let guard = CancelOnDrop(cancel.clone());
    let limit = state.limits.request_timeout;
    let deadline = Instant::now() + limit;
    state.worker.submit(Job::Plan {
        request: Box::new(request),
        verifier: Box::new(verifier),
        reply,
        progress,
        cancel,
        deadline,
        limit,
    })?;
    // The worker stops at the deadline itself; the grace covers its last step.
    let grace = deadline + Duration::from_secs(5);
    let outcome = async move {
        let outcome = tokio::time::timeout_at(grace.into(), rx)
            .await
            .map_err(|_| ApiError::timeout(limit))?
            .map_err(|_| ApiError::internal("the model worker failed on this request"))??;
        Ok::<_, ApiError>(outcome.report(verifier_scene.as_deref(), None))
    };
    match progress_rx {
        None => {
            let value = outcome.await?;
            drop(guard);
            Ok(Json(value).into_response())
        }
        Some(progress) => Ok(plan_stream(progress, grace, outcome, guard).into_response()),
    }
}

/// A streamed `/v1/bt`: server-sent events `started`, `token` and `verified` per candidate as they
/// happen, then one `result` (the same JSON as without `stream`) or one `error` (the API's error
/// body). Dropping the stream (the client went away) cancels the plan through `guard`.
fn plan_stream(
    progress: mpsc::UnboundedReceiver<PlanProgress>,
    deadline: Instant,
    outcome: impl std::future::Future<Output = Result<serde_json::Value, ApiError>> + Send + 'static,
    guard: CancelOnDrop,
) -> Sse<impl futures_util::Stream<Item = Result<SseEvent, Infallible>>> {
    use futures_util::StreamExt;
    let events = futures_util::stream::unfold(progress, move |mut progress| async move {
        let next = tokio::time::timeout_at(deadline.into(), progress.recv()).await.ok().flatten()?;
        Some((Ok(progress_event(next)), progress))
    });
    let end = futures_util::stream::once(async move {
        let _guard = guard;
        Ok(match outcome.await {
            Ok(value) => SseEvent::default().event("result").data(value.to_string()),
            Err(e) => SseEvent::default().event("error").data(e.body().to_string()),
        })
    });
    Sse::new(events.chain(end))
}

fn progress_event(progress: PlanProgress) -> SseEvent {
    let (name, data) = match progress {
        PlanProgress::Started { index, repair } => ("started", json!({ "candidate": index, "repair": repair })),
        PlanProgress::Delta { index, text } => ("token", json!({ "candidate": index, "text": text })),
        PlanProgress::Verified { index, passes, raw } => {
            ("verified", json!({ "candidate": index, "passes": passes, "raw": raw }))
        }
    };
    SseEvent::default().event(name).data(data.to_string())
}

/// Runs the server until Ctrl-C: binds `addr` (refused outside loopback unless
/// `access.any_host`), loads the model on its thread with `open`, calls `on_ready` with the bound
/// address.
pub fn run(
    addr: SocketAddr,
    access: Access,
    limits: Limits,
    queue: usize,
    name: String,
    open: impl FnOnce() -> Result<bt_plan::Planner, String> + Send + 'static,
    on_ready: impl FnOnce(SocketAddr),
) -> Result<(), ServeError> {
    check_bind(addr, access.any_host)?;
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind(addr).await?;
        let worker = Worker::start(name, queue, open)?;
        let state = AppState::new(worker, limits, access)?;
        on_ready(listener.local_addr()?);
        serve(listener, state, async {
            let _ = tokio::signal::ctrl_c().await;
        })
        .await?;
        Ok(())
    })
}
