//! Whole-model hot paths: a KV-cached decode step and a QLoRA training step.
//!
//! * `decode_step`: greedy decoding of 32 tokens after a short chat prompt, timing only the
//!   decode steps (the prefill is excluded; throughput is decoded tokens), on the tiny SmolVLM2
//!   fixture (always) and on SmolLM2-135M in f32 and NF4 when `MMBT_SMOLLM2_GGUF` names its GGUF.
//! * `train_step`: one optimiser step (forward, backward, AdamW) of the tiny SmolVLM2 fixture
//!   with its LoRA adapter on two image+text examples (throughput is answer tokens).
//!
//! The tiny fixture measures the per-token and per-step overhead of the framework code (its
//! matrices are a few kilobytes); SmolLM2 measures the real decode.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Duration;

use burn::tensor::Device;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use vlm_burn::chat_model::{ChatModel, LoadOptions};
use vlm_burn::generate::GenerationConfig;
use vlm_burn::processing::image::load_image;
use vlm_burn::processing::{ChatMessage, ContentPart, ContentStyle};
use vlm_burn::quant::Nf4Params;
use vlm_burn::train::{AdamWConfig, TrainConfig, TrainExample, Trainer};

/// Tokens decoded per measured generation.
const DECODED: usize = 32;

fn tiny_dir(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/fixtures/tiny_vlms").join(name)
}

fn open(path: &Path, options: &LoadOptions) -> ChatModel {
    ChatModel::open_with(path, Device::flex(), options).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The models to decode with: the tiny fixture, and SmolLM2 f32 and NF4 when its GGUF is named.
fn decode_models() -> Vec<(String, ChatModel)> {
    let mut models = vec![("smolvlm2_tiny".to_owned(), open(&tiny_dir("smolvlm2_tiny"), &LoadOptions::default()))];
    match std::env::var_os("MMBT_SMOLLM2_GGUF") {
        Some(gguf) => {
            let gguf = PathBuf::from(gguf);
            models.push(("smollm2_135m_f32".into(), open(&gguf, &LoadOptions::default())));
            let nf4 = LoadOptions { quantize: Some(Nf4Params::default()), ..Default::default() };
            models.push(("smollm2_135m_nf4".into(), open(&gguf, &nf4)));
        }
        None => eprintln!("decode_step: MMBT_SMOLLM2_GGUF is not set; timing the tiny fixture only"),
    }
    models
}

fn decode_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("decode_step");
    group.sample_size(10).measurement_time(Duration::from_secs(10));
    group.throughput(Throughput::Elements(DECODED as u64 - 1));
    for (name, model) in decode_models() {
        let message = ChatMessage::text("user", "Put the cup on the table. Which actions do you need?");
        let text = model.template.render(&[message], true, ContentStyle::String).expect("the template renders");
        let input = model.prepare(&text, None).expect("a text prompt");
        let config = GenerationConfig { min_new_tokens: DECODED, ..GenerationConfig::greedy(DECODED, Vec::new()) };
        group.bench_function(BenchmarkId::new(name, format!("{}_prompt_tokens", input.ids().len())), |b| {
            // One iteration is one generation; only its decode steps are timed.
            b.iter_custom(|iters| {
                (0..iters)
                    .map(|_| {
                        let out = model
                            .generate_prepared(&input, &config, None, |_| ControlFlow::Continue(()))
                            .expect("generation");
                        assert_eq!(out.tokens.len(), DECODED);
                        out.decode_time
                    })
                    .sum()
            })
        });
    }
    group.finish();
}

/// The tiny fixture's two training examples (an image and a question each, as its golden).
fn train_examples(model: &ChatModel) -> Vec<TrainExample> {
    let manifest = tiny_dir("smolvlm2_tiny").join("train_step_golden.json");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&manifest).expect("the golden manifest")).expect("JSON");
    manifest["records"]
        .as_array()
        .expect("records")
        .iter()
        .map(|r| {
            let image = load_image(&tiny_dir("images").join(r["image"].as_str().expect("image"))).expect("image");
            let question = r["question"].as_str().expect("question");
            let user = ChatMessage {
                role: "user".into(),
                content: vec![ContentPart::Image, ContentPart::Text(question.into())],
            };
            TrainExample::from_turns(model, user, Some(&image), r["answer"].as_str().expect("answer"))
                .expect("a training example")
        })
        .collect()
}

fn train_step(c: &mut Criterion) {
    let options = LoadOptions { adapter: Some(tiny_dir("smolvlm2_tiny").join("lora")), ..Default::default() };
    let model = open(&tiny_dir("smolvlm2_tiny"), &options);
    let examples = train_examples(&model);
    let tokens: usize = examples.iter().map(TrainExample::n_labels).sum();
    let config = TrainConfig {
        learning_rate: 2e-4,
        epochs: 1_000_000,
        batch_size: examples.len(),
        warmup_ratio: 0.0,
        adamw: AdamWConfig::default(),
        max_grad_norm: None,
        seed: 0,
        max_steps: None,
    };
    let mut trainer = Trainer::new(vec![model], config, examples.clone(), examples).expect("a trainer");
    let mut group = c.benchmark_group("train_step");
    group.sample_size(20);
    group.throughput(Throughput::Elements(tokens as u64));
    group.bench_function(BenchmarkId::new("smolvlm2_tiny_lora", format!("{tokens}_answer_tokens")), |b| {
        b.iter(|| trainer.train_step().expect("a finite step"))
    });
    group.finish();
}

criterion_group!(benches, decode_step, train_step);
criterion_main!(benches);
