//! SmolVLM2 parity with transformers on the tiny random checkpoint, stage by stage.

use crate::common;

use burn::tensor::Device;
use common::*;
use vlm_burn::config::JsonFile;
use vlm_burn::generate::{GenerationConfig, generate};
use vlm_burn::loading::Weights;
use vlm_burn::loading::safetensors::SafetensorsSource;
use vlm_burn::models::VlmInput;
use vlm_burn::models::smolvlm::{SmolVlm, SmolVlmConfig};
use vlm_burn::processing::image::load_image;
use vlm_burn::processing::smolvlm_image::SmolVlmImageProcessor;
use vlm_burn::processing::{ChatMessage, ChatTemplate, ContentPart, ContentStyle, TextTokenizer};

const NAME: &str = "smolvlm2_tiny";

fn load() -> SmolVlm {
    let dir = tiny_dir(NAME);
    let config = SmolVlmConfig::from_file(&JsonFile::read(&dir.join("config.json")).unwrap()).unwrap();
    let weights = Weights::new(Box::new(SafetensorsSource::open(&dir).unwrap()), Device::flex());
    SmolVlm::load(&weights, config).unwrap()
}

#[test]
fn hub_and_v5_configs_agree() {
    let dir = tiny_dir(NAME);
    let v5 = SmolVlmConfig::from_file(&JsonFile::read(&dir.join("config.json")).unwrap()).unwrap();
    let hub = SmolVlmConfig::from_file(&JsonFile::read(&dir.join("config_hub.json")).unwrap()).unwrap();
    assert_eq!(v5, hub);
    assert_eq!(v5.tokens_per_tile(), 4);
}

#[test]
fn preprocessing_matches_the_processor() {
    let dir = tiny_dir(NAME);
    let golden = goldens(dir.join("golden.safetensors"));
    let processor = SmolVlmImageProcessor::from_dir(&dir, 4).unwrap();
    let images = tiny_dir("images");
    // Our resampler is Pillow's, so the PIL backend matches to float rounding; the torchvision
    // backend (the processor's default) differs from PIL by at most one uint8 level, 1/127.5.
    let level = 1.0 / 127.5 + 1e-6;
    for (file, prefix) in [("gradient_64x64.png", "square"), ("pattern_80x48.png", "wide")] {
        let image = processor.preprocess(&load_image(&images.join(file)).unwrap());
        assert_eq!((image.tiles, image.rows, image.cols), (5, 2, 2), "{file}");
        assert_close(
            &format!("{file} vs PIL"),
            &image.pixels,
            &golden[&format!("{prefix}.pil.pixel_values")].values,
            1e-6,
        );
        let tv = &golden[&format!("{prefix}.torchvision.pixel_values")].values;
        assert_close(&format!("{file} vs torchvision"), &image.pixels, tv, level);
    }
}

#[test]
fn prompt_ids_match_the_processor() {
    let dir = tiny_dir(NAME);
    let golden = goldens(dir.join("golden.safetensors"));
    let tokenizer = TextTokenizer::from_file(&dir.join("tokenizer.json")).unwrap();
    let template = ChatTemplate::from_model_dir(&dir).unwrap();
    let messages = [ChatMessage {
        role: "user".into(),
        content: vec![ContentPart::Image, ContentPart::Text("What is in the image?".into())],
    }];
    let text = template.render(&messages, true, ContentStyle::Parts).unwrap();
    assert_eq!(text, manifest(NAME)["prompt_text"].as_str().unwrap());
    let processor = SmolVlmImageProcessor::from_dir(&dir, 4).unwrap();
    let image = processor.preprocess(&load_image(&tiny_dir("images").join("gradient_64x64.png")).unwrap());
    let expanded = text.replacen("<image>", &processor.expand_placeholder(&image), 1);
    assert_eq!(expanded, manifest(NAME)["expanded_text"].as_str().unwrap());
    assert_eq!(tokenizer.encode(&expanded, false).unwrap(), golden["input_ids"].ids());
}

#[test]
fn every_stage_matches_transformers() {
    let model = load();
    let golden = goldens(tiny_dir(NAME).join("golden.safetensors"));
    let (pixels, vision) = checked_vision_tower(&model.vision, &golden);
    assert_close(
        "connector.pixel_shuffle",
        &values(model.pixel_shuffle(vision)),
        &golden["connector.pixel_shuffle"].values,
        1e-4,
    );
    assert_close(
        "image_features",
        &values(model.image_features(pixels.clone())),
        &golden["image_features"].values,
        1e-4,
    );
    let ids = golden["input_ids"].ids();
    let input = VlmInput { ids: ids.clone(), pixels: Some(pixels) };
    let embeds = model.input_embeds(&input).unwrap();
    assert_close("lm.inputs_embeds", &values(embeds.clone()), &golden["lm.inputs_embeds"].values, 1e-4);
    let mut cache = model.text.new_cache();
    let logits = model.text.logits(model.text.forward_hidden(embeds, &mut cache));
    assert_close("logits", &values(logits), &golden["logits"].values, 1e-4);

    let config = GenerationConfig::greedy(8, vec![]);
    let out = generate(&model, &input, &config, None, |_| std::ops::ControlFlow::Continue(())).unwrap();
    let want: Vec<u32> =
        manifest(NAME)["generated_ids"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as u32).collect();
    assert_eq!(out.tokens, want, "greedy ids (smallest top-1/top-2 gap 0.032)");
}

#[test]
fn text_only_prompt_matches_transformers() {
    let model = load();
    let golden = goldens(tiny_dir(NAME).join("golden.safetensors"));
    let ids = golden["text_only.input_ids"].ids();
    let mut cache = model.text.new_cache();
    let logits = model.text.logits(model.text.forward_hidden(model.text.embed(&ids), &mut cache));
    assert_close("text_only.logits", &values(logits), &golden["text_only.logits"].values, 1e-4);
    let input = VlmInput { ids, pixels: None };
    let config = GenerationConfig::greedy(8, vec![]);
    let out = generate(&model, &input, &config, None, |_| std::ops::ControlFlow::Continue(())).unwrap();
    let want: Vec<u32> = manifest(NAME)["text_only_generated_ids"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as u32)
        .collect();
    assert_eq!(out.tokens, want);
}

/// A CPU decode step on host vectors gives the logits of the one-position tensor forward, over
/// a cache that moves between the two (host steps, then a tensor step, then host steps again).
#[test]
fn host_decode_steps_match_the_tensor_forward() {
    let model = load();
    let text = &model.text;
    let ids = goldens(tiny_dir(NAME).join("golden.safetensors"))["text_only.input_ids"].ids();
    let mut host = text.new_cache();
    text.forward_hidden(text.embed(&ids), &mut host);
    let mut tensors = host.clone();
    for (i, token) in [7u32, 3, 11, 2, 9, 4].into_iter().enumerate() {
        let want = text.last_logits(text.forward_hidden(text.embed(&[token]), &mut tensors)).unwrap();
        let got = if i == 3 {
            text.last_logits(text.forward_hidden(text.embed(&[token]), &mut host)).unwrap()
        } else {
            text.step_rows(token, &mut host).unwrap()
        };
        assert_close(&format!("step {i}"), &got, &want, 1e-5);
    }
    assert_eq!(host.len(), ids.len() + 6);
}

#[test]
fn placeholder_count_mismatch_is_an_error() {
    let model = load();
    let golden = goldens(tiny_dir(NAME).join("golden.safetensors"));
    let mut ids = golden["input_ids"].ids();
    ids.retain(|&t| t != 5);
    ids.push(5);
    let input = VlmInput { ids, pixels: Some(golden["pixel_values"].tensor::<4>(&Device::flex())) };
    let err = model.input_embeds(&input).expect_err("mismatch must fail").to_string();
    assert!(err.contains("1 image placeholder tokens but the images give 20"), "{err}");
}
