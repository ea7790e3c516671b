//! `bt-eval bench`: a planner writes the trees for all 15 tasks × both prompts, bddl-sim runs
//! them, and the `sim` tables come out.
//!
//! * `symbolic`: bddl-sim's best-first planner on the task's BDDL problem under the chosen rules.
//!   It does not read the prompt and is deterministic, so every attempt and both prompts get the
//!   same tree (planned once per task).
//! * `random`: a baseline that draws 1–12 actions from the prompt's Allowed Actions, each on one
//!   of its Available Objects (RELEASE on none), from a SplitMix64 generator seeded with
//!   `--seed`, the task, the prompt and the attempt: the same arguments give the same trees.
//! * `vlm`: a local model (`--model`) answers each task's own prompt through bt-plan — the path
//!   `bt-gen --task` takes: grammar-constrained unless `--no-constrain`, `--samples` candidates
//!   verified by validation and a strict dry run in the task's scene (the first that passes is
//!   run, else the best), `--repair` once. Attempt *a* samples with seed
//!   `seed + (a − 1) · (samples + repair)`; the temperature is greedy for one attempt and one
//!   sample, else 0.7 unless `--temperature` says otherwise. The tree is then scored like any
//!   other under `--rules` (OmniGibson by default), and the episode's time is the generation's.

use crate::args::{BenchArgs, PlannerArg, VlmArgs};
use crate::episodes::{Episode, Prompting, Runner, failure_words};
use crate::output::{self, Exit};
use crate::report;
use anyhow::{Context, Result, bail};
use bddl_sim::benchmark::{Suite, Task};
use bt_plan::{BenchmarkPrompt, Event, Planner, PlanRequest, PromptSpec, Scene, Settings, Verifier};
use indicatif::ProgressBar;
use std::ops::ControlFlow;
use std::time::Instant;
use bddl_sim::planner::{self, Plan, PlanOptions};
use bddl_sim::primitives::Primitive;
use serde_json::{Map, json};

/// SplitMix64 (Steele, Lea and Flood 2014): small, fast, and the same on every platform.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in 0..n (n > 0; the modulo bias is negligible for the small n used here).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// FNV-1a over the parts, as the random planner's seed.
fn seed_of(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for part in parts {
        for &b in *part {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        h ^= 0xff;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The random baseline's tree for one attempt.
fn random_tree(task: &Task, prompting: Prompting, attempt: u32, seed: u64) -> String {
    let info = match prompting {
        Prompting::Cot => &task.info.prompts.cot,
        Prompting::ZeroShot => &task.info.prompts.zs,
    };
    let mut rng = SplitMix64(seed_of(&[
        &seed.to_le_bytes(),
        task.id.as_bytes(),
        prompting.key().as_bytes(),
        &attempt.to_le_bytes(),
    ]));
    let actions: Vec<Primitive> = info.allowed_actions.iter().filter_map(|a| Primitive::from_id(a)).collect();
    let mut steps = Vec::new();
    if !actions.is_empty() {
        for _ in 0..1 + rng.below(12) {
            let action = actions[rng.below(actions.len())];
            let obj = if action == Primitive::Release || info.available_objects.is_empty() {
                String::new()
            } else {
                info.available_objects[rng.below(info.available_objects.len())].clone()
            };
            steps.push((action, obj));
        }
    }
    Plan { steps, expanded: 0 }.to_xml()
}

/// The model planner of `--planner vlm`.
struct VlmPlanner {
    planner: Planner,
    settings: Settings,
    name: String,
}

impl VlmPlanner {
    fn open(args: &VlmArgs, attempts: u32, seed: u64) -> Result<VlmPlanner> {
        let Some(path) = &args.model else { bail!("--planner vlm needs --model PATH (a model directory or a .gguf file)") };
        let model = vlm_burn::checkpoint::ChatModel::open(path, burn::tensor::Device::flex())
            .with_context(|| format!("cannot load the model at {}", path.display()))?;
        let constrain = !args.no_constrain;
        let temperature = match args.temperature {
            None if attempts > 1 => Some(bt_plan::planner::DEFAULT_SAMPLING_TEMPERATURE),
            t => t,
        };
        let settings = Settings {
            samples: args.samples,
            repair: args.repair,
            constrain,
            max_new_tokens: args.max_new_tokens,
            temperature,
            seed,
            ..Settings::default()
        };
        let stem = path.file_stem().map_or_else(|| "model".into(), |s| s.to_string_lossy().into_owned());
        let name = format!("{stem} ({})", if constrain { "constrained" } else { "unconstrained" });
        Ok(VlmPlanner { planner: Planner::new(model), settings, name })
    }

    /// The tree for one attempt and the seconds it took.
    fn tree(&self, task: &Task, prompting: Prompting, attempt: u32, bar: &ProgressBar) -> Result<(String, f64)> {
        let kind = match prompting {
            Prompting::Cot => BenchmarkPrompt::Cot,
            Prompting::ZeroShot => BenchmarkPrompt::Zs,
        };
        let prompt = PromptSpec::benchmark(task, kind)?;
        let verifier = Verifier::new(&prompt, Some(Scene::from_task(task)));
        let per_attempt = (self.settings.samples + usize::from(self.settings.repair)) as u64;
        let settings = Settings {
            seed: self.settings.seed.wrapping_add(u64::from(attempt - 1) * per_attempt),
            ..self.settings.clone()
        };
        let request = PlanRequest { prompt, image: None, settings };
        let label = format!("{} {} #{attempt}", task.id, prompting.key());
        let start = Instant::now();
        let outcome = self.planner.plan(&request, &verifier, &mut |event| {
            if let Event::Token { index, count, .. } = event {
                bar.set_message(format!("{label}: candidate {index}, {count} tokens"));
            }
            ControlFlow::Continue(())
        })?;
        Ok((outcome.chosen().raw.clone(), start.elapsed().as_secs_f64()))
    }
}

/// `bt-eval bench`.
pub fn run(args: &BenchArgs) -> Result<Exit> {
    let suite = Suite::behavior1k().context("loading the embedded BEHAVIOR-1K suite")?;
    let runner = Runner::new(crate::offline::validator(None)?, &args.sim);
    let mut tasks: Vec<&Task> = Vec::new();
    for name in &args.tasks {
        let task = bt_plan::find_task(&suite, name)?;
        if !tasks.iter().any(|t| t.id == task.id) {
            tasks.push(task);
        }
    }
    if args.tasks.is_empty() {
        tasks = suite.tasks().iter().collect();
    }
    let vlm = match args.planner {
        PlannerArg::Vlm => Some(VlmPlanner::open(&args.vlm, args.attempts, args.seed)?),
        _ => None,
    };
    let model = match (&args.planner, &vlm) {
        (_, Some(vlm)) => vlm.name.as_str(),
        (PlannerArg::Random, _) => "random",
        _ => "symbolic",
    };
    let total = tasks.len() * Prompting::ALL.len() * args.attempts as usize;
    let bar = output::progress(total, args.output.quiet, "bench");
    let mut episodes = Vec::with_capacity(total);
    let mut unplanned = 0usize;
    for task in tasks.iter().copied() {
        bar.set_message(task.id.clone());
        // The symbolic planner ignores the prompt and the attempt: plan once per task.
        let symbolic = match args.planner {
            PlannerArg::Symbolic => {
                match planner::plan(&task.problem, &task.rules_for(runner.rules()), &PlanOptions::default()) {
                    Ok(plan) => Some(plan.to_xml()),
                    Err(e) => {
                        unplanned += 1;
                        if !args.output.quiet {
                            bar.suspend(|| eprintln!("bt-eval: warning: {}: no plan: {e}", task.id));
                        }
                        Some(String::new())
                    }
                }
            }
            PlannerArg::Random | PlannerArg::Vlm => None,
        };
        for prompting in Prompting::ALL {
            for attempt in 1..=args.attempts {
                let (xml, time) = match (&symbolic, &vlm) {
                    (Some(xml), _) => (xml.clone(), None),
                    (None, Some(vlm)) => {
                        let (text, secs) = vlm.tree(task, prompting, attempt, &bar)?;
                        (text, Some(secs))
                    }
                    (None, None) => (random_tree(task, prompting, attempt, args.seed), None),
                };
                bar.inc(1);
                let run = runner.run(task, &xml, None).map_err(anyhow::Error::msg)?;
                episodes.push(Episode {
                    task: task.id.clone(),
                    difficulty: task.difficulty,
                    model: model.to_owned(),
                    prompting,
                    attempt,
                    bt_valid: run.bt_valid,
                    loads: run.result.load_error.is_none(),
                    success: run.result.success,
                    failure: failure_words(&run.result),
                    recorded: None,
                    time,
                });
            }
        }
    }
    bar.finish_and_clear();
    let mut notes = vec![format!(
        "Trees written by the {model} planner{}, {} attempt(s) per task and prompt, run in bddl-sim under the {} rules.",
        match args.planner {
            PlannerArg::Symbolic => " (it does not read the prompt: both prompts get the same tree)".to_owned(),
            PlannerArg::Random => format!(" (seed {})", args.seed),
            PlannerArg::Vlm => {
                let v = &args.vlm;
                format!(
                    " on each task's own prompt ({} sample(s){}, at most {} new tokens, seed {}; candidates verified under the strict rules)",
                    v.samples,
                    if v.repair { ", one repair" } else { "" },
                    v.max_new_tokens,
                    args.seed
                )
            }
        },
        args.attempts,
        runner.rules(),
    )];
    if tasks.len() < suite.tasks().len() {
        notes.push(format!("Only {} of the {} tasks were run.", tasks.len(), suite.tasks().len()));
    }
    if unplanned > 0 {
        notes.push(format!("{unplanned} task(s) had no plan and were run with an empty tree."));
    }
    let tables = report::tables(&suite, &episodes, args.sim.k, &notes);
    if let Some(dir) = &args.output.plot {
        crate::plot::sim(dir, &suite, &episodes, args.sim.k)?;
    }
    let mut extra = Map::new();
    extra.insert("command".into(), json!("bench"));
    extra.insert(
        "planner".into(),
        json!(match args.planner {
            PlannerArg::Symbolic => "symbolic",
            PlannerArg::Random => "random",
            PlannerArg::Vlm => "vlm",
        }),
    );
    extra.insert("model".into(), json!(model));
    extra.insert("rules".into(), json!(runner.rules()));
    extra.insert("attempts".into(), json!(args.attempts));
    extra.insert("k".into(), json!(args.sim.k));
    extra.insert("scored".into(), json!(episodes.len()));
    extra.insert("episodes".into(), report::episodes_json(&episodes));
    output::emit(&tables, &args.output, extra)?;
    if !args.output.quiet {
        eprintln!("bt-eval: {} attempt(s) run", episodes.len());
    }
    Ok(Exit::Clean)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_reference_values() {
        // The first outputs for seed 0 (the reference implementation's published values).
        let mut r = SplitMix64(0);
        assert_eq!(r.next(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next(), 0x6E78_9E6A_A1B9_65F4);
    }

    #[test]
    fn random_trees_are_seeded() {
        let suite = Suite::behavior1k().expect("suite");
        let task = suite.task("01").expect("task");
        let a = random_tree(task, Prompting::Cot, 1, 0);
        assert_eq!(a, random_tree(task, Prompting::Cot, 1, 0));
        assert_ne!(a, random_tree(task, Prompting::Cot, 2, 0));
        assert_ne!(a, random_tree(task, Prompting::Cot, 1, 1));
        assert!(a.contains("<Action ID=\""), "{a}");
        let allowed = &task.info.prompts.cot.allowed_actions;
        for id in a.split("Action ID=\"").skip(1).map(|s| s.split('"').next().unwrap_or("")) {
            assert!(allowed.iter().any(|x| x == id), "{id} not allowed");
        }
    }
}
