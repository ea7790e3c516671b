//! The reference system's data: every teacher tree loads, and the extraction of the calibration
//! outputs matches the oracle goldens' inputs.

use crate::util::{fixtures, goldens, jsonl, reference_data};
use bt_core::extract::extract_tree;
use bt_validate::Options;
use std::collections::{BTreeSet, HashMap};

/// The allowed actions of a student prompt: `Allowed Actions: [GRASP(obj), RELEASE()]`.
fn allowed_actions(prompt: &str) -> BTreeSet<String> {
    let line = prompt.lines().find_map(|l| l.strip_prefix("Allowed Actions:")).expect("an Allowed Actions line");
    line.trim()
        .trim_start_matches('[')
        .trim_end_matches(']')
        .split("),")
        .filter_map(|sig| sig.split('(').next())
        .map(|id| id.trim().to_owned())
        .filter(|id| !id.is_empty())
        .collect()
}

#[test]
fn every_teacher_tree_is_btcpp_valid_and_conformant_to_its_prompt() {
    let records = jsonl(&reference_data("teacher_corpus.jsonl"));
    assert_eq!(records.len(), 1622);
    let registry = bt_core::Registry::pal_v1();
    let mut failures = Vec::new();
    for (i, record) in records.iter().enumerate() {
        let xml = record["conformance_xml"].as_str().unwrap();
        let options = Options {
            allowed_actions: Some(allowed_actions(record["student_prompt"].as_str().unwrap())),
            allowed_conditions: None,
        };
        let report = bt_validate::Validator::new(registry.clone(), options).validate(xml);
        if !(report.xml_valid && report.btcpp_valid && report.conformant) {
            failures.push(format!("teacher-{i}: {:?}", report.diagnostics));
        }
    }
    assert!(failures.is_empty(), "{} teacher trees fail:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn calibration_extraction_matches_the_oracle_inputs() {
    let records = jsonl(&reference_data("b1k_calibration.jsonl"));
    let golden: HashMap<String, String> =
        goldens(&fixtures().join("calibration_oracle.jsonl")).into_iter().map(|g| (g.id, g.xml)).collect();
    let mut compared = 0;
    for (i, record) in records.iter().enumerate() {
        let output = record["vlm_output"].as_str().unwrap_or("");
        let id = format!("cal-{i}-vlm");
        match (extract_tree(output), golden.get(&id)) {
            (Ok(tree), Some(xml)) => {
                assert_eq!(&tree.xml, xml, "{id}");
                compared += 1;
            }
            (Err(_), None) => {}
            // Without `<root` the golden skips the case; our extractor falls back to <BehaviorTree>.
            (Ok(tree), None) => assert!(!tree.xml.contains("<root"), "{id}: extracted {:?}", tree.xml),
            (Err(e), Some(_)) => panic!("{id}: {e}"),
        }
    }
    assert!(compared >= 95, "only {compared} extractions compared");
}
