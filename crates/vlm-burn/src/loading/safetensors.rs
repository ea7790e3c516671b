//! Hugging Face safetensors checkpoints: one `model.safetensors` or shards listed by
//! `model.safetensors.index.json`; f32, f16 and bf16 tensors decode to f32.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use safetensors::SafeTensors;
use safetensors::tensor::{Dtype, TensorInfo};

use super::{FileBytes, RawTensor, WeightSource};
use crate::error::{Result, VlmError};

struct Shard {
    path: PathBuf,
    bytes: FileBytes,
    /// Offset of the data section in the file.
    data_start: usize,
    tensors: HashMap<String, TensorInfo>,
}

/// The tensors of a checkpoint directory or file, memory-mapped (or one file in memory).
pub struct SafetensorsSource {
    origin: PathBuf,
    shards: Vec<Shard>,
    /// Tensor name → shard index.
    index: HashMap<String, usize>,
}

impl SafetensorsSource {
    /// Opens `path`: a `.safetensors` file, or a directory holding `model.safetensors` or
    /// `model.safetensors.index.json` and its shards.
    pub fn open(path: &Path) -> Result<Self> {
        let files = if path.is_dir() { shard_files(path)? } else { vec![path.to_path_buf()] };
        let mut shards = Vec::with_capacity(files.len());
        let mut index = HashMap::new();
        for (i, file) in files.into_iter().enumerate() {
            let shard = open_shard(file)?;
            for name in shard.tensors.keys() {
                index.insert(name.clone(), i);
            }
            shards.push(shard);
        }
        Ok(SafetensorsSource { origin: path.to_path_buf(), shards, index })
    }

    /// The tensors of one safetensors file already in memory; `path` names it in errors.
    pub fn from_bytes(path: impl Into<PathBuf>, bytes: Vec<u8>) -> Result<Self> {
        let path = path.into();
        let shard = parse_shard(path.clone(), FileBytes::Owned(bytes))?;
        let index = shard.tensors.keys().map(|name| (name.clone(), 0)).collect();
        Ok(SafetensorsSource { origin: path, shards: vec![shard], index })
    }

    fn info(&self, name: &str) -> Option<(&Shard, &TensorInfo)> {
        let shard = &self.shards[*self.index.get(name)?];
        Some((shard, shard.tensors.get(name)?))
    }
}

fn shard_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let single = dir.join("model.safetensors");
    if single.is_file() {
        return Ok(vec![single]);
    }
    let index_path = dir.join("model.safetensors.index.json");
    let text = std::fs::read_to_string(&index_path).map_err(|e| {
        VlmError::bad_weights(dir, format!("no model.safetensors or model.safetensors.index.json ({e})"))
    })?;
    let index: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| VlmError::bad_weights(&index_path, e.to_string()))?;
    let map = index
        .get("weight_map")
        .and_then(|m| m.as_object())
        .ok_or_else(|| VlmError::bad_weights(&index_path, "no `weight_map` object"))?;
    let mut files: Vec<PathBuf> = map.values().filter_map(|v| v.as_str()).map(|f| dir.join(f)).collect();
    files.sort();
    files.dedup();
    Ok(files)
}

fn open_shard(path: PathBuf) -> Result<Shard> {
    let bytes = FileBytes::map(&path)?;
    parse_shard(path, bytes)
}

fn parse_shard(path: PathBuf, bytes: FileBytes) -> Result<Shard> {
    let refuse = |detail: String| VlmError::bad_weights(&path, format!("not a valid safetensors file: {detail}"));
    // Checked before the crate reads the header: it adds the claimed data length to the header's
    // without an overflow check, which panics where overflow checks are on.
    if let Some(problem) = header_problem(&bytes) {
        return Err(refuse(problem));
    }
    let (header_len, metadata) = SafeTensors::read_metadata(&bytes).map_err(|e| refuse(e.to_string()))?;
    let tensors = metadata.tensors().into_iter().map(|(k, v)| (k, v.clone())).collect();
    Ok(Shard { path, bytes, data_start: 8 + header_len, tensors })
}

/// What is wrong with a header, in more detail than the safetensors crate's errors: a claimed
/// header length beyond the file, or the first tensor whose shape overflows, does not match its
/// byte range or ends past the file. `None` when the header passes these checks, or fails in
/// another way (then the crate's message is used).
fn header_problem(bytes: &[u8]) -> Option<String> {
    let claimed = u64::from_le_bytes(bytes.get(..8)?.try_into().ok()?);
    let left = bytes.len() - 8;
    if claimed > left as u64 {
        return Some(format!("the header claims {claimed} bytes but only {left} follow its length"));
    }
    let data_len = (left - claimed as usize) as u64;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + claimed as usize]).ok()?;
    for (name, info) in header.as_object()?.iter().filter(|(name, _)| *name != "__metadata__") {
        let dtype: Dtype = serde_json::from_value(info.get("dtype")?.clone()).ok()?;
        let shape: Vec<u64> = serde_json::from_value(info.get("shape")?.clone()).ok()?;
        let [start, end]: [u64; 2] = serde_json::from_value(info.get("data_offsets")?.clone()).ok()?;
        let bits =
            shape.iter().try_fold(1u64, |n, &d| n.checked_mul(d)).and_then(|n| n.checked_mul(dtype.bitsize() as u64));
        match bits {
            None => return Some(format!("tensor `{name}` has shape {shape:?}, whose size overflows")),
            Some(bits) if Some(bits.div_ceil(8)) != end.checked_sub(start) => {
                return Some(format!(
                    "tensor `{name}` ({dtype:?}, shape {shape:?}) needs {} bytes but its offsets [{start}, {end}] hold {}",
                    bits.div_ceil(8),
                    end.saturating_sub(start)
                ));
            }
            Some(_) if end > data_len => {
                return Some(format!(
                    "tensor `{name}` ends at byte {end} of the data, past the {data_len} bytes that follow the header"
                ));
            }
            Some(_) => {}
        }
    }
    None
}

impl WeightSource for SafetensorsSource {
    fn origin(&self) -> &Path {
        &self.origin
    }

    fn shape(&self, name: &str) -> Option<Vec<usize>> {
        self.info(name).map(|(_, info)| info.shape.clone())
    }

    fn read(&self, name: &str) -> Result<RawTensor> {
        let (shard, info) =
            self.info(name).ok_or_else(|| VlmError::MissingTensor { name: name.into(), path: self.origin.clone() })?;
        let (start, end) = info.data_offsets;
        let bytes = &shard.bytes[shard.data_start + start..shard.data_start + end];
        let data = decode_floats(bytes, info.dtype).ok_or_else(|| VlmError::UnsupportedDtype {
            name: name.into(),
            path: shard.path.clone(),
            dtype: format!("{:?}", info.dtype),
        })?;
        Ok(RawTensor { shape: info.shape.clone(), data })
    }

    fn u8_bytes(&self, name: &str) -> Option<&[u8]> {
        self.bytes(name).filter(|(dtype, _)| *dtype == Dtype::U8).map(|(_, b)| b)
    }

    fn names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.index.keys().cloned().collect();
        names.sort();
        names
    }
}

/// Decodes little-endian floats of `dtype` to f32, or `None` for a non-float dtype.
pub fn decode_floats(bytes: &[u8], dtype: Dtype) -> Option<Vec<f32>> {
    Some(match dtype {
        Dtype::F32 => bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect(),
        Dtype::F16 => bytes.chunks_exact(2).map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f32()).collect(),
        Dtype::BF16 => bytes.chunks_exact(2).map(|c| half::bf16::from_le_bytes([c[0], c[1]]).to_f32()).collect(),
        _ => return None,
    })
}

/// One tensor to write: name, dtype, shape (outermost first) and little-endian bytes.
pub type TensorEntry = (String, Dtype, Vec<usize>, Vec<u8>);

/// Writes `entries` as a safetensors file. The bytes go to a temporary file beside `path`,
/// which is synced and then renamed over it, so an interrupted write never leaves a truncated
/// file where a good one was.
pub fn write_file(path: &Path, entries: &[TensorEntry], metadata: Option<HashMap<String, String>>) -> Result<()> {
    let views = entries
        .iter()
        .map(|(name, dtype, shape, bytes)| {
            safetensors::tensor::TensorView::new(*dtype, shape.clone(), bytes)
                .map(|v| (name.clone(), v))
                .map_err(|e| VlmError::bad_weights(path, format!("tensor `{name}`: {e}")))
        })
        .collect::<Result<Vec<_>>>()?;
    let bytes = safetensors::serialize(views, metadata).map_err(|e| VlmError::bad_weights(path, e.to_string()))?;
    crate::loading::write_atomically(path, &bytes)
}

/// `values` as an F32 entry.
pub fn f32_entry(name: impl Into<String>, shape: Vec<usize>, values: &[f32]) -> TensorEntry {
    (name.into(), Dtype::F32, shape, values.iter().flat_map(|v| v.to_le_bytes()).collect())
}

/// `values` rounded to `dtype` (F32, F16 or BF16, round-to-nearest-even) as an entry.
pub fn float_entry(name: impl Into<String>, dtype: Dtype, shape: Vec<usize>, values: &[f32]) -> TensorEntry {
    let bytes = match dtype {
        Dtype::F16 => values.iter().flat_map(|&v| half::f16::from_f32(v).to_le_bytes()).collect(),
        Dtype::BF16 => values.iter().flat_map(|&v| half::bf16::from_f32(v).to_le_bytes()).collect(),
        _ => return f32_entry(name, shape, values),
    };
    (name.into(), dtype, shape, bytes)
}

impl SafetensorsSource {
    /// The stored dtype and bytes of `name`, undecoded (for packed quantised weights).
    pub fn bytes(&self, name: &str) -> Option<(Dtype, &[u8])> {
        let (shard, info) = self.info(name)?;
        let (start, end) = info.data_offsets;
        Some((info.dtype, &shard.bytes[shard.data_start + start..shard.data_start + end]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_that_add_up_past_the_address_space_are_refused() {
        // Nine U8 tensors whose sizes sum to usize::MAX: each one's shape matches its offsets,
        // and the safetensors crate's sum of the data and header lengths overflowed (a panic
        // where overflow checks are on).
        let big = (1u64 << 61) - 1;
        let mut start = 0;
        let entries: Vec<String> = (0..9)
            .map(|i| {
                let size = if i < 8 { big } else { 7 };
                let entry =
                    format!(r#""t{i}":{{"dtype":"U8","shape":[{size}],"data_offsets":[{start},{}]}}"#, start + size);
                start += size;
                entry
            })
            .collect();
        let header = format!("{{{}}}", entries.join(","));
        let mut bytes = (header.len() as u64).to_le_bytes().to_vec();
        bytes.extend(header.as_bytes());
        let err = SafetensorsSource::from_bytes("huge.safetensors", bytes).err().expect("must fail").to_string();
        assert!(err.contains("huge.safetensors") && err.contains("past the 0 bytes that follow the header"), "{err}");
    }
}
