//! A "model" with random logits: with the mask every output is a valid, conformant tree that
//! uses only the allowed actions and listed objects; without it almost none is.

mod common;

use bt_constrain::{ConstraintFactory, ConstraintSpec, ObjectList, TokenConstraint, Vocabulary};
use bt_core::Registry;
use bt_validate::{Options, Validator};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeSet;

const RUNS: u64 = 200;
/// Tokens sampled before [`TokenConstraint::finish`] closes the output.
const BUDGET: usize = 1500;
const OBJECTS: [&str; 4] = ["table", "radio_receiver", "can_of_soda", "cabinet.n.01_1"];

/// Samples from softmax(logits) with the Gumbel trick.
fn sample(logits: &[f32], rng: &mut ChaCha8Rng) -> u32 {
    let mut best = (f32::NEG_INFINITY, 0);
    for (i, &logit) in logits.iter().enumerate() {
        let u: f32 = rng.random_range(f32::EPSILON..1.0);
        let score = logit - (-u.ln()).ln();
        if score > best.0 {
            best = (score, i as u32);
        }
    }
    best.1
}

fn random_logits(n: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(-3.0..3.0)).collect()
}

/// One seeded generation; with `constraint`, masked and finished within the budget. Also says
/// whether the sampler itself chose to end.
fn generate(vocabulary: &Vocabulary, mut constraint: Option<TokenConstraint>, seed: u64) -> (String, bool) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut tokens = Vec::new();
    let mut ended = false;
    while tokens.len() < BUDGET {
        let mut logits = random_logits(vocabulary.size(), &mut rng);
        if let Some(c) = constraint.as_mut() {
            c.apply(&mut logits).unwrap();
        }
        let token = sample(&logits, &mut rng);
        if token == 0 {
            ended = true;
            break;
        }
        if let Some(c) = constraint.as_mut() {
            c.commit(token).expect("a sampled token is allowed");
        }
        tokens.push(token);
    }
    if let Some(c) = constraint.as_mut() {
        match c.finish() {
            Ok(tail) => tokens.extend(tail),
            Err(e) => panic!("seed {seed}: {e} after {:?}", vocabulary.decode(&tokens)),
        }
        assert!(c.is_finished());
    }
    (vocabulary.decode(&tokens), ended)
}

#[test]
fn masked_random_generations_are_all_valid_and_unmasked_ones_are_not() {
    let tokenizer = common::byte_level_tokenizer(&common::sample_texts(), 700);
    let vocabulary = Vocabulary::new(&tokenizer, &[0], None).unwrap();
    let factory = ConstraintFactory::new(vocabulary.clone(), Registry::pal_v1()).unwrap();
    let pal: Vec<String> = Registry::pal_v1().library().primitives.keys().cloned().collect();
    let (mut valid_masked, mut valid_unmasked, mut ended_by_sampler) = (0, 0, 0);
    for seed in 0..RUNS {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        let actions: BTreeSet<String> =
            (0..rng.random_range(1..=5)).map(|_| pal[rng.random_range(0..pal.len())].clone()).collect();
        let conditions: BTreeSet<String> =
            if seed % 2 == 0 { ["IS_REACHABLE".to_owned()].into() } else { BTreeSet::new() };
        let mut spec = ConstraintSpec::new(actions.iter().cloned());
        spec.allowed_conditions = conditions.iter().cloned().collect();
        spec.objects = Some(ObjectList::new(OBJECTS, true));
        if seed % 3 == 0 {
            spec.structure.subtrees = vec!["ApproachTable".into()];
        }
        let validator = Validator::new(
            Registry::pal_v1(),
            Options { allowed_actions: Some(actions.clone()), allowed_conditions: Some(conditions.clone()) },
        );
        let judge = |text: &str| {
            let report = validator.validate_model_output(text);
            report.xml_valid && report.btcpp_valid && report.conformant
        };

        let (text, ended) = generate(&vocabulary, Some(factory.constraint(&spec).unwrap()), seed);
        ended_by_sampler += usize::from(ended);
        let report = validator.validate_model_output(&text);
        assert!(
            report.xml_valid && report.btcpp_valid && report.conformant,
            "seed {seed}: {:?}\n{text}",
            report.diagnostics
        );
        assert!(bt_core::extract::extract_scene_analysis(&text).is_ok(), "seed {seed}: scene analysis\n{text}");
        assert!(
            common::objects_used(&text).iter().all(|o| common::is_listed(o, &OBJECTS)),
            "seed {seed}: unlisted object\n{text}"
        );
        valid_masked += 1;
        valid_unmasked += usize::from(judge(&generate(&vocabulary, None, seed).0));
    }
    println!(
        "random logits, {RUNS} seeded runs: {valid_masked} valid with the mask ({ended_by_sampler} ended by the sampler, the rest by finish after {BUDGET} tokens), {valid_unmasked} without"
    );
    assert_eq!(valid_masked, RUNS as usize);
    assert!(valid_unmasked < RUNS as usize / 10, "{valid_unmasked} unmasked runs were valid");
}
