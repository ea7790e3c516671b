//! Agreement with BehaviorTree.CPP on the hand-written case corpus and the calibration corpus.

use crate::util::{disagreements, fixtures, goldens};

fn fixture(name: &str) -> std::path::PathBuf {
    fixtures().join(name)
}

#[test]
fn case_corpus_agrees_with_btcpp() {
    let cases = goldens(&fixture("cases.jsonl"));
    assert!(cases.len() >= 150, "the corpus has {} cases", cases.len());
    assert!(cases.iter().filter(|c| !c.loads).count() * 2 > cases.len(), "most cases should be invalid");
    let wrong = disagreements(&cases);
    assert!(wrong.is_empty(), "{} of {} cases disagree:\n{}", wrong.len(), cases.len(), wrong.join("\n"));
}

#[test]
fn calibration_outputs_agree_with_btcpp() {
    let cases = goldens(&fixture("calibration_oracle.jsonl"));
    assert!(cases.len() >= 200);
    let wrong = disagreements(&cases);
    assert!(wrong.is_empty(), "{} of {} cases disagree:\n{}", wrong.len(), cases.len(), wrong.join("\n"));
}
