//! Replays every recorded run of `data/reference/b1k_calibration.jsonl` with [`run_episode`] under
//! `Rules::omnigibson_for_task(task)`, the record's mapping and the task's alias table, on bddl
//! 3.6.0's problems (`BDDL_ACTIVITY_DIR`), and compares `success`, `bt_success` and the satisfied
//! condition sets with the recorded `result`. Skipped with a message without `BDDL_ACTIVITY_DIR`.

mod common;

use bddl_sim::bddl::{Binder, Formula, Problem, parse_problem};
use bddl_sim::episode::{EpisodeSetup, mapping_from_json, run_episode};
use bddl_sim::grounding::AliasFile;
use bddl_sim::primitives::Rules;
use serde_json::Value;
use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Agreement reached when this test was written (floors against regressions): `success`,
/// `bt_success`, exact satisfied sets. The remaining disagreements are physics noise (identical
/// plans that both succeeded and failed, the closed fridge, task 14's car lid, task 06's sampled
/// initial scene, task 07's packing).
const SUCCESS_FLOOR: usize = 103;
const BT_FLOOR: usize = 103;
const SETS_FLOOR: usize = 96;
/// The target: ≥ 95 % success agreement.
const TARGET: f64 = 0.95;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The token sequence of a condition as bddl prints it (`head(args…)` with nested Python lists),
/// without brackets, quotes, commas and `?`.
fn tokens(f: &Formula, out: &mut Vec<String>) {
    let binder = |b: &Binder, out: &mut Vec<String>| out.extend([b.variable.clone(), "-".into(), b.category.clone()]);
    match f {
        Formula::Atom(a) => {
            out.push(a.predicate.clone());
            out.extend(a.args.iter().cloned());
        }
        Formula::Not(e) => {
            out.push("not".into());
            tokens(e, out);
        }
        Formula::And(es) | Formula::Or(es) => {
            out.push(if matches!(f, Formula::And(_)) { "and" } else { "or" }.into());
            es.iter().for_each(|e| tokens(e, out));
        }
        Formula::Imply(a, b) => {
            out.push("imply".into());
            tokens(a, out);
            tokens(b, out);
        }
        Formula::ForAll { binder: b, body } | Formula::Exists { binder: b, body } => {
            out.push(if matches!(f, Formula::ForAll { .. }) { "forall" } else { "exists" }.into());
            binder(b, out);
            tokens(body, out);
        }
        Formula::ForN { count, binder: b, body } => {
            out.extend(["forn".into(), count.to_string()]);
            binder(b, out);
            tokens(body, out);
        }
        Formula::ForPairs { first, second, body } => {
            out.push("forpairs".into());
            binder(first, out);
            binder(second, out);
            tokens(body, out);
        }
        Formula::ForNPairs { count, first, second, body } => {
            out.extend(["fornpairs".into(), count.to_string()]);
            binder(first, out);
            binder(second, out);
            tokens(body, out);
        }
    }
}

fn recorded_tokens(s: &str) -> Vec<String> {
    s.replace(['(', ')', '[', ']', ',', '\''], " ")
        .split_whitespace()
        .map(|t| t.trim_start_matches('?').to_owned())
        .collect()
}

/// The condition indices of the recorded strings `names` (each used once, first match first);
/// `None` when one matches no condition.
fn indices(problem: &Problem, names: &[String], used: &mut BTreeSet<usize>) -> Option<BTreeSet<usize>> {
    let conds: Vec<Vec<String>> = problem
        .goal_conditions()
        .iter()
        .map(|c| {
            let mut t = Vec::new();
            tokens(c, &mut t);
            t
        })
        .collect();
    let mut set = BTreeSet::new();
    for name in names {
        let want = recorded_tokens(name);
        let i = (0..conds.len()).find(|i| !used.contains(i) && conds[*i] == want)?;
        used.insert(i);
        set.insert(i);
    }
    Some(set)
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array().map(|a| a.iter().filter_map(|s| s.as_str().map(str::to_owned)).collect()).unwrap_or_default()
}

#[test]
fn calibration_runs_replay() {
    let Ok(dir) = std::env::var("BDDL_ACTIVITY_DIR") else {
        eprintln!("SKIPPED: BDDL_ACTIVITY_DIR is not set (point it at bddl 3.6.0's activity_definitions)");
        return;
    };
    let text = common::reference_text("b1k_calibration.jsonl");
    let aliases = std::fs::read_to_string(root().join("data/benchmarks/behavior1k/aliases.json"))
        .map(|t| AliasFile::from_json(&t).expect("aliases.json is well-formed"))
        .unwrap_or_default();
    let mut problems: HashMap<String, Problem> = HashMap::new();
    let (mut n, mut agree, mut bt_agree, mut sets_agree, mut sets_compared) = (0usize, 0usize, 0usize, 0usize, 0usize);
    let mut disagreements = Vec::new();
    let (start, mut in_episodes) = (Instant::now(), 0.0f64);
    for (line_no, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let record: Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("line {}: {e}", line_no + 1));
        let task = record["task"].as_str().unwrap_or_default().to_owned();
        let label = format!(
            "{task}/{}/{}/{}",
            record["prompting"].as_str().unwrap_or("?"),
            record["model_dir"].as_str().unwrap_or("?"),
            record["experiment"].as_str().unwrap_or("?")
        );
        let result = &record["result"];
        let Some(recorded_success) = result["success"].as_bool() else {
            eprintln!("{label}: no recorded result, skipped");
            continue;
        };
        let problem = problems.entry(task.clone()).or_insert_with(|| {
            let activity = task.split_once('_').map_or(task.as_str(), |(_, a)| a);
            let file = Path::new(&dir).join(activity).join("problem0.bddl");
            let text = std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            parse_problem(&text).unwrap_or_else(|e| panic!("{}: {e}", file.display()))
        });
        let mapping = mapping_from_json(record.get("mapping")).expect("recorded mappings are objects of strings");
        let setup = EpisodeSetup {
            rules: Rules::omnigibson_for_task(&task),
            aliases: aliases.task(&task).cloned(),
            mapping,
            ..EpisodeSetup::default()
        };
        let xml = record["bt_xml"].as_str().unwrap_or_default();
        let t = Instant::now();
        let ours = run_episode(problem, xml, &setup);
        in_episodes += t.elapsed().as_secs_f64();
        assert!(ours.error.is_none(), "{label}: {:?}", ours.error);
        n += 1;
        let recorded_bt = result["bt_success"].as_bool() == Some(true);
        let (rec_sat, rec_unsat) = (strings(&result["satisfied"]), strings(&result["unsatisfied"]));
        let mut used = BTreeSet::new();
        let rec_sat_idx = indices(problem, &rec_sat, &mut used);
        let rec_unsat_idx = indices(problem, &rec_unsat, &mut used);
        let our_sat: BTreeSet<usize> = ours.satisfied.iter().copied().collect();
        let mut sets_ok = None;
        if let (Some(s), Some(_)) = (&rec_sat_idx, &rec_unsat_idx) {
            sets_compared += 1;
            let ok = *s == our_sat && rec_sat.len() + rec_unsat.len() == ours.satisfied.len() + ours.unsatisfied.len();
            sets_agree += usize::from(ok);
            sets_ok = Some(ok);
        } else {
            eprintln!("{label}: recorded conditions do not match the problem's goal: {rec_sat:?} / {rec_unsat:?}");
        }
        agree += usize::from(ours.success == recorded_success);
        bt_agree += usize::from(ours.bt_success == recorded_bt);
        if ours.success != recorded_success || ours.bt_success != recorded_bt || sets_ok == Some(false) {
            disagreements.push(format!(
                "{label}:\n  recorded: success={recorded_success} bt_success={recorded_bt} ticks={} satisfied={rec_sat_idx:?} \
                 reason={:?}\n  ours:     success={} bt_success={} ticks={} satisfied={our_sat:?} failure={:?}{}",
                result["ticks"],
                result.get("reason").or_else(|| result.get("failure_reason")).and_then(Value::as_str).unwrap_or(""),
                ours.success,
                ours.bt_success,
                ours.ticks,
                ours.failure,
                if ours.aborted { " (aborted)" } else { "" },
            ));
        }
    }
    let elapsed = start.elapsed().as_secs_f64();
    for d in &disagreements {
        eprintln!("DISAGREE {d}");
    }
    let share = agree as f64 / n.max(1) as f64;
    eprintln!(
        "calibration replay: success {agree}/{n} ({:.1} %, target ≥ {:.0} %: {}), bt_success {bt_agree}/{n}, \
         exact satisfied sets {sets_agree}/{sets_compared}; {n} episodes in {in_episodes:.4} s of run_episode \
         ({:.0} episodes/s; {elapsed:.3} s with reading and parsing)",
        100.0 * share,
        100.0 * TARGET,
        if share >= TARGET { "met" } else { "NOT met" },
        n as f64 / in_episodes.max(1e-9),
    );
    assert!(n > 0);
    assert!(agree >= SUCCESS_FLOOR, "success agreement {agree}/{n} fell below the floor {SUCCESS_FLOOR}");
    assert!(bt_agree >= BT_FLOOR, "bt_success agreement {bt_agree}/{n} fell below the floor {BT_FLOOR}");
    assert!(sets_agree >= SETS_FLOOR, "satisfied-set agreement {sets_agree}/{sets_compared} fell below {SETS_FLOOR}");
}
