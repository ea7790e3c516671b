//! Constraint overhead per decoded token: mask computation, logit masking and commit, replaying
//! a real answer (the first teacher-corpus record when ../shared/data is present, else a
//! built-in one) under each tokenizer found:
//! * `$BT_CONSTRAIN_TOKENIZER` (any tokenizer.json),
//! * `data/fixtures/smollm2/tokenizer.json` (SmolLM2, 49,152 tokens),
//! * `data/fixtures/tiny_vlms/smolvlm2_tiny/tokenizer.json` (the tiny test model).

use bt_constrain::{ConstraintFactory, ConstraintSpec, Vocabulary};
use bt_core::Registry;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::path::{Path, PathBuf};

const BUILT_IN: (&str, &str) = (
    "scene_analysis:\n  target: \"green_bottle\"\n  destination: \"\"\n  expanded_instruction: \"Pick up the green bottle from the table in front of the robot\"\n  scene_context: \"Robot not holding anything; green bottle on table near front-center; table clear of obstacles.\"\n  expected_sequence: \"Move to the green bottle, grasp it securely, and lift it off the table.\"\nPlan:\n<root main_tree_to_execute=\"MainTree\">\n  <BehaviorTree ID=\"MainTree\">\n    <Sequence>\n      <!-- Navigate to green_bottle -->\n      <Action ID=\"NAVIGATE_TO\" obj=\"green_bottle\"/>\n      <!-- Grasp green_bottle -->\n      <Action ID=\"GRASP\" obj=\"green_bottle\"/>\n    </Sequence>\n  </BehaviorTree>\n</root>",
    "NAVIGATE_TO GRASP",
);

/// The answer replayed and its allowed actions.
fn answer() -> (String, Vec<String>) {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/teacher_corpus.jsonl");
    let first = std::fs::read_to_string(corpus).ok().and_then(|text| {
        let record: serde_json::Value = serde_json::from_str(text.lines().next()?).ok()?;
        let analysis = record["scene_analysis"].as_str()?.trim();
        let xml = record["conformance_xml"].as_str()?.trim();
        let prompt = record["student_prompt"].as_str()?;
        let actions = prompt.split("Allowed Actions: [").nth(1)?.split(']').next()?;
        let ids = actions.split(", ").map(|a| a.split('(').next().unwrap_or(a).to_owned()).collect();
        Some((format!("{analysis}\nPlan:\n{xml}"), ids))
    });
    first.unwrap_or_else(|| (BUILT_IN.0.to_owned(), BUILT_IN.1.split(' ').map(String::from).collect()))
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

fn per_token(c: &mut Criterion) {
    let (text, actions) = answer();
    let spec = ConstraintSpec::new(actions);
    for (name, path) in tokenizers() {
        let tokenizer = tokenizers::Tokenizer::from_file(&path).expect("a valid tokenizer.json");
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
