//! Arbitrary bytes as the configuration files of a model directory, split at NUL bytes into
//! `config.json`, `tokenizer_config.json`, `chat_template.jinja` and `chat_template.json` (a
//! part that is missing or empty is a file the directory does not have). `config.json` is read
//! as every supported family (`vlm_burn::config` and the families' `from_file` / `from_hf`),
//! the chat template is found as `ChatTemplate::from_model_dir` finds it and rendered on a fixed
//! conversation under the fuel limit. Beyond "no panic" (and the time limit): a config that
//! reads keeps its sizes inside the documented limits, the derived image quantities (tokens per
//! tile, pooling kernel, merge window) are non-zero, and the M-RoPE split adds up to half the
//! head width.

#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use mmbt_fuzz::{assert_llama_config, render_conversation};
use vlm_burn::config::{Bound, JsonFile};
use vlm_burn::models::gemma3::Gemma3Config;
use vlm_burn::models::llama::LlamaConfig;
use vlm_burn::models::qwen2_5_vl::QwenVlConfig;
use vlm_burn::models::smolvlm::SmolVlmConfig;
use vlm_burn::processing::ChatTemplate;
use vlm_burn::processing::chat_template::TemplateFiles;

fn read_config(file: &JsonFile) {
    let root = file.root();
    // `ChatModel::open` reads the family from here before any family's reader runs.
    let _ = root.opt_str("model_type");
    if let Ok(config) = LlamaConfig::from_hf(&root, false) {
        assert_llama_config(&config);
    }
    if let Ok(config) = SmolVlmConfig::from_file(file) {
        assert_llama_config(&config.text);
        assert!(config.tokens_per_tile() > 0, "{config:?}");
    }
    if let Ok(config) = Gemma3Config::from_file(file) {
        assert!(config.tokens_per_side() > 0 && config.pool_kernel() > 0, "{config:?}");
        let layers = config.text.layer_types.len();
        assert!((1..=Bound::Layers.max()).contains(&layers), "{config:?}");
    }
    if let Ok(config) = QwenVlConfig::from_file(file) {
        let vision = &config.vision;
        assert!(vision.head_dim() > 0 && vision.row_len() > 0 && vision.window_units() > 0, "{config:?}");
        assert_eq!(config.text.mrope_section.iter().sum::<usize>(), config.text.head_dim / 2, "{config:?}");
    }
}

fuzz_target!(|data: &[u8]| {
    let mut parts = data.split(|&b| b == 0).map(|part| Some(part).filter(|p| !p.is_empty()));
    let mut next = || parts.next().flatten();
    let (config, tokenizer_config, jinja, template_json) = (next(), next(), next(), next());
    if let Some(bytes) = config
        && let Ok(file) = JsonFile::parse(Path::new("config.json"), bytes)
    {
        read_config(&file);
    }
    if let Ok(files) = TemplateFiles::parse(Path::new("."), jinja, template_json, tokenizer_config)
        && let Ok(template) = ChatTemplate::from_files(Path::new("."), &files)
    {
        render_conversation(&template);
    }
});
