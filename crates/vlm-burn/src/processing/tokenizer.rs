//! A `tokenizers` tokenizer, from `tokenizer.json` or rebuilt from GGUF metadata.

use std::path::Path;

use tokenizers::decoders::byte_level::ByteLevel as ByteLevelDecoder;
use tokenizers::models::bpe::{BPE, Vocab};
use tokenizers::pre_tokenizers::byte_level::ByteLevel;
use tokenizers::{AddedToken, Tokenizer};

use crate::error::{Result, VlmError};
use crate::loading::gguf::{GgufFile, GgufValue};

/// Text ↔ token ids.
#[derive(Clone)]
pub struct TextTokenizer {
    inner: Tokenizer,
}

impl std::fmt::Debug for TextTokenizer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "TextTokenizer({} tokens)", self.vocab_size())
    }
}

/// GGUF token types that are matched as whole special tokens (CONTROL, USER_DEFINED).
const SPECIAL_TOKEN_TYPES: [u64; 2] = [3, 4];

impl TextTokenizer {
    /// Wraps a `tokenizers` tokenizer.
    pub fn new(inner: Tokenizer) -> Self {
        TextTokenizer { inner }
    }

    /// Reads a Hugging Face `tokenizer.json`.
    pub fn from_file(path: &Path) -> Result<Self> {
        let inner = Tokenizer::from_file(path).map_err(|e| VlmError::Tokenizer(format!("{}: {e}", path.display())))?;
        Ok(TextTokenizer { inner })
    }

    /// Rebuilds the byte-level BPE tokenizer a GGUF file embeds (`tokenizer.ggml.model = gpt2`),
    /// the way transformers' GGUF loader does.
    pub fn from_gguf(file: &GgufFile) -> Result<Self> {
        let err = |m: String| VlmError::Tokenizer(format!("{}: {m}", file.path().display()));
        let model = file.get("tokenizer.ggml.model")?.as_str().unwrap_or_default();
        if model != "gpt2" {
            return Err(err(format!("GGUF tokenizer model `{model}` is not supported (only `gpt2` byte-level BPE)")));
        }
        let tokens = file.get_strings("tokenizer.ggml.tokens")?;
        let merges: Vec<(String, String)> = file
            .get_strings("tokenizer.ggml.merges")?
            .into_iter()
            .map(|m| {
                m.split_once(' ')
                    .map(|(a, b)| (a.to_string(), b.to_string()))
                    .ok_or_else(|| err(format!("bad merge `{m}`")))
            })
            .collect::<Result<_>>()?;
        // A token listed twice keeps one id only: the vocabulary would count fewer tokens than
        // the ids it produces, and the size check against the model's embedding would pass wrongly.
        let mut vocab = Vocab::with_capacity(tokens.len());
        for (id, token) in tokens.iter().enumerate() {
            if let Some(first) = vocab.insert(token.to_string(), id as u32) {
                return Err(err(format!("token `{token}` is listed twice (ids {first} and {id})")));
            }
        }
        let bpe = BPE::builder().vocab_and_merges(vocab, merges).build().map_err(|e| err(e.to_string()))?;
        let mut inner = Tokenizer::new(bpe);
        inner.with_pre_tokenizer(Some(ByteLevel::new(false, true, true)));
        inner.with_decoder(Some(ByteLevelDecoder::default()));
        let types = file.get("tokenizer.ggml.token_type").ok().and_then(GgufValue::as_array);
        if let Some(types) = types {
            let special: Vec<AddedToken> = types
                .iter()
                .zip(&tokens)
                .filter(|(t, _)| t.as_u64().is_some_and(|t| SPECIAL_TOKEN_TYPES.contains(&t)))
                .map(|(_, tok)| AddedToken::from(tok.to_string(), true))
                .collect();
            inner.add_special_tokens(&special);
        }
        Ok(TextTokenizer { inner })
    }

    /// Token ids of `text`; special-token strings in it map to their ids. `add_special` adds
    /// what the tokenizer's post-processor adds (e.g. Gemma's `<bos>`).
    pub fn encode(&self, text: &str, add_special: bool) -> Result<Vec<u32>> {
        let enc = self.inner.encode(text, add_special).map_err(|e| VlmError::Tokenizer(e.to_string()))?;
        Ok(enc.get_ids().to_vec())
    }

    /// Text of `ids`.
    pub fn decode(&self, ids: &[u32], skip_special: bool) -> Result<String> {
        self.inner.decode(ids, skip_special).map_err(|e| VlmError::Tokenizer(e.to_string()))
    }

    /// The id of a token string (special tokens included).
    pub fn token_id(&self, token: &str) -> Option<u32> {
        self.inner.token_to_id(token)
    }

    /// The id of a token the model needs, or an error naming it.
    pub fn require_token(&self, token: &str) -> Result<u32> {
        self.token_id(token).ok_or_else(|| VlmError::Tokenizer(format!("the tokenizer has no `{token}` token")))
    }

    /// Vocabulary size including added tokens.
    pub fn vocab_size(&self) -> usize {
        self.inner.get_vocab_size(true)
    }

    /// The wrapped `tokenizers` tokenizer (for grammar engines that need the vocabulary).
    pub fn inner(&self) -> &Tokenizer {
        &self.inner
    }
}
