//! The QLoRA loop: teacher-forced loss on the answer tokens, gradient accumulation to the
//! effective batch, AdamW on the adapters only, a linear warm-up/decay schedule, periodic eval
//! loss, checkpoints and bit-exact resume, data-parallel replicas.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::tensor::{Tensor, TensorData};
use rand::seq::SliceRandom;
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::adamw::{AdamW, AdamWConfig, linear_schedule};
use super::example::TrainExample;
use crate::chat_model::ChatModel;
use crate::error::{Result, VlmError};
use crate::loading::WeightSource;
use crate::loading::safetensors::{SafetensorsSource, f32_entry, write_file};
use crate::lora::{LoraAdapter, LoraPair, LoraSet};
use crate::nn::to_vec;

/// Training hyper-parameters; the defaults are the paper's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Peak learning rate.
    pub learning_rate: f64,
    /// Passes over the training set.
    pub epochs: usize,
    /// Examples per optimiser step (gradients are accumulated one example at a time).
    pub batch_size: usize,
    /// Share of the steps spent warming up linearly from 0.
    pub warmup_ratio: f64,
    /// The optimiser.
    pub adamw: AdamWConfig,
    /// Gradients are scaled down to this global norm when larger (`None`: no clipping).
    pub max_grad_norm: Option<f64>,
    /// Seed of the data order.
    pub seed: u64,
    /// Stop after this many optimiser steps (the schedule still spans all epochs).
    pub max_steps: Option<usize>,
}

impl Default for TrainConfig {
    /// lr 2e-4, 3 epochs, batch 16, 3% warm-up, AdamW (β 0.9/0.999, ε 1e-8, no decay), clipping
    /// at norm 1 as the Hugging Face Trainer does.
    fn default() -> Self {
        TrainConfig {
            learning_rate: 2e-4,
            epochs: 3,
            batch_size: 16,
            warmup_ratio: 0.03,
            adamw: AdamWConfig::default(),
            max_grad_norm: Some(1.0),
            seed: 42,
            max_steps: None,
        }
    }
}

/// What one optimiser step did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepReport {
    /// Steps done after this one.
    pub step: usize,
    /// Fractional epoch reached.
    pub epoch: f64,
    /// Mean token loss of the batch.
    pub loss: f64,
    /// Learning rate used.
    pub learning_rate: f64,
    /// Global gradient norm before clipping.
    pub grad_norm: f64,
    /// Labelled tokens in the batch.
    pub tokens: usize,
    /// Wall time of the step.
    pub seconds: f64,
    /// Mean token loss on the eval set, when measured after this step.
    pub eval_loss: Option<f64>,
}

/// Why training stopped early.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The loss or a gradient is NaN or infinite; the adapters were not updated.
    #[error("step {step}: the {what} is not finite ({value}); the adapters were left as they were before this step")]
    NonFinite {
        /// The step that failed (1-based).
        step: usize,
        /// `loss` or `gradient norm`.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// The adapters or the optimiser state would hold NaN or infinite values after this step's
    /// update, or the updated adapters give a non-finite loss: nothing of it is kept or saved.
    #[error("step {step}: the {what} is not finite ({value}); this step's update was not kept")]
    NonFiniteUpdate {
        /// The step whose update was refused (1-based).
        step: usize,
        /// What was not finite.
        what: &'static str,
        /// A non-finite value found.
        value: f64,
    },
    /// Loading, running or saving failed.
    #[error(transparent)]
    Vlm(#[from] VlmError),
}

/// A training run over replicas of one model (one replica per device).
pub struct Trainer {
    replicas: Vec<ChatModel>,
    config: TrainConfig,
    train: Vec<TrainExample>,
    eval: Vec<TrainExample>,
    optim: AdamW,
    history: Vec<StepReport>,
    records_sha256: String,
    base_sha256: Option<String>,
}

fn lora(model: &ChatModel) -> Result<&LoraSet> {
    model.lora.as_ref().ok_or_else(|| VlmError::Unsupported("the model has no LoRA adapters to train".into()))
}

fn flatten(pairs: Vec<LoraPair>) -> Vec<Tensor<2>> {
    pairs.into_iter().flat_map(|p| [p.a, p.b]).collect()
}

fn pairs(flat: Vec<Tensor<2>>) -> Vec<LoraPair> {
    let mut it = flat.into_iter();
    std::iter::from_fn(|| Some(LoraPair { a: it.next()?, b: it.next()? })).collect()
}

impl Trainer {
    /// A run on `replicas` (models opened with the same adapters), training on `train` and
    /// measuring on `eval`.
    pub fn new(
        replicas: Vec<ChatModel>,
        config: TrainConfig,
        train: Vec<TrainExample>,
        eval: Vec<TrainExample>,
    ) -> Result<Self> {
        if replicas.is_empty() || train.is_empty() || config.batch_size == 0 || config.epochs == 0 {
            return Err(VlmError::Unsupported("training needs a model, examples, a batch size and epochs".into()));
        }
        let params = flatten(lora(&replicas[0])?.params());
        for r in &replicas[1..] {
            if lora(r)?.modules() != lora(&replicas[0])?.modules() {
                return Err(VlmError::Unsupported("the replicas carry different adapters".into()));
            }
        }
        let optim = AdamW::new(config.adamw, &params);
        let records_sha256 = examples_sha256(&train);
        Ok(Trainer { replicas, config, train, eval, optim, history: Vec::new(), records_sha256, base_sha256: None })
    }

    /// Names the base model by a content hash ([`crate::loading::fingerprint::model_sha256`]):
    /// checkpoints record it and [`Self::resume`] refuses a checkpoint of another base.
    pub fn set_base_sha256(&mut self, sha256: String) {
        self.base_sha256 = Some(sha256);
    }

    /// Optimiser steps per epoch.
    pub fn steps_per_epoch(&self) -> usize {
        self.train.len().div_ceil(self.config.batch_size)
    }

    /// Steps the schedule spans (all epochs).
    pub fn schedule_steps(&self) -> usize {
        self.steps_per_epoch() * self.config.epochs
    }

    /// Steps this run takes (`max_steps` or all epochs).
    pub fn total_steps(&self) -> usize {
        self.config.max_steps.map_or(self.schedule_steps(), |m| m.min(self.schedule_steps()))
    }

    /// Steps done.
    pub fn step(&self) -> usize {
        self.optim.step as usize
    }

    /// Reports of the steps done.
    pub fn history(&self) -> &[StepReport] {
        &self.history
    }

    /// The model being trained (the first replica).
    pub fn model(&self) -> &ChatModel {
        &self.replicas[0]
    }

    /// The examples of step `step` (0-based): a seeded shuffle per epoch, then consecutive
    /// batches; the last batch of an epoch may be short.
    fn batch(&self, step: usize) -> Vec<usize> {
        let spe = self.steps_per_epoch();
        let (epoch, index) = (step / spe, step % spe);
        let mut order: Vec<usize> = (0..self.train.len()).collect();
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(self.config.seed ^ (epoch as u64).wrapping_mul(0x9E37_79B9)));
        let bs = self.config.batch_size;
        order[index * bs..((index + 1) * bs).min(order.len())].to_vec()
    }

    /// Runs one optimiser step.
    pub fn train_step(&mut self) -> Result<StepReport, TrainError> {
        let started = Instant::now();
        let step = self.step();
        let batch = self.batch(step);
        let tokens: usize = batch.iter().map(|&i| self.train[i].n_labels()).sum();
        let params = flatten(lora(&self.replicas[0])?.params());
        let (loss, grads) = self.gradients(&batch, tokens, &params)?;
        if !loss.is_finite() {
            return Err(TrainError::NonFinite { step: step + 1, what: "loss", value: loss });
        }
        let sq: f64 = grads.iter().map(|g| f64::from(g.clone().powf_scalar(2.0).sum().into_scalar::<f32>())).sum();
        let grad_norm = sq.sqrt();
        if !grad_norm.is_finite() {
            return Err(TrainError::NonFinite { step: step + 1, what: "gradient norm", value: grad_norm });
        }
        let grads = match self.config.max_grad_norm {
            Some(max) if grad_norm > max => {
                let scale = max / (grad_norm + 1e-6);
                grads.into_iter().map(|g| g.mul_scalar(scale)).collect()
            }
            _ => grads,
        };
        let warmup = (self.config.warmup_ratio * self.schedule_steps() as f64).ceil() as usize;
        let lr = linear_schedule(self.config.learning_rate, step, warmup, self.schedule_steps());
        let mut optim = self.optim.clone();
        let updated = optim.step(lr, params, grads);
        for (what, tensors) in [("updated adapter", &updated), ("first moment", &optim.m), ("second moment", &optim.v)]
        {
            if let Some(value) = first_non_finite(tensors)? {
                return Err(TrainError::NonFiniteUpdate { step: step + 1, what, value });
            }
        }
        self.optim = optim;
        let updated = pairs(updated);
        for r in &self.replicas {
            lora(r)?.set_params(updated.clone());
        }
        let report = StepReport {
            step: step + 1,
            epoch: (step + 1) as f64 / self.steps_per_epoch() as f64,
            loss,
            learning_rate: lr,
            grad_norm,
            tokens,
            seconds: started.elapsed().as_secs_f64(),
            eval_loss: None,
        };
        self.history.push(report.clone());
        Ok(report)
    }

    /// The mean token loss of training examples `batch` and its gradient for each adapter matrix
    /// (`A`, `B` of each module in [`LoraSet::modules`] order), without updating anything.
    pub fn batch_gradients(&self, batch: &[usize]) -> Result<(f64, Vec<Tensor<2>>)> {
        let tokens = batch.iter().map(|&i| self.train[i].n_labels()).sum();
        self.gradients(batch, tokens, &flatten(lora(&self.replicas[0])?.params()))
    }

    /// The batch's mean token loss and the gradient of each adapter matrix, accumulated one
    /// example at a time; examples are dealt round-robin to the replicas, which run in parallel.
    fn gradients(&self, batch: &[usize], tokens: usize, params: &[Tensor<2>]) -> Result<(f64, Vec<Tensor<2>>)> {
        let n_replicas = self.replicas.len().min(batch.len());
        let partial = |r: usize| -> Result<(f64, Option<Vec<Tensor<2>>>)> {
            let model = &self.replicas[r];
            let set = lora(model)?;
            let tracked: Vec<Tensor<2>> = params.iter().map(|p| p.clone().autodiff().require_grad()).collect();
            set.set_params(pairs(tracked.clone()));
            let mut loss = 0.0;
            let mut sum: Option<Vec<Tensor<2>>> = None;
            for &i in batch.iter().skip(r).step_by(n_replicas) {
                let ex = &self.train[i];
                // The example's masks depend on the run, the step and the example alone: resumed
                // runs and any number of replicas see the same ones.
                set.set_dropout(Some(dropout_seed(self.config.seed, self.step(), i)));
                let logits = model.logits_of_rows(&ex.input, ex.predicting_rows());
                set.set_dropout(None);
                let l = ex.answer_loss_sum(logits?).div_scalar(tokens as f64);
                let grads = l.backward();
                loss += f64::from(l.inner().into_scalar::<f32>());
                let g: Vec<Tensor<2>> = tracked
                    .iter()
                    .map(|t| t.grad(&grads).unwrap_or_else(|| Tensor::zeros(t.dims(), &t.device()).inner()))
                    .collect();
                sum = Some(match sum {
                    None => g,
                    Some(s) => s.into_iter().zip(g).map(|(a, b)| a + b).collect(),
                });
            }
            set.set_params(pairs(params.to_vec()));
            Ok((loss, sum))
        };
        let results: Vec<Result<(f64, Option<Vec<Tensor<2>>>)>> = if n_replicas == 1 {
            vec![partial(0)]
        } else {
            std::thread::scope(|s| {
                let handles: Vec<_> = (0..n_replicas).map(|r| s.spawn(move || partial(r))).collect();
                handles.into_iter().map(|h| h.join().expect("a replica thread panicked")).collect()
            })
        };
        let mut loss = 0.0;
        let mut total: Option<Vec<Tensor<2>>> = None;
        for result in results {
            let (l, g) = result?;
            loss += l;
            if let Some(g) = g {
                total = Some(match total {
                    None => g,
                    Some(t) => t.into_iter().zip(g).map(|(a, b)| a + b).collect(),
                });
            }
        }
        Ok((loss, total.expect("a non-empty batch has gradients")))
    }

    /// Mean token loss over the eval set (or the training set when there is none).
    pub fn eval_loss(&self) -> Result<f64> {
        let examples = if self.eval.is_empty() { &self.train } else { &self.eval };
        let (mut sum, mut n) = (0.0, 0);
        for ex in examples {
            let logits = self.replicas[0].logits_of_rows(&ex.input, ex.predicting_rows())?;
            sum += f64::from(ex.answer_loss_sum(logits).into_scalar::<f32>());
            n += ex.n_labels();
        }
        Ok(sum / n as f64)
    }

    /// Records an eval loss on the last step's report.
    pub fn record_eval(&mut self, loss: f64) {
        if let Some(last) = self.history.last_mut() {
            last.eval_loss = Some(loss);
        }
    }

    /// Whether the adapters as they are now can be trained on: the loss of the shortest
    /// training example is finite. Updates are checked for NaN and infinity as they are made,
    /// but finite adapters can still be too large to run (a learning rate of 1e38).
    pub fn check_adapters(&self) -> Result<(), TrainError> {
        let ex = self.train.iter().min_by_key(|ex| ex.input.ids().len()).expect("training has examples");
        let logits = self.replicas[0].logits_of_rows(&ex.input, ex.predicting_rows())?;
        let loss = f64::from(ex.answer_loss_sum(logits).into_scalar::<f32>()) / ex.n_labels().max(1) as f64;
        if !loss.is_finite() {
            return Err(TrainError::NonFiniteUpdate {
                step: self.step(),
                what: "loss of the updated adapters",
                value: loss,
            });
        }
        Ok(())
    }

    /// Writes `dir/checkpoint-{step}` (the PEFT adapter, the optimiser moments and the run
    /// state) next to the earlier ones, once [`Self::check_adapters`] passes; the directory
    /// appears only once complete.
    pub fn save_checkpoint(&self, dir: &Path) -> Result<PathBuf, TrainError> {
        self.check_adapters()?;
        let final_dir = dir.join(format!("checkpoint-{}", self.step()));
        let tmp = dir.join(format!(".checkpoint-{}.partial", self.step()));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(|e| VlmError::io(&tmp, e))?;
        }
        self.replicas[0].adapter()?.write(&tmp)?;
        let mut entries = Vec::new();
        for (i, (m, v)) in self.optim.m.iter().zip(&self.optim.v).enumerate() {
            entries.push(f32_entry(format!("m.{i}"), m.dims().to_vec(), &to_vec(m.clone())?));
            entries.push(f32_entry(format!("v.{i}"), v.dims().to_vec(), &to_vec(v.clone())?));
        }
        write_file(&tmp.join("optimizer.safetensors"), &entries, None)?;
        let state = RunState {
            step: self.step(),
            config: self.config.clone(),
            history: self.history.clone(),
            quantized_at_load: Some(self.replicas[0].quantized.len()),
            records_sha256: Some(self.records_sha256.clone()),
            base_sha256: self.base_sha256.clone(),
        };
        let json = serde_json::to_string_pretty(&state).expect("the run state serialises");
        crate::loading::write_atomically(&tmp.join(RunState::FILE), json.as_bytes())?;
        if final_dir.exists() {
            std::fs::remove_dir_all(&final_dir).map_err(|e| VlmError::io(&final_dir, e))?;
        }
        std::fs::rename(&tmp, &final_dir).map_err(|e| VlmError::io(&final_dir, e))?;
        Ok(final_dir)
    }

    /// Continues from a checkpoint written by [`Trainer::save_checkpoint`] with the same data
    /// and settings: adapters, moments, step and history are restored exactly.
    pub fn resume(&mut self, checkpoint: &Path) -> Result<()> {
        let state = RunState::read(checkpoint)?;
        let adapter = LoraAdapter::read(checkpoint)?;
        let set = lora(&self.replicas[0])?;
        let device = self.replicas[0].device();
        let mut restored = Vec::with_capacity(set.modules().len());
        for info in set.modules() {
            let m = adapter.modules.get(&info.path).ok_or_else(|| {
                VlmError::bad_weights(checkpoint, format!("the checkpoint has no adapter for `{}`", info.peft_path))
            })?;
            if (m.rank, m.d_in, m.d_out) != (info.rank, info.d_in, info.d_out) {
                return Err(VlmError::bad_weights(checkpoint, format!("`{}` has another shape", info.peft_path)));
            }
            restored.push(LoraPair {
                a: Tensor::from_data(TensorData::new(m.a.clone(), [m.rank, m.d_in]), &device),
                b: Tensor::from_data(TensorData::new(m.b.clone(), [m.d_out, m.rank]), &device),
            });
        }
        // Checked once the adapters match: another model is named as such first.
        let quantized = self.replicas[0].quantized.len();
        if let Some(saved) = state.quantized_at_load.filter(|&n| n != quantized) {
            return Err(VlmError::bad_config(
                checkpoint.join(RunState::FILE),
                format!(
                    "the run trained on a base with {saved} layers quantised to NF4 at load, this model has \
                     {quantized}: resume on the same base (bt-train --base)"
                ),
            ));
        }
        let state_path = checkpoint.join(RunState::FILE);
        if let Some(saved) = state.records_sha256.as_ref().filter(|&h| *h != self.records_sha256) {
            return Err(VlmError::bad_config(
                &state_path,
                format!(
                    "the run trained on other records (tokenised, sha256 {saved}; these are {}): resume with the \
                     same --data and model",
                    self.records_sha256
                ),
            ));
        }
        if let (Some(saved), Some(now)) = (&state.base_sha256, &self.base_sha256)
            && saved != now
        {
            return Err(VlmError::bad_config(
                &state_path,
                format!(
                    "the run trained on another base model (sha256 {saved}; this one is {now}): resume on the same --model"
                ),
            ));
        }
        let moments = SafetensorsSource::open(&checkpoint.join("optimizer.safetensors"))?;
        let read = |name: String, like: &Tensor<2>| -> Result<Tensor<2>> {
            let raw = moments.read(&name)?;
            if raw.shape != like.dims() {
                return Err(VlmError::bad_weights(checkpoint, format!("optimizer state `{name}` has another shape")));
            }
            Ok(Tensor::from_data(TensorData::new(raw.data, like.dims()), &device))
        };
        let mut m = Vec::new();
        let mut v = Vec::new();
        for (i, like) in self.optim.m.iter().enumerate() {
            m.push(read(format!("m.{i}"), like)?);
            v.push(read(format!("v.{i}"), like)?);
        }
        let flat = flatten(restored.clone());
        for (what, tensors) in [("adapter", &flat), ("first moment", &m), ("second moment", &v)] {
            if let Some(value) = first_non_finite(tensors)? {
                return Err(VlmError::bad_weights(
                    checkpoint,
                    format!("its {what} holds a non-finite value ({value})"),
                ));
            }
        }
        for r in &self.replicas {
            lora(r)?.set_params(restored.clone());
        }
        self.optim.m = m;
        self.optim.v = v;
        self.optim.step = state.step as u64;
        self.history = state.history;
        Ok(())
    }
}

/// The first NaN or infinite value in `tensors`, if any.
fn first_non_finite(tensors: &[Tensor<2>]) -> Result<Option<f64>> {
    for t in tensors {
        if let Some(v) = to_vec(t.clone())?.into_iter().find(|v| !v.is_finite()) {
            return Ok(Some(f64::from(v)));
        }
    }
    Ok(None)
}

/// The seed of the adapter-dropout masks of training example `example` at step `step`.
fn dropout_seed(run_seed: u64, step: usize, example: usize) -> u64 {
    let mut rng = ChaCha8Rng::seed_from_u64(run_seed ^ 0xD80F_0A7E);
    rng.set_stream(((step as u64) << 32) ^ example as u64);
    rng.next_u64()
}

/// A checkpoint's `trainer_state.json`: where the run stood and what it was run with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    /// Optimiser steps taken.
    pub step: usize,
    /// The run's settings.
    pub config: TrainConfig,
    /// Every step so far.
    pub history: Vec<StepReport>,
    /// How many linear layers the replicas quantised to NF4 at load: resuming on another base
    /// would not continue the same run (absent in checkpoints of older versions).
    #[serde(default)]
    pub quantized_at_load: Option<usize>,
    /// The SHA-256 of the tokenised training examples (absent in older checkpoints).
    #[serde(default)]
    pub records_sha256: Option<String>,
    /// The base model's content hash, when the caller named it.
    #[serde(default)]
    pub base_sha256: Option<String>,
}

impl RunState {
    /// The name of the file in a checkpoint directory.
    pub const FILE: &str = "trainer_state.json";

    /// Reads `checkpoint/trainer_state.json`.
    pub fn read(checkpoint: &Path) -> Result<RunState> {
        let path = checkpoint.join(Self::FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| VlmError::io(&path, e))?;
        serde_json::from_str(&text).map_err(|e| VlmError::bad_config(&path, e.to_string()))
    }
}

/// SHA-256 (hex) of what the run trains on: each example's token ids and labelled range, in order.
fn examples_sha256(examples: &[TrainExample]) -> String {
    use sha2::{Digest, Sha256};
    let mut hasher = Sha256::new();
    for ex in examples {
        let ids = ex.input.ids();
        hasher.update((ids.len() as u64).to_le_bytes());
        for id in ids {
            hasher.update(id.to_le_bytes());
        }
        hasher.update((ex.start as u64).to_le_bytes());
        hasher.update((ex.end as u64).to_le_bytes());
    }
    format!("{:x}", hasher.finalize())
}

/// The newest `checkpoint-N` directory in `dir`, if any.
pub fn latest_checkpoint(dir: &Path) -> Option<PathBuf> {
    let entries = std::fs::read_dir(dir).ok()?;
    let steps: HashMap<usize, PathBuf> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            let step = name.strip_prefix("checkpoint-")?.parse().ok()?;
            Some((step, e.path()))
        })
        .collect();
    steps.into_iter().max_by_key(|(s, _)| *s).map(|(_, p)| p)
}
