//! GGUF files (llama.cpp's format): header, metadata, tensor table, and the F32, F16, BF16,
//! Q4_0, Q4_1 and Q8_0 block layouts. [`GgufSource`] serves a Llama-architecture file under the
//! Hugging Face tensor names, with llama.cpp's q/k row permutation undone, so the same model code
//! loads from safetensors and GGUF.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::{FileBytes, RawTensor, WeightSource};
use crate::error::{Result, VlmError};
use crate::quant::ggml::{BLOCK, BlockFormat, GgmlMatrix};

/// One metadata value.
#[derive(Debug, Clone, PartialEq)]
pub enum GgufValue {
    /// Any unsigned integer type.
    Uint(u64),
    /// Any signed integer type.
    Int(i64),
    /// f32 or f64.
    Float(f64),
    /// A boolean.
    Bool(bool),
    /// A UTF-8 string.
    Str(String),
    /// An array of values.
    Array(Vec<GgufValue>),
}

impl GgufValue {
    /// The value as an unsigned integer, if it is a non-negative integer.
    pub fn as_u64(&self) -> Option<u64> {
        match *self {
            GgufValue::Uint(v) => Some(v),
            GgufValue::Int(v) => u64::try_from(v).ok(),
            _ => None,
        }
    }
    /// The value as a float, if numeric.
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            GgufValue::Float(v) => Some(v),
            GgufValue::Uint(v) => Some(v as f64),
            GgufValue::Int(v) => Some(v as f64),
            _ => None,
        }
    }
    /// The value as a string.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            GgufValue::Str(s) => Some(s),
            _ => None,
        }
    }
    /// The value as an array.
    pub fn as_array(&self) -> Option<&[GgufValue]> {
        match self {
            GgufValue::Array(a) => Some(a),
            _ => None,
        }
    }
}

/// ggml tensor types this reader decodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GgmlType {
    /// 32-bit float.
    F32,
    /// 16-bit IEEE float.
    F16,
    /// bfloat16.
    Bf16,
    /// 32 weights per 18-byte block: f16 scale, 4-bit codes, value = d·(q−8).
    Q4_0,
    /// 32 weights per 20-byte block: f16 scale and minimum, 4-bit codes, value = d·q + m.
    Q4_1,
    /// 32 weights per 34-byte block: f16 scale, int8 codes, value = d·q.
    Q8_0,
}

impl GgmlType {
    fn from_id(id: u32) -> Option<Self> {
        Some(match id {
            0 => GgmlType::F32,
            1 => GgmlType::F16,
            2 => GgmlType::Q4_0,
            3 => GgmlType::Q4_1,
            8 => GgmlType::Q8_0,
            30 => GgmlType::Bf16,
            _ => return None,
        })
    }

    /// (weights per block, bytes per block).
    fn block(self) -> (usize, usize) {
        match (self, self.block_format()) {
            (_, Some(format)) => (BLOCK, format.block_bytes()),
            (GgmlType::F32, _) => (1, 4),
            _ => (1, 2),
        }
    }

    /// The quantised block format, for Q4_0, Q4_1 and Q8_0.
    pub fn block_format(self) -> Option<BlockFormat> {
        match self {
            GgmlType::Q4_0 => Some(BlockFormat::Q4_0),
            GgmlType::Q4_1 => Some(BlockFormat::Q4_1),
            GgmlType::Q8_0 => Some(BlockFormat::Q8_0),
            GgmlType::F32 | GgmlType::F16 | GgmlType::Bf16 => None,
        }
    }
}

/// A tensor's entry in the file's table.
#[derive(Debug, Clone)]
pub struct GgufTensorInfo {
    /// Dimensions as GGUF stores them: innermost (contiguous) first.
    pub ne: Vec<usize>,
    /// The element type.
    pub ggml_type: GgmlType,
    /// Absolute byte offset of the data in the file.
    pub offset: usize,
    /// Byte length of the data.
    pub len: usize,
}

/// A parsed GGUF file, memory-mapped or in memory.
pub struct GgufFile {
    path: PathBuf,
    bytes: FileBytes,
    /// Metadata key → value.
    pub metadata: HashMap<String, GgufValue>,
    /// Tensor name → table entry.
    pub tensors: HashMap<String, GgufTensorInfo>,
}

/// The fewest bytes a metadata entry takes: key length (8), an empty key, value type (4) and a
/// one-byte value.
const MIN_KV_BYTES: usize = 8 + 4 + 1;
/// The fewest bytes a tensor-table entry takes: name length (8), an empty name, dimension count
/// (4), no dimensions, type (4) and offset (8).
const MIN_TENSOR_INFO_BYTES: usize = 8 + 4 + 4 + 8;
/// Entries reserved up front for a table or array; longer ones grow as they are read, so a
/// count the file cannot back never reserves more than this.
const MAX_RESERVED_ENTRIES: usize = 4096;

/// The fewest bytes one metadata value of type `kind` takes (an unknown type is refused when
/// its first element is read).
fn min_value_bytes(kind: u32) -> usize {
    match kind {
        0 | 1 | 7 => 1,
        2 | 3 => 2,
        4..=6 => 4,
        // A string is its 8-byte length; an array its 4-byte type and 8-byte count.
        8 | 10..=12 => 8,
        9 => 12,
        _ => 1,
    }
}

struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
    path: &'a Path,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.bytes.len()).ok_or_else(|| {
            VlmError::bad_weights(self.path, format!("truncated GGUF header: needs {n} bytes at offset {}", self.pos))
        })?;
        let out = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(out)
    }
    fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4 bytes")))
    }
    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }
    /// A count of `what`s, each encoded in at least `min_bytes` bytes: a count the rest of the
    /// file cannot hold is corrupt.
    fn count(&mut self, what: &str, min_bytes: usize) -> Result<usize> {
        let n = self.u64()?;
        let room = (self.bytes.len() - self.pos) / min_bytes;
        usize::try_from(n).ok().filter(|&n| n <= room).ok_or_else(|| {
            VlmError::bad_weights(
                self.path,
                format!(
                    "implausible {what} count {n} at offset {}: the {} bytes left hold at most {room}",
                    self.pos - 8,
                    self.bytes.len() - self.pos
                ),
            )
        })
    }
    fn string(&mut self) -> Result<String> {
        let n = self.count("string byte", 1)?;
        let bytes = self.take(n)?;
        String::from_utf8(bytes.to_vec())
            .map_err(|_| VlmError::bad_weights(self.path, format!("invalid UTF-8 string at offset {}", self.pos - n)))
    }
    fn value(&mut self, kind: u32, depth: usize) -> Result<GgufValue> {
        Ok(match kind {
            0 => GgufValue::Uint(self.take(1)?[0] as u64),
            1 => GgufValue::Int(self.take(1)?[0] as i8 as i64),
            2 => GgufValue::Uint(u16::from_le_bytes(self.take(2)?.try_into().expect("2")) as u64),
            3 => GgufValue::Int(i16::from_le_bytes(self.take(2)?.try_into().expect("2")) as i64),
            4 => GgufValue::Uint(self.u32()? as u64),
            5 => GgufValue::Int(self.u32()? as i32 as i64),
            6 => GgufValue::Float(f32::from_bits(self.u32()?) as f64),
            7 => GgufValue::Bool(self.take(1)?[0] != 0),
            8 => GgufValue::Str(self.string()?),
            9 if depth < 4 => {
                let item = self.u32()?;
                let n = self.count("array element", min_value_bytes(item))?;
                let mut items = Vec::with_capacity(n.min(MAX_RESERVED_ENTRIES));
                for _ in 0..n {
                    items.push(self.value(item, depth + 1)?);
                }
                GgufValue::Array(items)
            }
            10 => GgufValue::Uint(self.u64()?),
            11 => GgufValue::Int(self.u64()? as i64),
            12 => GgufValue::Float(f64::from_bits(self.u64()?)),
            other => {
                return Err(VlmError::bad_weights(
                    self.path,
                    format!("unknown metadata value type {other} at offset {}", self.pos - 4),
                ));
            }
        })
    }
}

impl GgufFile {
    /// Opens and parses `path` (the tensor data stays mapped, decoded on demand).
    pub fn open(path: &Path) -> Result<Self> {
        Self::parse(path.to_path_buf(), FileBytes::map(path)?)
    }

    /// Parses the contents of a GGUF file already in memory; `path` names it in errors.
    pub fn from_bytes(path: impl Into<PathBuf>, bytes: Vec<u8>) -> Result<Self> {
        Self::parse(path.into(), FileBytes::Owned(bytes))
    }

    fn parse(path: PathBuf, bytes: FileBytes) -> Result<Self> {
        let (metadata, tensors) = parse(&bytes, &path)?;
        Ok(GgufFile { path, bytes, metadata, tensors })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A metadata value, or an error naming the key.
    pub fn get(&self, key: &str) -> Result<&GgufValue> {
        self.metadata
            .get(key)
            .ok_or_else(|| VlmError::bad_config(&self.path, format!("metadata key `{key}` is missing")))
    }

    /// A metadata integer.
    pub fn get_u64(&self, key: &str) -> Result<u64> {
        self.get(key)?.as_u64().ok_or_else(|| VlmError::bad_config(&self.path, format!("`{key}` is not an integer")))
    }

    /// A metadata float.
    pub fn get_f64(&self, key: &str) -> Result<f64> {
        self.get(key)?.as_f64().ok_or_else(|| VlmError::bad_config(&self.path, format!("`{key}` is not a number")))
    }

    /// A metadata array of strings.
    pub fn get_strings(&self, key: &str) -> Result<Vec<&str>> {
        let items = self.get(key)?.as_array();
        items
            .and_then(|a| a.iter().map(GgufValue::as_str).collect::<Option<Vec<_>>>())
            .ok_or_else(|| VlmError::bad_config(&self.path, format!("`{key}` is not an array of strings")))
    }

    /// Decodes the GGUF tensor `name` (its own name, not the HF one) to f32, in file order.
    pub fn decode(&self, name: &str) -> Result<Vec<f32>> {
        let info = self
            .tensors
            .get(name)
            .ok_or_else(|| VlmError::MissingTensor { name: name.into(), path: self.path.clone() })?;
        let values = dequantize(&self.bytes[info.offset..info.offset + info.len], info.ggml_type);
        self.bytes.release(info.offset, info.len);
        Ok(values)
    }
}

fn parse(bytes: &[u8], path: &Path) -> Result<(HashMap<String, GgufValue>, HashMap<String, GgufTensorInfo>)> {
    let mut c = Cursor { bytes, pos: 0, path };
    if c.take(4).ok() != Some(b"GGUF".as_slice()) {
        return Err(VlmError::bad_weights(path, "not a GGUF file (bad magic)"));
    }
    let version = c.u32()?;
    if !(2..=3).contains(&version) {
        return Err(VlmError::bad_weights(path, format!("unsupported GGUF version {version} (2 and 3 are read)")));
    }
    let (n_tensors, n_kv) = (c.u64()?, c.u64()?);
    let left = bytes.len() - c.pos;
    let needed = n_kv
        .checked_mul(MIN_KV_BYTES as u64)
        .zip(n_tensors.checked_mul(MIN_TENSOR_INFO_BYTES as u64))
        .and_then(|(kv, tensors)| kv.checked_add(tensors));
    if needed.is_none_or(|n| n > left as u64) {
        return Err(VlmError::bad_weights(
            path,
            format!(
                "the header claims {n_kv} metadata keys and {n_tensors} tensors, more than the {left} bytes after it can hold"
            ),
        ));
    }
    // Both now fit in usize: each is at most `left`.
    let (n_tensors, n_kv) = (n_tensors as usize, n_kv as usize);
    let mut metadata = HashMap::with_capacity(n_kv.min(MAX_RESERVED_ENTRIES));
    for _ in 0..n_kv {
        let key = c.string()?;
        let kind = c.u32()?;
        let value = c.value(kind, 0)?;
        metadata.insert(key, value);
    }
    let mut table = Vec::with_capacity(n_tensors.min(MAX_RESERVED_ENTRIES));
    for _ in 0..n_tensors {
        let name = c.string()?;
        let n_dims = c.u32()? as usize;
        if n_dims > 4 {
            return Err(VlmError::bad_weights(path, format!("tensor `{name}` has {n_dims} dimensions")));
        }
        let ne = (0..n_dims).map(|_| c.u64().map(|d| d as usize)).collect::<Result<Vec<_>>>()?;
        let type_id = c.u32()?;
        let offset = c.u64()? as usize;
        let ggml_type = GgmlType::from_id(type_id).ok_or_else(|| VlmError::UnsupportedDtype {
            name: name.clone(),
            path: path.to_path_buf(),
            dtype: format!("ggml type {type_id}"),
        })?;
        table.push((name, ne, ggml_type, offset));
    }
    let alignment = metadata.get("general.alignment").and_then(GgufValue::as_u64).unwrap_or(32).max(1) as usize;
    let data_start = c.pos.div_ceil(alignment) * alignment;
    let mut tensors = HashMap::with_capacity(table.len());
    for (name, ne, ggml_type, offset) in table {
        let len = byte_len(&ne, ggml_type)
            .map_err(|what| VlmError::bad_weights(path, format!("tensor `{name}` ({ne:?}, {ggml_type:?}) {what}")))?;
        let start = data_start.checked_add(offset);
        match start {
            Some(start) if start.checked_add(len).is_some_and(|end| end <= bytes.len()) => {
                tensors.insert(name, GgufTensorInfo { ne, ggml_type, offset: start, len });
            }
            _ => {
                return Err(VlmError::bad_weights(
                    path,
                    format!("tensor `{name}` ({ne:?}, {ggml_type:?}) lies beyond the end of the file (truncated?)"),
                ));
            }
        }
    }
    Ok((metadata, tensors))
}

/// The bytes a tensor of dimensions `ne` and type `kind` takes, or what is wrong with its size:
/// an element count that overflows or does not fill whole blocks, or a byte length that overflows.
fn byte_len(ne: &[usize], kind: GgmlType) -> std::result::Result<usize, String> {
    let count =
        ne.iter().try_fold(1usize, |acc, &d| acc.checked_mul(d)).ok_or("has an element count that overflows")?;
    let (per_block, block_bytes) = kind.block();
    if !count.is_multiple_of(per_block) {
        return Err(format!("has {count} elements, not a whole number of blocks of {per_block}"));
    }
    (count / per_block)
        .checked_mul(block_bytes)
        .ok_or_else(|| format!("has {count} elements, whose byte size overflows"))
}

/// Decodes `bytes` of `kind` to f32.
pub fn dequantize(bytes: &[u8], kind: GgmlType) -> Vec<f32> {
    match kind {
        GgmlType::F32 => bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect(),
        GgmlType::F16 => bytes.chunks_exact(2).map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f32()).collect(),
        GgmlType::Bf16 => bytes.chunks_exact(2).map(|c| half::bf16::from_le_bytes([c[0], c[1]]).to_f32()).collect(),
        GgmlType::Q4_0 => BlockFormat::Q4_0.dequantize(bytes),
        GgmlType::Q4_1 => BlockFormat::Q4_1.dequantize(bytes),
        GgmlType::Q8_0 => BlockFormat::Q8_0.dequantize(bytes),
    }
}

/// A Llama-architecture GGUF file served under Hugging Face tensor names.
pub struct GgufSource {
    file: GgufFile,
    /// HF name → GGUF name.
    names: HashMap<String, String>,
    heads: usize,
    kv_heads: usize,
}

impl GgufSource {
    /// Wraps a parsed file; fails unless `general.architecture` is `llama`. `heads` and
    /// `kv_heads` are the query and key/value head counts of the checked config
    /// (`LlamaConfig::from_gguf`), which fix how llama.cpp reordered the q and k rows.
    pub fn new(file: GgufFile, heads: usize, kv_heads: usize) -> Result<Self> {
        let arch = file.get("general.architecture")?.as_str().unwrap_or_default().to_string();
        if arch != "llama" {
            return Err(VlmError::bad_config(
                file.path(),
                format!("GGUF architecture `{arch}` is not supported (only `llama`)"),
            ));
        }
        if heads == 0 || kv_heads == 0 {
            return Err(VlmError::bad_config(file.path(), "a Llama model needs at least one query and key/value head"));
        }
        let names = file.tensors.keys().filter_map(|g| hf_name(g).map(|h| (h, g.clone()))).collect();
        Ok(GgufSource { file, names, heads, kv_heads })
    }

    /// The parsed file (metadata, tokenizer).
    pub fn file(&self) -> &GgufFile {
        &self.file
    }

    fn gguf_name(&self, name: &str) -> Result<&String> {
        self.names
            .get(name)
            .ok_or_else(|| VlmError::MissingTensor { name: name.into(), path: self.file.path().to_path_buf() })
    }

    /// `data` (weights or whole-row blocks of HF tensor `name`, in file order) with the q and k
    /// projections' rows put back in Hugging Face order.
    fn in_hf_row_order<T: Copy + Default>(&self, name: &str, data: Vec<T>) -> Result<Vec<T>> {
        let heads = if name.ends_with("q_proj.weight") {
            self.heads
        } else if name.ends_with("k_proj.weight") {
            self.kv_heads
        } else {
            return Ok(data);
        };
        let shape = self.shape(name).unwrap_or_default();
        let rows = shape.split_last().map_or(1, |(_, outer)| outer.iter().product());
        unpermute_rows(&data, heads, rows).map_err(|what| {
            VlmError::bad_weights(
                self.file.path(),
                format!("tensor `{}` (`{name}`, shape {shape:?}): {what}", self.names[name]),
            )
        })
    }
}

/// llama.cpp tensor name → Hugging Face Llama name.
fn hf_name(gguf: &str) -> Option<String> {
    Some(match gguf {
        "token_embd.weight" => "model.embed_tokens.weight".into(),
        "output_norm.weight" => "model.norm.weight".into(),
        "output.weight" => "lm_head.weight".into(),
        _ => {
            let rest = gguf.strip_prefix("blk.")?;
            let (layer, suffix) = rest.split_once('.')?;
            let hf = match suffix {
                "attn_norm.weight" => "input_layernorm.weight",
                "ffn_norm.weight" => "post_attention_layernorm.weight",
                "attn_q.weight" => "self_attn.q_proj.weight",
                "attn_k.weight" => "self_attn.k_proj.weight",
                "attn_v.weight" => "self_attn.v_proj.weight",
                "attn_output.weight" => "self_attn.o_proj.weight",
                "ffn_gate.weight" => "mlp.gate_proj.weight",
                "ffn_up.weight" => "mlp.up_proj.weight",
                "ffn_down.weight" => "mlp.down_proj.weight",
                _ => return None,
            };
            format!("model.layers.{layer}.{hf}")
        }
    })
}

/// Undoes llama.cpp's q/k row order: GGUF row `2j + k` of a head is HF row `k·d/2 + j`. The
/// `rows` of equal length in `data` (weights, or a row's blocks as bytes) must split into `heads`
/// heads of an even number `d` of rows.
fn unpermute_rows<T: Copy + Default>(data: &[T], heads: usize, rows: usize) -> std::result::Result<Vec<T>, String> {
    let row_len = data.len().checked_div(rows).unwrap_or_default();
    let d = rows.checked_div(heads).unwrap_or_default();
    if heads == 0 || d * heads != rows || !d.is_multiple_of(2) {
        return Err(format!("its {rows} rows do not split into {heads} heads of an even number of rows"));
    }
    let mut out = vec![T::default(); data.len()];
    for h in 0..heads {
        for j in 0..d / 2 {
            for k in 0..2 {
                let src = (h * d + 2 * j + k) * row_len;
                let dst = (h * d + k * d / 2 + j) * row_len;
                out[dst..dst + row_len].copy_from_slice(&data[src..src + row_len]);
            }
        }
    }
    Ok(out)
}

impl WeightSource for GgufSource {
    fn origin(&self) -> &Path {
        self.file.path()
    }

    fn shape(&self, name: &str) -> Option<Vec<usize>> {
        let info = &self.file.tensors[self.names.get(name)?];
        Some(info.ne.iter().rev().copied().collect())
    }

    fn read(&self, name: &str) -> Result<RawTensor> {
        let gguf = self.gguf_name(name)?;
        let shape = self.shape(name).expect("name is mapped");
        let data = self.in_hf_row_order(name, self.file.decode(gguf)?)?;
        Ok(RawTensor { shape, data })
    }

    fn ggml_matrix(&self, name: &str) -> Result<Option<GgmlMatrix>> {
        let gguf = self.gguf_name(name)?;
        let info = &self.file.tensors[gguf];
        let (Some(format), &[cols, rows]) = (info.ggml_type.block_format(), &info.ne[..]) else {
            return Ok(None);
        };
        let bytes = self.in_hf_row_order(name, self.file.bytes[info.offset..info.offset + info.len].to_vec())?;
        self.file.bytes.release(info.offset, info.len);
        GgmlMatrix::new(format, rows, cols, bytes).map(Some)
    }

    fn names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.names.keys().cloned().collect();
        names.sort();
        names
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn q4_1_block_decodes_low_nibbles_first() {
        let mut block = Vec::new();
        block.extend(half::f16::from_f32(0.5).to_le_bytes());
        block.extend(half::f16::from_f32(-1.0).to_le_bytes());
        block.extend((0..16u8).map(|j| j | ((15 - j) << 4)));
        let out = dequantize(&block, GgmlType::Q4_1);
        assert_eq!(out.len(), 32);
        assert_eq!(out[0], -1.0); // q = 0
        assert_eq!(out[3], 0.5); // q = 3: 0.5·3 − 1
        assert_eq!(out[16], 6.5); // high nibble of byte 0 is 15
        assert_eq!(out[31], -1.0);
    }

    #[test]
    fn q8_0_block_is_scaled_int8() {
        let mut block = Vec::new();
        block.extend(half::f16::from_f32(0.25).to_le_bytes());
        block.extend((0..32i8).map(|q| (q - 16) as u8));
        let out = dequantize(&block, GgmlType::Q8_0);
        assert_eq!(out[0], -4.0);
        assert_eq!(out[16], 0.0);
        assert_eq!(out[31], 3.75);
    }

    #[test]
    fn unpermute_restores_half_split_order() {
        // One head of dim 4, rows of length 1: GGUF order [a0, b0, a1, b1] → HF [a0, a1, b0, b1].
        let gguf = [0.0, 10.0, 1.0, 11.0];
        assert_eq!(unpermute_rows(&gguf, 1, 4).unwrap(), vec![0.0, 1.0, 10.0, 11.0]);
    }

    /// A GGUF file with `general.architecture = llama` and the given tensor-table entries
    /// (name, GGUF dimensions, ggml type id, offset), followed by `data_len` zero bytes of data.
    fn llama_gguf(tensors: &[(&str, &[u64], u32, u64)], data_len: usize) -> Vec<u8> {
        fn string(out: &mut Vec<u8>, s: &str) {
            out.extend((s.len() as u64).to_le_bytes());
            out.extend(s.as_bytes());
        }
        let mut out = b"GGUF".to_vec();
        out.extend(3u32.to_le_bytes());
        out.extend((tensors.len() as u64).to_le_bytes());
        out.extend(1u64.to_le_bytes());
        string(&mut out, "general.architecture");
        out.extend(8u32.to_le_bytes());
        string(&mut out, "llama");
        for &(name, ne, type_id, offset) in tensors {
            string(&mut out, name);
            out.extend((ne.len() as u32).to_le_bytes());
            ne.iter().for_each(|d| out.extend(d.to_le_bytes()));
            out.extend(type_id.to_le_bytes());
            out.extend(offset.to_le_bytes());
        }
        out.resize(out.len().div_ceil(32) * 32 + data_len, 0);
        out
    }

    #[test]
    fn a_tensor_whose_byte_size_overflows_is_refused() {
        // 2^62 F32 values are 2^64 bytes: the length used to wrap to 0 (or panic with overflow
        // checks), so the tensor was listed with an empty extent.
        let bytes = llama_gguf(&[("big", &[1 << 62], 0, 0)], 0);
        let err = GgufFile::from_bytes("big.gguf", bytes).err().expect("must fail").to_string();
        assert!(
            err.contains("big.gguf") && err.contains("tensor `big`") && err.contains("byte size overflows"),
            "{err}"
        );
        let bytes = llama_gguf(&[("odd", &[33], 2, 0)], 64);
        let err = GgufFile::from_bytes("odd.gguf", bytes).err().expect("must fail").to_string();
        assert!(err.contains("has 33 elements, not a whole number of blocks of 32"), "{err}");
    }

    #[test]
    fn q_and_k_rows_that_do_not_split_into_heads_are_refused() {
        // Three rows for two heads, or one row per head, came back as zeros.
        for ne in [[1u64, 3], [1, 2]] {
            let bytes = llama_gguf(&[("blk.0.attn_q.weight", &ne, 0, 0)], 16);
            let source = GgufSource::new(GgufFile::from_bytes("q.gguf", bytes).unwrap(), 2, 1).unwrap();
            let err = source.read("model.layers.0.self_attn.q_proj.weight").expect_err("must fail").to_string();
            assert!(err.contains("q.gguf") && err.contains("do not split into 2 heads"), "{ne:?}: {err}");
        }
        // Rows of zero length used to divide by zero: four empty rows are two heads of two.
        let bytes = llama_gguf(&[("blk.0.attn_k.weight", &[0, 4], 0, 0)], 0);
        let source = GgufSource::new(GgufFile::from_bytes("k.gguf", bytes).unwrap(), 2, 2).unwrap();
        let empty = source.read("model.layers.0.self_attn.k_proj.weight").unwrap();
        assert_eq!((empty.shape, empty.data.len()), (vec![4, 0], 0));
        let bytes = llama_gguf(&[("blk.0.attn_k.weight", &[1, 4], 0, 0)], 16);
        let source = GgufSource::new(GgufFile::from_bytes("k.gguf", bytes).unwrap(), 2, 2).unwrap();
        assert_eq!(source.read("model.layers.0.self_attn.k_proj.weight").unwrap().data.len(), 4);
    }

    #[test]
    fn truncated_file_is_an_error_not_a_panic() {
        let dir = std::env::temp_dir().join(format!("vlm-burn-gguf-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("short.gguf");
        std::fs::write(&path, b"GGUF\x03\x00\x00\x00\x01").unwrap();
        let err = GgufFile::open(&path).err().expect("must fail").to_string();
        assert!(err.contains("truncated GGUF header"), "{err}");
        std::fs::write(&path, b"NOPE").unwrap();
        assert!(GgufFile::open(&path).err().unwrap().to_string().contains("bad magic"));
    }
}
