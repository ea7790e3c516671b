//! Bad input gives a precise error, never a panic.

use crate::common;

use std::path::PathBuf;

use burn::tensor::Device;
use common::tiny_dir;
use image::RgbImage;
use vlm_burn::chat_model::{ChatModel, ChatRequest};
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

/// The error of a greedy chat of one user message (and `image`), which must fail.
fn chat_err(model: &ChatModel, text: &str, image: Option<RgbImage>) -> String {
    let request = ChatRequest {
        messages: vec![ChatMessage::text("user", text)],
        image,
        max_new_tokens: 4,
        sampling: Sampling::Greedy,
    };
    model.chat(&request, None, |_| std::ops::ControlFlow::Continue(())).expect_err("must fail").to_string()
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
    let err = load_image(&path).expect_err("must fail").to_string();
    assert!(err.contains("broken.png") && err.contains("cannot decode"), "{err}");
    assert!(load_image(&dir.join("missing.png")).err().unwrap().to_string().contains("missing.png"));
}

#[test]
fn a_prompt_longer_than_the_context_is_refused() {
    let model = ChatModel::open(&tiny_dir("smolvlm2_tiny"), Device::flex()).unwrap();
    let long = "the image ".repeat(model.context_len());
    let err = chat_err(&model, &long, None);
    assert!(err.contains("the model's context is 512"), "{err}");
}

#[test]
fn an_image_for_a_text_only_prompt_is_refused() {
    let model = ChatModel::open(&tiny_dir("smolvlm2_tiny"), Device::flex()).unwrap();
    let image = load_image(&tiny_dir("images").join("gradient_64x64.png")).unwrap();
    let err = chat_err(&model, "what is this?", Some(image));
    assert!(err.contains("0 image parts"), "{err}");
}

/// A copy of a tiny model whose `config.json` is edited by `edit`.
fn model_with_config(name: &str, tag: &str, edit: impl FnOnce(&mut serde_json::Value)) -> PathBuf {
    let dir = copy_model(name, tag);
    let path = dir.join("config.json");
    let mut config: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    edit(&mut config);
    std::fs::write(&path, serde_json::to_string_pretty(&config).unwrap()).unwrap();
    dir
}

/// Sets the value at a `/`-separated JSON pointer.
fn set(pointer: &str, value: serde_json::Value) -> impl FnOnce(&mut serde_json::Value) {
    move |config| *config.pointer_mut(pointer).unwrap_or_else(|| panic!("no {pointer}")) = value
}

fn assert_config_error(dir: &std::path::Path, expected: &str) {
    let err = open_err(dir);
    assert!(err.contains("config.json") && err.contains(expected), "expected `{expected}`, got: {err}");
}

/// Each `(model, pointer, value, expected)` case: the model with that one config value set is
/// refused at load with an error naming `config.json` and holding `expected`.
fn assert_configs_refused(tag: &str, cases: &[(&str, &str, u64, &str)]) {
    for (i, &(model, pointer, value, expected)) in cases.iter().enumerate() {
        let dir = model_with_config(model, &format!("{tag}{i}"), set(pointer, value.into()));
        assert_config_error(&dir, expected);
    }
}

#[test]
fn zero_attention_heads_are_refused_in_every_family() {
    assert_configs_refused(
        "heads",
        &[
            ("smolvlm2_tiny", "/text_config/num_attention_heads", 0, "`text_config.num_attention_heads` is 0"),
            ("smolvlm2_tiny", "/vision_config/num_attention_heads", 0, "`vision_config.num_attention_heads` is 0"),
            ("gemma3_tiny", "/text_config/num_attention_heads", 0, "`text_config.num_attention_heads` is 0"),
            ("qwen2_5_vl_tiny", "/text_config/num_attention_heads", 0, "`text_config.num_attention_heads` is 0"),
            ("qwen2_5_vl_tiny", "/vision_config/num_heads", 0, "`vision_config.num_heads` is 0"),
        ],
    );
}

#[test]
fn heads_that_do_not_divide_what_they_split_are_refused() {
    assert_configs_refused(
        "split",
        &[
            (
                "smolvlm2_tiny",
                "/text_config/num_key_value_heads",
                3,
                "`text_config.num_attention_heads` (4) must be a multiple of `text_config.num_key_value_heads` (3)",
            ),
            (
                "smolvlm2_tiny",
                "/vision_config/num_attention_heads",
                5,
                "`vision_config.hidden_size` (32) must be a multiple of `vision_config.num_attention_heads` (5)",
            ),
            (
                "gemma3_tiny",
                "/text_config/head_dim",
                15,
                "`text_config.head_dim` gives an odd head width 15; RoPE needs an even one",
            ),
        ],
    );
}

#[test]
fn zero_patch_size_is_refused() {
    assert_configs_refused(
        "patch",
        &[
            ("smolvlm2_tiny", "/vision_config/patch_size", 0, "`vision_config.patch_size` is 0; it must be at least 1"),
            ("gemma3_tiny", "/vision_config/patch_size", 0, "`vision_config.patch_size` is 0"),
            ("qwen2_5_vl_tiny", "/vision_config/patch_size", 0, "`vision_config.patch_size` is 0"),
            (
                "smolvlm2_tiny",
                "/vision_config/patch_size",
                7,
                "`vision_config.image_size` (32) must be a multiple of `vision_config.patch_size` (7)",
            ),
        ],
    );
}

#[test]
fn zero_or_mismatched_scale_factor_is_refused() {
    assert_configs_refused(
        "scale",
        &[
            ("smolvlm2_tiny", "/scale_factor", 0, "`scale_factor` is 0; it must be at least 1"),
            ("smolvlm2_tiny", "/scale_factor", 3, "`scale_factor` (3) must divide the 4 patches per image side"),
        ],
    );
}

#[test]
fn huge_sizes_are_refused_before_anything_is_allocated() {
    let huge = serde_json::Value::from(1_000_000_000_000u64);
    let cases = [
        (
            "smolvlm2_tiny",
            "/text_config/num_hidden_layers",
            "`text_config.num_hidden_layers` is 1000000000000, above the limit of 1024 for layer counts",
        ),
        (
            "smolvlm2_tiny",
            "/vision_config/num_hidden_layers",
            "`vision_config.num_hidden_layers` is 1000000000000, above the limit of 1024",
        ),
        (
            "smolvlm2_tiny",
            "/text_config/vocab_size",
            "`text_config.vocab_size` is 1000000000000, above the limit of 4194304 for vocabularies",
        ),
        (
            "smolvlm2_tiny",
            "/text_config/intermediate_size",
            "`text_config.intermediate_size` is 1000000000000, above the limit of 65536 for widths",
        ),
        ("gemma3_tiny", "/text_config/num_hidden_layers", "`text_config.num_hidden_layers` is 1000000000000"),
        ("gemma3_tiny", "/mm_tokens_per_image", "`mm_tokens_per_image` is 1000000000000"),
        ("qwen2_5_vl_tiny", "/vision_config/depth", "`vision_config.depth` is 1000000000000"),
        (
            "qwen2_5_vl_tiny",
            "/text_config/max_position_embeddings",
            "`text_config.max_position_embeddings` is 1000000000000, above the limit of 16777216",
        ),
    ];
    for (i, (model, pointer, expected)) in cases.into_iter().enumerate() {
        let dir = model_with_config(model, &format!("huge{i}"), set(pointer, huge.clone()));
        assert_config_error(&dir, expected);
    }
}

#[test]
fn an_empty_chat_template_is_refused_at_load() {
    let dir = copy_model("smolvlm2_tiny", "emptytpl");
    std::fs::write(dir.join("chat_template.jinja"), " \n").unwrap();
    let err = open_err(&dir);
    assert!(err.contains("chat_template.jinja") && err.contains("is empty"), "{err}");
}

#[test]
fn a_template_that_renders_nothing_is_an_empty_prompt_error() {
    let dir = copy_model("smolvlm2_tiny", "silenttpl");
    std::fs::write(dir.join("chat_template.jinja"), "{# nothing #}").unwrap();
    let model = ChatModel::open(&dir, Device::flex()).unwrap();
    let err = chat_err(&model, "hi", None);
    assert!(err.contains("the prompt is empty"), "{err}");
}

#[test]
fn a_template_that_loops_runs_out_of_fuel() {
    let dir = copy_model("smolvlm2_tiny", "looptpl");
    let looping = "{% for a in range(100000) %}{% for b in range(100000) %}{% for c in range(100000) %}x{% endfor %}\
                   {% endfor %}{% endfor %}";
    std::fs::write(dir.join("chat_template.jinja"), looping).unwrap();
    let model = ChatModel::open(&dir, Device::flex()).unwrap();
    let err = chat_err(&model, "hi", None);
    let limit = vlm_burn::processing::TEMPLATE_FUEL;
    assert!(err.contains("chat_template.jinja") && err.contains(&format!("ran past {limit} instructions")), "{err}");
}

/// Writes safetensors bytes with a hand-made header over a copy of a tiny model's weights.
fn model_with_weights(tag: &str, bytes: &[u8]) -> PathBuf {
    let dir = copy_model("smolvlm2_tiny", tag);
    std::fs::write(dir.join("model.safetensors"), bytes).unwrap();
    dir
}

fn safetensors_bytes(header_len: u64, header: &str, data: &[u8]) -> Vec<u8> {
    let mut bytes = header_len.to_le_bytes().to_vec();
    bytes.extend(header.as_bytes());
    bytes.extend(data);
    bytes
}

#[test]
fn a_safetensors_header_longer_than_the_file_is_refused() {
    let header = r#"{"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}}"#;
    let dir = model_with_weights("sthdr", &safetensors_bytes(1 << 40, header, &[0; 4]));
    let err = open_err(&dir);
    assert!(err.contains("model.safetensors") && err.contains("header"), "{err}");
    let dir = model_with_weights("sthdr2", &safetensors_bytes(header.len() as u64 + 1000, header, &[0; 4]));
    let err = open_err(&dir);
    assert!(err.contains("model.safetensors") && err.contains("the header claims"), "{err}");
}

#[test]
fn safetensors_shapes_that_overflow_or_exceed_the_data_are_refused() {
    let overflow = r#"{"a":{"dtype":"F32","shape":[4294967296,4294967296,16],"data_offsets":[0,4]}}"#;
    let dir = model_with_weights("stovf", &safetensors_bytes(overflow.len() as u64, overflow, &[0; 4]));
    let err = open_err(&dir);
    assert!(err.contains("model.safetensors") && err.contains("tensor `a`") && err.contains("overflow"), "{err}");
    let larger = r#"{"a":{"dtype":"F32","shape":[1024,1024],"data_offsets":[0,4]}}"#;
    let dir = model_with_weights("stbig", &safetensors_bytes(larger.len() as u64, larger, &[0; 4]));
    let err = open_err(&dir);
    assert!(err.contains("model.safetensors") && err.contains("tensor `a`") && err.contains("4194304 bytes"), "{err}");
}

/// A GGUF metadata value, as written by [`gguf_file`].
enum Meta {
    U32(u32),
    Str(&'static str),
    Strs(Vec<&'static str>),
}

fn gguf_string(out: &mut Vec<u8>, s: &str) {
    out.extend((s.len() as u64).to_le_bytes());
    out.extend(s.as_bytes());
}

/// A GGUF v3 file: the given counts in the header (which may lie), then the metadata entries and
/// no tensors.
fn gguf_file(n_tensors: u64, n_kv: u64, entries: &[(&str, Meta)]) -> Vec<u8> {
    let mut out = b"GGUF".to_vec();
    out.extend(3u32.to_le_bytes());
    out.extend(n_tensors.to_le_bytes());
    out.extend(n_kv.to_le_bytes());
    for (key, value) in entries {
        gguf_string(&mut out, key);
        match value {
            Meta::U32(v) => {
                out.extend(4u32.to_le_bytes());
                out.extend(v.to_le_bytes());
            }
            Meta::Str(s) => {
                out.extend(8u32.to_le_bytes());
                gguf_string(&mut out, s);
            }
            Meta::Strs(items) => {
                out.extend(9u32.to_le_bytes());
                out.extend(8u32.to_le_bytes());
                out.extend((items.len() as u64).to_le_bytes());
                for s in items {
                    gguf_string(&mut out, s);
                }
            }
        }
    }
    out
}

/// Metadata of a tiny Llama GGUF with `head_count` query heads (no tensors: loading must stop at
/// the config).
fn llama_metadata(head_count: u32) -> Vec<(&'static str, Meta)> {
    vec![
        ("general.architecture", Meta::Str("llama")),
        ("tokenizer.ggml.model", Meta::Str("gpt2")),
        ("tokenizer.ggml.tokens", Meta::Strs(vec!["a", "b", "ab"])),
        ("tokenizer.ggml.merges", Meta::Strs(vec!["a b"])),
        ("tokenizer.ggml.eos_token_id", Meta::U32(0)),
        ("tokenizer.chat_template", Meta::Str("{% for m in messages %}{{ m['content'] }}{% endfor %}")),
        ("llama.embedding_length", Meta::U32(64)),
        ("llama.feed_forward_length", Meta::U32(128)),
        ("llama.block_count", Meta::U32(2)),
        ("llama.attention.head_count", Meta::U32(head_count)),
    ]
}

fn write_gguf(tag: &str, bytes: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vlm-burn-bad-gguf-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("crafted.gguf");
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn a_gguf_with_zero_heads_is_refused() {
    let entries = llama_metadata(0);
    let path = write_gguf("heads", &gguf_file(0, entries.len() as u64, &entries));
    let err = open_err(&path);
    assert!(err.contains("crafted.gguf") && err.contains("`llama.attention.head_count` is 0"), "{err}");
    // The same file with a valid head count gets past the config (to the missing tensors), so the
    // crafted metadata is otherwise sound.
    let entries = llama_metadata(4);
    let path = write_gguf("heads4", &gguf_file(0, entries.len() as u64, &entries));
    let err = open_err(&path);
    assert!(err.contains("crafted.gguf") && err.contains("is missing"), "{err}");
}

#[test]
fn a_gguf_with_an_empty_chat_template_is_refused() {
    let mut entries = llama_metadata(4);
    entries.retain(|(k, _)| *k != "tokenizer.chat_template");
    entries.push(("tokenizer.chat_template", Meta::Str("")));
    let path = write_gguf("tpl", &gguf_file(0, entries.len() as u64, &entries));
    let err = open_err(&path);
    assert!(err.contains("crafted.gguf") && err.contains("`tokenizer.chat_template`: is empty"), "{err}");
}

#[test]
fn a_gguf_vocabulary_listing_a_token_twice_is_refused() {
    // The tokenizer kept one id of the two, so it reported fewer tokens than the ids it could
    // produce (found by the gguf_header fuzz target).
    let mut entries = llama_metadata(4);
    entries.retain(|(k, _)| *k != "tokenizer.ggml.tokens");
    entries.push(("tokenizer.ggml.tokens", Meta::Strs(vec!["a", "b", "ab", "b"])));
    let path = write_gguf("dup", &gguf_file(0, entries.len() as u64, &entries));
    let err = open_err(&path);
    assert!(err.contains("crafted.gguf") && err.contains("token `b` is listed twice (ids 1 and 3)"), "{err}");
}

#[test]
fn gguf_headers_claiming_huge_counts_are_refused() {
    let entries = llama_metadata(4);
    let n = entries.len() as u64;
    for (tensors, keys) in [(u64::MAX / 2, n), (0, u64::MAX / 2), (1 << 40, n), (0, 1 << 40)] {
        let path = write_gguf("counts", &gguf_file(tensors, keys, &entries));
        let err = open_err(&path);
        assert!(
            err.contains("crafted.gguf") && err.contains(&format!("claims {keys} metadata keys and {tensors} tensors")),
            "{err}"
        );
    }
}
