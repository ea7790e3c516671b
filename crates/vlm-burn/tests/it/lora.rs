//! PEFT LoRA adapters on the tiny models: logits with the adapter applied beside the weights
//! and merged into them equal PEFT's (peft 0.22.0, transformers 5.27.1), an adapter saved by
//! mmbt reads back equal, and adapters that do not fit are refused.

use crate::common;

use burn::tensor::Device;
use common::{assert_close, goldens, manifest, max_abs_diff, tiny_dir};
use vlm_burn::chat_model::{ChatModel, LoadOptions};
use vlm_burn::lora::{BasePrecision, LoraAdapter, LoraConfig, TargetModules};
use vlm_burn::processing::image::load_image;
use vlm_burn::quant::Nf4Params;

const MODELS: [&str; 3] = ["smolvlm2_tiny", "gemma3_tiny", "qwen2_5_vl_tiny"];

fn logits(model: &ChatModel, name: &str) -> Vec<f32> {
    let prompt = manifest(name)["prompt_text"].as_str().unwrap().to_string();
    let image = load_image(&tiny_dir("images").join("gradient_64x64.png")).unwrap();
    let input = model.prepare(&prompt, Some(&image)).unwrap();
    let golden = goldens(tiny_dir(name).join("golden.safetensors"));
    assert_eq!(input.ids(), golden["input_ids"].ids().as_slice(), "{name}: prompt ids");
    model.sequence_logits(&input).unwrap().into_data().try_into_vec::<f32>().unwrap()
}

fn open(name: &str, options: &LoadOptions) -> ChatModel {
    ChatModel::open_with(&tiny_dir(name), Device::flex(), options).unwrap()
}

#[test]
fn applied_and_merged_adapters_match_peft() {
    for name in MODELS {
        let golden = goldens(tiny_dir(name).join("lora_golden.safetensors"));
        let adapter = Some(tiny_dir(name).join("lora"));
        let active = open(name, &LoadOptions { adapter: adapter.clone(), ..Default::default() });
        let n_files = LoraAdapter::read(&tiny_dir(name).join("lora")).unwrap().modules.len();
        assert_eq!(active.lora.as_ref().unwrap().modules().len(), n_files, "{name}: every module applied");
        let got = logits(&active, name);
        let base = max_abs_diff("base", &got, &golden_logits(name));
        eprintln!(
            "{name}: adapter vs PEFT max |Δ| {:.2e} (adapter vs base {base:.2})",
            max_abs_diff("adapter", &got, &golden["logits_with_adapter"].values)
        );
        assert!(base > 0.1, "{name}: the adapter must change the logits");
        assert_close(&format!("{name} logits_with_adapter"), &got, &golden["logits_with_adapter"].values, 1e-5);
        let merged = open(name, &LoadOptions { adapter, merge_adapter: true, ..Default::default() });
        assert!(merged.lora.is_none());
        let got = logits(&merged, name);
        eprintln!(
            "{name}: merged vs PEFT max |Δ| {:.2e}",
            max_abs_diff("merged", &got, &golden["logits_merged"].values)
        );
        assert_close(&format!("{name} logits_merged"), &got, &golden["logits_merged"].values, 1e-5);
    }
}

#[test]
fn fresh_adapters_cover_what_peft_targets_and_change_nothing() {
    for name in MODELS {
        let reference = LoraAdapter::read(&tiny_dir(name).join("lora")).unwrap();
        let config = LoraConfig::new(4, 4.0, reference.config.target_modules.clone());
        let fresh = open(name, &LoadOptions { new_adapter: Some((config, 7)), ..Default::default() });
        let set = fresh.lora.as_ref().unwrap();
        let mut got: Vec<String> = set.modules().iter().map(|m| m.peft_path.clone()).collect();
        let mut want: Vec<String> = reference.modules.values().map(|m| m.peft_path.clone()).collect();
        got.sort();
        want.sort();
        assert_eq!(got, want, "{name}: PEFT names of the injected modules");
        // B starts at zero, so the model is the base model.
        let base = golden_logits(name);
        assert_close(&format!("{name} fresh adapter"), &logits(&fresh, name), &base, 1e-5);
    }
}

fn golden_logits(name: &str) -> Vec<f32> {
    goldens(tiny_dir(name).join("golden.safetensors"))["logits"].values.clone()
}

#[test]
fn saved_adapters_read_back_equal() {
    let dir = tempfile::tempdir().unwrap();
    let model = open(
        "smolvlm2_tiny",
        &LoadOptions { adapter: Some(tiny_dir("smolvlm2_tiny").join("lora")), ..Default::default() },
    );
    let adapter = model.adapter().unwrap();
    adapter.write(dir.path()).unwrap();
    let back = LoraAdapter::read(dir.path()).unwrap();
    assert_eq!(back, adapter);
    assert_eq!(back.trained_base, Some(BasePrecision::Float), "saved with the base it adapts");
    let peft = LoraAdapter::read(&tiny_dir("smolvlm2_tiny").join("lora")).unwrap();
    assert_eq!((back.config, back.modules), (peft.config, peft.modules));
    assert_eq!(peft.trained_base, None, "PEFT's files do not record it");
}

#[test]
fn an_adapter_applied_to_another_base_than_it_was_trained_beside_warns() {
    let dir = tempfile::tempdir().unwrap();
    let name = "smolvlm2_tiny";
    let fixture = Some(tiny_dir(name).join("lora"));
    // An adapter of unknown origin (PEFT's file) warns on no base.
    let quantize = Some(Nf4Params::default());
    assert!(open(name, &LoadOptions { adapter: fixture.clone(), quantize, ..Default::default() }).warnings.is_empty());
    let float = open(name, &LoadOptions { adapter: fixture, ..Default::default() });
    assert_eq!(float.base, BasePrecision::Float);
    float.adapter().unwrap().write(dir.path()).unwrap();
    let adapter = Some(dir.path().to_path_buf());
    assert!(open(name, &LoadOptions { adapter: adapter.clone(), ..Default::default() }).warnings.is_empty());
    let nf4 = open(name, &LoadOptions { adapter, quantize, ..Default::default() });
    assert_eq!(nf4.base, BasePrecision::Nf4);
    assert_eq!(nf4.warnings.len(), 1, "{:?}", nf4.warnings);
    assert!(
        nf4.warnings[0].contains("trained beside the float base but is applied to an NF4 base"),
        "{:?}",
        nf4.warnings
    );
    // Saved from the NF4 model, the adapter says so, and warns on the float base.
    nf4.adapter().unwrap().write(dir.path()).unwrap();
    let back = open(name, &LoadOptions { adapter: Some(dir.path().to_path_buf()), ..Default::default() });
    assert!(
        back.warnings[0].contains("trained beside an NF4 base but is applied to the float base"),
        "{:?}",
        back.warnings
    );
}

#[test]
fn an_adapter_for_another_model_is_refused() {
    let err = ChatModel::open_with(
        &tiny_dir("smolvlm2_tiny"),
        Device::flex(),
        &LoadOptions { adapter: Some(tiny_dir("gemma3_tiny").join("lora")), ..Default::default() },
    )
    .err()
    .expect("a Gemma adapter on SmolVLM must fail")
    .to_string();
    assert!(err.contains("shape") || err.contains("another base model"), "{err}");
    let only_text = LoraConfig::new(2, 2.0, TargetModules::Names(vec!["q_proj".into()]));
    let model = open("smolvlm2_tiny", &LoadOptions { new_adapter: Some((only_text, 1)), ..Default::default() });
    assert!(model.lora.unwrap().modules().iter().all(|m| m.peft_path.ends_with("q_proj")));
}
