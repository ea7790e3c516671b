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

/// Whether the answer writes every declared action with exactly its declared parameters, and a
/// scene analysis the grammar's YAML can hold (a few answers quote a whole list: `"["a", "b"]"`).
fn keeps_to_its_prompt(record: &serde_json::Value, spec: &ConstraintSpec) -> bool {
    let xml = record["xml"].as_str().unwrap();
    let Ok(doc) = bt_core::parse(xml, &Registry::pal_v1()) else { return false };
    let declared_as_written = doc.trees().flat_map(|t| t.walk()).all(|node| match spec.declaration(node.id()) {
        Some(signature) => node.attributes().map(|a| a.name).eq(signature.param_names().iter().map(String::as_str)),
        None => true,
    });
    declared_as_written && !record["scene_analysis"].as_str().unwrap().contains(": \"[")
}

#[test]
fn answers_to_prompts_that_declare_their_own_signatures_are_accepted() {
    // Lexical augmentation lists synonyms (`GO_TO(obj)`) and two-parameter forms
    // (`PLACE_INSIDE(obj, container)`); the grammar writes them as declared. Left out: answers
    // that use a condition or subtree the prompt does not list, or break their own prompt's
    // signatures (23 of the 201 two-parameter actions omit the second), which the grammar refuses
    // by design; and the few prompts the teacher garbled (a tree line inside the list), which no
    // grammar can be built for.
    let records = common::reference_records("paper_splits.jsonl");
    let texts: Vec<String> = records.iter().step_by(10).map(common::paper_answer).collect();
    let tokenizer = common::byte_level_tokenizer(&texts, 2000);
    let declaring: Vec<serde_json::Value> = records
        .into_iter()
        .filter(|r| {
            let spec = ConstraintSpec::from_prompt(r["student_prompt"].as_str().unwrap()).unwrap();
            !spec.declared.is_empty()
                && spec.check(&Registry::pal_v1()).is_ok()
                && !["<Condition", "<SubTree"].iter().any(|tag| r["xml"].as_str().unwrap().contains(tag))
                && keeps_to_its_prompt(r, &spec)
        })
        .collect();
    let two_parameters = declaring
        .iter()
        .filter(|r| {
            ConstraintSpec::from_prompt(r["student_prompt"].as_str().unwrap())
                .unwrap()
                .declared
                .iter()
                .any(|s| s.param_names().len() == 2)
        })
        .count();
    assert!(two_parameters > 50, "only {two_parameters} two-parameter prompts");
    let factory = factory(&tokenizer);
    let mut failures = Vec::new();
    for record in &declaring {
        let spec = ConstraintSpec::from_prompt(record["student_prompt"].as_str().unwrap()).unwrap();
        let mut constraint = factory.constraint(&spec).expect("a valid spec");
        if let Err(e) = accept(&mut constraint, factory.vocabulary(), &common::paper_answer(record)) {
            failures.push(format!("{} {}: {e}", record["dataset"], record["episode"]));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} refused:\n{}",
        failures.len(),
        declaring.len(),
        failures[..failures.len().min(5)].join("\n")
    );
    println!("{} answers to declaring prompts accepted, {two_parameters} with two-parameter actions", declaring.len());
    assert!(declaring.len() > 700, "only {} answers checked", declaring.len());
}
