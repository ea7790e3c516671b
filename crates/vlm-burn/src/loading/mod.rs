//! Reading weights from Hugging Face safetensors and GGUF files into burn tensors.
//!
//! A [`WeightSource`] knows names, shapes and how to decode one tensor to f32; [`Weights`] wraps
//! one with a device and turns names into checked tensors, so that every model file asks for
//! `weights.tensor::<2>("model.norm.weight", [hidden])` and gets an error naming the tensor and
//! the file when it is missing or has another shape.

pub mod fingerprint;
pub mod gguf;
pub mod huge_pages;
pub mod safetensors;

use std::path::Path;

use burn::tensor::{Device, Tensor, TensorData};
use memmap2::Mmap;

use crate::error::{Result, VlmError};
use crate::lora::{BasePrecision, LayerLora, LoraInjector, LoraPlan, LoraSet, LoraSource};
use crate::quant::ggml::GgmlMatrix;
use crate::quant::{Nf4Matrix, Nf4Params, bnb};

/// A tensor decoded to f32, row-major.
#[derive(Debug, Clone)]
pub struct RawTensor {
    /// Dimensions, outermost first (PyTorch order).
    pub shape: Vec<usize>,
    /// The values.
    pub data: Vec<f32>,
}

/// A file (or set of shards) of named tensors.
pub trait WeightSource: Send + Sync {
    /// The file or directory, for error messages.
    fn origin(&self) -> &Path;
    /// The shape of `name`, outermost first, if present.
    fn shape(&self, name: &str) -> Option<Vec<usize>>;
    /// Decodes `name` to f32.
    fn read(&self, name: &str) -> Result<RawTensor>;
    /// All tensor names.
    fn names(&self) -> Vec<String>;
    /// The stored bytes of `name` when the file keeps it as raw unsigned bytes (packed 4-bit
    /// codes), `None` otherwise.
    fn u8_bytes(&self, name: &str) -> Option<&[u8]> {
        let _ = name;
        None
    }
    /// The 2-D weight `name` in the quantised block format the file stores it in (rows in
    /// Hugging Face order), `None` when it is stored in another type.
    fn ggml_matrix(&self, name: &str) -> Result<Option<GgmlMatrix>> {
        let _ = name;
        Ok(None)
    }
}

/// Named tensors on a device, with shape checks.
pub struct Weights {
    source: Box<dyn WeightSource>,
    device: Device,
    lora: Option<LoraInjector>,
    quantize: Option<Nf4Params>,
    quantized: std::sync::Mutex<Vec<String>>,
    stored_nf4: std::sync::atomic::AtomicBool,
    /// The base the applied adapter says it was trained beside, if it says.
    adapter_base: Option<BasePrecision>,
    /// Serve quantised GGUF weights in their blocks (see [`Self::with_stored_blocks`]).
    stored_blocks: bool,
    /// The tensors served so.
    served_in_blocks: std::sync::Mutex<Vec<String>>,
}

impl Weights {
    /// Wraps a source; tensors are created on `device`.
    pub fn new(source: Box<dyn WeightSource>, device: Device) -> Self {
        Weights {
            source,
            device,
            lora: None,
            quantize: None,
            quantized: Default::default(),
            stored_nf4: Default::default(),
            adapter_base: None,
            stored_blocks: false,
            served_in_blocks: Default::default(),
        }
    }

    /// Keeps weights a GGUF file stores in Q4_0, Q4_1 or Q8_0 blocks in those blocks, multiplied
    /// as stored, instead of decoding them to f32: the same weights in a quarter of the memory.
    /// Only on the CPU (the block kernels are flex's); elsewhere, and where NF4 quantisation at
    /// load is on, weights are decoded as before.
    pub fn with_stored_blocks(mut self) -> Self {
        self.stored_blocks = true;
        self
    }

    /// `{prefix}.weight` `[d_out, d_in]` in its stored block format, when
    /// [`Self::with_stored_blocks`] is on and the file stores it so.
    pub fn stored_blocks(&self, prefix: &str, d_in: usize, d_out: usize) -> Result<Option<GgmlMatrix>> {
        self.stored_blocks_of(&format!("{prefix}.weight"), d_in, d_out)
    }

    /// The tensor `name` `[d_out, d_in]` in its stored block format (see [`Self::stored_blocks`]).
    pub fn stored_blocks_of(&self, name: &str, d_in: usize, d_out: usize) -> Result<Option<GgmlMatrix>> {
        if !self.stored_blocks || self.quantize.is_some() || self.device != Device::flex() || !self.contains(name) {
            return Ok(None);
        }
        let matrix = self.source.ggml_matrix(name)?;
        if let Some(m) = &matrix
            && (m.rows, m.cols) != (d_out, d_in)
        {
            return Err(VlmError::ShapeMismatch {
                name: name.to_string(),
                path: self.source.origin().to_path_buf(),
                found: vec![m.rows, m.cols],
                expected: vec![d_out, d_in],
            });
        }
        if matrix.is_some() {
            self.served_in_blocks.lock().expect("not poisoned").push(name.to_string());
        }
        Ok(matrix)
    }

    /// The tensors served in their blocks so far, in load order.
    pub fn stored_block_tensors(&self) -> Vec<String> {
        self.served_in_blocks.lock().expect("not poisoned").clone()
    }

    /// Quantises the linear layers loaded from here to NF4 (checkpoints already in NF4 load as
    /// they are either way).
    pub fn with_quantization(mut self, params: Nf4Params) -> Self {
        self.quantize = Some(params);
        self
    }

    /// Records that the linear layer stored as `prefix` was quantised at load.
    pub(crate) fn note_quantized(&self, prefix: &str) {
        self.quantized.lock().expect("not poisoned").push(prefix.to_string());
    }

    /// Records that a linear layer was loaded as the checkpoint stores it in NF4.
    pub(crate) fn note_stored_nf4(&self) {
        self.stored_nf4.store(true, std::sync::atomic::Ordering::Relaxed);
    }

    /// NF4 when any linear layer loaded so far is (stored so or quantised at load), float otherwise.
    pub fn base_precision(&self) -> BasePrecision {
        let stored = self.stored_nf4.load(std::sync::atomic::Ordering::Relaxed);
        if stored || !self.quantized.lock().expect("not poisoned").is_empty() {
            BasePrecision::Nf4
        } else {
            BasePrecision::Float
        }
    }

    /// What the caller should tell the user about the weights loaded so far: an adapter applied
    /// to another base than it was trained beside. It learnt to correct those weights, and a 4-bit
    /// requantisation moves them further than it can absorb.
    pub fn warnings(&self) -> Vec<String> {
        let loaded = self.base_precision();
        let Some(trained) = self.adapter_base.filter(|&t| t != loaded) else { return Vec::new() };
        let name = |p: BasePrecision| match p {
            BasePrecision::Float => "the float base",
            BasePrecision::Nf4 => "an NF4 base",
        };
        vec![format!(
            "the adapter was trained beside {} but is applied to {}; its answers will be worse than the ones it was \
             scored with (load the base as it was trained)",
            name(trained),
            name(loaded)
        )]
    }

    /// The linear layers quantised at load so far (their `{prefix}`es), in load order.
    pub fn quantized_linears(&self) -> Vec<String> {
        self.quantized.lock().expect("not poisoned").clone()
    }

    /// The NF4 settings of quantisation at load, if on.
    pub fn quantization(&self) -> Option<Nf4Params> {
        self.quantize
    }

    /// `{prefix}.weight` as stored by transformers + bitsandbytes in 4-bit NF4, if it is.
    pub fn bnb_nf4(&self, prefix: &str, d_in: usize, d_out: usize) -> Result<Option<Nf4Matrix>> {
        let name = format!("{prefix}.weight");
        let file = bnb::TensorReader {
            u8s: |n: &str| self.source.u8_bytes(n).map(<[u8]>::to_vec),
            f32s: |n: &str| if self.contains(n) { Ok(Some(self.source.read(n)?.data)) } else { Ok(None) },
            missing: |n: &str| self.missing(n),
        };
        let Some(parts) = bnb::read_parts(&name, &file)? else { return Ok(None) };
        let matrix = Nf4Matrix::from_bnb_parts(&parts)
            .map_err(|e| VlmError::bad_weights(self.source.origin(), format!("`{name}`: {e}")))?;
        if (matrix.rows, matrix.cols) != (d_out, d_in) {
            return Err(VlmError::ShapeMismatch {
                name,
                path: self.source.origin().to_path_buf(),
                found: vec![matrix.rows, matrix.cols],
                expected: vec![d_out, d_in],
            });
        }
        Ok(Some(matrix))
    }

    /// Gives the linear layers loaded from here their adapters as `plan` says.
    pub fn with_lora(mut self, plan: LoraPlan) -> Self {
        self.adapter_base = match &plan.source {
            LoraSource::Adapter(adapter) => adapter.trained_base,
            LoraSource::Fresh { .. } => None,
        };
        self.lora = Some(LoraInjector::new(plan, self.device.clone()));
        self
    }

    /// The adapter of the layer stored as `prefix`, `[out, in]`.
    pub(crate) fn lora_for(&self, prefix: &str, d_in: usize, d_out: usize) -> Result<LayerLora> {
        match &self.lora {
            Some(injector) => injector.for_layer(prefix, d_in, d_out),
            None => Ok(LayerLora::None),
        }
    }

    /// Ends loading: the adapters applied at run time, after checking that a loaded adapter
    /// fitted this model.
    pub fn finish_lora(&mut self) -> Result<Option<LoraSet>> {
        match self.lora.take() {
            Some(injector) => injector.finish(),
            None => Ok(None),
        }
    }

    /// The device tensors are created on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The underlying source.
    pub fn source(&self) -> &dyn WeightSource {
        self.source.as_ref()
    }

    /// Whether `name` is present.
    pub fn contains(&self, name: &str) -> bool {
        self.source.shape(name).is_some()
    }

    /// The first of `names` that is present, or a missing-tensor error naming the first.
    pub fn first_present<'a>(&self, names: &[&'a str]) -> Result<&'a str> {
        names.iter().copied().find(|n| self.contains(n)).ok_or_else(|| self.missing(names[0]))
    }

    /// Reads `name` as f32 values, checking its shape.
    pub fn raw(&self, name: &str, expected: &[usize]) -> Result<RawTensor> {
        let found = self.source.shape(name).ok_or_else(|| self.missing(name))?;
        if found != expected {
            return Err(VlmError::ShapeMismatch {
                name: name.to_string(),
                path: self.source.origin().to_path_buf(),
                found,
                expected: expected.to_vec(),
            });
        }
        self.source.read(name)
    }

    /// Reads `name` as a rank-`D` tensor of the given shape.
    pub fn tensor<const D: usize>(&self, name: &str, shape: [usize; D]) -> Result<Tensor<D>> {
        let raw = self.raw(name, &shape)?;
        Ok(Tensor::from_data(TensorData::new(raw.data, shape), &self.device))
    }

    /// Reads `name` if present.
    pub fn optional<const D: usize>(&self, name: &str, shape: [usize; D]) -> Result<Option<Tensor<D>>> {
        if self.contains(name) { self.tensor(name, shape).map(Some) } else { Ok(None) }
    }

    fn missing(&self, name: &str) -> VlmError {
        VlmError::MissingTensor { name: name.to_string(), path: self.source.origin().to_path_buf() }
    }
}

/// The bytes of a weights file: memory-mapped from disk, or handed over already in memory.
pub(crate) enum FileBytes {
    /// A read-only map of the file.
    Mapped(Mmap),
    /// Bytes read elsewhere.
    Owned(Vec<u8>),
}

impl FileBytes {
    /// Maps `path` read-only.
    pub(crate) fn map(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(|e| VlmError::io(path, e))?;
        // SAFETY: the map is read-only and the file is not modified while the model is loaded; a
        // concurrent writer could change the bytes we decode, never memory safety of our own data.
        #[allow(unsafe_code)]
        let map = unsafe { Mmap::map(&file) }.map_err(|e| VlmError::io(path, e))?;
        Ok(FileBytes::Mapped(map))
    }

    /// Drops the mapped pages of `len` bytes at `offset` once they are decoded, so that the file
    /// does not stay resident beside the model built from it (peak memory); a later read faults
    /// them in again. Bytes in memory stay as they are.
    pub(crate) fn release(&self, offset: usize, len: usize) {
        #[cfg(unix)]
        if let FileBytes::Mapped(map) = self {
            // SAFETY: `map` is a read-only file mapping and no slice into it outlives the decode
            // that calls this. MADV_DONTNEED on such a mapping only discards page-cache
            // references: the next access re-reads the same bytes from the file, so no data
            // visible to Rust changes.
            #[allow(unsafe_code)]
            let released = unsafe { map.unchecked_advise_range(memmap2::UncheckedAdvice::DontNeed, offset, len) };
            // Failing to release only costs memory.
            drop(released);
        }
        #[cfg(not(unix))]
        let _ = (offset, len);
    }
}

impl std::ops::Deref for FileBytes {
    type Target = [u8];

    fn deref(&self) -> &[u8] {
        match self {
            FileBytes::Mapped(map) => map,
            FileBytes::Owned(bytes) => bytes,
        }
    }
}

/// Writes `bytes` to a temporary file beside `path`, syncs it and renames it over `path`.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let tmp = path.with_extension("partial");
    let mut file = std::fs::File::create(&tmp).map_err(|e| VlmError::io(&tmp, e))?;
    file.write_all(bytes).and_then(|()| file.sync_all()).map_err(|e| VlmError::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| VlmError::io(path, e))
}
