//! Opening what users have on disk — a Hugging Face model directory or a GGUF file — as one
//! [`ChatModel`]: the network, its tokenizer, chat template, image processor and stop tokens,
//! behind a single chat-level entry point for text-only and image+text prompts.

use std::ops::ControlFlow;
use std::path::Path;

use burn::tensor::Device;
use image::RgbImage;

use crate::config::JsonFile;
use crate::error::{Result, VlmError};
use crate::generate::{generate, CausalModel, Generation, GenerationConfig, LogitsFilter, Sampling};
use crate::loading::gguf::{GgufFile, GgufSource};
use crate::loading::safetensors::SafetensorsSource;
use crate::loading::Weights;
use crate::models::gemma3::{Gemma3, Gemma3Config};
use crate::models::llama::{Llama, LlamaConfig};
use crate::models::qwen2_5_vl::{QwenPixels, QwenVl, QwenVlConfig, QwenVlInput};
use crate::models::smolvlm::{SmolVlm, SmolVlmConfig};
use crate::models::VlmInput;
use crate::processing::gemma3_image::Gemma3ImageProcessor;
use crate::processing::image::pixel_tensor;
use crate::processing::qwen_image::QwenImageProcessor;
use crate::processing::smolvlm_image::SmolVlmImageProcessor;
use crate::processing::{ChatMessage, ChatTemplate, ContentPart, ContentStyle, TextTokenizer};

/// The network of a loaded checkpoint.
pub enum Network {
    /// A text-only Llama (SmolLM2 from GGUF or safetensors).
    Llama(Llama),
    /// SmolVLM2 / Idefics3 and its image processor.
    SmolVlm(SmolVlm, SmolVlmImageProcessor),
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
        if path.is_file() {
            return Self::open_gguf(path, device);
        }
        let config_path = path.join("config.json");
        let config = JsonFile::read(&config_path)?;
        let model_type = config.root().opt_str("model_type")?.unwrap_or_default().to_string();
        let tokenizer = TextTokenizer::from_file(&path.join("tokenizer.json"))?;
        let template = ChatTemplate::from_model_dir(path)?;
        let weights = Weights::new(Box::new(SafetensorsSource::open(path)?), device);
        let network = match model_type.as_str() {
            "smolvlm" | "idefics3" => {
                let cfg = SmolVlmConfig::from_file(&config)?;
                let processor = SmolVlmImageProcessor::from_dir(path, cfg.tokens_per_tile())?;
                Network::SmolVlm(SmolVlm::load(&weights, cfg)?, processor)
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
                Network::Llama(Llama::load(&weights, "model.", cfg)?)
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
            if let Some(id) = tokenizer.token_id(marker) {
                if !stop_tokens.contains(&id) {
                    stop_tokens.push(id);
                }
            }
        }
        check_vocab(&network, &tokenizer)?;
        Ok(ChatModel { network, tokenizer, template, stop_tokens, kind: model_type })
    }

    fn open_gguf(path: &Path, device: Device) -> Result<Self> {
        let file = GgufFile::open(path)?;
        let tokenizer = TextTokenizer::from_gguf(&file)?;
        let template = file
            .get("tokenizer.chat_template")
            .ok()
            .and_then(|v| v.as_str())
            .map(ChatTemplate::new)
            .ok_or_else(|| VlmError::Template(format!("{}: no `tokenizer.chat_template`", path.display())))?;
        let eos = file.get_u64("tokenizer.ggml.eos_token_id")? as u32;
        let config = LlamaConfig::from_gguf(&file)?;
        let weights = Weights::new(Box::new(GgufSource::new(file)?), device);
        let network = Network::Llama(Llama::load(&weights, "model.", config)?);
        check_vocab(&network, &tokenizer)?;
        Ok(ChatModel { network, tokenizer, template, stop_tokens: vec![eos], kind: "llama (GGUF)".into() })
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
        let images: Vec<RgbImage> = request.image.iter().cloned().collect();
        let style = if self.takes_images() { ContentStyle::Parts } else { ContentStyle::String };
        let prompt = self.template.render(&request.messages, true, style)?;
        let (prompt_ids, generation) = match &self.network {
            Network::Llama(model) => {
                if !images.is_empty() {
                    return Err(VlmError::Prompt(format!("{} is a text-only model: it takes no image", self.kind)));
                }
                let ids = self.tokenizer.encode(&prompt, false)?;
                (ids.clone(), generate(model, &ids, &config, filter, on_token)?)
            }
            Network::SmolVlm(model, processor) => {
                let mut expanded = prompt.clone();
                let mut pixels = None;
                if let Some(image) = images.first() {
                    let pre = processor.preprocess(image);
                    expanded = prompt.replacen("<image>", &processor.expand_placeholder(&pre), 1);
                    pixels = Some(pixel_tensor(pre.pixels, pre.tiles, pre.size, pre.size, model.device()));
                }
                let input = VlmInput { ids: self.tokenizer.encode(&expanded, false)?, pixels };
                (input.ids.clone(), generate(model, &input, &config, filter, on_token)?)
            }
            Network::Gemma3(model, processor) => {
                let expanded = processor.expand_prompt(&prompt, images.len())?;
                let pixels = (!images.is_empty()).then(|| processor.pixels(&images, model.device()));
                let input = VlmInput { ids: self.tokenizer.encode(&expanded, false)?, pixels };
                (input.ids.clone(), generate(model.as_ref(), &input, &config, filter, on_token)?)
            }
            Network::QwenVl(model, processor) => {
                let pre = images.iter().map(|i| processor.preprocess(i)).collect::<Result<Vec<_>>>()?;
                let expanded = processor.expand_prompt(&prompt, &pre)?;
                let pixels = if pre.is_empty() { None } else { Some(QwenPixels::from_images(&pre, &model.device())?) };
                let input = QwenVlInput { ids: self.tokenizer.encode(&expanded, false)?, images: pixels };
                (input.ids.clone(), generate(model.as_ref(), &input, &config, filter, on_token)?)
            }
        };
        let text = self.tokenizer.decode(&generation.tokens, true)?;
        Ok(ChatOutput { prompt, prompt_ids, text, generation })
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
