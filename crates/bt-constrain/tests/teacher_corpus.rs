//! The grammar accepts every real training answer, token by token, through the public API.

mod common;

use bt_constrain::{ConstraintFactory, ConstraintSpec, TokenConstraint, Vocabulary};
use bt_core::Registry;
use std::sync::Arc;
use tokenizers::Tokenizer;

/// Commits `text` token by token and ends it; the error names the first refused token.
fn accept(constraint: &mut TokenConstraint, vocabulary: &Vocabulary, text: &str) -> Result<(), String> {
    let tokens = vocabulary.tokenize(text);
    assert_eq!(vocabulary.decode(&tokens), text, "the tokenizer round-trips");
    for (i, &token) in tokens.iter().enumerate() {
        if let Err(e) = constraint.commit(token) {
            let before = vocabulary.decode(&tokens[..i]);
            let context = &before[before.len().saturating_sub(80)..];
            return Err(format!("{e} after …{context:?}"));
        }
    }
    if !constraint.is_accepting() {
        return Err("the complete answer is not accepting".into());
    }
    constraint.commit(0).map_err(|e| e.to_string())?;
    assert!(constraint.is_finished());
    Ok(())
}

fn factory(tokenizer: &Tokenizer) -> Arc<ConstraintFactory> {
    let vocabulary = Vocabulary::new(tokenizer, &[0], None).expect("supported tokenizer");
    ConstraintFactory::new(vocabulary, Registry::pal_v1()).expect("factory")
}

/// Every record whose index passes `every`, checked under `tokenizer`; failures listed.
fn check_corpus(records: &[serde_json::Value], tokenizer: &Tokenizer, every: usize) -> usize {
    let factory = factory(tokenizer);
    let mut failures = Vec::new();
    let mut checked = 0;
    for (i, record) in records.iter().enumerate().filter(|(i, _)| i % every == 0) {
        let spec = ConstraintSpec::from_prompt(record["student_prompt"].as_str().unwrap()).unwrap();
        let mut constraint = factory.constraint(&spec).expect("a valid spec");
        if let Err(e) = accept(&mut constraint, factory.vocabulary(), &common::assistant_text(record)) {
            failures.push(format!("record {i} ({}): {e}", record["episode"]));
        }
        checked += 1;
    }
    assert!(
        failures.is_empty(),
        "{} of {checked} refused:\n{}",
        failures.len(),
        failures[..failures.len().min(5)].join("\n")
    );
    checked
}

#[test]
fn every_teacher_answer_is_accepted_under_a_byte_level_tokenizer() {
    let records = common::teacher_corpus();
    let texts: Vec<String> = records.iter().step_by(4).map(common::assistant_text).collect();
    let checked = check_corpus(&records, &common::byte_level_tokenizer(&texts, 2000), 1);
    assert_eq!(checked, 1622);
}

#[test]
fn teacher_answers_are_accepted_under_a_sentencepiece_tokenizer() {
    let records = common::teacher_corpus();
    let texts: Vec<String> = records.iter().step_by(8).map(common::assistant_text).collect();
    check_corpus(&records, &common::sentencepiece_tokenizer(&texts, 1500), 7);
}

#[test]
fn teacher_answers_are_accepted_under_the_tiny_smolvlm2_tokenizer() {
    let records = common::teacher_corpus();
    let Some(tokenizer) = common::fixture_tokenizer() else { return };
    check_corpus(&records, &tokenizer, 5);
}
