//! Drawing candidates from a model, verifying each, repairing once, choosing one.
//!
//! [`Planner::plan`] draws [`Settings::samples`] candidates: candidate *i* is sampled with seed
//! `seed + i` (greedy when there is one sample and no temperature; with several samples the
//! temperature defaults to [`DEFAULT_SAMPLING_TEMPERATURE`]). Every candidate is verified
//! ([`Verifier`](bt_judge::Verifier)); drawing stops at the first that passes. When none passes and
//! [`Settings::repair`] is set, the model is asked once more, in a second turn after the best
//! candidate, with that candidate's problems listed ([`repair_text`]); the answer is candidate
//! `samples` (seed `seed + samples`). The choice among all candidates is
//! [`choose`](bt_judge::choose)'s.

use std::ops::ControlFlow;
use std::sync::{Arc, OnceLock};
use std::time::Duration;

use bt_constrain::{ConstraintFactory, Vocabulary};
use bt_core::Registry;
use bt_core::extract::{SceneAnalysis, extract_scene_analysis};
use bt_judge::{ChoiceReason, PromptSpec, Score, Verdict, Verifier, choose};
use image::RgbImage;
use vlm_burn::chat_model::{ChatModel, ChatRequest};
use vlm_burn::generate::{LogitsFilter, SampleParams, Sampling, StopReason};
use vlm_burn::processing::{ChatMessage, ContentPart};

use crate::constrain::{Constrained, constraint_spec};
use crate::error::{PlanError, Result};

/// The temperature candidates are sampled at when several are drawn and none is given.
pub const DEFAULT_SAMPLING_TEMPERATURE: f32 = 0.7;

/// The most candidates one request may draw.
pub const MAX_SAMPLES: usize = 64;

/// How candidates are drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Candidates to draw (1..=[`MAX_SAMPLES`]).
    pub samples: usize,
    /// Ask once more with the diagnostics when no candidate passes.
    pub repair: bool,
    /// Constrain every token to the answer format (bt-constrain); ignored for raw prompts.
    pub constrain: bool,
    /// Most tokens per candidate, a hard cap: a constrained answer cut off by it is completed
    /// inside it (taking its last tokens back when the completion needs the room), or left
    /// unfinished when even the shortest complete answer does not fit.
    pub max_new_tokens: usize,
    /// Sampling temperature; `None`: greedy for one sample, [`DEFAULT_SAMPLING_TEMPERATURE`]
    /// for several. `Some(0.0)` is greedy.
    pub temperature: Option<f32>,
    /// Keep only the k most likely tokens when sampling; 0 keeps all.
    pub top_k: usize,
    /// Nucleus mass.
    pub top_p: f32,
    /// Drop tokens less likely than this share of the most likely one when sampling; 0 keeps all.
    pub min_p: f32,
    /// The seed of candidate 0.
    pub seed: u64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            samples: 1,
            repair: false,
            constrain: true,
            max_new_tokens: 768,
            temperature: None,
            top_k: 0,
            top_p: 0.9,
            min_p: 0.0,
            seed: 0,
        }
    }
}

impl Settings {
    /// The temperature candidates are drawn at; `None` is greedy.
    pub fn temperature(&self) -> Option<f32> {
        match self.temperature {
            Some(t) if t <= 0.0 => None,
            Some(t) => Some(t),
            None if self.samples > 1 => Some(DEFAULT_SAMPLING_TEMPERATURE),
            None => None,
        }
    }

    /// The sampling of candidate `index`.
    pub fn sampling(&self, index: usize) -> Sampling {
        match self.temperature() {
            Some(temperature) => Sampling::Sample(SampleParams {
                temperature,
                top_k: self.top_k,
                top_p: self.top_p,
                min_p: self.min_p,
                seed: self.seed.wrapping_add(index as u64),
            }),
            None => Sampling::Greedy,
        }
    }

    fn check(&self) -> Result<()> {
        if self.samples == 0 || self.samples > MAX_SAMPLES {
            return Err(PlanError::BadRequest(format!(
                "samples must be between 1 and {MAX_SAMPLES}, not {}",
                self.samples
            )));
        }
        if self.max_new_tokens == 0 {
            return Err(PlanError::BadRequest("max_new_tokens must be at least 1".into()));
        }
        SampleParams::check_ranges(self.temperature, self.top_p, self.min_p)
            .map_err(|e| PlanError::BadRequest(e.to_string()))
    }
}

/// One planning request.
#[derive(Debug, Clone)]
pub struct PlanRequest {
    /// The prompt and its lists.
    pub prompt: PromptSpec,
    /// The scene image, for models that take one.
    pub image: Option<RgbImage>,
    /// How candidates are drawn.
    pub settings: Settings,
}

/// Progress of [`Planner::plan`], for progress bars and streaming.
#[derive(Debug)]
pub enum Event<'a> {
    /// Candidate `index` starts (`repair`: it answers the repair prompt).
    Started {
        /// The candidate.
        index: usize,
        /// Whether it is the repair.
        repair: bool,
    },
    /// Candidate `index` has `count` tokens, the last being `token`.
    Token {
        /// The candidate.
        index: usize,
        /// Tokens so far.
        count: usize,
        /// The newest token.
        token: u32,
    },
    /// Candidate `index` was verified.
    Verified {
        /// The candidate.
        index: usize,
        /// Its final text (after a grammar completion cut at the token budget, so it may end
        /// differently from the streamed tokens).
        raw: &'a str,
        /// Its verdict.
        verdict: &'a Verdict,
    },
}

/// One generated and verified answer.
#[derive(Debug, Clone)]
pub struct Candidate {
    /// Its position in draw order, from 0.
    pub index: usize,
    /// The candidate whose problems the repair prompt listed, for the repair.
    pub repair_of: Option<usize>,
    /// Sampling seed (`None`: greedy).
    pub seed: Option<u64>,
    /// Sampling temperature (`None`: greedy).
    pub temperature: Option<f32>,
    /// Whether the grammar constraint was on.
    pub constrained: bool,
    /// The answer text.
    pub raw: String,
    /// The extracted scene analysis.
    pub scene_analysis: Option<SceneAnalysis>,
    /// What verification found (the extracted tree included).
    pub verdict: Verdict,
    /// Generated token ids (grammar completion included).
    pub token_ids: Vec<u32>,
    /// Prompt tokens.
    pub prompt_tokens: usize,
    /// Why generation ended.
    pub stop_reason: StopReason,
    /// Seconds of prefill.
    pub prefill_s: f64,
    /// Seconds of decoding.
    pub decode_s: f64,
}

impl Candidate {
    /// The tree that was judged, when one was found.
    pub fn xml(&self) -> Option<&str> {
        self.verdict.xml.as_deref()
    }

    /// Whether it passes verification.
    pub fn passes(&self) -> bool {
        self.verdict.passes()
    }

    /// Its score.
    pub fn score(&self) -> Score {
        self.verdict.score()
    }

    /// Decoded tokens per second (the first comes from the prefill).
    pub fn decode_tokens_per_s(&self) -> f64 {
        self.token_ids.len().saturating_sub(1) as f64 / self.decode_s.max(1e-9)
    }

    /// The JSON report of this candidate that `bt-gen --json` and the server's `/v1/bt` print.
    pub fn report(&self) -> serde_json::Value {
        serde_json::json!({
            "index": self.index,
            "repair_of": self.repair_of,
            "seed": self.seed,
            "temperature": self.temperature,
            "constrained": self.constrained,
            "passes": self.passes(),
            "summary": self.verdict.summary(),
            "score": self.score(),
            "verdict": self.verdict,
            "xml": self.xml(),
            "tokens": self.token_ids.len(),
            "stop_reason": self.stop_reason,
            "prefill_s": self.prefill_s,
            "decode_s": self.decode_s,
        })
    }
}

/// What [`Planner::plan`] produced: every candidate and the chosen one.
#[derive(Debug, Clone)]
pub struct PlanOutcome {
    /// All candidates in draw order.
    pub candidates: Vec<Candidate>,
    /// The chosen candidate's index.
    pub chosen: usize,
    /// Why it was chosen.
    pub reason: ChoiceReason,
}

impl PlanOutcome {
    /// The chosen candidate.
    pub fn chosen(&self) -> &Candidate {
        &self.candidates[self.chosen]
    }

    /// The answer `bt-gen --json` and `/v1/bt` print: the chosen candidate (scene analysis, tree,
    /// text, tokens, timings, validation in bt-validate's JSON shape, unlisted objects) and the
    /// verification of every candidate. `scene` names the dry-run scene; `load_s` is the model's
    /// load time, when the caller measured it.
    pub fn report(&self, scene: Option<&str>, load_s: Option<f64>) -> serde_json::Value {
        let chosen = self.chosen();
        serde_json::json!({
            "scene_analysis": chosen.scene_analysis,
            "xml": chosen.xml(),
            "raw": chosen.raw,
            "token_ids": chosen.token_ids,
            "prompt_tokens": chosen.prompt_tokens,
            "stop_reason": chosen.stop_reason,
            "constrained": chosen.constrained,
            "timings": {
                "load_s": load_s,
                "prefill_s": chosen.prefill_s,
                "decode_s": chosen.decode_s,
                "decode_tokens_per_s": chosen.decode_tokens_per_s(),
            },
            "validation": chosen.verdict.validation,
            "unlisted_objects": chosen.verdict.unlisted_objects,
            "verification": {
                "scene": scene,
                "passes": chosen.passes(),
                "chosen": self.chosen,
                "reason": self.reason,
                "explanation": self.explanation(),
                "candidates": self.candidates.iter().map(Candidate::report).collect::<Vec<_>>(),
            },
        })
    }

    /// Why the chosen candidate was chosen, in words.
    pub fn explanation(&self) -> String {
        let chosen = self.chosen();
        match self.reason {
            ChoiceReason::FirstPassing => format!("candidate {} is the first that passes verification", chosen.index),
            ChoiceReason::BestScore => format!(
                "no candidate passes; candidate {} scores best (valid > conformant > dry run loads > completes > fewer failed steps)",
                chosen.index
            ),
        }
    }
}

/// A model with its constraint factory (built on first use, once per model).
pub struct Planner {
    model: ChatModel,
    factory: OnceLock<Arc<ConstraintFactory>>,
}

/// The second-turn prompt of a repair: the problems of the previous answer, one per line.
pub fn repair_text(problems: &[String]) -> String {
    let mut text = String::from("Your previous answer has these problems:\n");
    for p in problems {
        text.push_str("- ");
        text.push_str(p);
        text.push('\n');
    }
    text.push_str(
        "Write the complete answer again in the same format (scene_analysis, Plan:, the XML tree), fixing every \
         problem. Use only the allowed actions and the available objects, and make sure each action's \
         preconditions hold when it runs (navigate to an object before manipulating it, open a closed container \
         before taking from or placing into it).",
    );
    text
}

impl Planner {
    /// A planner over `model`.
    pub fn new(model: ChatModel) -> Self {
        Planner { model, factory: OnceLock::new() }
    }

    /// The model.
    pub fn model(&self) -> &ChatModel {
        &self.model
    }

    fn factory(&self) -> Result<Arc<ConstraintFactory>> {
        if let Some(factory) = self.factory.get() {
            return Ok(Arc::clone(factory));
        }
        let model = &self.model;
        let vocabulary =
            Vocabulary::new(model.tokenizer.inner(), &model.stop_tokens, Some(model.network.vocab_size()))?;
        let factory = ConstraintFactory::new(vocabulary, Registry::pal_v1())?;
        Ok(Arc::clone(self.factory.get_or_init(|| factory)))
    }

    /// Draws, verifies, repairs and chooses (see the [module docs](self)). `on_event` sees the
    /// progress; returning `Break` from a token event cancels the request ([`PlanError::Cancelled`]).
    pub fn plan(
        &self,
        request: &PlanRequest,
        verifier: &Verifier,
        on_event: &mut dyn FnMut(Event<'_>) -> ControlFlow<()>,
    ) -> Result<PlanOutcome> {
        let settings = &request.settings;
        settings.check()?;
        if request.image.is_some() && !self.model.takes_images() {
            return Err(PlanError::BadRequest(format!(
                "the model is text-only ({}): it takes no image",
                self.model.kind
            )));
        }
        let mut content = vec![ContentPart::Text(request.prompt.user_text.clone())];
        if request.image.is_some() {
            content.push(ContentPart::Image);
        }
        let first_turn = vec![ChatMessage { role: "user".into(), content }];
        let mut candidates: Vec<Candidate> = Vec::new();
        for index in 0..settings.samples {
            let candidate = self.candidate(request, verifier, first_turn.clone(), index, None, on_event)?;
            let passes = candidate.passes();
            candidates.push(candidate);
            if passes {
                break;
            }
        }
        if settings.repair && !request.prompt.is_raw() && !candidates.iter().any(Candidate::passes) {
            let verdicts: Vec<&Verdict> = candidates.iter().map(|c| &c.verdict).collect();
            if let Some((best, _)) = choose(&verdicts) {
                let mut messages = first_turn;
                messages.push(ChatMessage {
                    role: "assistant".into(),
                    content: vec![ContentPart::Text(candidates[best].raw.clone())],
                });
                let problems = candidates[best].verdict.problems();
                messages.push(ChatMessage {
                    role: "user".into(),
                    content: vec![ContentPart::Text(repair_text(&problems))],
                });
                let index = candidates.len().max(settings.samples);
                candidates.push(self.candidate(request, verifier, messages, index, Some(best), on_event)?);
            }
        }
        let verdicts: Vec<&Verdict> = candidates.iter().map(|c| &c.verdict).collect();
        let (chosen, reason) =
            choose(&verdicts).ok_or_else(|| PlanError::BadRequest("no candidate was drawn".into()))?;
        Ok(PlanOutcome { candidates, chosen, reason })
    }

    fn candidate(
        &self,
        request: &PlanRequest,
        verifier: &Verifier,
        messages: Vec<ChatMessage>,
        index: usize,
        repair_of: Option<usize>,
        on_event: &mut dyn FnMut(Event<'_>) -> ControlFlow<()>,
    ) -> Result<Candidate> {
        let settings = &request.settings;
        if on_event(Event::Started { index, repair: repair_of.is_some() }).is_break() {
            return Err(PlanError::Cancelled);
        }
        let sampling = settings.sampling(index);
        let spec = if settings.constrain { constraint_spec(&request.prompt) } else { None };
        let mut constraint = match &spec {
            Some(spec) => Some(Constrained(self.factory()?.constraint(spec)?)),
            None => None,
        };
        let chat = ChatRequest {
            messages,
            image: request.image.clone(),
            max_new_tokens: settings.max_new_tokens,
            sampling: sampling.clone(),
        };
        let mut count = 0usize;
        let filter = constraint.as_mut().map(|c| c as &mut dyn LogitsFilter);
        let mut output = self.model.chat(&chat, filter, |token| {
            count += 1;
            on_event(Event::Token { index, count, token })
        })?;
        if output.generation.stop_reason == StopReason::Cancelled {
            return Err(PlanError::Cancelled);
        }
        if let Some(c) = constraint.as_mut() {
            let tokens = &mut output.generation.tokens;
            if let Some(finish) = c.complete(tokens.len(), settings.max_new_tokens)? {
                let stops = &self.model.stop_tokens;
                tokens.truncate(tokens.len() - finish.rollback);
                tokens.extend(finish.tokens.iter().filter(|t| !stops.contains(t)));
                output.text = self.model.tokenizer.decode(tokens, true)?;
            }
        }
        let raw = output.text.trim().to_owned();
        let verdict = verifier.verify(&raw);
        if on_event(Event::Verified { index, raw: &raw, verdict: &verdict }).is_break() {
            return Err(PlanError::Cancelled);
        }
        let (seed, temperature) = match sampling {
            Sampling::Sample(ref p) => (Some(p.seed), Some(p.temperature)),
            Sampling::Greedy => (None, None),
        };
        let generation = output.generation;
        Ok(Candidate {
            index,
            repair_of,
            seed,
            temperature,
            constrained: constraint.is_some(),
            scene_analysis: extract_scene_analysis(&raw).ok(),
            verdict,
            raw,
            token_ids: generation.tokens,
            prompt_tokens: generation.prompt_tokens,
            stop_reason: generation.stop_reason,
            prefill_s: secs(generation.prefill_time),
            decode_s: secs(generation.decode_time),
        })
    }
}

fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}
