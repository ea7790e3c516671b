//! `bt-eval bench`: a planner writes the trees for all 15 tasks × both prompts, bddl-sim runs
//! them, and the `sim` tables come out.
//!
//! * `symbolic`: bddl-sim's best-first planner on the task's BDDL problem under the chosen rules.
//!   It does not read the prompt and is deterministic, so every attempt and both prompts get the
//!   same tree (planned once per task).
//! * `random`: a baseline that draws 1–12 actions from the prompt's Allowed Actions, each on one
//!   of its Available Objects (RELEASE on none), from a SplitMix64 generator seeded with
//!   `--seed`, the task, the prompt and the attempt: the same arguments give the same trees.
//! * `vlm`: a local model writes each tree ([`crate::vlm`]; built with the `vlm` feature). The tree
//!   is then scored like any other under `--rules` (OmniGibson by default), and the episode's time
//!   is the generation's.
//!
//! `--shard I/N` runs one slice of the work units ([`crate::shard`]); its `--format json` output
//! carries the run's description ([`RunInfo`]), the shard and its episodes, from which
//! `bt-eval merge` prints exactly what the whole run would have ([`emit`]).

use crate::args::{BenchArgs, ClassesArg, OutputArgs, PlannerArg};
use crate::episodes::Episode;
use crate::output;
use crate::report;
use crate::shard::Shard;
use crate::vlm::VlmPlanner;
use anyhow::{Context, Result};
use bddl_sim::benchmark::{RuleSet, Suite, Task};
use bddl_sim::planner::{self, Plan, PlanOptions};
use bddl_sim::primitives::Primitive;
use bt_cli::{Exit, ModeArg};
use bt_judge::{Prompting, Runner};
use serde::{Deserialize, Serialize};
use serde_json::{Map, json};
use std::collections::BTreeSet;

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

/// What identifies a benchmark run: the shards of one run agree on all of it, and the notes under
/// the tables are written from it alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The bt-eval version that ran it.
    pub version: String,
    /// `symbolic`, `random` or `vlm`.
    pub planner: String,
    /// The model column of the tables.
    pub model: String,
    /// How the planner wrote the trees, as the first note says it.
    pub generation: String,
    /// The seed.
    pub seed: u64,
    /// Attempts per task and prompt.
    pub attempts: u32,
    /// The k of Pass@k.
    pub k: u32,
    /// The rule set.
    pub rules: RuleSet,
    /// The tick semantics (`reference` or `btcpp`).
    pub mode: String,
    /// The difficulty classes (`paper` or `tracker`).
    pub difficulty: String,
    /// The task ids, in run order.
    pub tasks: Vec<String>,
}

impl RunInfo {
    /// The work units in order: (index into `tasks`, prompting, attempt).
    pub fn units(&self) -> Vec<(usize, Prompting, u32)> {
        let mut units = Vec::new();
        for task in 0..self.tasks.len() {
            for prompting in Prompting::ALL {
                units.extend((1..=self.attempts).map(|attempt| (task, prompting, attempt)));
            }
        }
        units
    }

    /// The difficulty classes as the option names them.
    pub fn classes(&self) -> ClassesArg {
        if self.difficulty == "tracker" { ClassesArg::Tracker } else { ClassesArg::Paper }
    }
}

/// What a run (or one shard of it) gave.
#[derive(Debug, Clone)]
pub struct BenchResult {
    /// The run.
    pub run: RunInfo,
    /// Which slice of its units these are.
    pub shard: Shard,
    /// One episode per unit of the slice, in unit order.
    pub episodes: Vec<Episode>,
    /// The tasks the symbolic planner found no plan for (run with an empty tree), in run order.
    pub unplanned: Vec<String>,
}

fn select_tasks<'a>(suite: &'a Suite, names: &[String]) -> Result<Vec<&'a Task>> {
    if names.is_empty() {
        return Ok(suite.tasks().iter().collect());
    }
    let mut tasks: Vec<&Task> = Vec::new();
    for name in names {
        let task = suite.task(name).map_err(|e| {
            let known: Vec<&str> = suite.tasks().iter().map(|t| t.id.as_str()).collect();
            anyhow::anyhow!("{e}; known tasks: {}", known.join(", "))
        })?;
        if !tasks.iter().any(|t| t.id == task.id) {
            tasks.push(task);
        }
    }
    Ok(tasks)
}

/// `bt-eval bench`.
pub fn run(args: &BenchArgs) -> Result<Exit> {
    let suite = Suite::behavior1k().context("loading the embedded BEHAVIOR-1K suite")?;
    let runner = Runner::new(crate::offline::validator(None)?, args.sim.rules.rule_set(), args.sim.mode.exec_mode());
    let tasks = select_tasks(&suite, &args.tasks)?;
    let vlm = match args.planner {
        PlannerArg::Vlm => Some(VlmPlanner::open(&args.vlm, args.attempts)?),
        _ => None,
    };
    let (planner_name, model, generation) = match (&args.planner, &vlm) {
        (_, Some(vlm)) => ("vlm", vlm.name().to_owned(), args.vlm.describe()),
        (PlannerArg::Random, _) => ("random", "random".to_owned(), format!(" (seed {})", args.vlm.decode.seed)),
        _ => (
            "symbolic",
            "symbolic".to_owned(),
            " (it does not read the prompt: both prompts get the same tree)".to_owned(),
        ),
    };
    let run = RunInfo {
        version: env!("CARGO_PKG_VERSION").to_owned(),
        planner: planner_name.to_owned(),
        model,
        generation,
        seed: args.vlm.decode.seed,
        attempts: args.attempts,
        k: args.sim.k,
        rules: runner.rules(),
        mode: match args.sim.mode {
            ModeArg::Reference => "reference",
            ModeArg::Btcpp => "btcpp",
        }
        .to_owned(),
        difficulty: match args.sim.difficulty {
            ClassesArg::Paper => "paper",
            ClassesArg::Tracker => "tracker",
        }
        .to_owned(),
        tasks: tasks.iter().map(|t| t.id.clone()).collect(),
    };
    let shard = args.shard.unwrap_or(Shard::WHOLE);
    let units = run.units();
    let slice = &units[shard.range(units.len())];
    let bar = output::progress(slice.len(), args.output.quiet, "bench");
    let mut episodes = Vec::with_capacity(slice.len());
    let mut unplanned = Vec::new();
    // The symbolic planner ignores the prompt and the attempt: plan once per task.
    let mut symbolic: Option<(usize, String)> = None;
    for &(index, prompting, attempt) in slice {
        let task = tasks[index];
        bar.set_message(task.id.clone());
        let (xml, time) = match (args.planner, &vlm) {
            (PlannerArg::Symbolic, _) => {
                if symbolic.as_ref().is_none_or(|(planned, _)| *planned != index) {
                    let rules = task.rules_for(runner.rules());
                    let xml = match planner::plan(&task.problem, &rules, &PlanOptions::default()) {
                        Ok(plan) => plan.to_xml(),
                        Err(e) => {
                            unplanned.push(task.id.clone());
                            if !args.output.quiet {
                                bar.suspend(|| eprintln!("bt-eval: warning: {}: no plan: {e}", task.id));
                            }
                            String::new()
                        }
                    };
                    symbolic = Some((index, xml));
                }
                (symbolic.as_ref().map(|(_, xml)| xml.clone()).unwrap_or_default(), None)
            }
            (_, Some(vlm)) => {
                let (text, secs) = vlm.tree(task, prompting, attempt, &bar)?;
                (text, Some(secs))
            }
            _ => (random_tree(task, prompting, attempt, args.vlm.decode.seed), None),
        };
        bar.inc(1);
        let result = runner.run(task, &xml, None).map_err(anyhow::Error::msg)?;
        episodes.push(Episode::scored(task, (run.model.clone(), prompting, attempt), &result, None, time));
    }
    bar.finish_and_clear();
    let result = BenchResult { run, shard, episodes, unplanned };
    emit(&suite, &result, &args.output)?;
    if !args.output.quiet {
        eprintln!("bt-eval: {} attempt(s) run", result.episodes.len());
    }
    Ok(Exit::Success)
}

/// Prints the tables of `result` (and writes its figures): what `bench` prints, and what `merge`
/// prints for the joined shards.
pub fn emit(suite: &Suite, result: &BenchResult, output: &OutputArgs) -> Result<()> {
    let BenchResult { run, shard, episodes, unplanned } = result;
    let mut notes = vec![format!(
        "Trees written by the {} planner{}, {} attempt(s) per task and prompt, run in bddl-sim under the {} rules.",
        run.model, run.generation, run.attempts, run.rules,
    )];
    if run.tasks.len() < suite.tasks().len() {
        notes.push(format!("Only {} of the {} tasks were run.", run.tasks.len(), suite.tasks().len()));
    }
    let units = run.units().len();
    if shard.count > 1 {
        let range = shard.range(units);
        notes.push(format!(
            "Shard {shard}: work units {}–{} of {units} (tasks × prompts × attempts); `bt-eval merge` joins the shards.",
            range.start + 1,
            range.end
        ));
    }
    if !unplanned.is_empty() {
        notes.push(format!("{} task(s) had no plan and were run with an empty tree.", unplanned.len()));
    }
    let classes = run.classes();
    let tables = report::tables(suite, episodes, run.k, classes, &notes);
    if let Some(dir) = &output.plot {
        crate::plot::sim(dir, suite, episodes, run.k, classes)?;
    }
    let range = shard.range(units);
    let mut extra = Map::new();
    extra.insert("command".into(), json!("bench"));
    extra.insert("planner".into(), json!(run.planner));
    extra.insert("model".into(), json!(run.model));
    extra.insert("rules".into(), json!(run.rules));
    extra.insert("attempts".into(), json!(run.attempts));
    extra.insert("k".into(), json!(run.k));
    extra.insert("scored".into(), json!(episodes.len()));
    extra.insert("run".into(), json!(run));
    extra.insert(
        "shard".into(),
        json!({"index": shard.index, "count": shard.count, "units": units, "first": range.start, "end": range.end}),
    );
    extra.insert("unplanned".into(), json!(unplanned));
    extra.insert("episodes".into(), report::episodes_json(episodes));
    output::emit(&tables, output, extra)
}

/// The tasks of `unplanned`, each once, in the order of `tasks`.
pub fn unplanned_in_order(tasks: &[String], unplanned: &BTreeSet<String>) -> Vec<String> {
    tasks.iter().filter(|t| unplanned.contains(*t)).cloned().collect()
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
