//! The bytes of every token of a Hugging Face tokenizer, as llguidance needs them.
//!
//! Two families are supported, told apart by the tokenizer's decoder:
//! * byte-level BPE (GPT-2, SmolLM2, Qwen): token text is written in the GPT-2 byte alphabet
//!   (`Ġ` for a space, `Ċ` for a newline) and maps back one character per byte;
//! * SentencePiece-style (Gemma, Llama 2): `▁` (or the decoder's replacement character) stands
//!   for a space, and byte-fallback tokens `<0xNN>` are the single byte `NN`.
//!
//! Special tokens (and added tokens written `<…>`, such as image placeholders) are marked so
//! that no grammar text can match them; the end-of-sequence tokens are the caller's choice.

use crate::error::{ConstrainError, Result};
use llguidance::toktrie::{TokEnv, TokRxInfo, TokTrie, TokenId, TokenizerEnv};
use serde_json::Value;
use std::sync::Arc;
use tokenizers::Tokenizer;

/// How token text maps to bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Alphabet {
    /// GPT-2's byte-to-character table.
    ByteLevel,
    /// Text with `space` for a space, `<0xNN>` tokens for raw bytes.
    SentencePiece { space: char },
}

/// A tokenizer's vocabulary for constrained decoding: built once per model and shared (it is
/// cheap to clone and safe to use from several threads).
#[derive(Clone)]
pub struct Vocabulary {
    env: TokEnv,
}

impl std::fmt::Debug for Vocabulary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Vocabulary").field("size", &self.size()).finish()
    }
}

impl Vocabulary {
    /// The vocabulary of `tokenizer`, with `eos` as the tokens that end a generation and
    /// `logits_len` (the model's output width, at least the tokenizer's size) as its size:
    /// ids past the tokenizer's own are never allowed.
    pub fn new(tokenizer: &Tokenizer, eos: &[u32], logits_len: Option<usize>) -> Result<Self> {
        let json = tokenizer.to_string(false).map_err(|e| ConstrainError::Tokenizer(e.to_string()))?;
        let json: Value = serde_json::from_str(&json).map_err(|e| ConstrainError::Tokenizer(e.to_string()))?;
        let alphabet = alphabet(&json["decoder"])?;
        let own = tokenizer.get_vocab_size(true);
        let size = logits_len.unwrap_or(own);
        if size < own {
            return Err(ConstrainError::LogitsTooShort { logits: size, vocab: own });
        }
        let (&first, _) = eos.split_first().ok_or(ConstrainError::NoEos)?;
        if let Some(&token) = eos.iter().find(|&&t| t as usize >= size) {
            return Err(ConstrainError::EosOutOfRange { token, vocab: size });
        }
        let words = token_bytes(tokenizer, alphabet, size)?;
        let info = TokRxInfo::new(size as u32, first);
        let trie = TokTrie::from(&info, &words).with_eos_tokens(eos);
        let encoder = literal_encoder(json)?;
        Ok(Self { env: Arc::new(Env { trie, encoder }) })
    }

    /// The number of token ids (the logits length).
    pub fn size(&self) -> usize {
        self.env.tok_trie().vocab_size()
    }

    /// The bytes token `id` stands for (special tokens start with 0xFF); `None` past the end.
    pub fn token_bytes(&self, id: u32) -> Option<&[u8]> {
        ((id as usize) < self.size()).then(|| self.env.tok_trie().token(id))
    }

    /// Tokens of `text` as the model would write it.
    pub fn tokenize(&self, text: &str) -> Vec<u32> {
        self.env.tokenize(text)
    }

    /// `tokens` as text (special tokens left out).
    pub fn decode(&self, tokens: &[u32]) -> String {
        self.env.tok_trie().decode_str(tokens)
    }

    pub(crate) fn env(&self) -> &TokEnv {
        &self.env
    }
}

struct Env {
    trie: TokTrie,
    encoder: Tokenizer,
}

impl TokenizerEnv for Env {
    fn tok_trie(&self) -> &TokTrie {
        &self.trie
    }

    fn tokenize_bytes(&self, bytes: &[u8]) -> Vec<TokenId> {
        let (text, rest) = match std::str::from_utf8(bytes) {
            Ok(text) => (text, &[][..]),
            Err(e) => (std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default(), &bytes[e.valid_up_to()..]),
        };
        let mut tokens = match self.encoder.encode_fast(text, false) {
            Ok(encoding) => encoding.get_ids().to_vec(),
            Err(_) => self.trie.greedy_tokenize(text.as_bytes()),
        };
        tokens.extend(self.trie.greedy_tokenize(rest));
        tokens
    }
}

fn alphabet(decoder: &Value) -> Result<Alphabet> {
    let mut byte_level = false;
    let mut space = None;
    let mut visit = |d: &Value| match d["type"].as_str() {
        Some("ByteLevel") => byte_level = true,
        Some("Metaspace") => space = d["replacement"].as_str().and_then(|s| s.chars().next()),
        Some("Replace") if d["content"] == " " => {
            space = d["pattern"]["String"].as_str().and_then(|s| s.chars().next())
        }
        _ => {}
    };
    match decoder["decoders"].as_array() {
        Some(list) => list.iter().for_each(&mut visit),
        None => visit(decoder),
    }
    match (byte_level, space) {
        (true, _) => Ok(Alphabet::ByteLevel),
        (false, Some(space)) => Ok(Alphabet::SentencePiece { space }),
        (false, None) => Err(ConstrainError::Tokenizer(format!(
            "decoder {} is neither byte-level nor SentencePiece-style (Metaspace or Replace '▁' → ' ')",
            decoder["type"].as_str().unwrap_or("(none)")
        ))),
    }
}

/// The bytes of ids `0..size`; ids the tokenizer lacks become unmatchable special tokens.
fn token_bytes(tokenizer: &Tokenizer, alphabet: Alphabet, size: usize) -> Result<Vec<Vec<u8>>> {
    let added = tokenizer.get_added_tokens_decoder();
    let gpt2 = gpt2_bytes();
    (0..size as u32)
        .map(|id| {
            let special = |name: &str| [&[TokTrie::SPECIAL_TOKEN_MARKER][..], name.as_bytes()].concat();
            if let Some(token) = added.get(&id) {
                let marked = token.special || (token.content.starts_with('<') && token.content.ends_with('>'));
                return Ok(if marked { special(&token.content) } else { token.content.as_bytes().to_vec() });
            }
            let Some(text) = tokenizer.id_to_token(id) else {
                return Ok(special(&format!("<[{id}]>")));
            };
            match alphabet {
                Alphabet::ByteLevel => text
                    .chars()
                    .map(|c| {
                        gpt2.get(c as usize).copied().flatten().ok_or_else(|| {
                            ConstrainError::Tokenizer(format!(
                                "token {id} {text:?}: {c:?} is not a GPT-2 byte character"
                            ))
                        })
                    })
                    .collect(),
                Alphabet::SentencePiece { space } => Ok(match fallback_byte(&text) {
                    Some(byte) => vec![byte],
                    None => text.replace(space, " ").into_bytes(),
                }),
            }
        })
        .collect()
}

/// `<0xNN>` → `NN`.
fn fallback_byte(text: &str) -> Option<u8> {
    let hex = text.strip_prefix("<0x")?.strip_suffix('>')?;
    (hex.len() == 2).then(|| u8::from_str_radix(hex, 16).ok()).flatten()
}

/// GPT-2's table, indexed by character: printable Latin-1 bytes stand for themselves, the other
/// 68 bytes are shifted to U+0100 onwards in byte order.
fn gpt2_bytes() -> Vec<Option<u8>> {
    let mut table = vec![None; 0x100 + 68];
    let mut shifted = 0x100;
    for byte in 0..=255u8 {
        let c = if matches!(byte, b'!'..=b'~' | 0xA1..=0xAC | 0xAE..=0xFF) {
            usize::from(byte)
        } else {
            shifted += 1;
            shifted - 1
        };
        table[c] = Some(byte);
    }
    table
}

/// A copy of the tokenizer that encodes text literally: no space prepended by a normalizer,
/// a Metaspace or a ByteLevel pre-tokenizer, as the text continues an answer.
fn literal_encoder(mut json: Value) -> Result<Tokenizer> {
    if let Some(normalizer) = json.get_mut("normalizer") {
        drop_prepend(normalizer);
    }
    if let Some(pre) = json.get_mut("pre_tokenizer") {
        no_prefix_space(pre);
    }
    let text = json.to_string();
    text.parse::<Tokenizer>().map_err(|e| ConstrainError::Tokenizer(e.to_string()))
}

fn drop_prepend(normalizer: &mut Value) {
    if normalizer["type"] == "Prepend" {
        *normalizer = Value::Null;
    } else if let Some(list) = normalizer.get_mut("normalizers").and_then(Value::as_array_mut) {
        list.retain(|n| n["type"] != "Prepend");
    }
}

fn no_prefix_space(pre: &mut Value) {
    match pre["type"].as_str() {
        Some("Metaspace") => pre["prepend_scheme"] = "never".into(),
        Some("ByteLevel") => pre["add_prefix_space"] = false.into(),
        Some("Sequence") => {
            if let Some(list) = pre.get_mut("pretokenizers").and_then(Value::as_array_mut) {
                list.iter_mut().for_each(no_prefix_space);
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tokenizer(decoder: &str, normalizer: &str, vocab: &str, merges: &str, byte_fallback: bool) -> Tokenizer {
        let added = r#"[{"id":0,"content":"</s>","single_word":false,"lstrip":false,"rstrip":false,"normalized":false,"special":true}]"#;
        let json = format!(
            r#"{{"version":"1.0","truncation":null,"padding":null,"added_tokens":{added},"normalizer":{normalizer},"pre_tokenizer":null,"post_processor":null,"decoder":{decoder},
            "model":{{"type":"BPE","dropout":null,"unk_token":null,"continuing_subword_prefix":null,"end_of_word_suffix":null,"fuse_unk":false,"byte_fallback":{byte_fallback},"ignore_merges":false,"vocab":{vocab},"merges":{merges}}}}}"#
        );
        json.parse().unwrap()
    }

    #[test]
    fn byte_level_tokens_map_through_the_gpt2_alphabet() {
        let decoder = r#"{"type":"ByteLevel","add_prefix_space":true,"trim_offsets":true,"use_regex":true}"#;
        let vocab = r#"{"</s>":0,"a":1,"Ġ":2,"Ċ":3,"Ġa":4,"Ã":5,"©":6,"Ã©":7}"#;
        let t = tokenizer(decoder, "null", vocab, r#"[["Ġ","a"],["Ã","©"]]"#, false);
        let v = Vocabulary::new(&t, &[0], Some(10)).unwrap();
        assert_eq!(v.size(), 10);
        assert_eq!(v.token_bytes(4), Some(&b" a"[..]));
        assert_eq!(v.token_bytes(3), Some(&b"\n"[..]));
        assert_eq!(v.token_bytes(7), Some("é".as_bytes()));
        assert_eq!(v.token_bytes(0).unwrap()[0], TokTrie::SPECIAL_TOKEN_MARKER);
        assert_eq!(v.token_bytes(9).unwrap()[0], TokTrie::SPECIAL_TOKEN_MARKER, "padding ids are unmatchable");
        assert_eq!(v.token_bytes(10), None);
    }

    #[test]
    fn sentencepiece_tokens_map_spaces_and_byte_fallback() {
        let decoder = r#"{"type":"Sequence","decoders":[{"type":"Replace","pattern":{"String":"▁"},"content":" "},{"type":"ByteFallback"},{"type":"Fuse"},{"type":"Strip","content":" ","start":1,"stop":0}]}"#;
        let normalizer = r#"{"type":"Sequence","normalizers":[{"type":"Prepend","prepend":"▁"},{"type":"Replace","pattern":{"String":" "},"content":"▁"}]}"#;
        let vocab = r#"{"</s>":0,"▁":1,"a":2,"▁a":3,"<0x0A>":4,"<0xC3>":5,"<0xA9>":6}"#;
        let t = tokenizer(decoder, normalizer, vocab, r#"[["▁","a"]]"#, true);
        let v = Vocabulary::new(&t, &[0], None).unwrap();
        assert_eq!(v.token_bytes(3), Some(&b" a"[..]));
        assert_eq!(v.token_bytes(4), Some(&b"\n"[..]));
        assert_eq!(v.tokenize("a a"), [2, 3], "no space is prepended to a continuation");
        assert_eq!(v.tokenize("a\né"), [2, 4, 5, 6]);
        assert_eq!(v.decode(&[2, 3, 4, 5, 6]), "a a\né");
    }

    #[test]
    fn unusable_tokenizers_and_token_ids_are_refused() {
        let vocab = r#"{"</s>":0,"a":1}"#;
        let wordpiece =
            tokenizer(r###"{"type":"WordPiece","prefix":"##","cleanup":true}"###, "null", vocab, "[]", false);
        let err = Vocabulary::new(&wordpiece, &[0], None).unwrap_err();
        assert!(err.to_string().contains("decoder WordPiece is neither byte-level"), "{err}");
        let byte_level = tokenizer(
            r#"{"type":"ByteLevel","add_prefix_space":true,"trim_offsets":true,"use_regex":true}"#,
            "null",
            vocab,
            "[]",
            false,
        );
        assert_eq!(Vocabulary::new(&byte_level, &[], None).unwrap_err(), ConstrainError::NoEos);
        assert_eq!(
            Vocabulary::new(&byte_level, &[2], None).unwrap_err(),
            ConstrainError::EosOutOfRange { token: 2, vocab: 2 }
        );
        assert_eq!(
            Vocabulary::new(&byte_level, &[0], Some(1)).unwrap_err(),
            ConstrainError::LogitsTooShort { logits: 1, vocab: 2 }
        );
    }
}
