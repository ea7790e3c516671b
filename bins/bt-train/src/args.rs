//! Command-line arguments.

use std::path::PathBuf;

use clap::Parser;
use vlm_burn::lora::{LoraConfig, TargetModules};
use vlm_burn::train::{AdamWConfig, TrainConfig};

/// LoRA fine-tuning of a local VLM (SmolVLM2, Gemma-3, Qwen2.5-VL, or a text-only Llama from
/// GGUF) on the dataset's two-turn records: the loss is taken on the answer tokens only, the
/// base weights stay frozen, AdamW updates the adapters.
///
/// Writes into --out: `checkpoint-N/` (adapter, optimiser state, run state; every
/// --save-every steps and at the end), `history.jsonl` (one step report per line, appended as
/// training goes), `adapter/` (the final PEFT adapter) and `loss.png` (train loss per step and
/// the eval points).
///
/// Exit status: 0 when training finished, 1 when the loss or a gradient became NaN or
/// infinite (everything saved before that step is kept), 2 on other errors.
#[derive(Debug, Parser)]
#[command(name = "bt-train", version, args_override_self = true)]
pub struct Args {
    /// A Hugging Face model directory (config.json, safetensors, tokenizer.json) or a .gguf file.
    #[arg(long, env = "MMBT_MODEL")]
    pub model: PathBuf,
    /// Training records, one JSON conversation per line (image paths relative to the file).
    #[arg(long)]
    pub data: PathBuf,
    /// Eval records, same format; without them no eval loss is measured.
    #[arg(long)]
    pub eval: Option<PathBuf>,
    /// Output directory (created if needed).
    #[arg(long)]
    pub out: PathBuf,

    /// Passes over the training records.
    #[arg(long, default_value_t = 3)]
    pub epochs: usize,
    /// Examples per optimiser step (the effective batch, whatever --devices is).
    #[arg(long, default_value_t = 16)]
    pub batch_size: usize,
    /// Peak learning rate.
    #[arg(long, default_value_t = 2e-4)]
    pub lr: f64,
    /// Share of the steps spent warming the learning rate up linearly from 0.
    #[arg(long, default_value_t = 0.03)]
    pub warmup_ratio: f64,
    /// Clip the global gradient norm to this value; 0 disables clipping.
    #[arg(long, default_value_t = 1.0)]
    pub max_grad_norm: f64,
    /// The frozen base: `nf4` is QLoRA (4-bit NF4 as bitsandbytes stores it, block 64,
    /// double-quantised absmax), `f32` trains LoRA on the float weights.
    #[arg(long, value_enum, default_value_t = Base::Nf4)]
    pub base: Base,
    /// Seed of the data order and of the new adapters' initialisation.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,
    /// Stop after this many optimiser steps (the learning-rate schedule still spans all epochs).
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// AdamW decoupled weight decay.
    #[arg(long, default_value_t = 0.0)]
    pub weight_decay: f64,
    /// AdamW β₁.
    #[arg(long, default_value_t = 0.9)]
    pub adam_beta1: f64,
    /// AdamW β₂.
    #[arg(long, default_value_t = 0.999)]
    pub adam_beta2: f64,
    /// AdamW ε.
    #[arg(long, default_value_t = 1e-8)]
    pub adam_epsilon: f64,

    /// LoRA rank.
    #[arg(long, default_value_t = 16)]
    pub rank: usize,
    /// LoRA scale numerator (the update is alpha / rank · B·A).
    #[arg(long, default_value_t = 16.0)]
    pub alpha: f64,
    /// Dropout on the adapters' inputs while training (PEFT's lora_dropout; the paper uses 0).
    #[arg(long, default_value_t = 0.0)]
    pub lora_dropout: f64,
    /// Adapted layers: `all-linear` (every linear layer but the output head) or module-name
    /// suffixes, comma-separated (q_proj,v_proj,...).
    #[arg(long, default_value = "all-linear")]
    pub targets: String,

    /// Measure the eval loss every N steps (and always at the end); 0: only at the end.
    #[arg(long, default_value_t = 100)]
    pub eval_every: usize,
    /// Save a checkpoint every N steps (and always at the end); 0: only at the end.
    #[arg(long, default_value_t = 100)]
    pub save_every: usize,
    /// Continue from the newest checkpoint in --out: same records, --epochs, --batch-size,
    /// --seed and LoRA settings; --max-steps and the optimiser settings may differ. Without it,
    /// --out must not hold an earlier run.
    #[arg(long)]
    pub resume: bool,
    /// Data-parallel replicas: the model is opened N times and each batch is dealt round-robin
    /// to them, gradients summed. On the CPU every replica runs on the same device in its own
    /// thread (useful when one replica cannot keep all cores busy); on GPUs each replica would
    /// take its own device. The effective batch stays --batch-size.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..))]
    pub devices: u16,
    /// How the final `adapter/` stores its matrices: `f32`, or `f16`/`bf16` for a file half
    /// the size (checkpoints stay f32, so a resume is exact).
    #[arg(long, value_enum, default_value_t = StoredDtype::F32)]
    pub adapter_dtype: StoredDtype,
    /// Print one JSON object per step and a summary line on stdout instead of the progress bar.
    #[arg(long)]
    pub json: bool,
}

impl Args {
    /// The training hyper-parameters these arguments name.
    pub fn train_config(&self) -> TrainConfig {
        TrainConfig {
            learning_rate: self.lr,
            epochs: self.epochs,
            batch_size: self.batch_size,
            warmup_ratio: self.warmup_ratio,
            adamw: AdamWConfig {
                beta1: self.adam_beta1,
                beta2: self.adam_beta2,
                eps: self.adam_epsilon,
                weight_decay: self.weight_decay,
            },
            max_grad_norm: (self.max_grad_norm > 0.0).then_some(self.max_grad_norm),
            seed: self.seed,
            max_steps: self.max_steps,
        }
    }

    /// The adapters to train.
    pub fn lora_config(&self) -> LoraConfig {
        let targets = if self.targets.trim() == "all-linear" {
            TargetModules::all_linear()
        } else {
            TargetModules::Names(
                self.targets.split(',').map(str::trim).filter(|t| !t.is_empty()).map(String::from).collect(),
            )
        };
        LoraConfig { lora_dropout: self.lora_dropout, ..LoraConfig::new(self.rank, self.alpha, targets) }
    }
}

/// A `--adapter-dtype` value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StoredDtype {
    /// 32-bit floats.
    F32,
    /// IEEE half precision.
    F16,
    /// bfloat16.
    Bf16,
}

impl StoredDtype {
    /// The adapter writer's dtype.
    pub fn adapter_dtype(self) -> vlm_burn::lora::AdapterDtype {
        match self {
            Self::F32 => vlm_burn::lora::AdapterDtype::F32,
            Self::F16 => vlm_burn::lora::AdapterDtype::F16,
            Self::Bf16 => vlm_burn::lora::AdapterDtype::Bf16,
        }
    }
}

/// The precision of the frozen base weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Base {
    /// 4-bit NF4 (QLoRA).
    Nf4,
    /// The checkpoint's float weights, computed in f32.
    F32,
}
