//! Arbitrary text through the readers of the teacher's answers (`dataset_teacher::teacher::parse`).
//! Beyond "no panic": what they return is a non-empty, trimmed piece of the answer, and a tree
//! starts at `<root` or `<BehaviorTree`.

#![no_main]

use dataset_teacher::teacher::parse::{architect_xml, scene_analysis};
use libfuzzer_sys::fuzz_target;

fn assert_trimmed_piece(what: &str, piece: &str, answer: &str) {
    assert!(!piece.is_empty() && piece.trim() == piece, "{what} {piece:?} is empty or untrimmed");
    assert!(answer.contains(piece), "{what} {piece:?} is not part of the answer {answer:?}");
}

fuzz_target!(|data: &[u8]| {
    let Ok(answer) = std::str::from_utf8(data) else { return };
    if let Some(scene) = scene_analysis(answer) {
        assert_trimmed_piece("scene analysis", &scene, answer);
    }
    if let Some(xml) = architect_xml(answer) {
        assert_trimmed_piece("tree", &xml, answer);
        assert!(xml.starts_with("<root") || xml.starts_with("<BehaviorTree"), "tree {xml:?} starts elsewhere");
    }
});
