//! PEFT adapter directories: `adapter_config.json` + `adapter_model.safetensors`.

use std::collections::BTreeMap;
use std::path::Path;

use super::config::LoraConfig;
use super::module_path::ModulePath;
use crate::error::{Result, VlmError};
use crate::loading::WeightSource;
use crate::loading::safetensors::{SafetensorsSource, float_entry, write_file};

/// The key prefix PEFT puts before every module path.
pub const PEFT_PREFIX: &str = "base_model.model.";

/// One adapted module's matrices, f32, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct AdapterModule {
    /// The module path as PEFT names it (without [`PEFT_PREFIX`]).
    pub peft_path: String,
    /// `A`, shape `[r, in]`.
    pub a: Vec<f32>,
    /// `B`, shape `[out, r]`.
    pub b: Vec<f32>,
    /// Rank.
    pub rank: usize,
    /// Input features.
    pub d_in: usize,
    /// Output features.
    pub d_out: usize,
}

/// A LoRA adapter read from (or to be written to) a PEFT directory.
#[derive(Debug, Clone, PartialEq)]
pub struct LoraAdapter {
    /// Its hyper-parameters.
    pub config: LoraConfig,
    /// The adapted modules, by their naming-independent path.
    pub modules: BTreeMap<ModulePath, AdapterModule>,
    /// The base it was trained beside, when the file records it (bt-train does).
    pub trained_base: Option<BasePrecision>,
}

/// The file beside the PEFT pair in which an adapter records the base it was trained beside
/// (PEFT refuses unknown keys in `adapter_config.json`, and a second safetensors metadata key
/// would be written in hash order, so the adapter would not be byte-reproducible).
pub const TRAINED_BASE_FILE: &str = "mmbt_adapter.json";

/// The precision of a model's frozen base weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BasePrecision {
    /// The checkpoint's float weights (LoRA).
    Float,
    /// 4-bit NF4, stored so or quantised at load (QLoRA).
    Nf4,
}

impl BasePrecision {
    /// The value [`TRAINED_BASE_FILE`] records (`float`, `nf4`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Float => "float",
            Self::Nf4 => "nf4",
        }
    }

    fn parse(value: &str) -> Option<Self> {
        [Self::Float, Self::Nf4].into_iter().find(|p| p.as_str() == value)
    }
}

/// One stored matrix of a module (its A or B): shape and values.
type Half = (Vec<usize>, Vec<f32>);

impl LoraAdapter {
    /// Reads a PEFT adapter directory; every tensor must be a `lora_A`/`lora_B` weight and
    /// every module must have both, with consistent ranks.
    pub fn read(dir: &Path) -> Result<Self> {
        let config = LoraConfig::read(&dir.join("adapter_config.json"))?;
        let file = dir.join("adapter_model.safetensors");
        if !file.is_file() {
            return Err(VlmError::MissingTensor { name: "adapter_model.safetensors".into(), path: dir.to_path_buf() });
        }
        let source = SafetensorsSource::open(&file)?;
        let trained_base = read_trained_base(&dir.join(TRAINED_BASE_FILE))?;
        let mut halves: BTreeMap<String, [Option<Half>; 2]> = BTreeMap::new();
        for name in source.names() {
            let (path, half) = split_key(&name).ok_or_else(|| {
                VlmError::bad_weights(
                    &file,
                    format!("`{name}` is not a LoRA A/B weight (only plain LoRA is supported)"),
                )
            })?;
            let raw = source.read(&name)?;
            if raw.shape.len() != 2 {
                return Err(VlmError::bad_weights(&file, format!("`{name}` has rank {}, expected 2", raw.shape.len())));
            }
            halves.entry(path.to_string()).or_default()[half] = Some((raw.shape, raw.data));
        }
        let mut modules = BTreeMap::new();
        for (peft_path, [a, b]) in halves {
            let missing = if a.is_none() { "lora_A" } else { "lora_B" };
            let (Some((a_shape, a)), Some((b_shape, b))) = (a, b) else {
                return Err(VlmError::bad_weights(&file, format!("`{peft_path}` has no {missing} weight")));
            };
            if a_shape[0] != b_shape[1] {
                return Err(VlmError::bad_weights(
                    &file,
                    format!("`{peft_path}`: lora_A has rank {} but lora_B has rank {}", a_shape[0], b_shape[1]),
                ));
            }
            let module = AdapterModule {
                peft_path: peft_path.clone(),
                a,
                b,
                rank: a_shape[0],
                d_in: a_shape[1],
                d_out: b_shape[0],
            };
            if modules.insert(ModulePath::of(&peft_path), module).is_some() {
                return Err(VlmError::bad_weights(&file, format!("`{peft_path}` names a module twice")));
            }
        }
        if modules.is_empty() {
            return Err(VlmError::bad_weights(&file, "the adapter holds no LoRA weights"));
        }
        Ok(LoraAdapter { config, modules, trained_base })
    }

    /// Writes `adapter_config.json` and `adapter_model.safetensors` (f32) into `dir` (created
    /// if needed), each replaced atomically.
    pub fn write(&self, dir: &Path) -> Result<()> {
        self.write_as(dir, AdapterDtype::F32)
    }

    /// [`LoraAdapter::write`] with the matrices stored as `dtype` (f16 or bf16 halve the file;
    /// PEFT and [`LoraAdapter::read`] load all three).
    pub fn write_as(&self, dir: &Path, dtype: AdapterDtype) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| VlmError::io(dir, e))?;
        let dtype = dtype.safetensors();
        let mut entries = Vec::with_capacity(2 * self.modules.len());
        for m in self.modules.values() {
            let (a, b) = (
                format!("{PEFT_PREFIX}{}.lora_A.weight", m.peft_path),
                format!("{PEFT_PREFIX}{}.lora_B.weight", m.peft_path),
            );
            entries.push(float_entry(a, dtype, vec![m.rank, m.d_in], &m.a));
            entries.push(float_entry(b, dtype, vec![m.d_out, m.rank], &m.b));
        }
        entries.sort_by(|x, y| x.0.cmp(&y.0));
        let metadata = [("format".to_string(), "pt".to_string())].into_iter().collect();
        write_file(&dir.join("adapter_model.safetensors"), &entries, Some(metadata))?;
        crate::loading::write_atomically(&dir.join("adapter_config.json"), self.config.to_json().as_bytes())?;
        let marker = dir.join(TRAINED_BASE_FILE);
        match self.trained_base {
            Some(base) => {
                let json = format!("{{\n  \"trained_base\": \"{}\"\n}}\n", base.as_str());
                crate::loading::write_atomically(&marker, json.as_bytes())
            }
            None if marker.exists() => std::fs::remove_file(&marker).map_err(|e| VlmError::io(&marker, e)),
            None => Ok(()),
        }
    }
}

/// How an adapter's matrices are stored on disk.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AdapterDtype {
    /// 32-bit floats (what training computes in).
    #[default]
    F32,
    /// IEEE half precision.
    F16,
    /// bfloat16 (f32's range, 8 bits of mantissa).
    Bf16,
}

impl AdapterDtype {
    fn safetensors(self) -> safetensors::Dtype {
        match self {
            Self::F32 => safetensors::Dtype::F32,
            Self::F16 => safetensors::Dtype::F16,
            Self::Bf16 => safetensors::Dtype::BF16,
        }
    }
}

/// The `trained_base` that `path` records; `None` when there is no such file (PEFT's own
/// directories).
fn read_trained_base(path: &Path) -> Result<Option<BasePrecision>> {
    /// Far above the few bytes bt-train writes; a larger file is not one.
    const MAX_BYTES: u64 = 4096;
    let size = match std::fs::metadata(path) {
        Ok(meta) => meta.len(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(VlmError::io(path, e)),
    };
    if size > MAX_BYTES {
        return Err(VlmError::bad_config(
            path,
            format!("{size} bytes, more than the {MAX_BYTES} such a file can need"),
        ));
    }
    let text = std::fs::read_to_string(path).map_err(|e| VlmError::io(path, e))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| VlmError::bad_config(path, e.to_string()))?;
    let field = value.get("trained_base").and_then(serde_json::Value::as_str);
    field.and_then(BasePrecision::parse).map(Some).ok_or_else(|| {
        VlmError::bad_config(path, format!("`trained_base` is {:?}, expected \"float\" or \"nf4\"", field))
    })
}

/// `base_model.model.<path>.lora_A.weight` → (`<path>`, 0); `lora_B` → 1. PEFT's in-memory
/// `.default` adapter level is accepted too.
fn split_key(name: &str) -> Option<(&str, usize)> {
    let rest = name.strip_prefix(PEFT_PREFIX).unwrap_or(name);
    let rest = rest.strip_suffix(".weight")?;
    let rest = rest.strip_suffix(".default").unwrap_or(rest);
    if let Some(path) = rest.strip_suffix(".lora_A") {
        Some((path, 0))
    } else {
        rest.strip_suffix(".lora_B").map(|path| (path, 1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lora::TargetModules;

    #[test]
    fn half_precision_adapters_round_to_the_nearest_value_and_read_back() {
        let values: Vec<f32> = (0..12).map(|i| (i as f32 - 5.5) * 0.0123457).collect();
        let module = AdapterModule {
            peft_path: "model.layers.0.self_attn.q_proj".into(),
            a: values[..6].to_vec(),
            b: values[6..].to_vec(),
            rank: 2,
            d_in: 3,
            d_out: 3,
        };
        let adapter = LoraAdapter {
            config: LoraConfig::new(2, 2.0, TargetModules::all_linear()),
            modules: [(ModulePath::of(&module.peft_path), module)].into_iter().collect(),
            trained_base: Some(BasePrecision::Float),
        };
        let dir = tempfile::tempdir().unwrap();
        for (dtype, round) in [
            (AdapterDtype::F16, (|v: f32| half::f16::from_f32(v).to_f32()) as fn(f32) -> f32),
            (AdapterDtype::Bf16, |v: f32| half::bf16::from_f32(v).to_f32()),
            (AdapterDtype::F32, |v: f32| v),
        ] {
            let path = dir.path().join(format!("{dtype:?}"));
            adapter.write_as(&path, dtype).unwrap();
            let size = std::fs::metadata(path.join("adapter_model.safetensors")).unwrap().len();
            let back = LoraAdapter::read(&path).unwrap();
            let m = back.modules.values().next().unwrap();
            let expected: Vec<f32> = values.iter().map(|&v| round(v)).collect();
            assert_eq!([m.a.clone(), m.b.clone()].concat(), expected, "{dtype:?}");
            assert_eq!(back.trained_base, Some(BasePrecision::Float), "{dtype:?}");
            assert!(size < 400, "{dtype:?}: {size} bytes");
        }
        let dir = dir.path().join("F32");
        for (garbled, cause) in [("{}", "`trained_base` is None"), ("{\"trained_base\": \"int8\"}", "\"int8\"")] {
            std::fs::write(dir.join(TRAINED_BASE_FILE), garbled).unwrap();
            let err = LoraAdapter::read(&dir).unwrap_err().to_string();
            assert!(err.contains(TRAINED_BASE_FILE) && err.contains(cause), "{err}");
        }
        std::fs::write(dir.join(TRAINED_BASE_FILE), " ".repeat(5000)).unwrap();
        let err = LoraAdapter::read(&dir).unwrap_err().to_string();
        assert!(err.contains("5000 bytes"), "{err}");
    }

    #[test]
    fn keys_of_both_generations_split() {
        assert_eq!(
            split_key("base_model.model.model.layers.0.mlp.up_proj.lora_A.weight"),
            Some(("model.layers.0.mlp.up_proj", 0))
        );
        assert_eq!(
            split_key("base_model.model.visual.merger.mlp.0.lora_B.default.weight"),
            Some(("visual.merger.mlp.0", 1))
        );
        assert_eq!(split_key("base_model.model.model.layers.0.mlp.up_proj.lora_magnitude_vector"), None);
        assert_eq!(split_key("base_model.model.lm_head.weight"), None);
    }
}
