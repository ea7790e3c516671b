//! Tokenizers and data shared by the integration tests.
#![allow(dead_code)] // each test binary uses a part

use bt_core::PrimitiveLibrary;
use serde_json::Value;
use std::path::PathBuf;
use tokenizers::models::bpe::{BPE, BpeTrainerBuilder};
use tokenizers::normalizers::Replace;
use tokenizers::pre_tokenizers::byte_level::ByteLevel;
use tokenizers::{AddedToken, Tokenizer};

/// The end-of-sequence token of the tokenizers built here (added first, so id 0).
pub const EOS: &str = "<|endoftext|>";

/// The records of the reference data file `name` (JSONL): `data/reference/<name>`, or
/// `$MMBT_REFERENCE_DATA/<name>` when that variable names another copy.
pub fn reference_records(name: &str) -> Vec<Value> {
    let path = std::env::var_os("MMBT_REFERENCE_DATA")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/reference"), PathBuf::from)
        .join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines().map(|l| serde_json::from_str(l).expect("one JSON record per line")).collect()
}

/// The records of the teacher corpus.
pub fn teacher_corpus() -> Vec<Value> {
    reference_records("teacher_corpus.jsonl")
}

/// A record's assistant text: scene analysis, `Plan:`, tree (the training format).
pub fn assistant_text(record: &Value) -> String {
    let analysis = record["scene_analysis"].as_str().expect("scene_analysis").trim();
    let xml = record["conformance_xml"].as_str().expect("conformance_xml").trim();
    format!("{analysis}\nPlan:\n{xml}")
}

/// A paper-split record's answer: scene analysis, `Plan:`, tree, as its training text joins them.
pub fn paper_answer(record: &Value) -> String {
    let analysis = record["scene_analysis"].as_str().expect("scene_analysis").trim();
    let xml = record["xml"].as_str().expect("xml").trim();
    format!("{analysis}\nPlan:\n{xml}")
}

/// Texts in the output format naming every PAL v1 primitive, to train test tokenizers on.
pub fn sample_texts() -> Vec<String> {
    let pal = PrimitiveLibrary::pal_v1();
    pal.primitives
        .keys()
        .map(|id| {
            format!(
                "scene_analysis:\n  target: \"red_cup\"\n  destination: \"table\"\n  expanded_instruction: \"Use {id} on the red cup, then put it on the table.\"\n  scene_context: \"A red cup stands on the table; nothing is held.\"\n  expected_sequence: \"Move to the cup, act on it, and finish.\"\nPlan:\n<root main_tree_to_execute=\"MainTree\">\n  <BehaviorTree ID=\"MainTree\">\n    <Sequence>\n      <!-- {id} red_cup -->\n      <Action ID=\"{id}\" obj=\"red_cup\"/>\n      <RetryUntilSuccessful num_attempts=\"3\">\n        <Timeout msec=\"15000\">\n          <Action ID=\"RELEASE\" />\n        </Timeout>\n      </RetryUntilSuccessful>\n    </Sequence>\n  </BehaviorTree>\n</root>"
            )
        })
        .collect()
}

/// A GPT-2-style byte-level BPE tokenizer trained on `texts`.
pub fn byte_level_tokenizer(texts: &[String], vocab_size: usize) -> Tokenizer {
    let mut tokenizer = Tokenizer::new(BPE::default());
    tokenizer.with_pre_tokenizer(Some(ByteLevel::new(false, true, true)));
    tokenizer.with_decoder(Some(ByteLevel::default()));
    train(tokenizer, texts, vocab_size, ByteLevel::alphabet().into_iter().collect())
}

/// A Gemma-style tokenizer trained on `texts`: spaces normalised to `▁`, no pre-tokenizer,
/// byte-fallback tokens `<0x00>`..`<0xFF>` for characters outside the vocabulary.
pub fn sentencepiece_tokenizer(texts: &[String], vocab_size: usize) -> Tokenizer {
    let mut tokenizer = Tokenizer::new(BPE::default());
    tokenizer.with_normalizer(Some(Replace::new(" ", "▁").expect("valid pattern")));
    let trained = train(tokenizer, texts, vocab_size, Default::default());
    let mut json: Value = serde_json::from_str(&trained.to_string(false).unwrap()).unwrap();
    let vocab = json["model"]["vocab"].as_object_mut().unwrap();
    for (id, byte) in (vocab.len()..).zip(0..=255u8) {
        vocab.insert(format!("<0x{byte:02X}>"), id.into());
    }
    json["model"]["byte_fallback"] = true.into();
    json["decoder"] = serde_json::json!({"type": "Sequence", "decoders": [
        {"type": "Replace", "pattern": {"String": "▁"}, "content": " "},
        {"type": "ByteFallback"}, {"type": "Fuse"}]});
    json.to_string().parse().expect("a valid tokenizer")
}

fn train(
    mut tokenizer: Tokenizer,
    texts: &[String],
    vocab_size: usize,
    alphabet: std::collections::HashSet<char>,
) -> Tokenizer {
    let trainer = BpeTrainerBuilder::new()
        .vocab_size(vocab_size)
        .show_progress(false)
        .initial_alphabet(alphabet)
        .special_tokens(vec![AddedToken::from(EOS, true)])
        .build();
    let mut trainer: tokenizers::models::TrainerWrapper = trainer.into();
    tokenizer.train(&mut trainer, texts.iter()).expect("training works");
    tokenizer
}

/// The tiny SmolVLM2 fixture's tokenizer, when another part of the project has committed it.
pub fn fixture_tokenizer() -> Option<Tokenizer> {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/fixtures/tiny_vlms/smolvlm2_tiny/tokenizer.json");
    let found = path.exists().then(|| Tokenizer::from_file(&path).expect("a valid fixture"));
    if found.is_none() {
        eprintln!("SKIPPED part: {} is absent", path.display());
    }
    found
}

/// Whether `object` is one of `objects`, or a numbered instance (`name_N`, N < 256) of a listed
/// name that is not numbered itself: the rule of [`bt_constrain::ObjectList`].
pub fn is_listed(object: &str, objects: &[&str]) -> bool {
    let number = |s: &str| s.parse::<u8>().is_ok();
    objects.iter().any(|listed| {
        let numbered = listed.rsplit_once('_').is_some_and(|(_, n)| number(n));
        object == *listed
            || !numbered && object.strip_prefix(listed).and_then(|s| s.strip_prefix('_')).is_some_and(number)
    })
}

/// The `obj` values of a tree's text, in order.
pub fn objects_used(text: &str) -> Vec<&str> {
    text.split("obj=\"").skip(1).map(|rest| &rest[..rest.find('"').unwrap_or(rest.len())]).collect()
}
