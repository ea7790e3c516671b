//! `--model`, `--adapter`, `--merge-adapter`, `--nf4`, `--dense-gguf`, `--device`.

use std::path::PathBuf;

use crate::CliError;

/// Which model to load and how.
#[derive(Debug, Clone, clap::Args)]
pub struct ModelArgs {
    /// A Hugging Face model directory (config.json, safetensors, tokenizer.json) or a .gguf file.
    #[arg(long, env = "MMBT_MODEL")]
    pub model: Option<PathBuf>,
    /// A PEFT LoRA adapter directory (adapter_config.json + adapter_model.safetensors), e.g. one
    /// written by bt-train or the one shipped in data/models/.
    #[arg(long, value_name = "DIR")]
    pub adapter: Option<PathBuf>,
    /// Fold the adapter into the base weights at load instead of applying it beside them.
    #[arg(long, requires = "adapter")]
    pub merge_adapter: bool,
    /// Quantise the linear layers to 4-bit NF4 at load (bitsandbytes' format; about 7× less
    /// weight memory and faster decoding on CPU). Checkpoints already in NF4 load as they are.
    #[arg(long)]
    pub nf4: bool,
    /// Decode a GGUF file's Q4_0, Q4_1 and Q8_0 weights to f32 at load instead of multiplying by
    /// them as stored: the same weights in 4–7× the memory, decoded more slowly.
    #[arg(long, conflicts_with = "nf4")]
    pub dense_gguf: bool,
    /// Where the model runs: `cpu` (burn's flex backend) or `wgpu` (the GPU wgpu picks, or
    /// Mesa's llvmpipe; `CUBECL_WGPU_DEFAULT_DEVICE` chooses another). `wgpu` needs a build
    /// with `--features wgpu`.
    #[arg(long, value_enum, default_value_t = DeviceArg::Cpu)]
    pub device: DeviceArg,
}

/// A `--device` value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DeviceArg {
    /// The CPU (flex).
    Cpu,
    /// burn's wgpu backend.
    Wgpu,
}

impl ModelArgs {
    /// The `--model` path, or the error that names the flag.
    pub fn path(&self) -> Result<&std::path::Path, CliError> {
        self.model.as_deref().ok_or(CliError::NoModel)
    }

    /// A short name for reports: the model file's stem, with the adapter's directory name.
    pub fn display_name(&self) -> String {
        let stem = |p: &std::path::Path| p.file_stem().map(|s| s.to_string_lossy().into_owned());
        let base = self.model.as_deref().and_then(stem).unwrap_or_else(|| "model".into());
        match self.adapter.as_deref().and_then(|a| a.file_name()) {
            Some(adapter) => format!("{base}+{}", adapter.to_string_lossy()),
            None => base,
        }
    }
}

#[cfg(feature = "model")]
impl ModelArgs {
    /// The burn device for `--device`.
    pub fn device(&self) -> Result<burn::tensor::Device, CliError> {
        match self.device {
            DeviceArg::Cpu => Ok(burn::tensor::Device::flex()),
            #[cfg(feature = "wgpu")]
            DeviceArg::Wgpu => Ok(burn::tensor::Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
            #[cfg(not(feature = "wgpu"))]
            DeviceArg::Wgpu => Err(CliError::NoWgpu),
        }
    }

    /// The loader's options.
    pub fn load_options(&self) -> vlm_burn::chat_model::LoadOptions {
        vlm_burn::chat_model::LoadOptions {
            adapter: self.adapter.clone(),
            merge_adapter: self.merge_adapter,
            quantize: self.nf4.then(vlm_burn::quant::Nf4Params::default),
            stored_blocks: !self.dense_gguf,
            ..Default::default()
        }
    }

    /// Loads the model these flags name; the loader's warnings go to stderr.
    pub fn open(&self) -> Result<vlm_burn::chat_model::ChatModel, CliError> {
        let path = self.path()?;
        let model = vlm_burn::chat_model::ChatModel::open_with(path, self.device()?, &self.load_options())
            .map_err(|source| CliError::Load { path: path.to_owned(), source })?;
        for warning in &model.warnings {
            eprintln!("warning: {warning}");
        }
        Ok(model)
    }
}
