//! Writing a quantised checkpoint: a model directory whose linear layers are stored as
//! transformers + bitsandbytes store 4-bit NF4 weights, so that mmbt (and transformers with
//! bitsandbytes) load it without quantising again.

use std::path::Path;

use safetensors::tensor::Dtype;

use super::nf4::{Nf4Matrix, Nf4Params};
use crate::error::{Result, VlmError};
use crate::loading::WeightSource;
use crate::loading::safetensors::{SafetensorsSource, TensorEntry, write_file};

/// Writes `out/model.safetensors`: every `{prefix}.weight` of `linears` quantised to NF4 in
/// bitsandbytes' layout (packed codes, absmax, code books, quant state), every other tensor
/// copied as stored. Returns the number of quantised weights.
pub fn write_nf4_safetensors(
    src: &SafetensorsSource,
    linears: &[String],
    params: Nf4Params,
    out: &Path,
) -> Result<usize> {
    let mut entries: Vec<TensorEntry> = Vec::new();
    let mut quantized = 0;
    for name in src.names() {
        let (dtype, bytes) =
            src.bytes(&name).ok_or_else(|| VlmError::bad_weights(src.origin(), format!("`{name}` vanished")))?;
        let shape = src.shape(&name).unwrap_or_default();
        let is_linear = name.strip_suffix(".weight").is_some_and(|p| linears.iter().any(|l| l == p));
        if !is_linear {
            entries.push((name, dtype, shape, bytes.to_vec()));
            continue;
        }
        let [rows, cols] = shape[..] else {
            return Err(VlmError::bad_weights(src.origin(), format!("linear weight `{name}` is not 2-D")));
        };
        let mut matrix = Nf4Matrix::quantize(&src.read(&name)?.data, rows, cols, params)?;
        matrix.source_dtype = match dtype {
            Dtype::BF16 => "bfloat16",
            Dtype::F16 => "float16",
            _ => "float32",
        }
        .into();
        let parts = matrix.to_bnb_parts();
        let f32_bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let n_packed = parts.packed.len();
        entries.push((name.clone(), Dtype::U8, vec![n_packed, 1], parts.packed.clone()));
        let absmax_len = if parts.absmax_is_u8 { parts.absmax.len() } else { parts.absmax.len() / 4 };
        let absmax_dtype = if parts.absmax_is_u8 { Dtype::U8 } else { Dtype::F32 };
        entries.push((format!("{name}.absmax"), absmax_dtype, vec![absmax_len], parts.absmax.clone()));
        entries.push((format!("{name}.quant_map"), Dtype::F32, vec![16], f32_bytes(&parts.quant_map)));
        if let (Some(a2), Some(map)) = (&parts.nested_absmax, &parts.nested_quant_map) {
            entries.push((format!("{name}.nested_absmax"), Dtype::F32, vec![a2.len()], f32_bytes(a2)));
            entries.push((format!("{name}.nested_quant_map"), Dtype::F32, vec![map.len()], f32_bytes(map)));
        }
        let json = parts.quant_state_json.clone();
        entries.push((format!("{name}.quant_state.bitsandbytes__nf4"), Dtype::U8, vec![json.len()], json));
        quantized += 1;
    }
    entries.sort_by(|a, b| a.0.cmp(&b.0));
    let metadata = [("format".to_string(), "pt".to_string())].into_iter().collect();
    write_file(&out.join("model.safetensors"), &entries, Some(metadata))?;
    Ok(quantized)
}

/// `config.json` with the `quantization_config` transformers writes for a bnb 4-bit model.
pub fn quantized_config(config: &serde_json::Value, params: Nf4Params) -> serde_json::Value {
    let mut config = config.clone();
    if let Some(map) = config.as_object_mut() {
        map.insert(
            "quantization_config".into(),
            serde_json::json!({
                "quant_method": "bitsandbytes",
                "load_in_4bit": true,
                "load_in_8bit": false,
                "bnb_4bit_quant_type": "nf4",
                "bnb_4bit_use_double_quant": params.double_quant,
                "bnb_4bit_compute_dtype": "float32",
                "bnb_4bit_quant_storage": "uint8",
                "llm_int8_skip_modules": null,
            }),
        );
    }
    config
}
