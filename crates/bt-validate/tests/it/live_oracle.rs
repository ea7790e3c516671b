//! The live cross-check: when `BT_ORACLE_PYTHON` names a Python with `behaviortreepy==0.1.4`
//! (BehaviorTree.CPP 4.8.2), every case of the corpus, every calibration output and every teacher
//! tree is loaded by the real library, and bt-validate must agree on each verdict and error family.
//! Without the variable the test says so and checks only the committed goldens (oracle.rs).

use crate::util::{family, fixtures, goldens, jsonl, reference_data, validator, workspace};
use serde_json::{Value, json};
use std::io::Write;
use std::process::{Command, Stdio};

/// Runs the oracle on `(id, xml)` cases; returns `(id, loads, family)` per case.
pub fn oracle(python: &str, cases: &[(String, String)]) -> Vec<(String, bool, Option<String>)> {
    let script = workspace().join("python/btcpp_oracle.py");
    let mut child = Command::new(python)
        .arg(&script)
        .arg("--family")
        .arg("--library")
        .arg(workspace().join("data/primitives/pal_v1.json"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("the oracle starts");
    let mut stdin = child.stdin.take().unwrap();
    let input: String = cases.iter().map(|(id, xml)| format!("{}\n", json!({"id": id, "xml": xml}))).collect();
    let writer = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let output = child.wait_with_output().expect("the oracle runs");
    writer.join().unwrap().unwrap();
    assert!(output.status.success(), "the oracle failed");
    String::from_utf8(output.stdout)
        .unwrap()
        .lines()
        .map(|line| {
            let v: Value = serde_json::from_str(line).unwrap();
            let loads = v["loads"].as_bool().unwrap_or_else(|| panic!("no verdict: {line}"));
            (v["id"].as_str().unwrap().to_owned(), loads, v["family"].as_str().map(str::to_owned))
        })
        .collect()
}

#[test]
fn bt_validate_agrees_with_live_btcpp() {
    let Ok(python) = std::env::var("BT_ORACLE_PYTHON") else {
        eprintln!(
            "SKIPPED: set BT_ORACLE_PYTHON to a Python with behaviortreepy==0.1.4 to cross-check against BT.CPP 4.8.2"
        );
        return;
    };
    let fixtures = fixtures();
    let mut cases: Vec<(String, String)> = Vec::new();
    let mut committed = std::collections::HashMap::new();
    for file in ["cases.jsonl", "calibration_oracle.jsonl"] {
        for g in goldens(&fixtures.join(file)) {
            committed.insert(g.id.clone(), (g.loads, g.family.clone()));
            cases.push((g.id, g.xml));
        }
    }
    for (i, record) in jsonl(&reference_data("teacher_corpus.jsonl")).iter().enumerate() {
        cases.push((format!("teacher-{i}"), record["conformance_xml"].as_str().unwrap().to_owned()));
    }
    let verdicts = oracle(&python, &cases);
    assert_eq!(verdicts.len(), cases.len());
    let validator = validator();
    let mut wrong = Vec::new();
    let (mut loads, mut fails) = (0, 0);
    for ((id, xml), (oracle_id, oracle_loads, oracle_family)) in cases.iter().zip(&verdicts) {
        assert_eq!(id, oracle_id);
        if let Some(golden) = committed.get(id)
            && *golden != (*oracle_loads, oracle_family.clone())
        {
            wrong.push(format!(
                "{id}: the committed golden {golden:?} is stale; the oracle says {oracle_loads} {oracle_family:?}"
            ));
        }
        let report = validator.validate(xml);
        if report.btcpp_valid != *oracle_loads || (!oracle_loads && family(&report) != oracle_family.as_deref()) {
            wrong.push(format!(
                "{id}: bt-validate {} {:?}, BT.CPP {oracle_loads} {oracle_family:?}",
                report.btcpp_valid,
                family(&report)
            ));
        }
        if *oracle_loads { loads += 1 } else { fails += 1 }
    }
    eprintln!("live oracle: {} cases ({loads} load, {fails} fail), {} disagreements", cases.len(), wrong.len());
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}
