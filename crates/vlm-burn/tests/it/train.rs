//! QLoRA training on the tiny SmolVLM2: one step equals torch+PEFT's (loss, every LoRA
//! gradient, every updated weight), resume is bit-exact, the base stays frozen, and a short
//! run overfits 16 examples until greedy decoding reproduces them.

use crate::common;

use burn::tensor::Device;
use common::{goldens, tiny_dir};
use vlm_burn::chat_model::{ChatModel, LoadOptions, PreparedInput};
use vlm_burn::generate::{GenerationConfig, StopReason};
use vlm_burn::lora::{LoraConfig, LoraPair, TargetModules};
use vlm_burn::models::VlmInput;
use vlm_burn::processing::image::load_image;
use vlm_burn::processing::{ChatMessage, ContentPart};
use vlm_burn::train::{AdamWConfig, TrainConfig, TrainExample, Trainer};

const NAME: &str = "smolvlm2_tiny";

fn host(t: burn::tensor::Tensor<2>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().unwrap()
}

fn golden_examples(model: &ChatModel) -> Vec<TrainExample> {
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tiny_dir(NAME).join("train_step_golden.json")).unwrap()).unwrap();
    manifest["records"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let image = load_image(&tiny_dir("images").join(r["image"].as_str().unwrap())).unwrap();
            let user = ChatMessage {
                role: "user".into(),
                content: vec![ContentPart::Image, ContentPart::Text(r["question"].as_str().unwrap().into())],
            };
            let ex = TrainExample::from_turns(model, user, Some(&image), r["answer"].as_str().unwrap()).unwrap();
            assert_eq!(
                (ex.start, ex.end),
                (r["start"].as_u64().unwrap() as usize, r["end_exclusive"].as_u64().unwrap() as usize)
            );
            assert_eq!(ex.input.ids().len(), r["n_real_tokens"].as_u64().unwrap() as usize);
            ex
        })
        .collect()
}

fn one_step_config() -> TrainConfig {
    TrainConfig {
        learning_rate: 2e-4,
        epochs: 1,
        batch_size: 2,
        warmup_ratio: 0.0,
        adamw: AdamWConfig::default(),
        max_grad_norm: None,
        seed: 0,
        max_steps: None,
    }
}

/// `‖got − want‖ / ‖want‖` (Frobenius norms).
fn rel_err(got: &[f32], want: &[f32]) -> f32 {
    assert_eq!(got.len(), want.len());
    let norm = |it: &mut dyn Iterator<Item = f32>| it.map(|v| (v as f64) * (v as f64)).sum::<f64>().sqrt();
    let diff = norm(&mut got.iter().zip(want).map(|(g, w)| g - w));
    (diff / norm(&mut want.iter().copied())) as f32
}

#[test]
fn one_step_equals_torch_and_peft() {
    let options = LoadOptions { adapter: Some(tiny_dir(NAME).join("lora")), ..Default::default() };
    let model = ChatModel::open_with(&tiny_dir(NAME), Device::flex(), &options).unwrap();
    let golden = goldens(tiny_dir(NAME).join("train_step_golden.safetensors"));
    let ids = golden["input_ids"].ids();
    let width = golden["input_ids"].shape[1];
    // The golden's pixels come from transformers' torchvision resize, which differs from Pillow's
    // (ours) by up to one uint8 level on the 80×48 image: feed the golden pixels, so that the
    // comparison is of the training step alone.
    let pixels = golden["pixel_values"].tensor::<5>(&Device::flex());
    let examples: Vec<TrainExample> = golden_examples(&model)
        .into_iter()
        .enumerate()
        .map(|(i, mut ex)| {
            assert_eq!(ex.input.ids(), &ids[i * width..i * width + ex.input.ids().len()], "record {i} ids");
            let [_, tiles, c, h, w] = pixels.dims();
            let mine = pixels.clone().narrow(0, i, 1).reshape([tiles, c, h, w]);
            ex.input = PreparedInput::Vlm(VlmInput { ids: ex.input.ids().to_vec(), pixels: Some(mine) });
            ex
        })
        .collect();
    let names: Vec<String> = model
        .lora
        .as_ref()
        .unwrap()
        .modules()
        .iter()
        .flat_map(|m| ["lora_A", "lora_B"].map(|h| format!("base_model.model.{}.{h}.weight", m.peft_path)))
        .collect();
    let mut trainer = Trainer::new(vec![model], one_step_config(), examples.clone(), examples).unwrap();
    let (loss, grads) = trainer.batch_gradients(&[0, 1]).unwrap();
    let want_loss = golden["loss"].values[0] as f64;
    assert!((loss - want_loss).abs() < 1e-5 * want_loss, "loss {loss} vs {want_loss}");
    let mut worst_grad = 0f32;
    for (name, g) in names.iter().zip(grads) {
        let e = rel_err(&host(g), &golden[&format!("grad.{name}")].values);
        worst_grad = worst_grad.max(e);
        assert!(e <= 1e-4, "{name}: gradient relative error {e:.2e}");
    }
    let report = trainer.train_step().unwrap();
    assert_eq!(report.tokens, 32);
    let mut worst_update = 0f32;
    let after = trainer.model().lora.as_ref().unwrap().params();
    for (name, t) in names.iter().zip(after.into_iter().flat_map(|p| [p.a, p.b])) {
        let e = rel_err(&host(t), &golden[&format!("updated.{name}")].values);
        worst_update = worst_update.max(e);
        assert!(e <= 1e-4, "{name}: updated weight relative error {e:.2e}");
    }
    let loss_after = trainer.eval_loss().unwrap();
    let want_after = golden["loss_after_step"].values[0] as f64;
    eprintln!(
        "loss {loss:.7} (torch {want_loss:.7}), after the step {loss_after:.7} (torch {want_after:.7}); \
         worst gradient rel. error {worst_grad:.2e}, worst updated weight {worst_update:.2e} over {} tensors",
        names.len()
    );
    assert!((loss_after - want_after).abs() < 1e-5 * want_after);
}

fn fresh_model(rank: usize, targets: TargetModules) -> ChatModel {
    model_with(LoraConfig::new(rank, rank as f64, targets))
}

fn model_with(config: LoraConfig) -> ChatModel {
    let options = LoadOptions { new_adapter: Some((config, 3)), ..Default::default() };
    ChatModel::open_with(&tiny_dir(NAME), Device::flex(), &options).unwrap()
}

#[test]
fn adapter_dropout_is_seeded_per_example_and_off_outside_training() {
    let losses = |dropout: f64, replicas: usize| {
        let mut config = LoraConfig::new(4, 4.0, TargetModules::all_linear());
        config.lora_dropout = dropout;
        let models: Vec<ChatModel> = (0..replicas).map(|_| model_with(config.clone())).collect();
        let ex = text_examples(&models[0], 8);
        let mut t = Trainer::new(models, small_run(3), ex.clone(), vec![]).unwrap();
        let losses: Vec<f64> = (0..3).map(|_| t.train_step().unwrap().loss).collect();
        let once = host(t.model().sequence_logits(&ex[0].input).unwrap());
        assert_eq!(once, host(t.model().sequence_logits(&ex[0].input).unwrap()), "no dropout outside training");
        losses
    };
    let plain = losses(0.0, 1);
    let dropped = losses(0.3, 1);
    eprintln!("losses without dropout {plain:?}, with p = 0.3 {dropped:?}");
    assert_eq!(plain[0], dropped[0], "B starts at 0: dropout cannot touch the first loss");
    assert_ne!(plain[1..], dropped[1..], "the masks change the gradients");
    assert_eq!(dropped, losses(0.3, 1), "the masks are seeded");
    let two = losses(0.3, 2);
    for (a, b) in two.iter().zip(&dropped) {
        assert!(
            (a - b).abs() <= 1e-6 * b.abs(),
            "two replicas draw the examples' masks as one: {two:?} vs {dropped:?}"
        );
    }
}

fn text_examples(model: &ChatModel, n: usize) -> Vec<TrainExample> {
    let colours = ["red", "green", "blue", "white", "black", "pink", "grey", "gold"];
    let objects = ["apple", "cup", "teapot", "plate", "box", "pan", "fork", "book"];
    (0..n)
        .map(|i| {
            let user = ChatMessage { role: "user".into(), content: vec![ContentPart::Text(format!("item {i}"))] };
            let answer = format!("{} {}", colours[i % 8], objects[(i / 2 + i) % 8]);
            TrainExample::from_turns(model, user, None, &answer).unwrap()
        })
        .collect()
}

fn small_run(steps: usize) -> TrainConfig {
    TrainConfig {
        learning_rate: 1e-2,
        epochs: 50,
        batch_size: 4,
        warmup_ratio: 0.0,
        max_steps: Some(steps),
        ..TrainConfig::default()
    }
}

#[test]
fn resume_continues_bit_exactly_and_the_base_stays_frozen() {
    let straight = {
        let model = fresh_model(4, TargetModules::all_linear());
        let ex = text_examples(&model, 8);
        let mut t = Trainer::new(vec![model], small_run(4), ex, vec![]).unwrap();
        for _ in 0..4 {
            t.train_step().unwrap();
        }
        (t.model().adapter().unwrap(), t.history().to_vec())
    };
    let dir = tempfile::tempdir().unwrap();
    {
        let model = fresh_model(4, TargetModules::all_linear());
        let ex = text_examples(&model, 8);
        let mut t = Trainer::new(vec![model], small_run(4), ex, vec![]).unwrap();
        t.train_step().unwrap();
        t.train_step().unwrap();
        t.save_checkpoint(dir.path()).unwrap();
    }
    let model = fresh_model(4, TargetModules::all_linear());
    let ex = text_examples(&model, 8);
    let mut t = Trainer::new(vec![model], small_run(4), ex.clone(), vec![]).unwrap();
    t.resume(&vlm_burn::train::latest_checkpoint(dir.path()).unwrap()).unwrap();
    assert_eq!(t.step(), 2);
    t.train_step().unwrap();
    t.train_step().unwrap();
    let resumed = t.model().adapter().unwrap();
    assert_eq!(resumed, straight.0, "adapters after 2 + 2 steps equal 4 straight steps, bit for bit");
    let losses = |h: &[vlm_burn::train::StepReport]| h.iter().map(|r| r.loss).collect::<Vec<_>>();
    assert_eq!(losses(t.history()), losses(&straight.1));
    assert!(straight.1[3].loss < straight.1[0].loss, "the loss falls: {:?}", losses(&straight.1));

    // Zeroing every B leaves exactly the base model: training touched only the adapters.
    let set = t.model().lora.as_ref().unwrap();
    set.set_params(set.params().into_iter().map(|p| LoraPair { b: p.b.zeros_like(), a: p.a }).collect());
    let base = fresh_model(4, TargetModules::all_linear());
    for e in &ex[..2] {
        assert_eq!(host(t.model().sequence_logits(&e.input).unwrap()), host(base.sequence_logits(&e.input).unwrap()));
    }
}

#[test]
fn a_short_run_overfits_sixteen_examples() {
    // The random tiny model's frozen head (behind an RMS norm) caps how peaked its logits can
    // get, so this run also adapts `lm_head`, as a real fine-tune of a trained head need not.
    let targets = ["q_proj", "k_proj", "v_proj", "o_proj", "gate_proj", "up_proj", "down_proj", "lm_head"];
    let model = fresh_model(16, TargetModules::Names(targets.map(String::from).to_vec()));
    let examples = text_examples(&model, 16);
    let config = TrainConfig {
        learning_rate: 5e-3,
        epochs: 100,
        batch_size: 4,
        warmup_ratio: 0.05,
        max_grad_norm: None,
        ..TrainConfig::default()
    };
    let mut t = Trainer::new(vec![model], config, examples.clone(), vec![]).unwrap();
    let first = t.train_step().unwrap().loss;
    while t.step() < t.total_steps() {
        t.train_step().unwrap();
    }
    let last = t.eval_loss().unwrap();
    eprintln!("overfit: loss {first:.3} → {last:.4} in {} steps", t.step());
    assert!(last < 0.05, "loss {first} → {last}");
    let model = t.model();
    for (i, e) in examples.iter().enumerate() {
        let prompt = PreparedInput::Vlm(VlmInput { ids: e.input.ids()[..e.start].to_vec(), pixels: None });
        let want = &e.input.ids()[e.start..e.end];
        let config = GenerationConfig::greedy(want.len(), model.stop_tokens.clone());
        let out = model.generate_prepared(&prompt, &config, None, |_| std::ops::ControlFlow::Continue(())).unwrap();
        // The answer, then its end-of-turn token, which generation stops at.
        assert_eq!(out.tokens, want[..want.len() - 1], "example {i}");
        assert_eq!(out.stop_reason, StopReason::StopToken, "example {i}");
        assert!(model.stop_tokens.contains(&want[want.len() - 1]));
    }
}
