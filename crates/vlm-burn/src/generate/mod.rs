//! Prefill + KV-cached decoding with stop tokens, a token budget, a streaming callback and an
//! optional logits filter (the hook grammar constraints use). One entry point, [`generate`],
//! serves text-only and image+text prompts: the model's [`CausalModel`] impl decides what the
//! prompt's images mean.

pub mod sampling;

use std::ops::{ControlFlow, Range};
use std::time::{Duration, Instant};

pub use sampling::{SampleParams, Sampler, Sampling, SamplingRangeError, argmax};

use crate::error::Result;

/// A model that continues a prompt one token at a time.
pub trait CausalModel {
    /// The prompt type (token ids plus whatever pixels the family takes).
    type Input;
    /// The per-generation state (KV cache, position bookkeeping).
    type State;
    /// Processes the prompt; returns the state and the logits of its last position.
    fn prefill(&self, input: &Self::Input) -> Result<(Self::State, Vec<f32>)>;
    /// Feeds one token; returns the logits of the next position.
    fn step(&self, token: u32, state: &mut Self::State) -> Result<Vec<f32>>;
    /// The logits of the prompt positions in `rows`, `[rows.len(), vocab]`, as one
    /// differentiable forward (teacher forcing, for losses and training). The whole sequence
    /// runs through the layers; only `rows` go through the output head, which on a
    /// 49k-token vocabulary is a large share of a training step's work.
    fn sequence_logits(&self, input: &Self::Input, rows: Range<usize>) -> Result<burn::tensor::Tensor<2>>;
    /// Tokens the prompt occupies (for the context check).
    fn prompt_len(&self, input: &Self::Input) -> usize;
    /// The longest sequence the model supports.
    fn context_len(&self) -> usize;
}

/// Edits logits before sampling and learns which token was chosen (grammar constraints).
pub trait LogitsFilter {
    /// Masks or reshapes the next-token logits in place.
    fn apply(&mut self, logits: &mut [f32]) -> Result<()>;
    /// Records the chosen token.
    fn commit(&mut self, token: u32) -> Result<()>;
    /// Whether the filter's language is complete (generation stops).
    fn is_finished(&self) -> bool;
}

/// Settings of one generation.
#[derive(Debug, Clone)]
pub struct GenerationConfig {
    /// Most tokens to generate.
    pub max_new_tokens: usize,
    /// How tokens are chosen.
    pub sampling: Sampling,
    /// Token ids that end generation (they are not part of the output).
    pub stop_tokens: Vec<u32>,
    /// Stop tokens are masked until this many tokens exist (transformers' `min_new_tokens`).
    pub min_new_tokens: usize,
}

impl GenerationConfig {
    /// Greedy decoding of at most `max_new_tokens`, stopping at `stop_tokens`.
    pub fn greedy(max_new_tokens: usize, stop_tokens: Vec<u32>) -> Self {
        GenerationConfig { max_new_tokens, sampling: Sampling::Greedy, stop_tokens, min_new_tokens: 0 }
    }
}

/// Why generation ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// A stop token was generated.
    StopToken,
    /// `max_new_tokens` was reached.
    MaxTokens,
    /// The logits filter's language was complete.
    FilterFinished,
    /// The streaming callback asked to stop.
    Cancelled,
}

/// The result of a generation.
#[derive(Debug, Clone)]
pub struct Generation {
    /// Generated ids, without the stop token.
    pub tokens: Vec<u32>,
    /// Why it ended.
    pub stop_reason: StopReason,
    /// Tokens in the prompt.
    pub prompt_tokens: usize,
    /// Time to process the prompt (up to the first token's logits).
    pub prefill_time: Duration,
    /// Time spent in decode steps.
    pub decode_time: Duration,
}

impl Generation {
    /// Prompt tokens per second.
    pub fn prefill_tokens_per_s(&self) -> f64 {
        self.prompt_tokens as f64 / self.prefill_time.as_secs_f64().max(1e-9)
    }
    /// Decoded tokens per second (the first token comes from the prefill, so it is not counted).
    pub fn decode_tokens_per_s(&self) -> f64 {
        self.tokens.len().saturating_sub(1) as f64 / self.decode_time.as_secs_f64().max(1e-9)
    }
}

/// Generates a continuation of `input`. `on_token` sees each token as it is chosen and may stop
/// the generation; `filter` (if any) edits the logits before each choice.
pub fn generate<M: CausalModel>(
    model: &M,
    input: &M::Input,
    config: &GenerationConfig,
    mut filter: Option<&mut dyn LogitsFilter>,
    mut on_token: impl FnMut(u32) -> ControlFlow<()>,
) -> Result<Generation> {
    let prompt_tokens = model.prompt_len(input);
    if prompt_tokens == 0 {
        return Err(crate::VlmError::Prompt("the prompt is empty (0 tokens): there is nothing to continue".into()));
    }
    let budget = model.context_len().saturating_sub(prompt_tokens);
    if budget == 0 {
        return Err(crate::VlmError::Prompt(format!(
            "the prompt has {prompt_tokens} tokens, the model's context is {}",
            model.context_len()
        )));
    }
    let max_new = config.max_new_tokens.min(budget);
    let start = Instant::now();
    let (mut state, mut logits) = model.prefill(input)?;
    let prefill_time = start.elapsed();
    let mut sampler = Sampler::new(config.sampling.clone());
    let mut tokens = Vec::new();
    let decode_start = Instant::now();
    let stop_reason = loop {
        if tokens.len() >= max_new {
            break StopReason::MaxTokens;
        }
        if let Some(f) = filter.as_deref_mut() {
            if f.is_finished() {
                break StopReason::FilterFinished;
            }
            f.apply(&mut logits)?;
        }
        if tokens.len() < config.min_new_tokens {
            for &t in &config.stop_tokens {
                if let Some(l) = logits.get_mut(t as usize) {
                    *l = f32::NEG_INFINITY;
                }
            }
        }
        let token = sampler.sample(&logits);
        if config.stop_tokens.contains(&token) {
            break StopReason::StopToken;
        }
        if let Some(f) = filter.as_deref_mut() {
            f.commit(token)?;
        }
        tokens.push(token);
        if on_token(token).is_break() {
            break StopReason::Cancelled;
        }
        if tokens.len() < max_new && !filter.as_deref().is_some_and(|f| f.is_finished()) {
            logits = model.step(token, &mut state)?;
        }
    };
    Ok(Generation { tokens, stop_reason, prompt_tokens, prefill_time, decode_time: decode_start.elapsed() })
}
