//! The bitsandbytes checkpoint format of 4-bit NF4 weights, both ways: the tensors that
//! transformers and bitsandbytes store for one quantised linear ([`BnbParts`], their names in
//! [`read_parts`]), turning them into an [`Nf4Matrix`] and back, and writing a whole quantised
//! checkpoint ([`write_nf4_safetensors`], [`quantized_config`]). The layout is in
//! docs/formats.md, section "In a transformers checkpoint".

use std::path::Path;

use safetensors::tensor::Dtype;

use super::nf4::{Absmax, NF4_CODEBOOK, Nf4Matrix, Nf4Params, check_blocksize, err};
use crate::error::{Result, VlmError};
use crate::loading::WeightSource;
use crate::loading::safetensors::{SafetensorsSource, TensorEntry, write_file};

/// The tensors a transformers + bitsandbytes checkpoint stores for one `<prefix>.weight`
/// (docs/formats.md#in-a-transformers-checkpoint), in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct BnbParts {
    /// `<prefix>.weight`: U8 `[(n + 1) / 2, 1]`, the packed codes.
    pub packed: Vec<u8>,
    /// `<prefix>.weight.absmax`, raw little-endian bytes: U8 codes when nested, F32 otherwise.
    pub absmax: Vec<u8>,
    /// Whether [`BnbParts::absmax`] holds U8 codes (double quantisation) rather than F32 values.
    pub absmax_is_u8: bool,
    /// `<prefix>.weight.quant_map`: F32 `[16]`, the NF4 code book.
    pub quant_map: Vec<f32>,
    /// `<prefix>.weight.nested_absmax`: F32 `[ceil(n_blocks / 256)]` (double quantisation only).
    pub nested_absmax: Option<Vec<f32>>,
    /// `<prefix>.weight.nested_quant_map`: F32 `[256]` (double quantisation only).
    pub nested_quant_map: Option<Vec<f32>>,
    /// `<prefix>.weight.quant_state.bitsandbytes__nf4`: the UTF-8 JSON quant state.
    pub quant_state_json: Vec<u8>,
}

/// The suffix of the quant state's tensor name after `<prefix>.weight`.
const QUANT_STATE: &str = ".quant_state.bitsandbytes__nf4";

/// How [`read_parts`] reads a file of tensors.
pub struct TensorReader<U, F, M> {
    /// A U8 tensor's bytes, `None` when absent.
    pub u8s: U,
    /// An F32 tensor's values, `None` when absent.
    pub f32s: F,
    /// The error for a tensor the format needs that is absent.
    pub missing: M,
}

/// The stored parts of `weight` (`<prefix>.weight`) read through `file`; `None` when the weight
/// is not stored in 4-bit NF4 (it has no quant state).
pub fn read_parts<U, F, M>(weight: &str, file: &TensorReader<U, F, M>) -> Result<Option<BnbParts>>
where
    U: Fn(&str) -> Option<Vec<u8>>,
    F: Fn(&str) -> Result<Option<Vec<f32>>>,
    M: Fn(&str) -> VlmError,
{
    let Some(quant_state_json) = (file.u8s)(&format!("{weight}{QUANT_STATE}")) else { return Ok(None) };
    let named = |suffix: &str| format!("{weight}{suffix}");
    let floats = |suffix: &str| (file.f32s)(&named(suffix));
    let required = |suffix: &str, found: Option<Vec<u8>>| found.ok_or_else(|| (file.missing)(&named(suffix)));
    let nested_absmax = floats(".nested_absmax")?;
    let absmax_is_u8 = nested_absmax.is_some();
    let absmax = if absmax_is_u8 {
        required(".absmax", (file.u8s)(&named(".absmax")))?
    } else {
        let values = floats(".absmax")?.ok_or_else(|| (file.missing)(&named(".absmax")))?;
        values.iter().flat_map(|v| v.to_le_bytes()).collect()
    };
    Ok(Some(BnbParts {
        packed: required("", (file.u8s)(weight))?,
        absmax,
        absmax_is_u8,
        quant_map: floats(".quant_map")?.ok_or_else(|| (file.missing)(&named(".quant_map")))?,
        nested_absmax,
        nested_quant_map: floats(".nested_quant_map")?,
        quant_state_json,
    }))
}

/// The tensors of `parts` as `weight` (`<prefix>.weight`) stores them, for a safetensors file.
fn tensor_entries(weight: &str, parts: BnbParts) -> Vec<TensorEntry> {
    let f32_bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let mut entries = vec![(weight.to_owned(), Dtype::U8, vec![parts.packed.len(), 1], parts.packed)];
    let (absmax_dtype, absmax_len) =
        if parts.absmax_is_u8 { (Dtype::U8, parts.absmax.len()) } else { (Dtype::F32, parts.absmax.len() / 4) };
    entries.push((format!("{weight}.absmax"), absmax_dtype, vec![absmax_len], parts.absmax));
    entries.push((format!("{weight}.quant_map"), Dtype::F32, vec![16], f32_bytes(&parts.quant_map)));
    if let (Some(a2), Some(map)) = (&parts.nested_absmax, &parts.nested_quant_map) {
        entries.push((format!("{weight}.nested_absmax"), Dtype::F32, vec![a2.len()], f32_bytes(a2)));
        entries.push((format!("{weight}.nested_quant_map"), Dtype::F32, vec![map.len()], f32_bytes(map)));
    }
    let json = parts.quant_state_json;
    entries.push((format!("{weight}{QUANT_STATE}"), Dtype::U8, vec![json.len()], json));
    entries
}

impl Nf4Matrix {
    /// Builds the matrix from the tensors a transformers + bnb checkpoint stores for
    /// `<prefix>.weight` (docs/formats.md#in-a-transformers-checkpoint), checking the quant state
    /// (quant type `nf4`, block sizes, dtype, 2-D shape), the code book (must equal
    /// [`NF4_CODEBOOK`]) and every size.
    pub fn from_bnb_parts(parts: &BnbParts) -> Result<Self> {
        let state: serde_json::Value = serde_json::from_slice(&parts.quant_state_json)
            .map_err(|e| err(format!("quant state is not JSON: {e}")))?;
        let field = |name: &str| state.get(name).ok_or_else(|| err(format!("quant state lacks `{name}`")));
        let quant_type = field("quant_type")?.as_str().unwrap_or("");
        if quant_type != "nf4" {
            return Err(err(format!("quant_type is {}, only nf4 is supported", field("quant_type")?)));
        }
        let blocksize = as_usize(field("blocksize")?, "blocksize")?;
        check_blocksize(blocksize)?;
        let dtype = field("dtype")?.as_str().unwrap_or("").to_string();
        if !matches!(dtype.as_str(), "float32" | "bfloat16" | "float16") {
            return Err(err(format!("dtype {} is not float32, bfloat16 or float16", field("dtype")?)));
        }
        let shape: Vec<usize> = field("shape")?
            .as_array()
            .ok_or_else(|| err("quant state `shape` is not a list"))?
            .iter()
            .map(|d| as_usize(d, "shape"))
            .collect::<Result<_>>()?;
        let [rows, cols] = shape[..] else {
            return Err(err(format!("shape {shape:?} is not 2-D [out, in]")));
        };
        let n = rows.checked_mul(cols).filter(|&n| n > 0).ok_or_else(|| err(format!("bad shape {shape:?}")))?;
        if parts.packed.len() != n.div_ceil(2) {
            return Err(err(format!(
                "packed weight has {} bytes, shape {shape:?} needs {}",
                parts.packed.len(),
                n.div_ceil(2)
            )));
        }
        if parts.quant_map.len() != 16
            || parts.quant_map.iter().zip(&NF4_CODEBOOK).any(|(a, b)| a.to_bits() != b.to_bits())
        {
            return Err(err(format!("quant_map {:?} is not the NF4 code book", parts.quant_map)));
        }
        let n_blocks = n.div_ceil(blocksize);
        let nested = state.get("nested_blocksize").is_some();
        if nested != parts.absmax_is_u8 {
            return Err(err(if nested {
                "quant state is double-quantised but absmax is float32"
            } else {
                "absmax is 8-bit but the quant state has no nested_blocksize"
            }));
        }
        let absmax = if nested {
            let blocksize2 = as_usize(field("nested_blocksize")?, "nested_blocksize")?;
            if blocksize2 == 0 {
                return Err(err("nested_blocksize is 0"));
            }
            if let Some(d) = state.get("nested_dtype").and_then(|d| d.as_str())
                && d != "float32"
            {
                return Err(err(format!("nested_dtype {d} is not float32")));
            }
            let offset = field("nested_offset")?.as_f64().ok_or_else(|| err("nested_offset is not a number"))? as f32;
            if !offset.is_finite() {
                return Err(err("nested_offset is not finite"));
            }
            if parts.absmax.len() != n_blocks {
                return Err(err(format!("absmax has {} codes, {n_blocks} blocks expected", parts.absmax.len())));
            }
            let absmax2 = parts.nested_absmax.clone().ok_or_else(|| err("nested_absmax is missing"))?;
            if absmax2.len() != n_blocks.div_ceil(blocksize2) {
                return Err(err(format!(
                    "nested_absmax has {} values, {} expected",
                    absmax2.len(),
                    n_blocks.div_ceil(blocksize2)
                )));
            }
            if absmax2.iter().any(|v| !v.is_finite()) {
                return Err(err("nested_absmax holds a non-finite value"));
            }
            let map = parts.nested_quant_map.clone().ok_or_else(|| err("nested_quant_map is missing"))?;
            if map.len() != 256 || map.iter().any(|v| !v.is_finite()) {
                return Err(err(format!("nested_quant_map has {} values (256 finite expected)", map.len())));
            }
            Absmax::Double { codes: parts.absmax.clone(), absmax2, offset, map, blocksize2 }
        } else {
            if parts.absmax.len() != 4 * n_blocks {
                return Err(err(format!(
                    "absmax has {} bytes, {n_blocks} float32 blocks ({} bytes) expected",
                    parts.absmax.len(),
                    4 * n_blocks
                )));
            }
            let values: Vec<f32> =
                parts.absmax.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
            if values.iter().any(|v| !v.is_finite()) {
                return Err(err("absmax holds a non-finite value"));
            }
            if parts.nested_absmax.is_some() || parts.nested_quant_map.is_some() {
                return Err(err("nested tensors given for a weight without double quantisation"));
            }
            Absmax::Plain(values)
        };
        Ok(Nf4Matrix { rows, cols, blocksize, packed: parts.packed.clone(), absmax, source_dtype: dtype })
    }

    /// The tensors to save for `<prefix>.weight` so that transformers + bnb load the file
    /// (the JSON is byte-identical to what bnb writes for the same state).
    pub fn to_bnb_parts(&self) -> BnbParts {
        let mut json = format!(
            "{{\"quant_type\": \"nf4\", \"blocksize\": {}, \"dtype\": \"{}\", \"shape\": [{}, {}]",
            self.blocksize, self.source_dtype, self.rows, self.cols
        );
        let (absmax, absmax_is_u8, nested_absmax, nested_quant_map) = match &self.absmax {
            Absmax::Plain(a) => (a.iter().flat_map(|v| v.to_le_bytes()).collect(), false, None, None),
            Absmax::Double { codes, absmax2, offset, map, blocksize2 } => {
                json.push_str(&format!(
                    ", \"nested_blocksize\": {blocksize2}, \"nested_dtype\": \"float32\", \"nested_offset\": {}",
                    py_float_repr(f64::from(*offset))
                ));
                (codes.clone(), true, Some(absmax2.clone()), Some(map.clone()))
            }
        };
        json.push('}');
        BnbParts {
            packed: self.packed.clone(),
            absmax,
            absmax_is_u8,
            quant_map: NF4_CODEBOOK.to_vec(),
            nested_absmax,
            nested_quant_map,
            quant_state_json: json.into_bytes(),
        }
    }
}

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
        entries.extend(tensor_entries(&name, matrix.to_bnb_parts()));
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

/// Python's `repr` of a float (what `json.dumps` writes), for the quant-state JSON.
fn py_float_repr(v: f64) -> String {
    if v == 0.0 || (1e-4..1e16).contains(&v.abs()) {
        let s = format!("{v:?}");
        if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") { s } else { format!("{s}.0") }
    } else {
        // Rust `1.5e-5` -> Python `1.5e-05`.
        let s = format!("{v:e}");
        let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
        let (sign, digits) = exp.strip_prefix('-').map_or(("+", exp), |d| ("-", d));
        format!("{mantissa}e{sign}{digits:0>2}")
    }
}

fn as_usize(v: &serde_json::Value, what: &str) -> Result<usize> {
    v.as_u64()
        .and_then(|v| usize::try_from(v).ok())
        .ok_or_else(|| err(format!("quant state `{what}` holds {v}, not a non-negative integer")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn python_float_repr() {
        assert_eq!(py_float_repr(0.25306984782218933), "0.25306984782218933");
        assert_eq!(py_float_repr(1.5e-5), "1.5e-05");
        assert_eq!(py_float_repr(0.0), "0.0");
        assert_eq!(py_float_repr(2.0), "2.0");
    }

    #[test]
    fn parts_read_back_under_their_names() {
        let m = Nf4Matrix::quantize(&[0.5; 200], 2, 100, Nf4Params::default()).unwrap();
        let entries = tensor_entries("l.weight", m.to_bnb_parts());
        let get = |name: &str| entries.iter().find(|e| e.0 == name);
        let u8s = |name: &str| get(name).filter(|e| e.1 == Dtype::U8).map(|e| e.3.clone());
        let f32s = |name: &str| {
            Ok(get(name)
                .filter(|e| e.1 == Dtype::F32)
                .map(|e| e.3.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()))
        };
        let missing = |name: &str| err(format!("`{name}` is missing"));
        let file = TensorReader { u8s, f32s, missing };
        let parts = read_parts("l.weight", &file).unwrap().expect("a quantised weight");
        assert_eq!(Nf4Matrix::from_bnb_parts(&parts).unwrap(), m);
        assert!(read_parts("other.weight", &file).unwrap().is_none());
        let without_map = |name: &str| if name.ends_with(".quant_map") { Ok(None) } else { f32s(name) };
        let file = TensorReader { u8s, f32s: without_map, missing };
        let e = read_parts("l.weight", &file).unwrap_err().to_string();
        assert!(e.contains("`l.weight.quant_map` is missing"), "{e}");
    }
}
