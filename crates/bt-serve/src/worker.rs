//! The one thread that owns the model. A model is not safe to run concurrently, so every
//! generation is a [`Job`] on a bounded queue that this thread takes in arrival order. A job
//! carries a cancellation flag and a deadline; the token callback checks both (and whether the
//! streaming client is still there) and stops the generation with `ControlFlow::Break`. A panic
//! inside one job fails that request only.

use std::ops::ControlFlow;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use bt_plan::{Event, PlanError, PlanOutcome, PlanRequest, Planner, Verifier};
use tokio::sync::{mpsc, oneshot};
use vlm_burn::checkpoint::ChatRequest;
use vlm_burn::generate::StopReason;

use crate::error::{ApiError, ServeError};

/// What the model reports once loaded.
#[derive(Debug, Clone)]
pub struct ModelInfo {
    /// The id `/v1/models` lists.
    pub name: String,
    /// Whether it takes images.
    pub takes_images: bool,
}

/// Stops a job: set by the HTTP side when the client goes away or the time limit passes.
#[derive(Debug, Clone, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// Asks the job to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Whether it was asked to stop.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// Cancels its job when dropped (the request's future was dropped: the client disconnected).
#[derive(Debug)]
pub struct CancelOnDrop(pub Cancel);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.cancel();
    }
}

/// What a chat generation sends back, in order: deltas, then one `Done`.
#[derive(Debug)]
pub enum ChatEvent {
    /// New answer text.
    Delta(String),
    /// The end: the summary or the error.
    Done(Result<ChatDone, ApiError>),
}

/// A finished chat generation.
#[derive(Debug, Clone)]
pub struct ChatDone {
    /// The whole answer.
    pub text: String,
    /// Prompt tokens.
    pub prompt_tokens: usize,
    /// Generated tokens.
    pub completion_tokens: usize,
    /// OpenAI's `finish_reason`: `stop` or `length`.
    pub finish_reason: &'static str,
}

/// One unit of work for the model thread.
pub enum Job {
    /// A chat completion.
    Chat {
        /// The generation.
        request: ChatRequest,
        /// Where deltas and the end go.
        events: mpsc::UnboundedSender<ChatEvent>,
        /// Set when the client is gone.
        cancel: Cancel,
        /// When the request's time is up.
        deadline: Instant,
        /// The limit, for the timeout message.
        limit: std::time::Duration,
    },
    /// A behaviour-tree plan.
    Plan {
        /// The request.
        request: Box<PlanRequest>,
        /// Its verifier.
        verifier: Box<Verifier>,
        /// Where the outcome goes.
        reply: oneshot::Sender<Result<PlanOutcome, ApiError>>,
        /// Set when the client is gone.
        cancel: Cancel,
        /// When the request's time is up.
        deadline: Instant,
        /// The limit, for the timeout message.
        limit: std::time::Duration,
    },
}

/// The sending side of the model thread's queue.
#[derive(Clone)]
pub struct Worker {
    jobs: mpsc::Sender<Job>,
    /// The loaded model.
    pub info: ModelInfo,
}

impl Worker {
    /// Starts the model thread: `open` runs on it (the model never leaves it); returns once
    /// the model is loaded, or with `open`'s error. `queue` jobs may wait.
    pub fn start(name: String, queue: usize, open: impl FnOnce() -> Result<Planner, String> + Send + 'static) -> Result<Worker, ServeError> {
        let (jobs, mut receiver) = mpsc::channel::<Job>(queue.max(1));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<bool, String>>();
        std::thread::Builder::new()
            .name("bt-serve-model".into())
            .spawn(move || {
                let planner = match catch_unwind(AssertUnwindSafe(open)) {
                    Ok(Ok(planner)) => planner,
                    Ok(Err(e)) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                    Err(_) => {
                        let _ = ready_tx.send(Err("the model loader panicked".into()));
                        return;
                    }
                };
                let _ = ready_tx.send(Ok(planner.model().takes_images()));
                while let Some(job) = receiver.blocking_recv() {
                    // A panic fails this job (its reply channel is dropped) but not the thread.
                    let _ = catch_unwind(AssertUnwindSafe(|| run(&planner, job)));
                }
            })?;
        match ready_rx.recv() {
            Ok(Ok(takes_images)) => Ok(Worker { jobs, info: ModelInfo { name, takes_images } }),
            Ok(Err(e)) => Err(ServeError::Model(e)),
            Err(_) => Err(ServeError::Model("the model thread ended while loading".into())),
        }
    }

    /// Queues a job; a full queue is a 503.
    pub fn submit(&self, job: Job) -> Result<(), ApiError> {
        self.jobs.try_send(job).map_err(|e| match e {
            mpsc::error::TrySendError::Full(_) => ApiError::busy("the server is busy: the request queue is full, retry later"),
            mpsc::error::TrySendError::Closed(_) => ApiError::busy("the model worker has stopped"),
        })
    }
}

fn run(planner: &Planner, job: Job) {
    match job {
        Job::Chat { request, events, cancel, deadline, limit } => {
            let done = chat(planner, &request, &events, &cancel, deadline, limit);
            let _ = events.send(ChatEvent::Done(done));
        }
        Job::Plan { request, verifier, reply, cancel, deadline, limit } => {
            if reply.is_closed() || cancel.is_cancelled() {
                return;
            }
            let mut on_event = |_: Event<'_>| {
                if cancel.is_cancelled() || Instant::now() > deadline || reply.is_closed() {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            };
            let result = match planner.plan(&request, &verifier, &mut on_event) {
                Err(PlanError::Cancelled) if Instant::now() > deadline => Err(ApiError::timeout(limit)),
                other => other.map_err(ApiError::from),
            };
            let _ = reply.send(result);
        }
    }
}

fn chat(
    planner: &Planner,
    request: &ChatRequest,
    events: &mpsc::UnboundedSender<ChatEvent>,
    cancel: &Cancel,
    deadline: Instant,
    limit: std::time::Duration,
) -> Result<ChatDone, ApiError> {
    let model = planner.model();
    let limit_passed = || Instant::now() > deadline;
    if events.is_closed() || cancel.is_cancelled() {
        return Err(ApiError::internal("cancelled before it started"));
    }
    let mut tokens: Vec<u32> = Vec::new();
    let mut sent = 0usize;
    let output = model.chat(request, None, |token| {
        if cancel.is_cancelled() || limit_passed() {
            return ControlFlow::Break(());
        }
        tokens.push(token);
        // Send whole characters only: a byte-fallback token may end mid-character.
        if let Ok(text) = model.tokenizer.decode(&tokens, true) {
            if text.len() > sent && text.is_char_boundary(sent) && !text.ends_with('\u{FFFD}') {
                if events.send(ChatEvent::Delta(text[sent..].to_owned())).is_err() {
                    return ControlFlow::Break(());
                }
                sent = text.len();
            }
        }
        ControlFlow::Continue(())
    })?;
    let generation = &output.generation;
    if generation.stop_reason == StopReason::Cancelled {
        return Err(if limit_passed() {
            ApiError::timeout(limit)
        } else {
            ApiError::internal("cancelled: the client went away")
        });
    }
    if output.text.len() > sent && output.text.is_char_boundary(sent) {
        let _ = events.send(ChatEvent::Delta(output.text[sent..].to_owned()));
    }
    Ok(ChatDone {
        text: output.text.clone(),
        prompt_tokens: generation.prompt_tokens,
        completion_tokens: generation.tokens.len(),
        finish_reason: if generation.stop_reason == StopReason::MaxTokens { "length" } else { "stop" },
    })
}
