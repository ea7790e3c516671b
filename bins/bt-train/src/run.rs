//! One training run: read and tokenise the records, open the replicas, resume or start, step
//! with eval and checkpoints, then write the final adapter and the loss curve.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use burn::tensor::Device;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use vlm_burn::chat_model::{ChatModel, LoadOptions};
use vlm_burn::loading::fingerprint::model_sha256;
use vlm_burn::lora::LoraConfig;
use vlm_burn::quant::Nf4Params;
use vlm_burn::train::{StepReport, TrainConfig, TrainError, TrainExample, TrainRecord, Trainer, latest_checkpoint};

use crate::args::{Args, Base};
use crate::output::{self, History};

/// Runs the command; the exit status says whether training finished.
pub fn run(args: &Args) -> Result<ExitCode> {
    let config = args.train_config();
    let lora = args.lora_config();
    check_settings(args, &config, &lora)?;
    let checkpoint = prepare_out(&args.out, args.resume)?;
    let train_records = read_records(&args.data)?;
    let eval_records = args.eval.as_deref().map(read_records).transpose()?;

    let bar = if args.json { ProgressBar::hidden() } else { spinner("loading the model") };
    let quantize = (args.base == Base::Nf4).then(Nf4Params::default);
    let options = LoadOptions { new_adapter: Some((lora.clone(), args.seed)), quantize, ..Default::default() };
    let mut replicas = Vec::with_capacity(args.devices.into());
    for _ in 0..args.devices {
        let model = ChatModel::open_with(&args.model, Device::flex(), &options)
            .with_context(|| format!("cannot load the model at {}", args.model.display()))?;
        replicas.push(model);
    }
    let adapted = replicas[0].lora.as_ref().map_or(0, |set| set.modules().len());
    if adapted == 0 {
        bail!("--targets {} matches no linear layer of {} ({})", args.targets, args.model.display(), replicas[0].kind);
    }
    bar.set_message("tokenising the records");
    let train = examples(&replicas[0], &args.data, &train_records)?;
    let eval = match (&args.eval, &eval_records) {
        (Some(path), Some(records)) => examples(&replicas[0], path, records)?,
        _ => Vec::new(),
    };
    let has_eval = !eval.is_empty();
    let mut trainer = Trainer::new(replicas, config.clone(), train, eval)?;
    bar.set_message("hashing the base model");
    trainer.set_base_sha256(
        model_sha256(&args.model).with_context(|| format!("cannot read the model at {}", args.model.display()))?,
    );

    let mut history = match &checkpoint {
        Some(dir) => {
            let changed = output::check_resumable(dir, &config, &lora)?;
            if !changed.is_empty() {
                bar.suspend(|| eprintln!("bt-train: resuming with changed optimiser settings: {}", changed.join(", ")));
            }
            trainer.resume(dir).context("cannot resume the run")?;
            History::rewrite(&args.out, trainer.history())?
        }
        None => History::create(&args.out)?,
    };
    bar.finish_and_clear();

    let total = trainer.total_steps();
    let first = trainer.step();
    let bar = if args.json { ProgressBar::hidden() } else { progress(total as u64, first as u64) };
    // The newest checkpoint on disk and its step: the resumed one, then each one saved.
    let mut last_saved = checkpoint.clone().map(|dir| (first, dir));
    let started = Instant::now();
    let (mut tokens, mut seconds) = (0usize, 0f64);
    while trainer.step() < total {
        let mut report = match trainer.train_step() {
            Ok(report) => report,
            Err(e) => {
                let context = format!("step {}", trainer.step() + 1);
                return stopped(e, &context, &bar, last_saved.as_ref(), &history, args.json);
            }
        };
        let step = report.step;
        if has_eval && (step == total || (args.eval_every > 0 && step % args.eval_every == 0)) {
            let loss = trainer.eval_loss().with_context(|| format!("eval after step {step}"))?;
            trainer.record_eval(loss);
            report.eval_loss = Some(loss);
        }
        history.append(&report)?;
        tokens += report.tokens;
        seconds += report.seconds;
        if args.json {
            println!("{}", serde_json::to_string(&report)?);
        }
        bar.set_position(step as u64);
        bar.set_message(step_message(&report));
        if args.save_every > 0 && step % args.save_every == 0 {
            match trainer.save_checkpoint(&args.out) {
                Ok(dir) => last_saved = Some((step, dir)),
                Err(e) => {
                    let context = format!("saving the checkpoint of step {step}");
                    return stopped(e, &context, &bar, last_saved.as_ref(), &history, args.json);
                }
            }
        }
    }
    bar.finish_and_clear();

    let final_checkpoint = match last_saved {
        Some((step, ref dir)) if step == trainer.step() => dir.clone(),
        _ => match trainer.save_checkpoint(&args.out) {
            Ok(dir) => dir,
            Err(e) => return stopped(e, "saving the final checkpoint", &bar, last_saved.as_ref(), &history, args.json),
        },
    };
    let adapter_dir = output::write_adapter(&args.out, &trainer, args.adapter_dtype.adapter_dtype())?;
    let plot = args.out.join("loss.png");
    output::plot_losses(trainer.history(), &plot)?;

    let steps_run = trainer.step() - first;
    let tokens_per_second = if seconds > 0.0 { tokens as f64 / seconds } else { 0.0 };
    let last = trainer.history().last();
    let eval_loss = trainer.history().iter().rev().find_map(|r| r.eval_loss);
    if args.json {
        let summary = json!({
            "summary": {
                "steps": trainer.step(),
                "steps_this_run": steps_run,
                "total_steps": total,
                "final_loss": last.map(|r| r.loss),
                "final_eval_loss": eval_loss,
                "answer_tokens": tokens,
                "train_seconds": seconds,
                "wall_seconds": started.elapsed().as_secs_f64(),
                "answer_tokens_per_second": tokens_per_second,
                "devices": args.devices,
                "adapter": adapter_dir,
                "checkpoint": final_checkpoint,
                "history": history.path(),
                "plot": plot,
            }
        });
        println!("{summary}");
    } else {
        let loss = last.map_or("–".to_owned(), |r| format!("{:.4}", r.loss));
        let eval = eval_loss.map_or(String::new(), |l| format!(", eval loss {l:.4}"));
        eprintln!(
            "bt-train: {} steps ({steps_run} in this run, {tokens_per_second:.0} answer tokens/s); loss {loss}{eval}",
            trainer.step()
        );
        eprintln!("  adapter    {}", adapter_dir.display());
        eprintln!("  checkpoint {}", final_checkpoint.display());
        eprintln!("  history    {}", history.path().display());
        eprintln!("  loss curve {}", plot.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Reports why training stopped: a non-finite loss, gradient or update exits 1 and names the
/// newest checkpoint (every checkpoint is checked before it is written, so it is one to resume
/// from); any other error is returned with `context`.
fn stopped(
    error: TrainError,
    context: &str,
    bar: &ProgressBar,
    last_saved: Option<&(usize, PathBuf)>,
    history: &History,
    json: bool,
) -> Result<ExitCode> {
    let (step, what, value) = match error {
        TrainError::NonFinite { step, what, value } | TrainError::NonFiniteUpdate { step, what, value } => {
            (step, what, value)
        }
        TrainError::Vlm(e) => return Err(anyhow::Error::from(e).context(context.to_owned())),
    };
    bar.abandon();
    let kept = match last_saved {
        Some((_, dir)) => {
            format!("the last good checkpoint is {} (continue with --resume, e.g. at a lower --lr)", dir.display())
        }
        None => "no checkpoint was saved before it".to_owned(),
    };
    eprintln!(
        "bt-train: training diverged at step {step}: the {what} is {value}, so that step was not kept; {kept}, and {} \
         holds the reports of the steps run",
        history.path().display(),
    );
    if json {
        println!("{}", json!({ "error": "non-finite", "step": step, "what": what, "value": value.to_string() }));
    }
    Ok(ExitCode::from(1))
}

/// Refuses settings that cannot train, before anything is loaded.
fn check_settings(args: &Args, config: &TrainConfig, lora: &LoraConfig) -> Result<()> {
    if config.epochs == 0 || config.batch_size == 0 {
        bail!("--epochs and --batch-size must be at least 1");
    }
    if config.max_steps == Some(0) {
        bail!("--max-steps must be at least 1");
    }
    if !(config.learning_rate.is_finite() && config.learning_rate > 0.0) {
        bail!("--lr must be a positive number, not {}", config.learning_rate);
    }
    if !(0.0..=1.0).contains(&config.warmup_ratio) {
        bail!("--warmup-ratio must lie in [0, 1], not {}", config.warmup_ratio);
    }
    if !args.max_grad_norm.is_finite() || args.max_grad_norm < 0.0 {
        bail!("--max-grad-norm must be 0 (no clipping) or positive, not {}", args.max_grad_norm);
    }
    if lora.r == 0 || !(lora.lora_alpha.is_finite() && lora.lora_alpha > 0.0) {
        bail!("--rank and --alpha must be positive");
    }
    if !(0.0..1.0).contains(&lora.lora_dropout) {
        bail!("--lora-dropout must lie in [0, 1), not {}", lora.lora_dropout);
    }
    if matches!(&lora.target_modules, vlm_burn::lora::TargetModules::Names(n) if n.is_empty()) {
        bail!("--targets names no module");
    }
    Ok(())
}

/// The checkpoint to resume from, after checking that `out` suits the run.
fn prepare_out(out: &Path, resume: bool) -> Result<Option<PathBuf>> {
    if out.exists() && !out.is_dir() {
        bail!("--out {} is not a directory", out.display());
    }
    let latest = latest_checkpoint(out);
    match (resume, latest) {
        (true, Some(dir)) => Ok(Some(dir)),
        (true, None) => bail!("--resume: {} holds no checkpoint-N directory to continue from", out.display()),
        (false, Some(dir)) => bail!(
            "{} already holds a run ({}); pass --resume to continue it or choose another --out",
            out.display(),
            dir.display()
        ),
        (false, None) if std::fs::metadata(out.join(output::HISTORY)).is_ok_and(|m| m.len() > 0) => bail!(
            "{} already holds {} of an earlier run without a checkpoint; choose another --out or remove it",
            out.display(),
            output::HISTORY
        ),
        (false, None) => {
            std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
            Ok(None)
        }
    }
}

fn read_records(path: &Path) -> Result<Vec<TrainRecord>> {
    Ok(TrainRecord::read_jsonl(path)?)
}

/// Tokenises every record; an error names the file and line.
fn examples(model: &ChatModel, path: &Path, records: &[TrainRecord]) -> Result<Vec<TrainExample>> {
    let lines = output::record_lines(path)?;
    records
        .iter()
        .zip(lines)
        .map(|(record, line)| {
            let at = || format!("{}: line {line}", path.display());
            if record.image.is_some() && !model.takes_images() {
                bail!("{}: the record has an image but the model ({}) is text-only", at(), model.kind);
            }
            TrainExample::build(model, record).with_context(at)
        })
        .collect()
}

fn spinner(message: &'static str) -> ProgressBar {
    let bar = ProgressBar::new_spinner().with_message(message);
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    bar
}

fn progress(total: u64, done: u64) -> ProgressBar {
    let bar = ProgressBar::new(total).with_position(done);
    let style = ProgressStyle::with_template("{bar:32.cyan/blue} step {pos}/{len} · {msg} · {elapsed} (ETA {eta})")
        .expect("a valid template")
        .progress_chars("█▉▊▋▌▍▎▏ ");
    bar.set_style(style);
    bar.set_message("starting");
    bar
}

fn step_message(report: &StepReport) -> String {
    let rate = if report.seconds > 0.0 { report.tokens as f64 / report.seconds } else { 0.0 };
    let eval = report.eval_loss.map_or(String::new(), |l| format!(" · eval {l:.4}"));
    format!("loss {:.4}{eval} · {rate:.0} tok/s", report.loss)
}
