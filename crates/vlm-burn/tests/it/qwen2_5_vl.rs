//! Qwen2.5-VL against the transformers 5.27.1 goldens of the tiny random checkpoint in
//! `data/fixtures/tiny_vlms/qwen2_5_vl_tiny`: config layouts, preprocessing, prompt ids, M-RoPE
//! positions, window layout, vision states, image features, logits and cached greedy decoding.

use std::path::PathBuf;

use burn::tensor::{Device, Tensor};
use safetensors::{Dtype, SafeTensors};
use serde_json::Value;
use vlm_burn::config::JsonFile;
use vlm_burn::generate::{CausalModel, GenerationConfig, argmax, generate};
use vlm_burn::loading::Weights;
use vlm_burn::loading::safetensors::SafetensorsSource;
use vlm_burn::models::qwen2_5_vl::{QwenPixels, QwenVl, QwenVlConfig, QwenVlInput, rope_index};
use vlm_burn::processing::image::load_image;
use vlm_burn::processing::qwen_image::{QwenImage, QwenImageProcessor};
use vlm_burn::processing::{ChatMessage, ChatTemplate, ContentPart, ContentStyle, TextTokenizer};

/// Logit / activation tolerance of the acceptance criteria (f32).
const TOL: f32 = 1e-4;

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/fixtures/tiny_vlms")
}

fn model_dir() -> PathBuf {
    fixtures().join("qwen2_5_vl_tiny")
}

/// `golden.safetensors` and `golden.json`.
struct Golden {
    bytes: Vec<u8>,
    json: Value,
}

impl Golden {
    fn load() -> Self {
        let dir = model_dir();
        let bytes = std::fs::read(dir.join("golden.safetensors")).unwrap();
        let json = serde_json::from_str(&std::fs::read_to_string(dir.join("golden.json")).unwrap()).unwrap();
        Golden { bytes, json }
    }

    fn view(&self, name: &str) -> (Dtype, Vec<usize>, Vec<u8>) {
        let st = SafeTensors::deserialize(&self.bytes).unwrap();
        let t = st.tensor(name).unwrap_or_else(|e| panic!("golden {name}: {e}"));
        (t.dtype(), t.shape().to_vec(), t.data().to_vec())
    }

    fn floats(&self, name: &str) -> (Vec<usize>, Vec<f32>) {
        let (dtype, shape, data) = self.view(name);
        assert_eq!(dtype, Dtype::F32, "{name}");
        (shape, data.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect())
    }

    fn ints(&self, name: &str) -> Vec<i64> {
        let (dtype, _, data) = self.view(name);
        assert_eq!(dtype, Dtype::I64, "{name}");
        data.chunks_exact(8).map(|b| i64::from_le_bytes(b.try_into().unwrap())).collect()
    }

    fn ids(&self, name: &str) -> Vec<u32> {
        self.ints(name).into_iter().map(|i| i as u32).collect()
    }

    fn json_ids(&self, key: &str) -> Vec<u32> {
        self.json[key].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as u32).collect()
    }
}

fn host<const D: usize>(t: Tensor<D>) -> (Vec<usize>, Vec<f32>) {
    let dims = t.dims().to_vec();
    (dims, t.into_data().try_into_vec::<f32>().unwrap())
}

/// Asserts equal shapes and max |Δ| ≤ `tol`; prints and returns the max |Δ|.
fn assert_close(name: &str, got: (Vec<usize>, Vec<f32>), want: (Vec<usize>, Vec<f32>), tol: f32) -> f32 {
    let (got_shape, got) = got;
    let (want_shape, want) = want;
    let strip = |s: &[usize]| s.iter().copied().filter(|&d| d != 1).collect::<Vec<_>>();
    assert_eq!(strip(&got_shape), strip(&want_shape), "{name}: shape");
    let diff = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    println!("{name}: max |Δ| = {diff:.3e}");
    assert!(diff <= tol, "{name}: max |Δ| {diff} > {tol}");
    diff
}

fn device() -> Device {
    Device::flex()
}

fn load_model() -> QwenVl {
    let dir = model_dir();
    let config = QwenVlConfig::from_file(&JsonFile::read(&dir.join("config.json")).unwrap()).unwrap();
    let weights = Weights::new(Box::new(SafetensorsSource::open(&dir).unwrap()), device());
    QwenVl::load(&weights, config).unwrap()
}

fn processor() -> QwenImageProcessor {
    QwenImageProcessor::from_dir(&model_dir()).unwrap()
}

fn image(name: &str) -> QwenImage {
    processor().preprocess(&load_image(&fixtures().join("images").join(name)).unwrap()).unwrap()
}

/// The image prompt of the goldens: image, then the question, as the processor builds it.
fn image_prompt_ids(img: &QwenImage) -> (String, Vec<u32>) {
    let dir = model_dir();
    let template = ChatTemplate::from_model_dir(&dir).unwrap();
    let message = ChatMessage {
        role: "user".into(),
        content: vec![ContentPart::Image, ContentPart::Text("What is in the image?".into())],
    };
    let text = template.render(&[message], true, ContentStyle::Parts).unwrap();
    let expanded = processor().expand_prompt(&text, std::slice::from_ref(img)).unwrap();
    let tokenizer = TextTokenizer::from_file(&dir.join("tokenizer.json")).unwrap();
    let ids = tokenizer.encode(&expanded, false).unwrap();
    (expanded, ids)
}

fn image_input(golden_prefix: &str, img: &QwenImage) -> QwenVlInput {
    let golden = Golden::load();
    let pixels = QwenPixels::from_images(std::slice::from_ref(img), &device()).unwrap();
    QwenVlInput { ids: golden.ids(&format!("{golden_prefix}input_ids")), images: Some(pixels) }
}

#[test]
fn both_config_layouts_give_the_same_config() {
    let dir = model_dir();
    let v5 = QwenVlConfig::from_file(&JsonFile::read(&dir.join("config.json")).unwrap()).unwrap();
    let hub = QwenVlConfig::from_file(&JsonFile::read(&dir.join("config_hub.json")).unwrap()).unwrap();
    assert_eq!(v5, hub);
    assert_eq!(v5.text.mrope_section, [2, 3, 3]);
    assert_eq!(v5.text.rope_theta, 1e6);
    assert_eq!(v5.vision.fullatt_block_indexes, [1, 3]);
    assert_eq!(v5.vision.window_units(), 2);
    assert_eq!(v5.vision.row_len(), 384);
    assert_eq!((v5.image_token_id, v5.vision_start_token_id, v5.vision_end_token_id), (12, 9, 10));

    let v5 = processor();
    let hub = QwenImageProcessor::from_file(&JsonFile::read(&dir.join("preprocessor_config.json")).unwrap()).unwrap();
    assert_eq!(v5, hub);
    assert_eq!((v5.min_pixels, v5.max_pixels, v5.patch_size), (1024, 16384, 8));
}

#[test]
fn pixels_match_the_torchvision_and_pil_goldens() {
    let golden = Golden::load();
    let square = image("gradient_64x64.png");
    assert_eq!(square.grid, [1, 8, 8]);
    assert_close(
        "square pixel_values (torchvision)",
        (vec![64, 384], square.rows),
        golden.floats("pixel_values"),
        1e-5,
    );
    let wide = image("pattern_80x48.png");
    assert_eq!(wide.grid, [1, 6, 10]);
    let rows = (vec![60, 384], wide.rows);
    assert_close("wide pixel_values (torchvision)", rows.clone(), golden.floats("wide.pixel_values"), 1e-5);
    // The PIL backend rescales and normalises in two steps; within one u8 level (1/(255·std)).
    assert_close("wide pixel_values (PIL)", rows, golden.floats("wide.pil.pixel_values"), 0.016);
}

#[test]
fn prompt_ids_match_the_processor() {
    let golden = Golden::load();
    let (expanded, ids) = image_prompt_ids(&image("gradient_64x64.png"));
    assert_eq!(expanded, golden.json["expanded_text"].as_str().unwrap());
    assert_eq!(ids, golden.ids("input_ids"));
    let (_, wide_ids) = image_prompt_ids(&image("pattern_80x48.png"));
    assert_eq!(wide_ids, golden.ids("wide.input_ids"));

    let dir = model_dir();
    let template = ChatTemplate::from_model_dir(&dir).unwrap();
    let text = template.render(&[ChatMessage::text("user", "Hello! How are you?")], true, ContentStyle::Parts).unwrap();
    assert_eq!(text, golden.json["text_only_prompt"].as_str().unwrap());
    let tokenizer = TextTokenizer::from_file(&dir.join("tokenizer.json")).unwrap();
    assert_eq!(tokenizer.encode(&text, false).unwrap(), golden.ids("text_only.input_ids"));

    let two_placeholders = format!("{text}<|image_pad|><|image_pad|>");
    assert!(processor().expand_prompt(&two_placeholders, &[image("gradient_64x64.png")]).is_err());
}

#[test]
fn rope_index_and_window_layout_match() {
    let golden = Golden::load();
    let model = load_model();
    for (prefix, file) in [("", "gradient_64x64.png"), ("wide.", "pattern_80x48.png")] {
        let input = image_input(prefix, &image(file));
        let (positions, delta) = model.positions(&input).unwrap();
        let want = golden.ints(&format!("{prefix}position_ids_3d"));
        let n = positions.len();
        let got: Vec<i64> = (0..3).flat_map(|axis| positions.iter().map(move |p| p[axis])).collect();
        assert_eq!(got, want, "{prefix}position_ids_3d");
        assert_eq!(want.len(), 3 * n);
        assert_eq!(delta, golden.ints(&format!("{prefix}rope_deltas"))[0], "{prefix}rope_deltas");

        let output = model.vision.forward(input.images.as_ref().unwrap(), false).unwrap();
        let index: Vec<i64> = output.layout.window_index.iter().map(|&i| i as i64).collect();
        assert_eq!(index, golden.ints(&format!("{prefix}vision.window_index")));
        let bounds: Vec<i64> = output.layout.window_bounds.iter().map(|&i| i as i64).collect();
        assert_eq!(bounds, golden.ints(&format!("{prefix}vision.cu_window_seqlens")));
    }
    // Text-only: ordinary positions, no delta. Placeholder count mismatches are errors.
    let (positions, delta) = rope_index(&[1, 2, 3], 12, &[], 2).unwrap();
    assert_eq!((positions, delta), (vec![[0; 3], [1; 3], [2; 3]], 0));
    assert!(rope_index(&[1, 12, 12, 12], 12, &[[1, 4, 4]], 2).is_err());
    assert!(rope_index(&[1, 12, 12, 12, 12, 12], 12, &[[1, 4, 4]], 2).is_err());
    assert!(rope_index(&[1, 2], 12, &[[1, 4, 4]], 2).is_err());
}

#[test]
fn vision_states_and_image_features_match() {
    let golden = Golden::load();
    let model = load_model();
    for (prefix, file) in [("", "gradient_64x64.png"), ("wide.", "pattern_80x48.png")] {
        let input = image_input(prefix, &image(file));
        let output = model.vision.forward(input.images.as_ref().unwrap(), true).unwrap();
        for (i, state) in output.hidden_states.iter().enumerate() {
            let name = format!("{prefix}vision.hidden_states_window_order.{i}");
            assert_close(&name, host(state.clone()), golden.floats(&name), TOL);
        }
        let name = format!("{prefix}vision.last_hidden_state_window_order");
        let last = output.hidden_states.last().unwrap().clone();
        assert_close(&name, host(last), golden.floats(&name), TOL);
        let name = format!("{prefix}image_features");
        assert_close(&name, host(output.features), golden.floats(&name), TOL);
    }
}

#[test]
fn embeddings_and_logits_match() {
    let golden = Golden::load();
    let model = load_model();
    for (prefix, file) in [("", "gradient_64x64.png"), ("wide.", "pattern_80x48.png")] {
        let input = image_input(prefix, &image(file));
        let name = format!("{prefix}lm.inputs_embeds");
        assert_close(&name, host(model.input_embeds(&input).unwrap()), golden.floats(&name), TOL);
        let out = model.run_prompt(&input, prefix.is_empty()).unwrap();
        if prefix.is_empty() {
            for i in 0..2 {
                let name = format!("lm.hidden_states.{i}");
                assert_close(&name, host(out.layer_hidden[i].clone()), golden.floats(&name), TOL);
            }
            // transformers' last hidden state is after the final norm.
            assert_close("lm.hidden_states.2", host(out.hidden.clone()), golden.floats("lm.hidden_states.2"), TOL);
        }
        let name = format!("{prefix}logits");
        assert_close(&name, host(model.text.logits(out.hidden)), golden.floats(&name), TOL);
    }
    let input = QwenVlInput { ids: golden.ids("text_only.input_ids"), images: None };
    let out = model.run_prompt(&input, false).unwrap();
    assert_close("text_only.logits", host(model.text.logits(out.hidden)), golden.floats("text_only.logits"), TOL);
}

/// Feeds the golden continuation through the KV cache and checks our argmax at every step whose
/// top-1/top-2 gap is well above the logit tolerance; returns how many steps were checked.
fn check_teacher_forced(model: &QwenVl, input: &QwenVlInput, want: &[u32]) -> usize {
    let (mut state, mut logits) = model.prefill(input).unwrap();
    let mut checked = 0;
    for &token in want {
        let top = argmax(&logits);
        let second =
            logits.iter().enumerate().filter(|&(i, _)| i as u32 != top).map(|(_, &v)| v).fold(f32::MIN, f32::max);
        if logits[top as usize] - second > 10.0 * TOL {
            assert_eq!(top, token, "greedy id (gap {})", logits[top as usize] - second);
            checked += 1;
        }
        logits = model.step(token, &mut state).unwrap();
    }
    checked
}

#[test]
fn cached_greedy_decoding_matches() {
    let golden = Golden::load();
    let model = load_model();
    let square = image_input("", &image("gradient_64x64.png"));
    let checked = check_teacher_forced(&model, &square, &golden.json_ids("generated_ids"));
    println!("image prompt: {checked} of 8 greedy ids had a clear top-1 and matched");
    assert!(checked >= 6);

    // The wide-image and text prompts have no near-ties (gaps 4e-3, 9e-4): plain generation.
    let config = GenerationConfig::greedy(8, vec![]);
    let wide = image_input("wide.", &image("pattern_80x48.png"));
    let out = generate(&model, &wide, &config, None, |_| std::ops::ControlFlow::Continue(())).unwrap();
    assert_eq!(out.tokens, golden.json_ids("wide.generated_ids"));
    let text = QwenVlInput { ids: golden.ids("text_only.input_ids"), images: None };
    let out = generate(&model, &text, &config, None, |_| std::ops::ControlFlow::Continue(())).unwrap();
    assert_eq!(out.tokens, golden.json_ids("text_only_generated_ids"));
}

#[test]
fn bad_inputs_are_errors() {
    let model = load_model();
    let img = image("gradient_64x64.png");
    let pixels = QwenPixels::from_images(std::slice::from_ref(&img), &device()).unwrap();
    // 15 placeholders for a 16-token image.
    let mut ids = vec![1u32, 9];
    ids.extend(std::iter::repeat_n(12, 15));
    ids.push(10);
    assert!(model.prefill(&QwenVlInput { ids, images: Some(pixels.clone()) }).is_err());
    // Grid that does not match the rows.
    let wrong = QwenPixels { rows: pixels.rows, grids: vec![[1, 8, 6]] };
    assert!(model.image_features(&wrong).is_err());
    // A token id outside the vocabulary.
    assert!(model.prefill(&QwenVlInput { ids: vec![1, 398], images: None }).is_err());
}
