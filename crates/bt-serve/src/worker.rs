//! The one thread that owns the model. A model is not safe to run concurrently, so every
//! generation is a [`Job`] on a bounded queue that this thread takes in arrival order. A job
//! carries a cancellation flag and a deadline; the token callback checks both (and whether the
//! streaming client is still there) and stops the generation with `ControlFlow::Break`. A panic
//! inside one job fails that request only.

use std::ops::ControlFlow;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use bt_judge::Verifier;
use bt_plan::{Event, PlanError, PlanOutcome, PlanRequest, Planner};
use tokio::sync::{mpsc, oneshot};
use vlm_burn::chat_model::ChatRequest;
use vlm_burn::generate::{LogitsFilter, StopReason};
use vlm_burn::processing::tokenizer::TextTokenizer;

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

/// What a streamed plan sends before its outcome, in order per candidate: `Started`, `Delta`s,
/// `Verified`.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanProgress {
    /// Candidate `index` starts (`repair`: it answers the repair prompt).
    Started {
        /// The candidate.
        index: usize,
        /// Whether it is the repair.
        repair: bool,
    },
    /// New answer text of candidate `index`.
    Delta {
        /// The candidate.
        index: usize,
        /// The text.
        text: String,
    },
    /// Candidate `index` was verified.
    Verified {
        /// The candidate.
        index: usize,
        /// Whether it passes.
        passes: bool,
        /// Its final text (may end differently from the deltas when the grammar's completion
        /// replaced the last tokens).
        raw: String,
    },
}

/// Incremental detokenisation (as text-generation-inference does): each new token decodes a
/// short window from `prefix`, and what it adds beyond the window up to `read` is new text,
/// whole characters only (a byte-fallback token may end mid-character).
#[derive(Debug, Default)]
struct TextStream {
    tokens: Vec<u32>,
    prefix: usize,
    read: usize,
    sent: String,
}

impl TextStream {
    /// Adds `token`; returns the text it completes, if any.
    fn push(&mut self, tokenizer: &TextTokenizer, token: u32) -> Option<String> {
        self.tokens.push(token);
        let before = tokenizer.decode(&self.tokens[self.prefix..self.read], true).ok()?;
        let now = tokenizer.decode(&self.tokens[self.prefix..], true).ok()?;
        if now.len() > before.len() && now.is_char_boundary(before.len()) && !now.ends_with('\u{FFFD}') {
            let delta = now[before.len()..].to_owned();
            self.sent.push_str(&delta);
            self.prefix = self.read;
            self.read = self.tokens.len();
            Some(delta)
        } else {
            None
        }
    }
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
        /// Stop tokens are masked until this many tokens exist.
        min_tokens: usize,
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
        /// Where each candidate's start, text and verdict go as they happen (streamed requests).
        progress: Option<mpsc::UnboundedSender<PlanProgress>>,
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
    pub fn start(
        name: String,
        queue: usize,
        open: impl FnOnce() -> Result<Planner, String> + Send + 'static,
    ) -> Result<Worker, ServeError> {
        let (jobs, mut receiver) = mpsc::channel::<Job>(queue.max(1));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<bool, String>>();
        std::thread::Builder::new().name("bt-serve-model".into()).spawn(move || {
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
            mpsc::error::TrySendError::Full(_) => {
                ApiError::busy("the server is busy: the request queue is full, retry later")
            }
            mpsc::error::TrySendError::Closed(_) => ApiError::busy("the model worker has stopped"),
        })
    }
}

fn run(planner: &Planner, job: Job) {
    match job {
        Job::Chat { request, min_tokens, events, cancel, deadline, limit } => {
            let done = chat(planner, &request, min_tokens, &events, &cancel, deadline, limit);
            let _ = events.send(ChatEvent::Done(done));
        }
        Job::Plan { request, verifier, reply, progress, cancel, deadline, limit } => {
            if reply.is_closed() || cancel.is_cancelled() {
                return;
            }
            let tokenizer = &planner.model().tokenizer;
            let mut text = TextStream::default();
            let mut on_event = |event: Event<'_>| {
                if cancel.is_cancelled() || Instant::now() > deadline || reply.is_closed() {
                    return ControlFlow::Break(());
                }
                let Some(progress) = &progress else { return ControlFlow::Continue(()) };
                let sent = match event {
                    Event::Started { index, repair } => {
                        text = TextStream::default();
                        progress.send(PlanProgress::Started { index, repair })
                    }
                    Event::Token { index, token, .. } => match text.push(tokenizer, token) {
                        Some(text) => progress.send(PlanProgress::Delta { index, text }),
                        None => Ok(()),
                    },
                    Event::Verified { index, raw, verdict } => {
                        progress.send(PlanProgress::Verified { index, passes: verdict.passes(), raw: raw.to_owned() })
                    }
                };
                if sent.is_err() { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
            };
            let result = match planner.plan(&request, &verifier, &mut on_event) {
                Err(PlanError::Cancelled) if Instant::now() > deadline => Err(ApiError::timeout(limit)),
                other => other.map_err(ApiError::from),
            };
            let _ = reply.send(result);
        }
    }
}

/// Masks the stop tokens until `min` tokens were generated.
struct MinTokens<'a> {
    stop: &'a [u32],
    min: usize,
    count: usize,
}

impl LogitsFilter for MinTokens<'_> {
    fn apply(&mut self, logits: &mut [f32]) -> vlm_burn::Result<()> {
        if self.count < self.min {
            for &t in self.stop {
                if let Some(l) = logits.get_mut(t as usize) {
                    *l = f32::NEG_INFINITY;
                }
            }
        }
        Ok(())
    }

    fn commit(&mut self, _token: u32) -> vlm_burn::Result<()> {
        self.count += 1;
        Ok(())
    }

    fn is_finished(&self) -> bool {
        false
    }
}

fn chat(
    planner: &Planner,
    request: &ChatRequest,
    min_tokens: usize,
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
    let mut text = TextStream::default();
    let mut min = MinTokens { stop: &model.stop_tokens, min: min_tokens, count: 0 };
    let filter = (min_tokens > 0).then_some(&mut min as &mut dyn LogitsFilter);
    let output = model.chat(request, filter, |token| {
        if cancel.is_cancelled() || limit_passed() {
            return ControlFlow::Break(());
        }
        let sent = text.push(&model.tokenizer, token).map(|delta| events.send(ChatEvent::Delta(delta)));
        if matches!(sent, Some(Err(_))) { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
    })?;
    let generation = &output.generation;
    if generation.stop_reason == StopReason::Cancelled {
        return Err(if limit_passed() {
            ApiError::timeout(limit)
        } else {
            ApiError::internal("cancelled: the client went away")
        });
    }
    // The whole text is the concatenation of the deltas, so streamed and plain answers agree.
    let mut sent_text = text.sent;
    if let Some(rest) = output.text.strip_prefix(sent_text.as_str())
        && !rest.is_empty()
    {
        sent_text.push_str(rest);
        let _ = events.send(ChatEvent::Delta(rest.to_owned()));
    }
    Ok(ChatDone {
        text: sent_text,
        prompt_tokens: generation.prompt_tokens,
        completion_tokens: generation.tokens.len(),
        finish_reason: if generation.stop_reason == StopReason::MaxTokens { "length" } else { "stop" },
    })
}
