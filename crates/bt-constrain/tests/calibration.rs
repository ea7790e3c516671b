//! The fine-tuned adapter's recorded benchmark answers: those naming only available objects
//! are accepted under their prompt's actions and objects, the others are refused.

mod common;

use bt_constrain::{ConstraintFactory, ConstraintSpec, Vocabulary};
use bt_core::Registry;

#[test]
fn adapter_answers_pass_exactly_when_their_objects_are_available() {
    let records = common::reference_records("b1k_calibration.jsonl");
    let answers: Vec<(&str, &str)> = records
        .iter()
        .filter(|r| r["model_dir"] == "adapter")
        .filter_map(|r| Some((r["prompt"].as_str()?, r["vlm_output"].as_str()?)))
        .collect();
    let texts: Vec<String> = answers.iter().map(|(_, answer)| answer.to_string()).collect();
    let tokenizer = common::byte_level_tokenizer(&texts, 800);
    let factory = ConstraintFactory::new(Vocabulary::new(&tokenizer, &[0], None).unwrap(), Registry::pal_v1()).unwrap();
    let (mut accepted, mut refused) = (0, 0);
    for (prompt, answer) in &answers {
        let spec = ConstraintSpec::from_prompt(prompt).unwrap();
        let available = spec.objects.as_ref().expect("benchmark prompts list objects");
        assert!(available.numbered_instances, "the prompts ask for numbered suffixes");
        let objects: Vec<&str> = available.names.iter().map(String::as_str).collect();
        let listed = common::objects_used(answer).iter().all(|o| common::is_listed(o, &objects));
        let mut constraint = factory.constraint(&spec).unwrap();
        let tokens = factory.vocabulary().tokenize(answer.trim_end());
        let ok = tokens.iter().all(|&t| constraint.commit(t).is_ok()) && constraint.is_accepting();
        assert_eq!(ok, listed, "{answer}");
        if ok { accepted += 1 } else { refused += 1 }
    }
    println!("adapter answers: {accepted} accepted, {refused} refused for unlisted objects");
    assert!(accepted >= 10 && refused >= 1, "{accepted} accepted, {refused} refused");
}
