//! Opening what users have on disk — a Hugging Face model directory or a GGUF file — as one
//! [`ChatModel`]: the network, its tokenizer, chat template, image processor and stop tokens,
//! behind a single chat-level entry point for text-only and image+text prompts.

use std::ops::{ControlFlow, Range};
use std::path::{Path, PathBuf};

use burn::tensor::{Device, Tensor};
use image::RgbImage;

use crate::config::JsonFile;
use crate::error::{Result, VlmError};
use crate::generate::{CausalModel, Generation, GenerationConfig, LogitsFilter, Sampling, generate};
use crate::loading::gguf::{GgufFile, GgufSource};
use crate::loading::safetensors::SafetensorsSource;
use crate::loading::{WeightSource, Weights};
use crate::lora::{BasePrecision, LoraAdapter, LoraConfig, LoraPlan, LoraSet, LoraSource, PeftRoots};
use crate::models::VlmInput;
use crate::models::gemma3::{Gemma3, Gemma3Config};
use crate::models::llama::{Llama, LlamaConfig};
use crate::models::qwen2_5_vl::{QwenPixels, QwenVl, QwenVlConfig, QwenVlInput};
use crate::models::smolvlm::{SmolVlm, SmolVlmConfig};
use crate::processing::gemma3_image::Gemma3ImageProcessor;
use crate::processing::image::pixel_tensor;
use crate::processing::qwen_image::QwenImageProcessor;
use crate::processing::smolvlm_image::SmolVlmImageProcessor;
use crate::processing::{ChatMessage, ChatTemplate, ContentPart, ContentStyle, TextTokenizer};
use crate::quant::Nf4Params;

/// A tokenised prompt in the input type of the network it was prepared for.
#[derive(Debug, Clone)]
pub enum PreparedInput {
    /// Token ids of a text-only model.
    Text(Vec<u32>),
    /// SmolVLM2 and Gemma-3 prompts.
    Vlm(VlmInput),
    /// Qwen2.5-VL prompts.
    Qwen(QwenVlInput),
}

impl PreparedInput {
    /// The token ids (image placeholders expanded).
    pub fn ids(&self) -> &[u32] {
        match self {
            PreparedInput::Text(ids) => ids,
            PreparedInput::Vlm(input) => &input.ids,
            PreparedInput::Qwen(input) => &input.ids,
        }
    }
}

/// The network of a loaded checkpoint.
pub enum Network {
    /// A text-only Llama (SmolLM2 from GGUF or safetensors).
    Llama(Box<Llama>),
    /// SmolVLM2 / Idefics3 and its image processor.
    SmolVlm(Box<SmolVlm>, SmolVlmImageProcessor),
    /// Gemma-3 with vision and its image processor.
    Gemma3(Box<Gemma3>, Gemma3ImageProcessor),
    /// Qwen2.5-VL and its image processor.
    QwenVl(Box<QwenVl>, QwenImageProcessor),
}

/// A checkpoint ready to chat.
pub struct ChatModel {
    /// The network.
    pub network: Network,
    /// Its tokenizer.
    pub tokenizer: TextTokenizer,
    /// Its chat template.
    pub template: ChatTemplate,
    /// Token ids that end an answer.
    pub stop_tokens: Vec<u32>,
    /// A short description (`smolvlm`, `llama (GGUF)`).
    pub kind: String,
    /// The LoRA adapters applied beside the base weights (none, or merged ones, otherwise).
    pub lora: Option<LoraSet>,
    /// The linear layers quantised to NF4 while loading (their checkpoint prefixes).
    pub quantized: Vec<String>,
    /// The tensors kept in a GGUF file's blocks and multiplied as stored (their names).
    pub stored_blocks: Vec<String>,
    /// The precision of the frozen base weights.
    pub base: BasePrecision,
    /// What the caller should tell the user about this load (an adapter applied to another
    /// base than it was trained beside).
    pub warnings: Vec<String>,
}

/// How [`ChatModel::open_with`] loads the weights.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// A PEFT adapter directory to apply.
    pub adapter: Option<PathBuf>,
    /// Fold the adapter into the base weights instead of applying it beside them.
    pub merge_adapter: bool,
    /// New adapters to train (with their initialisation seed), when no `adapter` is given.
    pub new_adapter: Option<(LoraConfig, u64)>,
    /// Quantise every linear layer (and a tied output head) to NF4 while loading.
    pub quantize: Option<Nf4Params>,
    /// Keep a GGUF file's Q4_0, Q4_1 and Q8_0 weights in their blocks and multiply by them as
    /// stored (on the CPU; see [`Weights::with_stored_blocks`]) instead of decoding them to f32.
    pub stored_blocks: bool,
}

impl LoadOptions {
    /// `source`'s weights on `device` as these options say (adapters planned for `model_type`).
    fn weights(&self, source: Box<dyn WeightSource>, device: Device, model_type: &str) -> Result<Weights> {
        let mut weights = Weights::new(source, device);
        if let Some(plan) = self.lora_plan(model_type)? {
            weights = weights.with_lora(plan);
        }
        if let Some(params) = self.quantize {
            weights = weights.with_quantization(params);
        }
        if self.stored_blocks {
            weights = weights.with_stored_blocks();
        }
        Ok(weights)
    }

    fn lora_plan(&self, model_type: &str) -> Result<Option<LoraPlan>> {
        let source = match (&self.adapter, &self.new_adapter) {
            (Some(dir), _) => LoraSource::Adapter(LoraAdapter::read(dir)?),
            (None, Some((config, seed))) => LoraSource::Fresh { config: config.clone(), seed: *seed },
            (None, None) => return Ok(None),
        };
        Ok(Some(LoraPlan { source, merge: self.merge_adapter, roots: PeftRoots::for_model_type(model_type) }))
    }
}

/// Model types a `config.json` may name.
pub const SUPPORTED_MODEL_TYPES: [&str; 5] = ["smolvlm", "idefics3", "gemma3", "qwen2_5_vl", "llama"];

/// Per-generation settings of [`ChatModel::chat`].
#[derive(Debug, Clone)]
pub struct ChatRequest {
    /// The conversation (an image part marks where the image goes).
    pub messages: Vec<ChatMessage>,
    /// The image, when a message has an image part.
    pub image: Option<RgbImage>,
    /// Most tokens to generate.
    pub max_new_tokens: usize,
    /// Token choice.
    pub sampling: Sampling,
}

/// What a chat generation produced.
#[derive(Debug, Clone)]
pub struct ChatOutput {
    /// The rendered prompt text (before image expansion).
    pub prompt: String,
    /// Prompt token ids (after image expansion).
    pub prompt_ids: Vec<u32>,
    /// The decoded answer (special tokens skipped).
    pub text: String,
    /// Generation details (ids, timings, stop reason).
    pub generation: Generation,
}

impl ChatModel {
    /// Opens a model directory (`config.json`, safetensors, `tokenizer.json`, a chat template,
    /// processor settings) or a `.gguf` file, on `device`.
    pub fn open(path: &Path, device: Device) -> Result<Self> {
        Self::open_with(path, device, &LoadOptions::default())
    }

    /// The applied adapters copied to the host as a PEFT adapter, marked with this model's base
    /// precision so that a later load can tell when it is applied to another base.
    pub fn adapter(&self) -> Result<LoraAdapter> {
        let set = self.lora.as_ref().ok_or_else(|| VlmError::Unsupported("the model has no LoRA adapters".into()))?;
        set.to_adapter(self.base)
    }

    /// [`ChatModel::open`] with adapters (and, later, quantisation) as `options` say.
    pub fn open_with(path: &Path, device: Device, options: &LoadOptions) -> Result<Self> {
        if path.is_file() {
            return Self::open_gguf(path, device, options);
        }
        let config_path = path.join("config.json");
        let config = JsonFile::read(&config_path)?;
        let model_type = config.root().opt_str("model_type")?.unwrap_or_default().to_string();
        let tokenizer = TextTokenizer::from_file(&path.join("tokenizer.json"))?;
        let template = ChatTemplate::from_model_dir(path)?;
        let weights = options.weights(Box::new(SafetensorsSource::open(path)?), device, &model_type)?;
        let network = match model_type.as_str() {
            "smolvlm" | "idefics3" => {
                let cfg = SmolVlmConfig::from_file(&config)?;
                let processor = SmolVlmImageProcessor::from_dir(path, cfg.tokens_per_tile())?;
                Network::SmolVlm(Box::new(SmolVlm::load(&weights, cfg)?), processor)
            }
            "gemma3" => {
                let cfg = Gemma3Config::from_file(&config)?;
                let processor = Gemma3ImageProcessor::from_dir(path, cfg.mm_tokens_per_image)?;
                Network::Gemma3(Box::new(Gemma3::load(&weights, cfg)?), processor)
            }
            "qwen2_5_vl" => {
                let cfg = QwenVlConfig::from_file(&config)?;
                Network::QwenVl(Box::new(QwenVl::load(&weights, cfg)?), QwenImageProcessor::from_dir(path)?)
            }
            "llama" => {
                let cfg = LlamaConfig::from_hf(&config.root(), false)?;
                Network::Llama(Box::new(Llama::load(&weights, "model.", cfg)?))
            }
            other => {
                return Err(VlmError::bad_config(
                    &config_path,
                    format!("unknown architecture `{other}` (supported: {})", SUPPORTED_MODEL_TYPES.join(", ")),
                ));
            }
        };
        let mut stop_tokens = generation_eos(path)?;
        for marker in ["<end_of_utterance>", "<|im_end|>", "<end_of_turn>", "<eos>"] {
            if let Some(id) = tokenizer.token_id(marker)
                && !stop_tokens.contains(&id)
            {
                stop_tokens.push(id);
            }
        }
        Self::assemble(network, tokenizer, template, stop_tokens, model_type, weights)
    }

    fn open_gguf(path: &Path, device: Device, options: &LoadOptions) -> Result<Self> {
        let file = GgufFile::open(path)?;
        let tokenizer = TextTokenizer::from_gguf(&file)?;
        let source = file
            .get("tokenizer.chat_template")
            .ok()
            .and_then(|v| v.as_str())
            .ok_or_else(|| VlmError::Template(format!("{}: no `tokenizer.chat_template`", path.display())))?;
        let template = ChatTemplate::new(source, format!("{}: `tokenizer.chat_template`", path.display()))?;
        let eos = file.get_u64("tokenizer.ggml.eos_token_id")? as u32;
        let config = LlamaConfig::from_gguf(&file)?;
        let source = GgufSource::new(file, config.num_heads, config.num_kv_heads)?;
        let weights = options.weights(Box::new(source), device, "llama")?;
        let network = Network::Llama(Box::new(Llama::load(&weights, "model.", config)?));
        Self::assemble(network, tokenizer, template, vec![eos], "llama (GGUF)".into(), weights)
    }

    /// The model around a loaded `network`, once its vocabulary is checked against `tokenizer`,
    /// with what loading `weights` found (adapters, quantised layers, blocks, base, warnings).
    fn assemble(
        network: Network,
        tokenizer: TextTokenizer,
        template: ChatTemplate,
        stop_tokens: Vec<u32>,
        kind: String,
        mut weights: Weights,
    ) -> Result<Self> {
        check_vocab(&network, &tokenizer)?;
        Ok(ChatModel {
            network,
            tokenizer,
            template,
            stop_tokens,
            kind,
            lora: weights.finish_lora()?,
            quantized: weights.quantized_linears(),
            stored_blocks: weights.stored_block_tensors(),
            base: weights.base_precision(),
            warnings: weights.warnings(),
        })
    }

    /// Whether the network takes images.
    pub fn takes_images(&self) -> bool {
        !matches!(self.network, Network::Llama(..))
    }

    /// Renders the conversation, tokenises it (expanding the image), and generates.
    pub fn chat(
        &self,
        request: &ChatRequest,
        filter: Option<&mut dyn LogitsFilter>,
        on_token: impl FnMut(u32) -> ControlFlow<()>,
    ) -> Result<ChatOutput> {
        let parts = request.messages.iter().flat_map(|m| &m.content).filter(|p| **p == ContentPart::Image).count();
        if parts > 1 || (parts == 1) != request.image.is_some() {
            return Err(VlmError::Prompt(format!(
                "the messages have {parts} image parts and {} image was given (one image per prompt is supported)",
                if request.image.is_some() { "an" } else { "no" }
            )));
        }
        let config = GenerationConfig {
            max_new_tokens: request.max_new_tokens,
            sampling: request.sampling.clone(),
            stop_tokens: self.stop_tokens.clone(),
            min_new_tokens: 0,
        };
        let style = if self.takes_images() { ContentStyle::Parts } else { ContentStyle::String };
        let prompt = self.template.render(&request.messages, true, style)?;
        let input = self.prepare(&prompt, request.image.as_ref())?;
        let prompt_ids = input.ids().to_vec();
        let generation = self.generate_prepared(&input, &config, filter, on_token)?;
        let text = self.tokenizer.decode(&generation.tokens, true)?;
        Ok(ChatOutput { prompt, prompt_ids, text, generation })
    }

    /// Generates from a prepared prompt.
    pub fn generate_prepared(
        &self,
        input: &PreparedInput,
        config: &GenerationConfig,
        filter: Option<&mut dyn LogitsFilter>,
        on_token: impl FnMut(u32) -> ControlFlow<()>,
    ) -> Result<Generation> {
        match (&self.network, input) {
            (Network::Llama(model), PreparedInput::Text(ids)) => {
                generate(model.as_ref(), ids, config, filter, on_token)
            }
            (Network::SmolVlm(model, _), PreparedInput::Vlm(input)) => {
                generate(model.as_ref(), input, config, filter, on_token)
            }
            (Network::Gemma3(model, _), PreparedInput::Vlm(input)) => {
                generate(model.as_ref(), input, config, filter, on_token)
            }
            (Network::QwenVl(model, _), PreparedInput::Qwen(input)) => {
                generate(model.as_ref(), input, config, filter, on_token)
            }
            _ => Err(VlmError::Prompt(format!("the input was not prepared for this {} model", self.kind))),
        }
    }

    /// Tokenises rendered chat text for this network, expanding its image placeholder with the
    /// family's image processor (`image` must be given exactly when the text has a placeholder).
    pub fn prepare(&self, text: &str, image: Option<&RgbImage>) -> Result<PreparedInput> {
        Ok(match &self.network {
            Network::Llama(_) => {
                if image.is_some() {
                    return Err(VlmError::Prompt(format!("{} is a text-only model: it takes no image", self.kind)));
                }
                PreparedInput::Text(self.tokenizer.encode(text, false)?)
            }
            Network::SmolVlm(model, processor) => {
                let mut expanded = text.to_string();
                let mut pixels = None;
                if let Some(image) = image {
                    let pre = processor.preprocess(image);
                    expanded = text.replacen("<image>", &processor.expand_placeholder(&pre), 1);
                    pixels = Some(pixel_tensor(pre.pixels, pre.tiles, pre.size, pre.size, model.device()));
                }
                PreparedInput::Vlm(VlmInput { ids: self.tokenizer.encode(&expanded, false)?, pixels })
            }
            Network::Gemma3(model, processor) => {
                let images: Vec<RgbImage> = image.into_iter().cloned().collect();
                let expanded = processor.expand_prompt(text, images.len())?;
                let pixels = (!images.is_empty()).then(|| processor.pixels(&images, model.device()));
                PreparedInput::Vlm(VlmInput { ids: self.tokenizer.encode(&expanded, false)?, pixels })
            }
            Network::QwenVl(model, processor) => {
                let pre = image.iter().map(|i| processor.preprocess(i)).collect::<Result<Vec<_>>>()?;
                let expanded = processor.expand_prompt(text, &pre)?;
                let images = if pre.is_empty() { None } else { Some(QwenPixels::from_images(&pre, &model.device())?) };
                PreparedInput::Qwen(QwenVlInput { ids: self.tokenizer.encode(&expanded, false)?, images })
            }
        })
    }

    /// The logits of every position of a prepared input, `[len, vocab]`, in one differentiable
    /// forward.
    pub fn sequence_logits(&self, input: &PreparedInput) -> Result<Tensor<2>> {
        self.logits_of_rows(input, 0..input.ids().len())
    }

    /// The logits of the positions in `rows` only, `[rows.len(), vocab]`, in one differentiable
    /// forward: every position runs through the layers, only `rows` through the output head
    /// (training needs the answer positions alone).
    pub fn logits_of_rows(&self, input: &PreparedInput, rows: Range<usize>) -> Result<Tensor<2>> {
        let len = input.ids().len();
        if rows.start > rows.end || rows.end > len {
            return Err(VlmError::Prompt(format!("logit rows {rows:?} lie outside the {len}-token input")));
        }
        match (&self.network, input) {
            (Network::Llama(model), PreparedInput::Text(ids)) => model.sequence_logits(ids, rows),
            (Network::SmolVlm(model, _), PreparedInput::Vlm(input)) => model.sequence_logits(input, rows),
            (Network::Gemma3(model, _), PreparedInput::Vlm(input)) => model.sequence_logits(input, rows),
            (Network::QwenVl(model, _), PreparedInput::Qwen(input)) => model.sequence_logits(input, rows),
            _ => Err(VlmError::Prompt(format!("the input was not prepared for this {} model", self.kind))),
        }
    }

    /// The device the weights live on.
    pub fn device(&self) -> Device {
        match &self.network {
            Network::Llama(m) => m.device().clone(),
            Network::SmolVlm(m, _) => m.device().clone(),
            Network::Gemma3(m, _) => m.device().clone(),
            Network::QwenVl(m, _) => m.device().clone(),
        }
    }

    /// The model's context length in tokens.
    pub fn context_len(&self) -> usize {
        match &self.network {
            Network::Llama(m) => m.context_len(),
            Network::SmolVlm(m, _) => m.context_len(),
            Network::Gemma3(m, _) => m.context_len(),
            Network::QwenVl(m, _) => m.context_len(),
        }
    }
}

/// Writes the model directory `src` to `out` with every linear layer stored in bitsandbytes'
/// 4-bit NF4 layout and `config.json` marked as transformers marks such a model; the other
/// files (tokenizer, templates, processor settings) are copied. The model is loaded once first,
/// which checks it and names the layers. Returns the number of quantised layers.
pub fn quantize_checkpoint(src: &Path, out: &Path, params: Nf4Params) -> Result<usize> {
    if !src.is_dir() {
        return Err(VlmError::Unsupported(format!("{}: only model directories are quantised to disk", src.display())));
    }
    let options = LoadOptions { quantize: Some(params), ..Default::default() };
    let model = ChatModel::open_with(src, Device::flex(), &options)?;
    std::fs::create_dir_all(out).map_err(|e| VlmError::io(out, e))?;
    let source = SafetensorsSource::open(src)?;
    let n = crate::quant::bnb::write_nf4_safetensors(&source, &model.quantized, params, out)?;
    let entries = std::fs::read_dir(src).map_err(|e| VlmError::io(src, e))?;
    for entry in entries {
        let path = entry.map_err(|e| VlmError::io(src, e))?.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
        if !path.is_file() || name.ends_with(".safetensors") || name == "model.safetensors.index.json" {
            continue;
        }
        if name == "config.json" {
            let config = crate::quant::bnb::quantized_config(&JsonFile::read(&path)?.value, params);
            let text = serde_json::to_string_pretty(&config).expect("JSON serialises");
            crate::loading::write_atomically(&out.join(&name), text.as_bytes())?;
        } else {
            std::fs::copy(&path, out.join(&name)).map_err(|e| VlmError::io(&path, e))?;
        }
    }
    Ok(n)
}

/// `eos_token_id` (an id or a list) from `generation_config.json`, if present.
fn generation_eos(dir: &Path) -> Result<Vec<u32>> {
    let path = dir.join("generation_config.json");
    if !path.is_file() {
        return Ok(Vec::new());
    }
    let file = JsonFile::read(&path)?;
    Ok(match file.value.get("eos_token_id") {
        Some(serde_json::Value::Number(n)) => n.as_u64().map(|v| vec![v as u32]).unwrap_or_default(),
        Some(serde_json::Value::Array(a)) => a.iter().filter_map(|v| v.as_u64()).map(|v| v as u32).collect(),
        _ => Vec::new(),
    })
}

impl Network {
    /// Rows of the output layer (the logits' length).
    pub fn vocab_size(&self) -> usize {
        match self {
            Network::Llama(m) => m.config.vocab_size,
            Network::SmolVlm(m, _) => m.config.text.vocab_size,
            Network::Gemma3(m, _) => m.config.text.vocab_size,
            Network::QwenVl(m, _) => m.config.text.vocab_size,
        }
    }
}

/// A tokenizer whose ids exceed the embedding table belongs to another model.
fn check_vocab(network: &Network, tokenizer: &TextTokenizer) -> Result<()> {
    let vocab = network.vocab_size();
    if tokenizer.vocab_size() > vocab {
        return Err(VlmError::Tokenizer(format!(
            "the tokenizer has {} tokens but the model's embedding has {vocab} rows: they do not belong together",
            tokenizer.vocab_size()
        )));
    }
    Ok(())
}
