//! Cross-checks goal evaluation against bddl 3.6.0's own `condition_evaluation.py` on random states.
//!
//! `tests/oracle/bddl_goal_oracle.py OUT_DIR` (needs bddl 3.6.0 and numpy) writes problem files
//! with random `:init` sections and `expected.tsv` (file, satisfied condition indices, activity);
//! this test reads `BDDL_GOAL_ORACLE_DIR=OUT_DIR` and is skipped without it.

use bddl_sim::bddl::parse_problem;
use bddl_sim::goal::{EvalOptions, evaluate_goal};
use bddl_sim::world::World;
use std::path::PathBuf;

#[test]
fn random_states_agree_with_bddl() {
    let Some(dir) = std::env::var_os("BDDL_GOAL_ORACLE_DIR").map(PathBuf::from).filter(|d| d.is_dir()) else {
        eprintln!("SKIPPED: set BDDL_GOAL_ORACLE_DIR to the output of tests/oracle/bddl_goal_oracle.py");
        return;
    };
    let expected = std::fs::read_to_string(dir.join("expected.tsv")).expect("expected.tsv readable");
    let (mut agree, mut disagree, mut satisfied) = (0usize, Vec::new(), 0usize);
    for line in expected.lines() {
        let mut fields = line.split('\t');
        let (Some(file), Some(want), activity) = (fields.next(), fields.next(), fields.next().unwrap_or("")) else {
            panic!("malformed line {line:?}");
        };
        let text = std::fs::read_to_string(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
        let problem = parse_problem(&text).unwrap_or_else(|e| panic!("{file}: {e}"));
        let world = World::from_problem(&problem).unwrap_or_else(|e| panic!("{file}: {e}"));
        let report = evaluate_goal(&problem, &world, &EvalOptions::default()).unwrap_or_else(|e| panic!("{file}: {e}"));
        let got: Vec<String> = report.satisfied.iter().map(usize::to_string).collect();
        satisfied += report.satisfied.len();
        if got.join(",") == want {
            agree += 1;
        } else {
            disagree.push(format!("{file} ({activity}): bddl [{want}], bddl-sim [{}]", got.join(",")));
        }
    }
    eprintln!("{agree} random states agree with bddl, {} disagree; {satisfied} satisfied conditions", disagree.len());
    assert!(agree > 0, "no cases in {}", dir.display());
    assert!(disagree.is_empty(), "{}", disagree.join("\n"));
}
