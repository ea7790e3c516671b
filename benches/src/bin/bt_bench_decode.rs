//! `bt-bench-decode`: prefill and greedy-decode speed of a model on flex, and the process's peak
//! memory, as one JSON object. Run it in release mode on a quiet machine:
//! `cargo run --release -p mmbt-benches --bin bt-bench-decode -- --model FILE.gguf`.
//! Compare with `python/vlm_reference/time_transformers.py` on the same file in the same sitting.

use std::path::PathBuf;

use anyhow::{Context, Result};
use burn::tensor::Device;
use clap::Parser;
use vlm_burn::chat_model::{ChatModel, LoadOptions, Network};
use vlm_burn::generate::{GenerationConfig, generate};
use vlm_burn::processing::{ChatMessage, ContentStyle};
use vlm_burn::quant::Nf4Params;

/// Time prefill and decode of a text-only model.
#[derive(Debug, Parser)]
struct Args {
    /// The model (a .gguf file or a Llama model directory).
    #[arg(long, env = "MMBT_SMOLLM2_GGUF")]
    model: PathBuf,
    /// Tokens to decode per run (EOS is suppressed so every run decodes exactly this many).
    #[arg(long, default_value_t = 64)]
    tokens: usize,
    /// Timed runs after one warm-up run.
    #[arg(long, default_value_t = 3)]
    runs: usize,
    /// The user message.
    #[arg(long, default_value = "What is the capital of France? Answer in one sentence.")]
    prompt: String,
    /// Quantise the weights to NF4 (block 64, double-quantised absmax) while loading.
    #[arg(long, conflicts_with = "blocks")]
    nf4: bool,
    /// Keep a GGUF file's Q4_0/Q4_1/Q8_0 weights in their blocks (as bt-gen does by default)
    /// instead of decoding them to f32.
    #[arg(long)]
    blocks: bool,
}

fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn main() -> Result<()> {
    let args = Args::parse();
    let options =
        LoadOptions { quantize: args.nf4.then(Nf4Params::default), stored_blocks: args.blocks, ..Default::default() };
    let model = ChatModel::open_with(&args.model, Device::flex(), &options)
        .with_context(|| format!("loading {}", args.model.display()))?;
    let Network::Llama(llama) = &model.network else { anyhow::bail!("bt-bench-decode times text-only models") };
    let llama = llama.as_ref();
    let text = model.template.render(&[ChatMessage::text("user", &args.prompt)], true, ContentStyle::String)?;
    let ids = model.tokenizer.encode(&text, false)?;
    let config = GenerationConfig {
        min_new_tokens: args.tokens,
        ..GenerationConfig::greedy(args.tokens, model.stop_tokens.clone())
    };
    let mut prefill = Vec::new();
    let mut decode = Vec::new();
    for run in 0..=args.runs {
        let out = generate(llama, &ids, &config, None, |_| std::ops::ControlFlow::Continue(()))?;
        if run > 0 {
            prefill.push(out.prefill_time.as_secs_f64());
            decode.push(out.decode_tokens_per_s());
        }
    }
    let value = serde_json::json!({
        "model": args.model.display().to_string(),
        "weights": if args.nf4 { "nf4" } else if args.blocks { "blocks" } else { "f32" },
        "prefill_tokens": ids.len(),
        "prefill_s": prefill,
        "prefill_tokens_per_s": prefill.iter().map(|s| ids.len() as f64 / s).collect::<Vec<_>>(),
        "decode_tokens": args.tokens,
        "decode_tokens_per_s": decode,
        "peak_rss_mb": peak_rss_mb(),
    });
    println!("{value}");
    Ok(())
}
