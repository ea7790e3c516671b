//! The CubeCL NF4 kernels (the `wgpu` feature) against the flex kernels, on the adapter wgpu
//! picks by default (llvmpipe on a machine without a GPU; `CUBECL_WGPU_DEFAULT_DEVICE` chooses
//! another): forward, input gradient, the autodiff input gradient, and a whole NF4 tiny SmolVLM2
//! (logits and greedy decoding through the KV cache).

use crate::common;

use burn::tensor::{Device, DeviceKind, Distribution, Tensor, TensorData};
use common::{goldens, max_abs_diff, tiny_dir};
use std::ops::ControlFlow;
use vlm_burn::config::JsonFile;

use vlm_burn::generate::{CausalModel, GenerationConfig, generate};
use vlm_burn::loading::Weights;
use vlm_burn::loading::safetensors::SafetensorsSource;
use vlm_burn::models::VlmInput;
use vlm_burn::models::smolvlm::{SmolVlm, SmolVlmConfig};
use vlm_burn::quant::{Nf4Matrix, Nf4Params, Nf4Tensor};

fn gpu() -> Device {
    Device::wgpu(DeviceKind::DefaultDevice)
}

fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_into_vec::<f32>().unwrap()
}

fn upload<const D: usize>(values: &[f32], shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(values.to_vec(), shape), device)
}

#[test]
fn cubecl_kernels_equal_the_flex_kernels() {
    // Blocks straddling rows, a row starting on a low nibble (7 × 333), a GEMV and batches.
    for (rows, cols, m) in [(96, 128, 5), (64, 32, 61), (64, 64, 1), (7, 333, 3), (576, 192, 1), (130, 576, 17)] {
        let cpu = Device::flex();
        let w = host(Tensor::<2>::random([rows, cols], Distribution::Normal(0.0, 0.05), &cpu));
        let q = Nf4Matrix::quantize(&w, rows, cols, Nf4Params::default()).unwrap();
        let x = host(Tensor::<2>::random([m, cols], Distribution::Normal(0.0, 1.0), &cpu));
        let g = host(Tensor::<2>::random([m, rows], Distribution::Normal(0.0, 1.0), &cpu));

        let (on_cpu, on_gpu) = (Nf4Tensor::new(&q, &cpu), Nf4Tensor::new(&q, &gpu()));
        let y_cpu = host(on_cpu.matmul_t(upload(&x, [m, cols], &cpu)));
        let y_gpu = host(on_gpu.matmul_t(upload(&x, [m, cols], &gpu())));
        let fwd = max_abs_diff("forward", &y_gpu, &y_cpu);
        let gx_cpu = host(on_cpu.matmul(upload(&g, [m, rows], &cpu)));
        let gx_gpu = host(on_gpu.matmul(upload(&g, [m, rows], &gpu())));
        let bwd = max_abs_diff("input gradient", &gx_gpu, &gx_cpu);
        // Both against dense products on the dequantised weight, so equal results are right ones.
        let dense = upload(&q.dequantize(), [rows, cols], &cpu);
        let y_ref = host(upload(&x, [m, cols], &cpu).matmul(dense.clone().transpose()));
        let gx_ref = host(upload(&g, [m, rows], &cpu).matmul(dense));
        let (fwd_ref, bwd_ref) =
            (max_abs_diff("dense forward", &y_gpu, &y_ref), max_abs_diff("dense grad", &gx_gpu, &gx_ref));
        eprintln!(
            "NF4 {rows}×{cols}, m = {m}: wgpu vs flex forward {fwd:.1e}, input gradient {bwd:.1e}; \
             vs dense {fwd_ref:.1e}, {bwd_ref:.1e}"
        );
        assert!(fwd < 1e-4 && bwd < 1e-4, "{rows}×{cols}, m = {m}: forward {fwd}, gradient {bwd}");
        assert!(fwd_ref < 1e-4 && bwd_ref < 1e-4, "{rows}×{cols}, m = {m}: vs dense {fwd_ref}, {bwd_ref}");
        assert_eq!(on_gpu.to_matrix().packed, q.packed, "the codes read back unchanged");
    }
}

#[test]
fn autodiff_through_the_op_on_wgpu_gives_the_flex_gradient() {
    let (rows, cols, m) = (48, 160, 4);
    let cpu = Device::flex();
    let w = host(Tensor::<2>::random([rows, cols], Distribution::Normal(0.0, 0.05), &cpu));
    let q = Nf4Matrix::quantize(&w, rows, cols, Nf4Params::default()).unwrap();
    let x = host(Tensor::<2>::random([m, cols], Distribution::Normal(0.0, 1.0), &cpu));
    let c = host(Tensor::<2>::random([m, rows], Distribution::Normal(0.0, 1.0), &cpu));
    let grad_on = |device: &Device| {
        let nf4 = Nf4Tensor::new(&q, device);
        let xt = upload(&x, [m, cols], device).autodiff().require_grad();
        let loss = (nf4.matmul_t(xt.clone()) * upload(&c, [m, rows], device).autodiff()).sum();
        let grads = loss.backward();
        host(xt.grad(&grads).expect("x gets a gradient"))
    };
    let err = max_abs_diff("grad_x", &grad_on(&gpu()), &grad_on(&cpu));
    eprintln!("autodiff NF4 grad_x, wgpu vs flex: {err:.1e}");
    assert!(err < 1e-4, "{err}");
}

#[test]
fn an_nf4_tiny_smolvlm2_decodes_the_same_on_wgpu_and_flex() {
    let dir = tiny_dir("smolvlm2_tiny");
    let golden = goldens(dir.join("golden.safetensors"));
    let run_on = |device: Device| {
        let config = SmolVlmConfig::from_file(&JsonFile::read(&dir.join("config.json")).unwrap()).unwrap();
        let weights = Weights::new(Box::new(SafetensorsSource::open(&dir).unwrap()), device.clone())
            .with_quantization(Nf4Params::default());
        let model = SmolVlm::load(&weights, config).unwrap();
        let input =
            VlmInput { ids: golden["input_ids"].ids(), pixels: Some(golden["pixel_values"].tensor::<4>(&device)) };
        let logits = host(model.sequence_logits(&input, 0..input.ids.len()).unwrap());
        let config = GenerationConfig::greedy(12, vec![]);
        let tokens = generate(&model, &input, &config, None, |_| ControlFlow::Continue(())).unwrap().tokens;
        (logits, tokens)
    };
    let (gpu_logits, gpu_tokens) = run_on(gpu());
    let (cpu_logits, cpu_tokens) = run_on(Device::flex());
    let err = max_abs_diff("logits", &gpu_logits, &cpu_logits);
    eprintln!("NF4 tiny SmolVLM2, wgpu vs flex: logits max |Δ| {err:.1e}; greedy ids {gpu_tokens:?}");
    assert!(err < 1e-3, "{err}");
    assert_eq!(gpu_tokens, cpu_tokens, "12 greedy ids");
}
