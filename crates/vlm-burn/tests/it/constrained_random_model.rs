//! The grammar constraint does the work: the tiny SmolVLM2 checkpoint has random weights, so
//! what it writes unconstrained is noise, yet every constrained generation is a valid,
//! conformant tree over the allowed actions and listed objects (issue 7's check). Both counts
//! are printed.

use crate::common;

use std::collections::BTreeSet;
use std::ops::ControlFlow;
use std::sync::Arc;

use bt_constrain::{ConstraintFactory, ConstraintSpec, ObjectList, TokenConstraint, Vocabulary};
use bt_core::Registry;
use bt_validate::{Options, Validator};
use burn::tensor::Device;
use common::tiny_dir;
use vlm_burn::VlmError;
use vlm_burn::chat_model::ChatModel;
use vlm_burn::generate::{GenerationConfig, LogitsFilter, SampleParams, Sampling, generate};
use vlm_burn::models::VlmInput;

struct Constrained(TokenConstraint);

impl LogitsFilter for Constrained {
    fn apply(&mut self, logits: &mut [f32]) -> vlm_burn::Result<()> {
        self.0.apply(logits).map_err(|e| VlmError::Filter(e.to_string()))
    }
    fn commit(&mut self, token: u32) -> vlm_burn::Result<()> {
        self.0.commit(token).map_err(|e| VlmError::Filter(e.to_string()))
    }
    fn is_finished(&self) -> bool {
        self.0.is_finished()
    }
}

const RUNS: u64 = 200;
const ACTIONS: [&str; 4] = ["NAVIGATE_TO", "GRASP", "PLACE_INSIDE", "RELEASE"];
const OBJECTS: [&str; 2] = ["cup", "sink"];

#[test]
fn constrained_random_model_output_is_always_valid() {
    let model = ChatModel::open(&tiny_dir("smolvlm2_tiny"), Device::flex()).unwrap();
    let vlm_burn::chat_model::Network::SmolVlm(vlm, _) = &model.network else { panic!("SmolVLM2 fixture") };
    let vlm = vlm.as_ref();
    let vocabulary =
        Vocabulary::new(model.tokenizer.inner(), &model.stop_tokens, Some(model.network.vocab_size())).unwrap();
    let factory = ConstraintFactory::new(vocabulary, Registry::pal_v1()).unwrap();
    let mut spec = ConstraintSpec::new(ACTIONS);
    spec.objects = Some(ObjectList::new(OBJECTS, false));
    let compiled = Arc::clone(&factory).compile(&spec).unwrap();
    let allowed: BTreeSet<String> = ACTIONS.iter().map(|s| s.to_string()).collect();
    let validator =
        Validator::new(Registry::pal_v1(), Options { allowed_actions: Some(allowed), allowed_conditions: None });
    let prompt = model
        .tokenizer
        .encode("<|im_start|>User: put the cup in the sink<end_of_utterance>\nAssistant:", false)
        .unwrap();
    let input = VlmInput { ids: prompt, pixels: None };

    let (mut constrained_ok, mut free_ok) = (0, 0);
    for seed in 0..RUNS {
        let sampling = Sampling::Sample(SampleParams::top_p(1.0, 1.0, seed));
        let config = GenerationConfig { sampling, ..GenerationConfig::greedy(256, model.stop_tokens.clone()) };
        let mut filter = Constrained(compiled.start());
        let out = generate(vlm, &input, &config, Some(&mut filter), |_| ControlFlow::Continue(())).unwrap();
        let mut tokens = out.tokens;
        if !filter.0.is_accepting() {
            tokens.extend(filter.0.finish().unwrap().into_iter().filter(|t| !model.stop_tokens.contains(t)));
        }
        let text = model.tokenizer.decode(&tokens, true).unwrap();
        let report = validator.validate_model_output(&text);
        let objects_listed =
            text.split("obj=\"").skip(1).all(|p| OBJECTS.iter().any(|o| p.starts_with(&format!("{o}\""))));
        if report.xml_valid && report.btcpp_valid && report.conformant && objects_listed {
            constrained_ok += 1;
        } else {
            eprintln!("seed {seed}: invalid constrained output:\n{text}\n{:?}", report.diagnostics);
        }

        let free = generate(vlm, &input, &GenerationConfig { max_new_tokens: 64, ..config }, None, |_| {
            ControlFlow::Continue(())
        })
        .unwrap();
        let text = model.tokenizer.decode(&free.tokens, true).unwrap();
        let report = validator.validate_model_output(&text);
        if report.xml_valid && report.btcpp_valid && report.conformant {
            free_ok += 1;
        }
    }
    eprintln!("constrained: {constrained_ok}/{RUNS} valid and conformant; unconstrained: {free_ok}/{RUNS}");
    assert_eq!(constrained_ok, RUNS);
    assert!(free_ok * 2 < RUNS, "unconstrained random output should be mostly invalid ({free_ok}/{RUNS})");
}
