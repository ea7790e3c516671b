//! What a run leaves in `--out` besides the checkpoints: `history.jsonl`, `adapter/`,
//! `loss.png`; and the checks that a checkpoint belongs to the run being resumed.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use metrics::plot::{LossCurve, write_png};
use vlm_burn::lora::{AdapterDtype, LoraConfig};
use vlm_burn::train::{RunState, StepReport, TrainConfig, Trainer};

/// The step reports' file name in `--out`.
pub const HISTORY: &str = "history.jsonl";

/// `history.jsonl`, one [`StepReport`] per line, flushed after every step.
pub struct History {
    path: PathBuf,
    file: File,
}

impl History {
    /// A new, empty history in `out`.
    pub fn create(out: &Path) -> Result<Self> {
        let path = out.join(HISTORY);
        let file = File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        Ok(History { path, file })
    }

    /// The history of a resumed run: exactly the checkpoint's steps (later lines of an
    /// interrupted run are redone, bit for bit, and appended again), replaced atomically.
    pub fn rewrite(out: &Path, reports: &[StepReport]) -> Result<Self> {
        let path = out.join(HISTORY);
        let tmp = out.join(format!("{HISTORY}.partial"));
        let mut text = String::new();
        for report in reports {
            text.push_str(&serde_json::to_string(report)?);
            text.push('\n');
        }
        std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
        std::fs::rename(&tmp, &path).with_context(|| format!("cannot replace {}", path.display()))?;
        let file =
            File::options().append(true).open(&path).with_context(|| format!("cannot open {}", path.display()))?;
        Ok(History { path, file })
    }

    /// Appends one step's report.
    pub fn append(&mut self, report: &StepReport) -> Result<()> {
        let line = serde_json::to_string(report)? + "\n";
        self.file
            .write_all(line.as_bytes())
            .and_then(|()| self.file.flush())
            .with_context(|| format!("cannot append to {}", self.path.display()))
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// The 1-based line numbers of the non-blank lines of a records file, in order: the lines
/// [`vlm_burn::train::TrainRecord::read_jsonl`] turns into records.
pub fn record_lines(path: &Path) -> Result<Vec<usize>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    Ok(text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()).map(|(i, _)| i + 1).collect())
}

/// Checks that a checkpoint belongs to this run: the settings that decide which examples each
/// step sees (`epochs`, `batch_size`, `seed`) and the adapters must be the checkpoint's. Returns
/// the optimiser settings that differ (a resumed run may lower the learning rate after a
/// divergence, say), as `name value (checkpoint: value)`; the run's length (`max_steps`) may
/// change silently.
pub fn check_resumable(checkpoint: &Path, config: &TrainConfig, lora: &LoraConfig) -> Result<Vec<String>> {
    let saved = RunState::read(checkpoint)?.config;
    // Every setting is named here, so that a new one has to be sorted into one of the lists.
    let TrainConfig { learning_rate, epochs, batch_size, warmup_ratio, adamw, max_grad_norm, seed, max_steps: _ } =
        config;
    let differs =
        |name: &str, now: String, was: String| (now != was).then(|| format!("{name} {now} (checkpoint: {was})"));
    let refused: Vec<String> = [
        differs("epochs", epochs.to_string(), saved.epochs.to_string()),
        differs("batch_size", batch_size.to_string(), saved.batch_size.to_string()),
        differs("seed", seed.to_string(), saved.seed.to_string()),
    ]
    .into_iter()
    .flatten()
    .collect();
    if !refused.is_empty() {
        bail!(
            "{} was written with another data order: {}; resume with the same --epochs, --batch-size and --seed",
            checkpoint.display(),
            refused.join(", ")
        );
    }
    let changed: Vec<String> = [
        differs("learning_rate", learning_rate.to_string(), saved.learning_rate.to_string()),
        differs("warmup_ratio", warmup_ratio.to_string(), saved.warmup_ratio.to_string()),
        differs("max_grad_norm", format!("{max_grad_norm:?}"), format!("{:?}", saved.max_grad_norm)),
        differs("adamw", format!("{adamw:?}"), format!("{:?}", saved.adamw)),
    ]
    .into_iter()
    .flatten()
    .collect();
    let adapter = LoraConfig::read(&checkpoint.join("adapter_config.json"))?;
    if (adapter.r, adapter.lora_alpha, &adapter.target_modules) != (lora.r, lora.lora_alpha, &lora.target_modules) {
        bail!(
            "{} holds adapters of rank {}, alpha {}, targets {:?}, not the rank {}, alpha {}, targets {:?} asked for",
            checkpoint.display(),
            adapter.r,
            adapter.lora_alpha,
            adapter.target_modules,
            lora.r,
            lora.lora_alpha,
            lora.target_modules
        );
    }
    Ok(changed)
}

/// Writes the trained adapter to `out/adapter` (a PEFT directory, matrices as `dtype`), replacing an earlier one
/// only once the new one is complete.
pub fn write_adapter(out: &Path, trainer: &Trainer, dtype: AdapterDtype) -> Result<PathBuf> {
    let dir = out.join("adapter");
    let tmp = out.join(".adapter.partial");
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).with_context(|| format!("cannot remove {}", tmp.display()))?;
    }
    trainer.model().adapter()?.write_as(&tmp, dtype)?;
    if dir.exists() {
        std::fs::remove_dir_all(&dir).with_context(|| format!("cannot replace {}", dir.display()))?;
    }
    std::fs::rename(&tmp, &dir).with_context(|| format!("cannot move the adapter to {}", dir.display()))?;
    Ok(dir)
}

/// Draws the train loss per step and the eval points.
pub fn plot_losses(history: &[StepReport], path: &Path) -> Result<()> {
    let curve = LossCurve {
        title: "Training loss".into(),
        train: history.iter().map(|r| (r.step as f64, r.loss)).collect(),
        eval: history.iter().filter_map(|r| Some((r.step as f64, r.eval_loss?))).collect(),
    };
    Ok(write_png(&curve, path)?)
}
