//! Helpers shared by the parity tests: fixture paths, golden tensors, tolerance checks.
#![allow(dead_code)]

use std::collections::HashMap;
use std::path::PathBuf;

use burn::tensor::{Device, Tensor, TensorData};
use safetensors::SafeTensors;
use safetensors::tensor::Dtype;
use vlm_burn::models::siglip::SiglipVision;

/// `data/fixtures/tiny_vlms/<name>` in the workspace.
pub fn tiny_dir(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/fixtures/tiny_vlms").join(name)
}

/// A golden tensor: shape and values (integers converted to f32, ids kept exact below 2^24).
#[derive(Debug, Clone)]
pub struct Golden {
    pub shape: Vec<usize>,
    pub values: Vec<f32>,
}

impl Golden {
    pub fn ids(&self) -> Vec<u32> {
        self.values.iter().map(|&v| v as u32).collect()
    }
    pub fn tensor<const D: usize>(&self, device: &Device) -> Tensor<D> {
        let shape: [usize; D] = self.shape.clone().try_into().expect("rank");
        Tensor::from_data(TensorData::new(self.values.clone(), shape), device)
    }
}

/// Every tensor of a golden safetensors file.
pub fn goldens(path: PathBuf) -> HashMap<String, Golden> {
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let st = SafeTensors::deserialize(&bytes).expect("golden file");
    st.iter()
        .map(|(name, view)| {
            let data = view.data();
            let values: Vec<f32> = match view.dtype() {
                Dtype::F32 => data.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect(),
                Dtype::I64 => data.chunks_exact(8).map(|c| i64::from_le_bytes(c.try_into().unwrap()) as f32).collect(),
                Dtype::I32 => data.chunks_exact(4).map(|c| i32::from_le_bytes(c.try_into().unwrap()) as f32).collect(),
                Dtype::BOOL | Dtype::U8 => data.iter().map(|&b| b as f32).collect(),
                other => panic!("golden {name}: unexpected dtype {other:?}"),
            };
            (name.to_string(), Golden { shape: view.shape().to_vec(), values })
        })
        .collect()
}

/// The golden.json manifest of a tiny model.
pub fn manifest(name: &str) -> serde_json::Value {
    let path = tiny_dir(name).join("golden.json");
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

/// Largest absolute difference; panics with the stage name when shapes differ.
pub fn max_abs_diff(stage: &str, got: &[f32], want: &[f32]) -> f32 {
    assert_eq!(got.len(), want.len(), "{stage}: {} values, golden has {}", got.len(), want.len());
    got.iter().zip(want).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max)
}

/// Asserts `max |got − want| ≤ tol` and prints the figure.
pub fn assert_close(stage: &str, got: &[f32], want: &[f32], tol: f32) {
    let diff = max_abs_diff(stage, got, want);
    eprintln!("{stage}: max |Δ| = {diff:.3e} (tolerance {tol:.0e})");
    assert!(diff <= tol, "{stage}: max |Δ| = {diff} > {tol}");
}

/// Host copy of a tensor.
pub fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().expect("f32 tensor")
}

/// The golden pixels through `tower`, checked against transformers: every hidden state the golden
/// file holds (at least one) and the last hidden state, within 1e-4. Returns the pixels and the
/// last hidden state.
pub fn checked_vision_tower(tower: &SiglipVision, golden: &HashMap<String, Golden>) -> (Tensor<4>, Tensor<3>) {
    let pixels = golden["pixel_values"].tensor::<4>(&Device::flex());
    let (last, hidden) = tower.forward(pixels.clone(), true);
    let held = golden.keys().filter(|k| k.starts_with("vision.hidden_states.")).count();
    assert!(held > 0 && hidden.len() >= held, "{} hidden states, the golden file holds {held}", hidden.len());
    for (i, h) in hidden.iter().take(held).enumerate() {
        let key = format!("vision.hidden_states.{i}");
        assert_close(&key, &values(h.clone()), &golden[&key].values, 1e-4);
    }
    assert_close("vision.last_hidden_state", &values(last.clone()), &golden["vision.last_hidden_state"].values, 1e-4);
    (pixels, last)
}
