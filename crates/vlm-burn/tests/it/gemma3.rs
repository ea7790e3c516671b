//! Gemma-3 parity with transformers on the tiny random checkpoint, stage by stage: config
//! layouts, preprocessing, prompt ids, vision tower, projector, decoder logits, greedy ids, and
//! the alternative tensor-name layouts.

use crate::common;

use std::ops::ControlFlow;
use std::path::Path;

use burn::tensor::Device;
use common::*;
use vlm_burn::config::JsonFile;
use vlm_burn::generate::{GenerationConfig, generate};
use vlm_burn::loading::safetensors::SafetensorsSource;
use vlm_burn::loading::{RawTensor, WeightSource, Weights};
use vlm_burn::models::VlmInput;
use vlm_burn::models::gemma3::{Gemma3, Gemma3Config, LayerKind, LayerRope, image_blocks};
use vlm_burn::processing::gemma3_image::Gemma3ImageProcessor;
use vlm_burn::processing::image::load_image;
use vlm_burn::processing::{ChatMessage, ChatTemplate, ContentPart, ContentStyle, TextTokenizer};

const NAME: &str = "gemma3_tiny";
/// One uint8 level after normalisation with std 0.5.
const ONE_LEVEL: f32 = 1.0 / 127.5 + 1e-6;

fn config(file: &str) -> Gemma3Config {
    Gemma3Config::from_file(&JsonFile::read(&tiny_dir(NAME).join(file)).unwrap()).unwrap()
}

fn load_from(source: Box<dyn WeightSource>) -> Gemma3 {
    Gemma3::load(&Weights::new(source, Device::flex()), config("config.json")).unwrap()
}

fn load() -> Gemma3 {
    load_from(Box::new(SafetensorsSource::open(&tiny_dir(NAME)).unwrap()))
}

fn manifest_ids(key: &str) -> Vec<u32> {
    manifest(NAME)[key].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as u32).collect()
}

fn greedy(model: &Gemma3, input: &VlmInput) -> Vec<u32> {
    let config = GenerationConfig::greedy(8, vec![]);
    generate(model, input, &config, None, |_| ControlFlow::Continue(())).unwrap().tokens
}

#[test]
fn hub_and_v5_configs_agree() {
    let v5 = config("config.json");
    assert_eq!(v5, config("config_hub.json"));
    let t = &v5.text;
    assert_eq!(t.layer_types, [LayerKind::Sliding, LayerKind::Sliding, LayerKind::Full]);
    assert_eq!(t.rope_full, LayerRope { theta: 1e6, linear_factor: 8.0 });
    assert_eq!(t.rope_sliding, LayerRope { theta: 1e4, linear_factor: 1.0 });
    assert_eq!((t.query_pre_attn_scalar, t.sliding_window, t.head_dim), (32.0, 8, 16));
    assert_eq!((v5.image_token_id, v5.boi_token_id, v5.eoi_token_id, v5.pool_kernel()), (8, 6, 7, 4));
}

#[test]
fn preprocessing_matches_both_backends() {
    let dir = tiny_dir(NAME);
    let golden = goldens(dir.join("golden.safetensors"));
    let v5 = Gemma3ImageProcessor::from_dir(&dir, 4).unwrap();
    let hub_only = std::env::temp_dir().join(format!("gemma3_hub_processor_{}", std::process::id()));
    std::fs::create_dir_all(&hub_only).unwrap();
    std::fs::copy(dir.join("preprocessor_config.json"), hub_only.join("preprocessor_config.json")).unwrap();
    assert_eq!(Gemma3ImageProcessor::from_dir(&hub_only, 4).unwrap(), v5);
    std::fs::remove_dir_all(&hub_only).unwrap();

    let images = tiny_dir("images");
    let square = v5.preprocess(&load_image(&images.join("gradient_64x64.png")).unwrap());
    assert_close("square pixel_values (prompt)", &square, &golden["pixel_values"].values, 1e-6);
    for (file, tag) in [("gradient_64x64.png", "square"), ("pattern_80x48.png", "wide")] {
        let got = v5.preprocess(&load_image(&images.join(file)).unwrap());
        for backend in ["pil", "torchvision"] {
            let key = format!("{tag}.{backend}.pixel_values");
            assert_close(&format!("{file} vs {backend}"), &got, &golden[&key].values, ONE_LEVEL);
        }
    }
}

fn image_messages() -> Vec<ChatMessage> {
    vec![ChatMessage {
        role: "user".into(),
        content: vec![ContentPart::Image, ContentPart::Text("What is in the image?".into())],
    }]
}

#[test]
fn prompt_ids_match_the_processor() {
    let dir = tiny_dir(NAME);
    let golden = goldens(dir.join("golden.safetensors"));
    let tokenizer = TextTokenizer::from_file(&dir.join("tokenizer.json")).unwrap();
    let template = ChatTemplate::from_model_dir(&dir).unwrap();
    let processor = Gemma3ImageProcessor::from_dir(&dir, 4).unwrap();
    let manifest = manifest(NAME);

    let text = template.render(&image_messages(), true, ContentStyle::Parts).unwrap();
    assert_eq!(text, manifest["prompt_text"].as_str().unwrap());
    let expanded = processor.expand_prompt(&text, 1).unwrap();
    assert_eq!(expanded, manifest["expanded_text"].as_str().unwrap());
    assert_eq!(tokenizer.encode(&expanded, false).unwrap(), manifest_ids("input_ids"));
    assert!(processor.expand_prompt(&text, 2).is_err(), "two images for one marker");

    let messages = [ChatMessage::text("user", "Hello! How are you?")];
    let text = template.render(&messages, true, ContentStyle::Parts).unwrap();
    assert_eq!(text, manifest["text_only_prompt"].as_str().unwrap());
    let expanded = processor.expand_prompt(&text, 0).unwrap();
    assert_eq!(tokenizer.encode(&expanded, false).unwrap(), golden["text_only.input_ids"].ids());
}

#[test]
fn every_stage_matches_transformers() {
    let model = load();
    let golden = goldens(tiny_dir(NAME).join("golden.safetensors"));
    let (pixels, _) = checked_vision_tower(&model.vision, &golden);
    assert_close(
        "image_features",
        &values(model.image_features(pixels.clone())),
        &golden["image_features"].values,
        1e-4,
    );

    let input = VlmInput { ids: manifest_ids("input_ids"), pixels: Some(pixels) };
    let embeds = model.input_embeds(&input).unwrap();
    assert_close("lm.inputs_embeds", &values(embeds), &golden["lm.inputs_embeds"].values, 1e-4);
    let logits = values(model.prompt_logits(&input).unwrap());
    assert_close("logits", &logits, &golden["logits"].values, 1e-4);
    let causal = max_abs_diff("logits_causal_only", &logits, &golden["logits_causal_only"].values);
    assert!(causal > 0.1, "the image block must attend bidirectionally (Δ vs causal-only = {causal})");
    assert_eq!(greedy(&model, &input), manifest_ids("generated_ids"), "greedy ids (smallest top-1/top-2 gap 0.019)");
}

#[test]
fn text_only_prompt_matches_transformers() {
    let model = load();
    let golden = goldens(tiny_dir(NAME).join("golden.safetensors"));
    let input = VlmInput { ids: golden["text_only.input_ids"].ids(), pixels: None };
    assert_close(
        "text_only.logits",
        &values(model.prompt_logits(&input).unwrap()),
        &golden["text_only.logits"].values,
        1e-4,
    );
    assert_eq!(greedy(&model, &input), manifest_ids("text_only_generated_ids"), "greedy ids (gap 0.152)");
}

/// The tiny checkpoint under other tensor names: `(from, to)` prefix rewrites.
struct Renamed {
    inner: SafetensorsSource,
    rules: Vec<(&'static str, &'static str)>,
}

impl Renamed {
    fn original(&self, name: &str) -> Option<String> {
        self.rules.iter().find_map(|(from, to)| name.strip_prefix(to).map(|rest| format!("{from}{rest}")))
    }
}

impl WeightSource for Renamed {
    fn origin(&self) -> &Path {
        self.inner.origin()
    }
    fn shape(&self, name: &str) -> Option<Vec<usize>> {
        self.inner.shape(&self.original(name)?)
    }
    fn read(&self, name: &str) -> vlm_burn::Result<RawTensor> {
        self.inner.read(&self.original(name).unwrap_or_default())
    }
    fn names(&self) -> Vec<String> {
        Vec::new()
    }
}

#[test]
fn hub_and_in_memory_tensor_names_load_the_same_model() {
    let golden = goldens(tiny_dir(NAME).join("golden.safetensors"));
    let input =
        VlmInput { ids: manifest_ids("input_ids"), pixels: Some(golden["pixel_values"].tensor::<4>(&Device::flex())) };
    let layouts = [
        vec![
            ("vision_tower.", "vision_tower.vision_model."),
            ("language_model.model.", "language_model.model."),
            ("multi_modal_projector.", "multi_modal_projector."),
        ],
        vec![
            ("vision_tower.", "model.vision_tower."),
            ("language_model.model.", "model.language_model."),
            ("multi_modal_projector.", "model.multi_modal_projector."),
        ],
    ];
    for rules in layouts {
        let source = Renamed { inner: SafetensorsSource::open(&tiny_dir(NAME)).unwrap(), rules };
        let logits = values(load_from(Box::new(source)).prompt_logits(&input).unwrap());
        assert_close("logits (renamed tensors)", &logits, &golden["logits"].values, 1e-4);
    }
}

#[test]
fn image_blocks_number_contiguous_runs() {
    assert_eq!(image_blocks(&[1, 8, 8, 2, 8, 3], 8), [None, Some(0), Some(0), None, Some(1), None]);
}

#[test]
fn placeholder_count_mismatch_is_an_error() {
    let model = load();
    let golden = goldens(tiny_dir(NAME).join("golden.safetensors"));
    let mut ids = manifest_ids("input_ids");
    ids.retain(|&t| t != 8);
    ids.push(8);
    let input = VlmInput { ids, pixels: Some(golden["pixel_values"].tensor::<4>(&Device::flex())) };
    let err = model.prompt_logits(&input).expect_err("mismatch must fail").to_string();
    assert!(err.contains("1 image placeholder tokens but the images give 4"), "{err}");
}
