//! `bt-bench-constrain`: what the grammar constraint costs per decoded token next to the model's
//! decode step, measured inside the same greedy generations. A benchmark task's own prompt (as
//! `bt-gen --task` sends it) is answered under its constraint (allowed actions, available
//! objects); the filter's mask computation + logit masking (`apply`) and commit are timed around
//! each call, the rest of the decode time is the model's step and sampling. One JSON object.
//! Run it in release mode on a quiet machine:
//! `cargo run --release -p mmbt-benches --bin bt-bench-constrain -- --model FILE.gguf`.

use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use bddl_sim::benchmark::Suite;
use bt_constrain::{ConstraintFactory, TokenConstraint, Vocabulary};
use bt_core::Registry;
use bt_judge::{PromptSpec, Prompting};
use burn::tensor::Device;
use clap::Parser;
use vlm_burn::VlmError;
use vlm_burn::chat_model::{ChatModel, ChatRequest};
use vlm_burn::generate::{LogitsFilter, Sampling};
use vlm_burn::processing::{ChatMessage, ContentPart};

/// Time the constraint against the decode step.
#[derive(Debug, Parser)]
struct Args {
    /// The model (a .gguf file or a model directory).
    #[arg(long, env = "MMBT_SMOLLM2_GGUF")]
    model: PathBuf,
    /// The benchmark task whose prompt and lists are used.
    #[arg(long, default_value = "01_picking_up_trash")]
    task: String,
    /// Most tokens per run.
    #[arg(long, default_value_t = 128)]
    tokens: usize,
    /// Timed runs after one warm-up run.
    #[arg(long, default_value_t = 2)]
    runs: usize,
}

/// The constraint with its time spent.
struct Timed {
    inner: TokenConstraint,
    apply: Duration,
    commit: Duration,
    calls: usize,
}

impl LogitsFilter for Timed {
    fn apply(&mut self, logits: &mut [f32]) -> vlm_burn::Result<()> {
        let start = Instant::now();
        let result = self.inner.apply(logits).map_err(|e| VlmError::Filter(e.to_string()));
        self.apply += start.elapsed();
        self.calls += 1;
        result
    }

    fn commit(&mut self, token: u32) -> vlm_burn::Result<()> {
        let start = Instant::now();
        let result = self.inner.commit(token).map_err(|e| VlmError::Filter(e.to_string()));
        self.commit += start.elapsed();
        result
    }

    fn is_finished(&self) -> bool {
        self.inner.is_finished()
    }
}

fn main() -> Result<()> {
    let args = Args::parse();
    let model =
        ChatModel::open(&args.model, Device::flex()).with_context(|| format!("loading {}", args.model.display()))?;
    let suite = Suite::behavior1k()?;
    let task = bt_judge::find_task(&suite, &args.task)?;
    let prompt = PromptSpec::benchmark(task, Prompting::Cot)?;
    let spec = bt_plan::constraint_spec(&prompt).context("a benchmark prompt has actions")?;
    let build = Instant::now();
    let vocabulary = Vocabulary::new(model.tokenizer.inner(), &model.stop_tokens, Some(model.network.vocab_size()))?;
    let factory = ConstraintFactory::new(vocabulary, Registry::pal_v1())?;
    let compiled = std::sync::Arc::clone(&factory).compile(&spec)?;
    let setup_s = build.elapsed().as_secs_f64();
    let request = ChatRequest {
        messages: vec![ChatMessage { role: "user".into(), content: vec![ContentPart::Text(prompt.user_text.clone())] }],
        image: None,
        max_new_tokens: args.tokens,
        sampling: Sampling::Greedy,
    };
    let mut runs = Vec::new();
    for run in 0..=args.runs {
        let mut filter = Timed { inner: compiled.start(), apply: Duration::ZERO, commit: Duration::ZERO, calls: 0 };
        let constrained = model.chat(&request, Some(&mut filter), |_| ControlFlow::Continue(()))?;
        let free = model.chat(&request, None, |_| ControlFlow::Continue(()))?;
        if run == 0 {
            continue;
        }
        let g = &constrained.generation;
        let tokens = g.tokens.len().max(1) as f64;
        let filter_s = (filter.apply + filter.commit).as_secs_f64();
        // The first token's mask is computed after the prefill, inside the decode loop.
        let step_s = (g.decode_time.as_secs_f64() - filter_s).max(0.0);
        let free_tokens = free.generation.tokens.len().saturating_sub(1).max(1) as f64;
        runs.push(serde_json::json!({
            "constrained_tokens": g.tokens.len(),
            "filter_calls": filter.calls,
            "apply_us_per_token": filter.apply.as_secs_f64() * 1e6 / tokens,
            "commit_us_per_token": filter.commit.as_secs_f64() * 1e6 / tokens,
            "filter_ms_per_token": filter_s * 1e3 / tokens,
            "model_step_ms_per_token": step_s * 1e3 / tokens,
            "overhead_share": filter_s / g.decode_time.as_secs_f64().max(1e-9),
            "unconstrained_tokens": free.generation.tokens.len(),
            "unconstrained_ms_per_token": free.generation.decode_time.as_secs_f64() * 1e3 / free_tokens,
        }));
    }
    let value = serde_json::json!({
        "model": args.model.display().to_string(),
        "task": task.id,
        "vocab": model.network.vocab_size(),
        "prompt_tokens": model.tokenizer.encode(&prompt.user_text, false)?.len(),
        "constraint_setup_s": setup_s,
        "runs": runs,
    });
    println!("{value}");
    Ok(())
}
