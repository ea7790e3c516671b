//! Bad input gives a precise error, never a panic.

use crate::common;

use std::path::PathBuf;

use burn::tensor::Device;
use common::tiny_dir;
use vlm_burn::checkpoint::{ChatModel, ChatRequest};
use vlm_burn::generate::Sampling;
use vlm_burn::processing::ChatMessage;
use vlm_burn::processing::image::load_image;

/// A copy of a tiny model directory in a fresh temporary folder.
fn copy_model(name: &str, tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vlm-burn-bad-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for entry in std::fs::read_dir(tiny_dir(name)).unwrap() {
        let path = entry.unwrap().path();
        if path.is_file() {
            std::fs::copy(&path, dir.join(path.file_name().unwrap())).unwrap();
        }
    }
    dir
}

fn open_err(path: &std::path::Path) -> String {
    ChatModel::open(path, Device::flex()).err().expect("must fail").to_string()
}

#[test]
fn unknown_architecture_is_named() {
    let dir = copy_model("smolvlm2_tiny", "arch");
    let config = std::fs::read_to_string(dir.join("config.json")).unwrap().replace("\"smolvlm\"", "\"mamba\"");
    std::fs::write(dir.join("config.json"), config).unwrap();
    let err = open_err(&dir);
    assert!(err.contains("unknown architecture `mamba`") && err.contains("config.json"), "{err}");
}

#[test]
fn truncated_weights_name_the_file() {
    let dir = copy_model("smolvlm2_tiny", "trunc");
    let weights = std::fs::read(dir.join("model.safetensors")).unwrap();
    std::fs::write(dir.join("model.safetensors"), &weights[..weights.len() / 2]).unwrap();
    let err = open_err(&dir);
    assert!(err.contains("model.safetensors") && err.contains("not a valid safetensors file"), "{err}");
}

#[test]
fn a_tokenizer_of_another_model_is_refused() {
    let dir = copy_model("smolvlm2_tiny", "tok");
    std::fs::copy(tiny_dir("gemma3_tiny").join("tokenizer.json"), dir.join("tokenizer.json")).unwrap();
    let err = open_err(&dir);
    assert!(err.contains("do not belong together"), "{err}");
}

#[test]
fn broken_images_are_errors() {
    let dir = std::env::temp_dir().join(format!("vlm-burn-bad-img-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("broken.png");
    std::fs::write(&path, b"\x89PNG\r\n\x1a\nnot really").unwrap();
    let err = load_image(&path).err().expect("must fail").to_string();
    assert!(err.contains("broken.png") && err.contains("cannot decode"), "{err}");
    assert!(load_image(&dir.join("missing.png")).err().unwrap().to_string().contains("missing.png"));
}

#[test]
fn a_prompt_longer_than_the_context_is_refused() {
    let model = ChatModel::open(&tiny_dir("smolvlm2_tiny"), Device::flex()).unwrap();
    let long = "the image ".repeat(model.context_len());
    let request = ChatRequest {
        messages: vec![ChatMessage::text("user", &long)],
        image: None,
        max_new_tokens: 8,
        sampling: Sampling::Greedy,
    };
    let err = model.chat(&request, None, |_| std::ops::ControlFlow::Continue(())).err().expect("must fail").to_string();
    assert!(err.contains("the model's context is 512"), "{err}");
}

#[test]
fn an_image_for_a_text_only_prompt_is_refused() {
    let model = ChatModel::open(&tiny_dir("smolvlm2_tiny"), Device::flex()).unwrap();
    let image = load_image(&tiny_dir("images").join("gradient_64x64.png")).unwrap();
    let request = ChatRequest {
        messages: vec![ChatMessage::text("user", "what is this?")],
        image: Some(image),
        max_new_tokens: 4,
        sampling: Sampling::Greedy,
    };
    let err = model.chat(&request, None, |_| std::ops::ControlFlow::Continue(())).err().expect("must fail").to_string();
    assert!(err.contains("0 image parts"), "{err}");
}
