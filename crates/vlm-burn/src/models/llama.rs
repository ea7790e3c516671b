//! The Llama decoder (transformers `models/llama/modeling_llama.py`): SmolVLM2's text model and
//! SmolLM2. RMSNorm → GQA attention with rotate-half RoPE → residual, RMSNorm → SiLU-gated MLP →
//! residual; final RMSNorm; `lm_head` (or the tied embedding).

use std::ops::Range;

use burn::tensor::{Device, Int, Tensor, TensorData};

use crate::config::{AttentionShape, Bound, ConfigObject, SizeCheck, rope_settings};
use crate::error::Result;
use crate::loading::Weights;
use crate::loading::gguf::GgufFile;
use crate::loading::huge_pages::tensors_onto_huge_pages;
use crate::nn::rope::inverse_frequencies;
use crate::nn::{
    Activation, AttentionMask, GatedMlp, KvCache, LayerCache, Linear, RmsNorm, RmsNormKind, RopeAngles, RowAngles,
    attend, attend_row, merge_heads, split_heads, to_vec,
};
use crate::polling::with_workers_polling;
use crate::quant::Nf4Matrix;
use crate::quant::ggml::GgmlMatrix;

/// Hyper-parameters of a Llama decoder.
#[derive(Debug, Clone, PartialEq)]
pub struct LlamaConfig {
    /// Vocabulary size.
    pub vocab_size: usize,
    /// Model width.
    pub hidden_size: usize,
    /// MLP inner width.
    pub intermediate_size: usize,
    /// Decoder layers.
    pub num_layers: usize,
    /// Query heads.
    pub num_heads: usize,
    /// Key/value heads.
    pub num_kv_heads: usize,
    /// Per-head width.
    pub head_dim: usize,
    /// RMSNorm epsilon.
    pub rms_norm_eps: f64,
    /// RoPE base.
    pub rope_theta: f64,
    /// Linear RoPE scaling factor (1 = none).
    pub rope_factor: f64,
    /// Biases on q/k/v/o.
    pub attention_bias: bool,
    /// Biases in the MLP.
    pub mlp_bias: bool,
    /// MLP activation.
    pub activation: Activation,
    /// Whether `lm_head` is the embedding matrix.
    pub tie_word_embeddings: bool,
    /// Context length the model was trained for.
    pub max_position_embeddings: usize,
}

impl LlamaConfig {
    /// From a Hugging Face `text_config` (or a flat Llama `config.json`).
    pub fn from_hf(cfg: &ConfigObject<'_>, tie_default: bool) -> Result<Self> {
        let AttentionShape { hidden_size, num_heads, num_kv_heads, head_dim } = cfg.attention_shape()?;
        let (rope_theta, rope_factor) = rope_settings(cfg, None, 10_000.0)?;
        Ok(LlamaConfig {
            vocab_size: cfg.size("vocab_size", Bound::Vocab)?,
            hidden_size,
            intermediate_size: cfg.size("intermediate_size", Bound::Width)?,
            num_layers: cfg.size("num_hidden_layers", Bound::Layers)?,
            num_heads,
            num_kv_heads,
            head_dim,
            rms_norm_eps: cfg.f64_or("rms_norm_eps", 1e-6)?,
            rope_theta,
            rope_factor,
            attention_bias: cfg.bool_or("attention_bias", false)?,
            mlp_bias: cfg.bool_or("mlp_bias", false)?,
            activation: Activation::parse(cfg.opt_str("hidden_act")?.unwrap_or("silu"))?,
            tie_word_embeddings: cfg.bool_or("tie_word_embeddings", tie_default)?,
            max_position_embeddings: cfg.opt_size("max_position_embeddings", Bound::Positions)?.unwrap_or(2048),
        })
    }

    /// From the `llama.*` metadata of a GGUF file.
    pub fn from_gguf(file: &GgufFile) -> Result<Self> {
        let check = SizeCheck::new(file.path());
        let size = |key: &str, bound: Bound| check.size(key, file.get_u64(key)?, bound);
        let opt_size = |key: &str, bound: Bound| match file.metadata.contains_key(key) {
            true => size(key, bound).map(Some),
            false => Ok(None),
        };
        let hidden_size = size("llama.embedding_length", Bound::Width)?;
        let num_heads = size("llama.attention.head_count", Bound::Heads)?;
        let num_kv_heads = opt_size("llama.attention.head_count_kv", Bound::Heads)?.unwrap_or(num_heads);
        let head_dim = opt_size("llama.rope.dimension_count", Bound::Width)?;
        let head_dim = check.attention(
            ("llama.embedding_length", hidden_size),
            ("llama.attention.head_count", num_heads),
            ("llama.attention.head_count_kv", num_kv_heads),
            head_dim.map(|d| ("llama.rope.dimension_count", d)),
            true,
        )?;
        let vocab_size = match opt_size("llama.vocab_size", Bound::Vocab)? {
            Some(v) => v,
            None => check.size(
                "tokenizer.ggml.tokens",
                file.get_strings("tokenizer.ggml.tokens")?.len() as u64,
                Bound::Vocab,
            )?,
        };
        Ok(LlamaConfig {
            vocab_size,
            hidden_size,
            intermediate_size: size("llama.feed_forward_length", Bound::Width)?,
            num_layers: size("llama.block_count", Bound::Layers)?,
            num_heads,
            num_kv_heads,
            head_dim,
            rms_norm_eps: file.get_f64("llama.attention.layer_norm_rms_epsilon").unwrap_or(1e-5),
            rope_theta: file.get_f64("llama.rope.freq_base").unwrap_or(10_000.0),
            rope_factor: 1.0,
            attention_bias: false,
            mlp_bias: false,
            activation: Activation::Silu,
            tie_word_embeddings: !file.tensors.contains_key("output.weight"),
            max_position_embeddings: opt_size("llama.context_length", Bound::Positions)?.unwrap_or(2048),
        })
    }
}

/// The token embedding: a float table, or NF4 rows or a GGUF file's blocks decoded on look-up
/// (with a tied head, one packed copy of the matrix serves both).
enum Embedding {
    Dense(Tensor<2>),
    Nf4 { matrix: Nf4Matrix, absmax: Vec<f32> },
    Ggml(GgmlMatrix),
}

struct Layer {
    input_norm: RmsNorm,
    /// `[q | k | v]` in one matrix.
    qkv: Linear,
    o: Linear,
    post_norm: RmsNorm,
    mlp: GatedMlp,
}

/// A loaded Llama decoder.
pub struct Llama {
    /// The hyper-parameters it was built with.
    pub config: LlamaConfig,
    embed: Embedding,
    layers: Vec<Layer>,
    norm: RmsNorm,
    lm_head: Linear,
    inv_freq: Vec<f64>,
    device: burn::tensor::Device,
}

impl Llama {
    /// Loads the decoder whose tensors start with `prefix` (`model.` for a plain Llama,
    /// `model.text_model.` in SmolVLM); `lm_head.weight` is looked up at the top level.
    pub fn load(w: &Weights, prefix: &str, config: LlamaConfig) -> Result<Self> {
        let c = &config;
        let embed_name = format!("{prefix}embed_tokens.weight");
        // With a tied head, quantising at load keeps one NF4 copy for both; otherwise the
        // embedding stays float, as bitsandbytes leaves it.
        let tied = !w.contains("lm_head.weight");
        let embed =
            match (w.quantization().filter(|_| tied), w.stored_blocks_of(&embed_name, c.hidden_size, c.vocab_size)?) {
                (Some(params), _) => {
                    let raw = w.raw(&embed_name, &[c.vocab_size, c.hidden_size])?;
                    let m = Nf4Matrix::quantize(&raw.data, c.vocab_size, c.hidden_size, params)?;
                    Embedding::Nf4 { absmax: m.absmax_f32(), matrix: m }
                }
                (None, Some(blocks)) => Embedding::Ggml(blocks),
                (None, None) => {
                    let table = w.tensor::<2>(&embed_name, [c.vocab_size, c.hidden_size])?;
                    Embedding::Dense(tensors_onto_huge_pages(vec![table]).remove(0))
                }
            };
        let mut layers: Vec<Layer> = Vec::with_capacity(c.num_layers);
        let mut placed = 0;
        let (q_dim, kv_dim) = (c.num_heads * c.head_dim, c.num_kv_heads * c.head_dim);
        for i in 0..c.num_layers {
            let p = format!("{prefix}layers.{i}");
            let layer = Layer {
                input_norm: RmsNorm::load(
                    w,
                    &format!("{p}.input_layernorm"),
                    c.hidden_size,
                    c.rms_norm_eps,
                    RmsNormKind::Scale,
                )?,
                qkv: Linear::concat(vec![
                    Linear::load(w, &format!("{p}.self_attn.q_proj"), c.hidden_size, q_dim, c.attention_bias)?,
                    Linear::load(w, &format!("{p}.self_attn.k_proj"), c.hidden_size, kv_dim, c.attention_bias)?,
                    Linear::load(w, &format!("{p}.self_attn.v_proj"), c.hidden_size, kv_dim, c.attention_bias)?,
                ]),
                o: Linear::load(w, &format!("{p}.self_attn.o_proj"), q_dim, c.hidden_size, c.attention_bias)?,
                post_norm: RmsNorm::load(
                    w,
                    &format!("{p}.post_attention_layernorm"),
                    c.hidden_size,
                    c.rms_norm_eps,
                    RmsNormKind::Scale,
                )?,
                mlp: GatedMlp::load(
                    w,
                    &format!("{p}.mlp"),
                    c.hidden_size,
                    c.intermediate_size,
                    c.mlp_bias,
                    c.activation,
                )?,
            };
            layers.push(layer);
            // Layers' matrices side by side on huge pages, a few layers at a time (SmolLM2's
            // f32 layer alone is 14 MB, its NF4 one 2 MB), moved as soon as a group loads so that
            // the next one reuses the memory they leave.
            let pending = &mut layers[placed..];
            if i + 1 == c.num_layers || pending.iter().map(Layer::placeable_bytes).sum::<usize>() >= HUGE_PAGE_GROUP {
                let mut linears: Vec<&mut Linear> = pending.iter_mut().flat_map(Layer::linears_mut).collect();
                Linear::place_on_huge_pages(&mut linears);
                placed = layers.len();
            }
        }
        let norm = RmsNorm::load(w, &format!("{prefix}norm"), c.hidden_size, c.rms_norm_eps, RmsNormKind::Scale)?;
        let mut lm_head = if !tied {
            Linear::load(w, "lm_head", c.hidden_size, c.vocab_size, false)?
        } else {
            match &embed {
                Embedding::Dense(e) => Linear::from_weight(e.clone(), None),
                Embedding::Nf4 { matrix, .. } => Linear::from_nf4(matrix, None, w.device()),
                Embedding::Ggml(matrix) => Linear::from_ggml(matrix, w.device()),
            }
        };
        // A tied dense head shares the embedding's table, already on huge pages; any other head
        // (an NF4 one is a copy of its own: the embedding's rows stay on the host) moves there.
        if !(tied && matches!(embed, Embedding::Dense(_))) {
            Linear::place_on_huge_pages(&mut [&mut lm_head]);
        }
        let inv_freq = inverse_frequencies(c.head_dim, c.rope_theta, c.rope_factor);
        Ok(Llama { config, embed, layers, norm, lm_head, inv_freq, device: w.device().clone() })
    }

    /// The device the weights live on.
    pub fn device(&self) -> &burn::tensor::Device {
        &self.device
    }

    /// A fresh cache for one generation.
    pub fn new_cache(&self) -> KvCache {
        KvCache::new(self.layers.len())
    }

    /// Token embeddings `[1, len, hidden]`.
    pub fn embed(&self, ids: &[u32]) -> Tensor<3> {
        let device = &self.device;
        match &self.embed {
            Embedding::Dense(table) => {
                let idx = Tensor::<1, Int>::from_data(
                    TensorData::new(ids.iter().map(|&i| i as i64).collect(), [ids.len()]),
                    device,
                );
                table.clone().select(0, idx).unsqueeze()
            }
            Embedding::Nf4 { matrix, absmax } => {
                let rows: Vec<usize> = ids.iter().map(|&i| i as usize).collect();
                let values = matrix.dequantize_rows(&rows, absmax);
                Tensor::<2>::from_data(TensorData::new(values, [ids.len(), matrix.cols]), device).unsqueeze()
            }
            Embedding::Ggml(matrix) => {
                let rows: Vec<usize> = ids.iter().map(|&i| i as usize).collect();
                let values = matrix.dequantize_rows(&rows);
                Tensor::<2>::from_data(TensorData::new(values, [ids.len(), matrix.cols]), device).unsqueeze()
            }
        }
    }

    /// Runs the decoder on `[1, len, hidden]` embeddings that continue `cache`, returning the
    /// final-normed hidden states.
    pub fn forward_hidden(&self, mut x: Tensor<3>, cache: &mut KvCache) -> Tensor<3> {
        let start = cache.len();
        let len = x.dims()[1];
        let rope = RopeAngles::for_positions(&self.inv_freq, start, len, &x.device());
        for (layer, layer_cache) in self.layers.iter().zip(cache.layers.iter_mut()) {
            x = layer.forward(x, &rope, layer_cache, &self.config);
        }
        self.norm.forward(x)
    }

    /// Feeds one token; returns the next-token logits. On the CPU the step runs on host vectors
    /// ([`Self::step_rows`]); elsewhere as a one-position forward.
    pub fn step(&self, token: u32, cache: &mut KvCache) -> Result<Vec<f32>> {
        if self.device == Device::flex() {
            return self.step_rows(token, cache);
        }
        let hidden = self.forward_hidden(self.embed(&[token]), cache);
        self.last_logits(hidden)
    }

    /// One decode step with every operation but the matrix products on host vectors: the same
    /// arithmetic as [`Self::forward_hidden`] on one position, without a tensor dispatch for each
    /// of the ~50 small operations of a layer. Runs on a rayon worker, so that the products'
    /// parallel loops start without a hand-over from a thread outside the pool, with the pool's
    /// other workers polling for them ([`with_workers_polling`]).
    pub fn step_rows(&self, token: u32, cache: &mut KvCache) -> Result<Vec<f32>> {
        with_workers_polling(|| {
            let c = &self.config;
            let device = &self.device;
            let position = cache.len();
            let (q_dim, kv_dim) = (c.num_heads * c.head_dim, c.num_kv_heads * c.head_dim);
            let scale = (c.head_dim as f64).powf(-0.5) as f32;
            let angles = RowAngles::at(position, &self.inv_freq);
            let mut x = to_vec(self.embed(&[token]))?;
            let mut normed = vec![0.0; c.hidden_size];
            let mut attn = vec![0.0; q_dim];
            for (layer, layer_cache) in self.layers.iter().zip(cache.layers.iter_mut()) {
                layer.input_norm.forward_row(&x, &mut normed);
                let mut qkv = layer.qkv.forward_row(&normed, device)?;
                let (q, kv) = qkv.split_at_mut(q_dim);
                let (k, v) = kv.split_at_mut(kv_dim);
                angles.rotate(q);
                angles.rotate(k);
                let rows = layer_cache.append_row(k, v, c.num_kv_heads, c.head_dim)?;
                attend_row(q, rows, c.num_heads, scale, &mut attn);
                add_row(&mut x, &layer.o.forward_row(&attn, device)?);
                layer.post_norm.forward_row(&x, &mut normed);
                add_row(&mut x, &layer.mlp.forward_row(&normed, device)?);
            }
            self.norm.forward_row(&x, &mut normed);
            self.lm_head.forward_row(&normed, device)
        })
    }

    /// Logits `[rows, vocab]` of `[1, rows, hidden]` hidden states.
    pub fn logits(&self, hidden: Tensor<3>) -> Tensor<2> {
        self.lm_head.forward_rows(hidden)
    }

    /// Logits of the last row of `[1, len, hidden]` hidden states, as a vector.
    pub fn last_logits(&self, hidden: Tensor<3>) -> Result<Vec<f32>> {
        self.lm_head.forward_last(hidden)
    }
}

/// Weight bytes of the layers moved onto huge pages together: four 2 MiB pages.
const HUGE_PAGE_GROUP: usize = 8 << 20;

/// `x += y` over one row.
fn add_row(x: &mut [f32], y: &[f32]) {
    x.iter_mut().zip(y).for_each(|(a, b)| *a += b);
}

impl Layer {
    /// The layer's linear maps.
    fn linears(&self) -> [&Linear; 4] {
        let [gate_up, down] = self.mlp.linears();
        [&self.qkv, &self.o, gate_up, down]
    }

    /// [`Self::linears`], to replace their weights' storage.
    fn linears_mut(&mut self) -> [&mut Linear; 4] {
        let [gate_up, down] = self.mlp.linears_mut();
        [&mut self.qkv, &mut self.o, gate_up, down]
    }

    /// Bytes its weights put on huge pages.
    fn placeable_bytes(&self) -> usize {
        self.linears().iter().map(|l| l.placeable_bytes()).sum()
    }

    fn forward(&self, x: Tensor<3>, rope: &RopeAngles, cache: &mut LayerCache, c: &LlamaConfig) -> Tensor<3> {
        let qkv = self.qkv.forward(self.input_norm.forward(x.clone()));
        let (q_dim, kv_dim) = (c.num_heads * c.head_dim, c.num_kv_heads * c.head_dim);
        let q = rope.apply(split_heads(qkv.clone().narrow(2, 0, q_dim), c.num_heads, c.head_dim));
        let k = rope.apply(split_heads(qkv.clone().narrow(2, q_dim, kv_dim), c.num_kv_heads, c.head_dim));
        let v = split_heads(qkv.narrow(2, q_dim + kv_dim, kv_dim), c.num_kv_heads, c.head_dim);
        let (k, v) = cache.append(k, v);
        let attn = attend(q, k, v, &AttentionMask::Causal, (c.head_dim as f64).powf(-0.5));
        let x = x + self.o.forward(merge_heads(attn));
        let mlp = self.mlp.forward(self.post_norm.forward(x.clone()));
        x + mlp
    }
}

impl crate::generate::CausalModel for Llama {
    type Input = Vec<u32>;
    type State = KvCache;

    fn prefill(&self, ids: &Vec<u32>) -> Result<(KvCache, Vec<f32>)> {
        let mut cache = self.new_cache();
        let hidden = self.forward_hidden(self.embed(ids), &mut cache);
        Ok((cache, self.last_logits(hidden)?))
    }

    fn step(&self, token: u32, cache: &mut KvCache) -> Result<Vec<f32>> {
        Llama::step(self, token, cache)
    }

    fn sequence_logits(&self, ids: &Vec<u32>, rows: Range<usize>) -> Result<Tensor<2>> {
        let hidden = self.forward_hidden(self.embed(ids), &mut self.new_cache());
        Ok(self.logits(hidden.narrow(1, rows.start, rows.len())))
    }

    fn prompt_len(&self, ids: &Vec<u32>) -> usize {
        ids.len()
    }

    fn context_len(&self) -> usize {
        self.config.max_position_embeddings
    }
}
