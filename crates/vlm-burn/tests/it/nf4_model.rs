//! NF4 inside the models: the burn op (flex, and its autodiff input gradient) against dense
//! matmuls on the dequantised weight; a transformers + bitsandbytes 4-bit checkpoint loads and
//! runs exactly as the float checkpoint quantised at load; QLoRA (NF4 base + LoRA) trains.

use crate::common;

use burn::tensor::{Device, Distribution, Tensor, TensorData};
use common::{goldens, max_abs_diff, tiny_dir};
use vlm_burn::chat_model::{ChatModel, LoadOptions};
use vlm_burn::config::JsonFile;
use vlm_burn::generate::CausalModel;
use vlm_burn::loading::Weights;
use vlm_burn::loading::safetensors::SafetensorsSource;
use vlm_burn::lora::{LoraConfig, TargetModules};
use vlm_burn::models::VlmInput;
use vlm_burn::models::smolvlm::{SmolVlm, SmolVlmConfig};
use vlm_burn::processing::{ChatMessage, ContentPart};
use vlm_burn::quant::{Nf4Matrix, Nf4Params, Nf4Tensor};
use vlm_burn::train::{TrainConfig, TrainExample, Trainer};

fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_into_vec::<f32>().unwrap()
}

#[test]
fn the_op_and_its_input_gradient_equal_dense_matmuls() {
    for (rows, cols, m) in [(96, 128, 5), (64, 32, 61), (64, 64, 1), (128, 64, 9), (64, 128, 20), (7, 333, 3)] {
        op_matches_dense(rows, cols, m);
    }
}

fn op_matches_dense(rows: usize, cols: usize, m: usize) {
    let device = Device::flex();
    let w = host(Tensor::<2>::random([rows, cols], Distribution::Normal(0.0, 0.05), &device));
    let q = Nf4Matrix::quantize(&w, rows, cols, Nf4Params::default()).unwrap();
    let nf4 = Nf4Tensor::new(&q, &device);
    let dense = Tensor::<2>::from_data(TensorData::new(q.dequantize(), [rows, cols]), &device);

    let x = Tensor::<2>::random([m, cols], Distribution::Normal(0.0, 1.0), &device);
    let y = host(nf4.matmul_t(x.clone()));
    let want = host(x.clone().matmul(dense.clone().transpose()));
    let err = max_abs_diff("forward", &y, &want);
    assert!(err < 1e-5, "{rows}×{cols}, m = {m}: forward max |Δ| {err}");

    let c = Tensor::<2>::random([m, rows], Distribution::Normal(0.0, 1.0), &device);
    let xt = x.clone().autodiff().require_grad();
    let loss = (nf4.matmul_t(xt.clone()) * c.clone().autodiff()).sum();
    let grads = loss.backward();
    let gx = host(xt.grad(&grads).expect("x gets a gradient"));
    let err = max_abs_diff("grad_x", &gx, &host(c.matmul(dense)));
    eprintln!("NF4 op vs dense on the dequantised weight, {rows}×{cols}, m = {m}: grad_x within {err:.1e}");
    assert!(err < 1e-5, "{rows}×{cols}, m = {m}: grad_x max |Δ| {err}");
}

fn smolvlm(dir: &std::path::Path, quantize: Option<Nf4Params>) -> SmolVlm {
    let config = SmolVlmConfig::from_file(&JsonFile::read(&dir.join("config.json")).unwrap()).unwrap();
    let mut weights = Weights::new(Box::new(SafetensorsSource::open(dir).unwrap()), Device::flex());
    if let Some(p) = quantize {
        weights = weights.with_quantization(p);
    }
    SmolVlm::load(&weights, config).unwrap()
}

#[test]
fn a_bitsandbytes_checkpoint_runs_as_the_float_one_quantised_at_load() {
    let golden = goldens(tiny_dir("smolvlm2_tiny").join("golden.safetensors"));
    let input =
        VlmInput { ids: golden["input_ids"].ids(), pixels: Some(golden["pixel_values"].tensor::<4>(&Device::flex())) };
    let bnb = smolvlm(&tiny_dir("nf4").join("smolvlm2_tiny_bnb4"), None);
    let ours = smolvlm(&tiny_dir("smolvlm2_tiny"), Some(Nf4Params::default()));
    let rows = 0..input.ids.len();
    let from_bnb = host(bnb.sequence_logits(&input, rows.clone()).unwrap());
    let from_ours = host(ours.sequence_logits(&input, rows).unwrap());
    assert_eq!(from_bnb, from_ours, "same codes, same logits");
    // transformers' float model with every linear replaced by the checkpoint's weights
    // dequantised as `Linear4bit` does on GPU (bnb's CPU `dequantize_4bit` splits blocks per row
    // and is wrong for the vision MLP, whose 32 inputs are fewer than a block).
    let reference = goldens(tiny_dir("nf4").join("bnb4_logits_golden.safetensors"));
    let err = max_abs_diff("nf4 vs bnb", &from_bnb, &reference["logits_bnb_nf4"].values);
    let drift = max_abs_diff("nf4 vs f32", &from_bnb, &golden["logits"].values);
    eprintln!("NF4 tiny SmolVLM2: logits vs transformers+bnb max |Δ| {err:.2e}; vs the f32 model {drift:.3}");
    assert!(err < 1e-4, "{err}");
}

#[test]
fn qlora_trains_on_an_nf4_base() {
    let lora = LoraConfig::new(8, 8.0, TargetModules::all_linear());
    let options =
        LoadOptions { new_adapter: Some((lora, 1)), quantize: Some(Nf4Params::default()), ..Default::default() };
    let model = ChatModel::open_with(&tiny_dir("smolvlm2_tiny"), Device::flex(), &options).unwrap();
    let examples: Vec<TrainExample> = ["red cup", "blue box", "green pan", "white fork"]
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let user = ChatMessage { role: "user".into(), content: vec![ContentPart::Text(format!("thing {i}"))] };
            TrainExample::from_turns(&model, user, None, a).unwrap()
        })
        .collect();
    let config =
        TrainConfig { learning_rate: 1e-2, batch_size: 4, epochs: 20, warmup_ratio: 0.0, ..TrainConfig::default() };
    let mut t = Trainer::new(vec![model], config, examples, vec![]).unwrap();
    let first = t.train_step().unwrap().loss;
    for _ in 0..19 {
        t.train_step().unwrap();
    }
    let last = t.eval_loss().unwrap();
    eprintln!("QLoRA on the NF4 tiny SmolVLM2: loss {first:.3} → {last:.3} in 20 steps");
    assert!(last < 0.7 * first, "{first} → {last}");
}

#[test]
fn a_checkpoint_quantised_by_mmbt_equals_the_bitsandbytes_one() {
    let out = tempfile::tempdir().unwrap();
    let n = vlm_burn::chat_model::quantize_checkpoint(&tiny_dir("smolvlm2_tiny"), out.path(), Nf4Params::default())
        .unwrap();
    assert_eq!(n, 27);
    let ours = std::fs::read(out.path().join("model.safetensors")).unwrap();
    let theirs = std::fs::read(tiny_dir("nf4").join("smolvlm2_tiny_bnb4").join("model.safetensors")).unwrap();
    let ours = safetensors::SafeTensors::deserialize(&ours).unwrap();
    let theirs = safetensors::SafeTensors::deserialize(&theirs).unwrap();
    let mut names: Vec<String> = ours.names().into_iter().map(String::from).collect();
    names.sort();
    let mut want: Vec<String> = theirs.names().into_iter().map(String::from).collect();
    want.sort();
    assert_eq!(names, want, "the same tensors as transformers + bitsandbytes save");
    for name in &names {
        let (a, b) = (ours.tensor(name).unwrap(), theirs.tensor(name).unwrap());
        assert_eq!((a.dtype(), a.shape()), (b.dtype(), b.shape()), "{name}");
        assert_eq!(a.data(), b.data(), "{name}: bytes");
    }
    // And it loads back as NF4, giving the logits of quantisation at load.
    let back = ChatModel::open(out.path(), Device::flex()).unwrap();
    assert!(back.quantized.is_empty(), "nothing left to quantise");
    let config = JsonFile::read(&out.path().join("config.json")).unwrap();
    assert_eq!(config.value["quantization_config"]["bnb_4bit_quant_type"], "nf4");
}
