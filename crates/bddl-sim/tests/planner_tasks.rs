//! Plans each of the 15 paper tasks of the embedded benchmark suite (bddl 3.6.0's problems) under
//! [`Rules::strict`] and [`Rules::omnigibson_for_task`], checks that the tree is
//! BehaviorTree.CPP-valid and that [`run_episode`] under the same rules reaches the goal. The tasks
//! solved when this test was written are asserted (a floor); the rest are printed.

use bddl_sim::benchmark::Suite;
use bddl_sim::episode::{EpisodeSetup, ExecMode, run_episode};
use bddl_sim::planner::{PlanOptions, plan};
use bddl_sim::primitives::Rules;
use bt_validate::Validator;
use std::time::Instant;

/// Task numbers that must be solved, and replay successfully, under both rule sets (all 15 when
/// this test was written).
const SOLVED_FLOOR: [&str; 15] =
    ["00", "01", "02", "05", "06", "07", "09", "12", "13", "14", "15", "16", "17", "18", "19"];

#[test]
fn planner_solves_the_paper_tasks() {
    let suite = Suite::behavior1k().expect("the embedded suite loads");
    assert_eq!(suite.tasks().len(), 15);
    let validator = Validator::new(bt_core::Registry::pal_v1(), Default::default());
    let mut solved = Vec::new();
    for entry in suite.tasks() {
        let (task, problem) = (entry.id.as_str(), &entry.problem);
        for (label, rules) in [("strict", Rules::strict()), ("omnigibson", Rules::omnigibson_for_task(task))] {
            let start = Instant::now();
            let outcome = plan(problem, &rules, &PlanOptions::default());
            let secs = start.elapsed().as_secs_f64();
            let found = match outcome {
                Ok(found) => found,
                Err(e) => {
                    eprintln!("UNSOLVED {task} [{label}]: {e} ({secs:.2} s)");
                    continue;
                }
            };
            let xml = found.to_xml();
            let report = validator.validate(&xml);
            assert!(report.btcpp_valid, "{task} [{label}]: tree is not BehaviorTree.CPP-valid:\n{xml}");
            let mode = if label == "strict" { ExecMode::BtCpp } else { ExecMode::Reference };
            let setup = EpisodeSetup { rules: rules.clone(), mode, ..EpisodeSetup::default() };
            let result = run_episode(problem, &xml, &setup);
            let ok = result.success && result.bt_success;
            eprintln!(
                "{} {task} [{label}]: {} steps, {} expanded, {secs:.2} s, replay success={} bt_success={}{}",
                if ok { "SOLVED" } else { "REPLAY-FAILED" },
                found.steps.len(),
                found.expanded,
                result.success,
                result.bt_success,
                result.failure.as_ref().map_or(String::new(), |f| format!(" failure={f:?}")),
            );
            let listing: Vec<String> = found.steps.iter().map(|(p, o)| format!("{p}({o})")).collect();
            eprintln!("  {}", listing.join(" "));
            if ok {
                solved.push((task.split('_').next().unwrap_or(task).to_owned(), label));
            } else {
                eprintln!("{xml}");
            }
        }
    }
    eprintln!("planner: {}/{} task × rule-set pairs solved", solved.len(), 2 * suite.tasks().len());
    for number in SOLVED_FLOOR {
        for label in ["strict", "omnigibson"] {
            assert!(
                solved.iter().any(|(n, l)| n == number && *l == label),
                "task {number} [{label}] is no longer solved"
            );
        }
    }
}
