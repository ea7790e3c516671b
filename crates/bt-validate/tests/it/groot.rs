//! Groot2-ready files ([`bt_core::groot::to_groot`]) load exactly as their originals do: in
//! bt-validate always, and in BehaviorTree.CPP 4.8.2 itself when `BT_ORACLE_PYTHON` names the
//! oracle. The cases are the teacher corpus and bt-core's hand-written Groot fixtures (decorators,
//! subtrees with a SubTree model, conditions).

use crate::live_oracle::oracle;
use crate::util::{jsonl, reference_data, validator, workspace};
use bt_core::groot::to_groot;

/// `(id, original, converted)` for every case.
fn cases() -> Vec<(String, String, String)> {
    let registry = bt_core::Registry::pal_v1();
    let mut originals = Vec::new();
    let dir = workspace().join("crates/bt-core/tests/fixtures/groot");
    let mut files: Vec<_> = std::fs::read_dir(&dir).expect("the Groot fixtures").map(|e| e.unwrap().path()).collect();
    files.sort();
    for path in files {
        originals
            .push((path.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read_to_string(&path).unwrap()));
    }
    for (i, record) in jsonl(&reference_data("teacher_corpus.jsonl")).iter().enumerate() {
        originals.push((format!("teacher-{i}"), record["conformance_xml"].as_str().unwrap().to_owned()));
    }
    originals
        .into_iter()
        .map(|(id, xml)| {
            let groot = to_groot(&xml, &registry).unwrap_or_else(|e| panic!("{id}: {e}"));
            (id, xml, groot)
        })
        .collect()
}

#[test]
fn groot_files_are_as_valid_as_their_originals() {
    let validator = validator();
    for (id, xml, groot) in cases() {
        let (before, after) = (validator.validate(&xml), validator.validate(&groot));
        assert!(before.btcpp_valid, "{id} does not load to begin with: {:?}", before.load_error());
        assert!(after.btcpp_valid, "{id}: the Groot file does not load: {:?}\n{groot}", after.load_error());
        assert_eq!(after.conformant, before.conformant, "{id}");
    }
}

#[test]
fn groot_files_load_in_live_btcpp() {
    let Ok(python) = std::env::var("BT_ORACLE_PYTHON") else {
        eprintln!(
            "SKIPPED: set BT_ORACLE_PYTHON to a Python with behaviortreepy==0.1.4 to load the Groot files in BT.CPP 4.8.2"
        );
        return;
    };
    let cases = cases();
    let both: Vec<(String, String)> = cases
        .iter()
        .flat_map(|(id, xml, groot)| [(format!("{id}:original"), xml.clone()), (format!("{id}:groot"), groot.clone())])
        .collect();
    let verdicts = oracle(&python, &both);
    assert_eq!(verdicts.len(), both.len());
    let failures: Vec<String> = verdicts
        .iter()
        .filter(|(_, loads, _)| !loads)
        .map(|(id, _, family)| format!("{id} does not load in BT.CPP ({family:?})"))
        .collect();
    eprintln!("live oracle: {} Groot files and their originals, {} fail to load", cases.len(), failures.len());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
