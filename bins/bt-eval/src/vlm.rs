//! `bench --planner vlm`: the model flags and the model planner, in one place.
//!
//! A local model (`--model`) answers each task's own prompt through bt-plan — the path
//! `bt-gen --task` takes: grammar-constrained unless `--no-constrain`, `--samples` candidates
//! verified by validation and a strict dry run in the task's scene (the first that passes is run,
//! else the best), `--repair` once. Attempt *a* samples with seed
//! `seed + (a − 1) · (samples + repair)`; the temperature is greedy for one attempt and one
//! sample, else 0.7 unless `--temperature` says otherwise. Greedy decoding (`--temperature 0`,
//! the paper's protocol for its smallest model) answers a prompt the same way at every attempt, so
//! the first attempt's answer, with its time, stands for the others instead of being generated
//! again.
//!
//! The planner links burn, so it is built only with the `vlm` feature; without it the flags are
//! still accepted and [`VlmPlanner::open`] says how to rebuild.

use anyhow::Result;
use bddl_sim::benchmark::Task;
use bt_judge::Prompting;
use indicatif::ProgressBar;

/// `bt-eval bench --planner vlm`: the model and how it generates — bt-gen's own flags
/// (bt-cli), so `--adapter`, `--nf4`, `--device` and every decoding option mean the same here.
#[derive(Debug, clap::Args)]
pub struct VlmArgs {
    /// The model, adapter, quantisation and device.
    #[command(flatten)]
    pub model: bt_cli::ModelArgs,
    /// Decoding options; `--seed` also seeds the random planner.
    #[command(flatten)]
    pub decode: bt_cli::DecodeArgs,
}

impl VlmArgs {
    /// How the trees were generated, for the notes under the tables.
    pub fn describe(&self) -> String {
        let d = &self.decode;
        format!(
            " on each task's own prompt ({} sample(s){}, at most {} new tokens, seed {}; candidates verified under the strict rules)",
            d.samples,
            if d.repair { ", one repair" } else { "" },
            d.max_new_tokens,
            d.seed,
        )
    }
}

/// The model planner of `--planner vlm`.
#[cfg(feature = "vlm")]
pub struct VlmPlanner {
    planner: bt_plan::Planner,
    settings: bt_plan::Settings,
    name: String,
    /// Greedy answers by task and prompt: (answer, seconds it took).
    greedy: std::sync::Mutex<std::collections::HashMap<(String, Prompting), (String, f64)>>,
}

/// The model planner of `--planner vlm`: not built in (no value can exist).
#[cfg(not(feature = "vlm"))]
pub enum VlmPlanner {}

#[cfg(not(feature = "vlm"))]
impl VlmPlanner {
    /// Refuses: this bt-eval was built without the `vlm` feature.
    pub fn open(_args: &VlmArgs, _attempts: u32) -> Result<VlmPlanner> {
        anyhow::bail!(
            "--planner vlm: this bt-eval was built without the model planner; rebuild with \
             `cargo build --release -p bt-eval --features vlm` (or `cargo run -p bt-eval --features vlm -- bench ...`)"
        )
    }

    /// The model's name in the tables.
    pub fn name(&self) -> &str {
        match *self {}
    }

    /// The tree for one attempt and the seconds it took.
    pub fn tree(
        &self,
        _task: &Task,
        _prompting: Prompting,
        _attempt: u32,
        _bar: &ProgressBar,
    ) -> Result<(String, f64)> {
        match *self {}
    }
}

#[cfg(feature = "vlm")]
impl VlmPlanner {
    /// Loads the model of `args` for `attempts` attempts per task and prompt.
    pub fn open(args: &VlmArgs, attempts: u32) -> Result<VlmPlanner> {
        if args.model.model.is_none() {
            anyhow::bail!("--planner vlm needs --model PATH (a model directory or a .gguf file; or set MMBT_MODEL)");
        }
        let model = args.model.open()?;
        let mut settings = args.decode.settings();
        if settings.temperature.is_none() && attempts > 1 {
            settings.temperature = Some(bt_plan::planner::DEFAULT_SAMPLING_TEMPERATURE);
        }
        let how = if settings.constrain { "constrained" } else { "unconstrained" };
        let name = format!("{} ({how})", args.model.display_name());
        Ok(VlmPlanner { planner: bt_plan::Planner::new(model), settings, name, greedy: Default::default() })
    }

    /// The model's name in the tables.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The tree for one attempt and the seconds it took.
    pub fn tree(&self, task: &Task, prompting: Prompting, attempt: u32, bar: &ProgressBar) -> Result<(String, f64)> {
        use bt_judge::{PromptSpec, Scene, Verifier};
        use bt_plan::{Event, PlanRequest, Settings};
        use std::ops::ControlFlow;
        let greedy = self.settings.temperature().is_none();
        let key = (task.id.clone(), prompting);
        if greedy && let Some(answer) = self.greedy.lock().expect("no thread panicked").get(&key) {
            return Ok(answer.clone());
        }
        let prompt = PromptSpec::benchmark(task, prompting)?;
        let verifier = Verifier::new(&prompt, Some(Scene::from_task(task)));
        let per_attempt = (self.settings.samples + usize::from(self.settings.repair)) as u64;
        let settings = Settings {
            seed: self.settings.seed.wrapping_add(u64::from(attempt - 1) * per_attempt),
            ..self.settings.clone()
        };
        let request = PlanRequest { prompt, image: None, settings };
        let label = format!("{} {} #{attempt}", task.id, prompting.key());
        let start = std::time::Instant::now();
        let outcome = self.planner.plan(&request, &verifier, &mut |event| {
            if let Event::Token { index, count, .. } = event {
                bar.set_message(format!("{label}: candidate {index}, {count} tokens"));
            }
            ControlFlow::Continue(())
        })?;
        let answer = (outcome.chosen().raw.clone(), start.elapsed().as_secs_f64());
        if greedy {
            self.greedy.lock().expect("no thread panicked").insert(key, answer.clone());
        }
        Ok(answer)
    }
}
