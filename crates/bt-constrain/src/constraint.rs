//! The per-step API a generation loop calls: the allowed-token mask, commit, and a forced
//! finish when the token budget runs out.

use crate::error::{ConstrainError, Result};
use crate::grammar;
use crate::spec::ConstraintSpec;
use crate::vocab::Vocabulary;
use bt_core::Registry;
use llguidance::api::TopLevelGrammar;
use llguidance::toktrie::SimpleVob;
use llguidance::{Matcher, ParserFactory};
use std::sync::Arc;

/// The most bytes [`TokenConstraint::finish`] appends before giving up.
pub const MAX_FINISH_BYTES: usize = 16 * 1024;

/// What is shared by every generation of one model: the vocabulary, the primitive registry and
/// the grammar engine's token tables. Build it once (it costs a pass over the vocabulary) and
/// share the `Arc` across requests and threads.
pub struct ConstraintFactory {
    vocabulary: Vocabulary,
    registry: Registry,
    parsers: ParserFactory,
}

impl std::fmt::Debug for ConstraintFactory {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ConstraintFactory").field("vocabulary", &self.vocabulary).finish_non_exhaustive()
    }
}

impl ConstraintFactory {
    /// A factory for `vocabulary`, checking specs against `registry`.
    pub fn new(vocabulary: Vocabulary, registry: Registry) -> Result<Arc<Self>> {
        let mut parsers = ParserFactory::new_simple(vocabulary.env()).map_err(engine)?;
        parsers.quiet();
        Ok(Arc::new(Self { vocabulary, registry, parsers }))
    }

    /// The vocabulary masks are computed over.
    pub fn vocabulary(&self) -> &Vocabulary {
        &self.vocabulary
    }

    /// Checks `spec`, builds its grammar and compiles it; the result starts any number of
    /// generations.
    pub fn compile(self: &Arc<Self>, spec: &ConstraintSpec) -> Result<CompiledConstraint> {
        let lark = grammar::lark(spec, &self.registry)?;
        let parser = self.parsers.create_parser(TopLevelGrammar::from_lark(lark.clone())).map_err(engine)?;
        let matcher = Matcher::new(Ok(parser));
        if let Some(error) = matcher.get_error() {
            return Err(ConstrainError::Engine(error));
        }
        let closing = grammar::closing_texts(spec, &self.registry).into();
        Ok(CompiledConstraint { vocabulary: self.vocabulary.clone(), matcher, closing, lark })
    }

    /// [`Self::compile`], then [`CompiledConstraint::start`].
    pub fn constraint(self: &Arc<Self>, spec: &ConstraintSpec) -> Result<TokenConstraint> {
        Ok(self.compile(spec)?.start())
    }
}

/// A compiled spec, ready to start generations.
pub struct CompiledConstraint {
    vocabulary: Vocabulary,
    matcher: Matcher,
    closing: Arc<[String]>,
    lark: String,
}

impl CompiledConstraint {
    /// The grammar text, for logs.
    pub fn grammar(&self) -> &str {
        &self.lark
    }

    /// A constraint at the start of the output.
    pub fn start(&self) -> TokenConstraint {
        TokenConstraint {
            vocabulary: self.vocabulary.clone(),
            matcher: self.matcher.clone(),
            closing: self.closing.clone(),
            mask: None,
            accepting: false,
        }
    }
}

/// How many trial completions [`TokenConstraint::finish_within`] tries before giving up.
const MAX_FINISH_TRIES: usize = 32;

/// A completion that fits the token budget: drop the output's last `rollback` tokens, then
/// append `tokens` (already committed, an end-of-sequence token last).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Finish {
    /// Tokens taken back from the end of the output.
    pub rollback: usize,
    /// The completion.
    pub tokens: Vec<u32>,
}

/// One generation's constraint. Each step: [`Self::apply`] (or [`Self::allowed_mask`]), sample,
/// [`Self::commit`]; stop when the sampled token is an end-of-sequence token (allowed only once
/// the output is complete) or call [`Self::finish`] when the token budget is spent.
pub struct TokenConstraint {
    vocabulary: Vocabulary,
    matcher: Matcher,
    closing: Arc<[String]>,
    mask: Option<SimpleVob>,
    accepting: bool,
}

impl TokenConstraint {
    /// The allowed tokens as a bitset: token `t` is allowed when bit `t % 32` of word `t / 32`
    /// is set. Once the output is complete only the end-of-sequence tokens are.
    pub fn allowed_mask(&mut self) -> Result<&[u32]> {
        Ok(self.mask()?.as_slice())
    }

    /// Whether `token` may come next.
    pub fn is_allowed(&mut self, token: u32) -> Result<bool> {
        let mask = self.mask()?;
        Ok((token as usize) < mask.len() && mask.is_allowed(token))
    }

    /// Sets the logits of disallowed tokens to `-inf`.
    pub fn apply(&mut self, logits: &mut [f32]) -> Result<()> {
        let expected = self.vocabulary.size();
        if logits.len() != expected {
            return Err(ConstrainError::LogitsLength { got: logits.len(), expected });
        }
        let mask = self.mask()?;
        for (chunk, &word) in logits.chunks_mut(32).zip(mask.as_slice()) {
            if word == u32::MAX {
                continue;
            }
            for (bit, logit) in chunk.iter_mut().enumerate() {
                if word >> bit & 1 == 0 {
                    *logit = f32::NEG_INFINITY;
                }
            }
        }
        Ok(())
    }

    /// Takes `token` as the next output token. A token the mask does not allow is refused and
    /// leaves the constraint as it was.
    pub fn commit(&mut self, token: u32) -> Result<()> {
        let allowed = match &self.mask {
            Some(mask) => (token as usize) < mask.len() && mask.is_allowed(token),
            None => (token as usize) < self.vocabulary.size() && self.accepts_tokens(&[token])?,
        };
        if !allowed {
            let text = String::from_utf8_lossy(self.vocabulary.token_bytes(token).unwrap_or_default()).into_owned();
            return Err(ConstrainError::TokenNotAllowed { token, text });
        }
        self.matcher.consume_token(token).map_err(engine)?;
        self.mask = None;
        self.accepting = self.matcher.is_accepting().map_err(engine)?;
        Ok(())
    }

    /// Whether the output so far is complete (an end-of-sequence token is allowed).
    pub fn is_accepting(&self) -> bool {
        self.accepting
    }

    /// Whether generation is over: an end-of-sequence token was committed.
    pub fn is_finished(&self) -> bool {
        self.matcher.is_stopped()
    }

    /// Completes the output without the model: commits and returns the tokens of a short
    /// completion (closing the open string, comment and elements, adding the least the grammar
    /// requires), then an end-of-sequence token. Empty when already finished.
    pub fn finish(&mut self) -> Result<Vec<u32>> {
        let mut appended = Vec::new();
        let mut bytes = 0;
        while !self.is_finished() {
            if self.accepting {
                let eos = self.vocabulary.env().tok_trie().eos_token();
                self.commit(eos)?;
                appended.push(eos);
                break;
            }
            let step = self.closing_bytes()?;
            bytes += step.len();
            if bytes > MAX_FINISH_BYTES {
                return Err(ConstrainError::CannotFinish(MAX_FINISH_BYTES));
            }
            for token in self.tokens_for(&step)? {
                self.commit(token)?;
                appended.push(token);
            }
        }
        Ok(appended)
    }

    /// Completes the output within a token budget: `generated` tokens were committed, and the
    /// output, completion included, may hold at most `budget` tokens (the end-of-sequence token
    /// not counted). When [`Self::finish`] from here would overrun, the last tokens are taken
    /// back until the completion fits; `None` when even the shortest complete answer does not
    /// (the constraint is then left as it was).
    pub fn finish_within(&mut self, generated: usize, budget: usize) -> Result<Option<Finish>> {
        let eos = self.vocabulary.env().tok_trie().eos_token();
        let mut rollback = 0;
        for _ in 0..MAX_FINISH_TRIES {
            let mut trial = self.fork();
            if rollback > 0 {
                trial.matcher.rollback(rollback).map_err(engine)?;
                trial.accepting = trial.matcher.is_accepting().map_err(engine)?;
            }
            let tokens = trial.finish()?;
            let total = generated - rollback + tokens.iter().filter(|&&t| t != eos).count();
            if total <= budget {
                *self = trial;
                return Ok(Some(Finish { rollback, tokens }));
            }
            rollback += total - budget;
            if rollback > generated {
                return Ok(None);
            }
        }
        Ok(None)
    }

    /// An independent copy of the grammar state.
    fn fork(&self) -> Self {
        TokenConstraint {
            vocabulary: self.vocabulary.clone(),
            matcher: self.matcher.deep_clone(),
            closing: self.closing.clone(),
            mask: None,
            accepting: self.accepting,
        }
    }

    fn mask(&mut self) -> Result<&SimpleVob> {
        if self.mask.is_none() {
            self.mask = Some(self.matcher.compute_mask_or_eos().map_err(engine)?);
        }
        Ok(self.mask.as_ref().expect("the mask was just computed"))
    }

    /// The next bytes toward the end: those the grammar forces, else the first closing text it
    /// accepts, else the first non-control byte it accepts (which completes a character that a
    /// token left unfinished).
    fn closing_bytes(&mut self) -> Result<Vec<u8>> {
        let forced = self.matcher.compute_ff_bytes();
        if !forced.is_empty() {
            return Ok(forced);
        }
        let closing = self.closing.clone();
        let texts = closing.iter().map(|t| t.as_bytes().to_vec()).chain((0x20..=0xff).map(|b| vec![b]));
        for text in texts {
            if self.accepts(&text)? {
                return Ok(text);
            }
        }
        Err(ConstrainError::CannotFinish(MAX_FINISH_BYTES))
    }

    fn accepts(&mut self, bytes: &[u8]) -> Result<bool> {
        let Some(tokens) = self.byte_tokens(bytes) else { return Ok(false) };
        self.accepts_tokens(&tokens)
    }

    /// Whether the grammar takes all of `tokens` next, without taking them.
    fn accepts_tokens(&mut self, tokens: &[u32]) -> Result<bool> {
        Ok(self.matcher.validate_tokens(tokens).map_err(engine)? == tokens.len())
    }

    /// The tokenizer's tokens for `bytes` when the grammar takes them, else one token per byte.
    fn tokens_for(&mut self, bytes: &[u8]) -> Result<Vec<u32>> {
        let tokens = self.vocabulary.env().tokenize_bytes(bytes);
        if self.accepts_tokens(&tokens)? {
            return Ok(tokens);
        }
        self.byte_tokens(bytes).ok_or(ConstrainError::CannotFinish(MAX_FINISH_BYTES))
    }

    fn byte_tokens(&self, bytes: &[u8]) -> Option<Vec<u32>> {
        let trie = self.vocabulary.env().tok_trie();
        bytes.iter().map(|&b| trie.token_id(&[b])).collect()
    }
}

fn engine(error: impl std::fmt::Display) -> ConstrainError {
    ConstrainError::Engine(error.to_string())
}
