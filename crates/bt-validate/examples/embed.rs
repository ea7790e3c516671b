//! Embedding the validator: judge a model's raw answer against a prompt's allowed actions.
//!
//! `cargo run -p bt-validate --example embed`

use bt_validate::{Options, Validator};

fn main() {
    let answer = "scene_analysis:\n  target: \"cup\"\n  destination: \"\"\n  expanded_instruction: \"pick up the cup\"\n  scene_context: \"a cup on a table\"\n  expected_sequence: \"go to the cup, grasp it\"\nPlan:\n<root main_tree_to_execute=\"MainTree\">\n  <BehaviorTree ID=\"MainTree\">\n    <Sequence>\n      <Action ID=\"NAVIGATE_TO\" obj=\"cup\"/>\n      <Action ID=\"PICK_UP\" obj=\"cup\"/>\n    </Sequence>\n  </BehaviorTree>\n</root>";

    let options =
        Options { allowed_actions: Some(["NAVIGATE_TO", "GRASP"].map(String::from).into()), ..Options::default() };
    let validator = Validator::new(bt_core::Registry::pal_v1(), options);
    let report = validator.validate_model_output(answer);

    println!("xml_valid={} btcpp_valid={} conformant={}", report.xml_valid, report.btcpp_valid, report.conformant);
    for d in report.diagnostics.iter().filter(|d| d.is_error()) {
        println!(
            "{}:{} {} {}{}",
            d.line,
            d.column,
            d.code.as_str(),
            d.message,
            d.help.as_ref().map(|h| format!(" ({h})")).unwrap_or_default()
        );
    }
}
