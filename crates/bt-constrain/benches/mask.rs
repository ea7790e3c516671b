//! Constraint overhead per decoded token: mask computation, logit masking and commit, replaying
//! an answer (the first teacher-corpus record of `data/reference/`) under each tokenizer found:
//! * `$BT_CONSTRAIN_TOKENIZER` (any tokenizer.json),
//! * `data/fixtures/smollm2/tokenizer.json` (SmolLM2, 49,152 tokens),
//! * `data/fixtures/tiny_vlms/smolvlm2_tiny/tokenizer.json` (the tiny test model),
//! * always: a synthetic byte-level tokenizer of SmolLM2's size (49,152 tokens: BPE trained on
//!   the answer texts, padded with their words and numbers), so that the mask's cost at that
//!   vocabulary size is measured even without the real tokenizer.

use bt_constrain::{ConstraintFactory, ConstraintSpec, Vocabulary};
use bt_core::Registry;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::path::{Path, PathBuf};
use tokenizers::Tokenizer;

#[path = "../tests/common/mod.rs"]
mod common;

/// The teacher corpus' answers with their specs; the first is replayed.
fn answers() -> Vec<(String, ConstraintSpec)> {
    common::teacher_corpus()
        .iter()
        .map(|r| {
            let spec = ConstraintSpec::from_prompt(r["student_prompt"].as_str().unwrap_or_default());
            (common::assistant_text(r), spec.expect("corpus prompts list their actions"))
        })
        .collect()
}

fn tokenizers() -> Vec<(String, PathBuf)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut found: Vec<(String, PathBuf)> =
        std::env::var_os("BT_CONSTRAIN_TOKENIZER").map(|p| ("custom".into(), p.into())).into_iter().collect();
    for (name, path) in [
        ("smollm2", "data/fixtures/smollm2/tokenizer.json"),
        ("smolvlm2_tiny", "data/fixtures/tiny_vlms/smolvlm2_tiny/tokenizer.json"),
    ] {
        found.push((name.into(), root.join(path)));
    }
    found.retain(|(_, path)| path.exists());
    found
}

/// SmolLM2's vocabulary size.
const SMOLLM2_VOCAB: usize = 49_152;

/// A byte-level tokenizer of exactly [`SMOLLM2_VOCAB`] tokens: BPE merges learnt from every
/// eighth of `texts` (training on all takes minutes), then `Ġword`, `word` and `Ġ<number>`
/// tokens until the size is reached.
fn synthetic_tokenizer(texts: &[String]) -> Tokenizer {
    let sample: Vec<String> = texts.iter().step_by(8).cloned().collect();
    let trained = common::byte_level_tokenizer(&sample, SMOLLM2_VOCAB);
    let mut json: serde_json::Value =
        serde_json::from_str(&trained.to_string(false).expect("serialises")).expect("JSON");
    let vocab = json["model"]["vocab"].as_object_mut().expect("a BPE vocabulary");
    let words =
        texts.iter().flat_map(|t| t.split(|c: char| !c.is_ascii_alphanumeric() && c != '_')).filter(|w| !w.is_empty());
    let candidates = words.flat_map(|w| [format!("Ġ{w}"), w.to_owned()]).chain((0..).map(|n| format!("Ġ{n}")));
    for candidate in candidates {
        if vocab.len() >= SMOLLM2_VOCAB {
            break;
        }
        if !vocab.contains_key(&candidate) {
            let id = vocab.len();
            vocab.insert(candidate, id.into());
        }
    }
    json.to_string().parse().expect("a valid tokenizer")
}

fn per_token(c: &mut Criterion) {
    let answers = answers();
    let texts: Vec<String> = answers.iter().map(|(text, _)| text.clone()).collect();
    let (text, spec) = answers.into_iter().next().expect("at least one answer");
    let synthetic = synthetic_tokenizer(&texts);
    let loaded = tokenizers()
        .into_iter()
        .map(|(name, path)| (name, Tokenizer::from_file(&path).expect("a valid tokenizer.json")));
    for (name, tokenizer) in loaded.chain([("synthetic_49k".to_owned(), synthetic)]) {
        let eos = tokenizer.token_to_id("<|endoftext|>").or_else(|| tokenizer.token_to_id("</s>")).unwrap_or(0);
        let vocabulary = Vocabulary::new(&tokenizer, &[eos], None).expect("a supported tokenizer");
        let tokens = vocabulary.tokenize(&text);
        let factory = ConstraintFactory::new(vocabulary.clone(), Registry::pal_v1()).expect("factory");
        let compiled = factory.compile(&spec).expect("a valid spec");
        let mut group = c.benchmark_group(format!("{name} ({} tokens)", vocabulary.size()));
        group.throughput(Throughput::Elements(tokens.len() as u64));
        group.bench_function("mask + commit, per token", |b| {
            b.iter(|| {
                let mut constraint = compiled.start();
                for &token in &tokens {
                    constraint.allowed_mask().expect("mask");
                    constraint.commit(token).expect("the answer is accepted");
                }
            })
        });
        let mut logits = vec![0.0f32; vocabulary.size()];
        group.bench_function("mask + apply to logits + commit, per token", |b| {
            b.iter(|| {
                let mut constraint = compiled.start();
                for &token in &tokens {
                    constraint.apply(&mut logits).expect("mask");
                    constraint.commit(token).expect("the answer is accepted");
                }
            })
        });
        group.bench_function("compile the spec", |b| b.iter(|| factory.compile(&spec).expect("compiles")));
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = per_token
}
criterion_main!(benches);
