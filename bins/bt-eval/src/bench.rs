//! `bt-eval bench`: a planner writes the trees for all 15 tasks × both prompts, bddl-sim runs
//! them, and the `sim` tables come out.
//!
//! * `symbolic`: bddl-sim's best-first planner on the task's BDDL problem under the chosen rules.
//!   It does not read the prompt and is deterministic, so every attempt and both prompts get the
//!   same tree (planned once per task).
//! * `random`: a baseline that draws 1–12 actions from the prompt's Allowed Actions, each on one
//!   of its Available Objects (RELEASE on none), from a SplitMix64 generator seeded with
//!   `--seed`, the task, the prompt and the attempt: the same arguments give the same trees.

use crate::args::{BenchArgs, PlannerArg};
use crate::episodes::{Episode, Prompting, Runner, failure_words};
use crate::output::{self, Exit};
use crate::report;
use anyhow::{Context, Result};
use bddl_sim::benchmark::{Suite, Task};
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

/// `bt-eval bench`.
pub fn run(args: &BenchArgs) -> Result<Exit> {
    let suite = Suite::behavior1k().context("loading the embedded BEHAVIOR-1K suite")?;
    let runner = Runner::new(crate::offline::validator(None)?, &args.sim);
    let model = match args.planner {
        PlannerArg::Symbolic => "symbolic",
        PlannerArg::Random => "random",
    };
    let total = suite.tasks().len() * Prompting::ALL.len() * args.attempts as usize;
    let bar = output::progress(total, args.output.quiet, "bench");
    let mut episodes = Vec::with_capacity(total);
    let mut unplanned = 0usize;
    for task in suite.tasks() {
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
            PlannerArg::Random => None,
        };
        for prompting in Prompting::ALL {
            for attempt in 1..=args.attempts {
                bar.inc(1);
                let xml = match &symbolic {
                    Some(xml) => xml.clone(),
                    None => random_tree(task, prompting, attempt, args.seed),
                };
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
                    time: None,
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
        },
        args.attempts,
        runner.rules(),
    )];
    if unplanned > 0 {
        notes.push(format!("{unplanned} task(s) had no plan and were run with an empty tree."));
    }
    let tables = report::tables(&suite, &episodes, args.sim.k, &notes);
    if let Some(dir) = &args.output.plot {
        crate::plot::sim(dir, &suite, &episodes, args.sim.k)?;
    }
    let mut extra = Map::new();
    extra.insert("command".into(), json!("bench"));
    extra.insert("planner".into(), json!(model));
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
