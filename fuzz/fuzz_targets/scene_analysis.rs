//! Arbitrary text through the scene-analysis block reader (`bt_core::extract`). Beyond "no
//! panic": a block that reads is written back with every value double-quoted (JSON escapes),
//! and that text must read to the same five fields.

#![no_main]

use bt_core::extract::{SCENE_FIELDS, SceneAnalysis, extract, extract_scene_analysis};
use libfuzzer_sys::fuzz_target;

fn quoted_block(scene: &SceneAnalysis) -> String {
    let values = [
        &scene.target,
        &scene.destination,
        &scene.expanded_instruction,
        &scene.scene_context,
        &scene.expected_sequence,
    ];
    let mut text = String::from("scene_analysis:\n");
    for (field, value) in SCENE_FIELDS.iter().zip(values) {
        let quoted = serde_json::to_string(value).expect("a string serialises");
        text.push_str(&format!("  {field}: {quoted}\n"));
    }
    text
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let _ = extract(text);
    let Ok(scene) = extract_scene_analysis(text) else { return };
    let written = quoted_block(&scene);
    match extract_scene_analysis(&written) {
        Ok(again) => assert_eq!(again, scene, "quoted write-back reads differently\ninput: {text:?}"),
        Err(e) => panic!("quoted write-back does not read: {e}\ninput: {text:?}\nwritten: {written:?}"),
    }
});
