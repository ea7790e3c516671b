//! The tiny random SmolVLM2 fixture with a longer context, for the binaries' tests that run the
//! model on benchmark prompts (bt-gen's, and bt-eval's by `#[path]`).

use std::path::Path;

/// The tiny SmolVLM2 fixture (random weights) copied into a temporary directory with its text
/// context raised from 512 to 8192 positions: the student and benchmark prompts are longer than
/// 512 of its tokens. RoPE has no learned positions, so only the limit changes.
pub fn tiny_model() -> tempfile::TempDir {
    let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/fixtures/tiny_vlms/smolvlm2_tiny");
    // Named `…-vlm`: a model is reported by its directory name, and tests read that name.
    let dir = tempfile::Builder::new().prefix("smolvlm2-tiny-").suffix("-vlm").tempdir().expect("temp dir");
    for name in [
        "chat_template.jinja",
        "generation_config.json",
        "model.safetensors",
        "preprocessor_config.json",
        "processor_config.json",
        "tokenizer.json",
        "tokenizer_config.json",
    ] {
        std::fs::copy(source.join(name), dir.path().join(name)).expect(name);
    }
    let config = std::fs::read_to_string(source.join("config.json")).expect("config.json");
    let mut config: serde_json::Value = serde_json::from_str(&config).expect("config.json is JSON");
    config["text_config"]["max_position_embeddings"] = serde_json::json!(8192);
    std::fs::write(dir.path().join("config.json"), config.to_string()).expect("write config.json");
    dir
}
