//! The step API on small cases: what is refused, what is accepted, masks and forced finishing.

mod common;

use bt_constrain::{
    ConstrainError, ConstraintFactory, ConstraintSpec, ObjectList, Structure, TokenConstraint, TreeFormat, Vocabulary,
};
use bt_core::Registry;
use bt_validate::{Options, Validator};
use std::sync::{Arc, OnceLock};

const ANALYSIS: &str = "scene_analysis:\n  target: \"cup\"\n  destination: \"table\"\n  expanded_instruction: \"Put the cup on the table.\"\n  scene_context: \"The cup is on the floor.\"\n  expected_sequence: \"Go to the cup, grasp it, place it.\"\nPlan:\n";
const ROOT: &str = "<root main_tree_to_execute=\"MainTree\">\n  <BehaviorTree ID=\"MainTree\">\n    <Sequence>\n      ";
const END: &str = "\n    </Sequence>\n  </BehaviorTree>\n</root>";

fn factory() -> &'static Arc<ConstraintFactory> {
    static FACTORY: OnceLock<Arc<ConstraintFactory>> = OnceLock::new();
    FACTORY.get_or_init(|| {
        let tokenizer = common::byte_level_tokenizer(&common::sample_texts(), 500);
        ConstraintFactory::new(Vocabulary::new(&tokenizer, &[0], None).unwrap(), Registry::pal_v1()).unwrap()
    })
}

fn start(spec: &ConstraintSpec) -> TokenConstraint {
    factory().constraint(spec).unwrap()
}

/// Commits the tokens of `text`; the first refusal is returned.
fn feed(constraint: &mut TokenConstraint, text: &str) -> Result<(), ConstrainError> {
    factory().vocabulary().tokenize(text).into_iter().try_for_each(|t| constraint.commit(t))
}

fn spec() -> ConstraintSpec {
    let mut spec = ConstraintSpec::new(["NAVIGATE_TO", "GRASP", "RELEASE"]);
    spec.objects = Some(ObjectList::new(["cup", "table"], false));
    spec
}

#[test]
fn a_complete_answer_is_accepting_and_ends_with_eos() {
    let mut c = start(&spec());
    feed(&mut c, ANALYSIS).unwrap();
    feed(&mut c, ROOT).unwrap();
    feed(&mut c, "<!-- Grasp cup -->\n      <Action ID=\"GRASP\" obj=\"cup\"/>\n      <Action ID=\"RELEASE\" />")
        .unwrap();
    assert!(!c.is_accepting());
    feed(&mut c, END).unwrap();
    assert!(c.is_accepting() && !c.is_finished());
    c.commit(0).unwrap();
    assert!(c.is_finished());
    assert!(c.finish().unwrap().is_empty(), "nothing to finish");
}

#[test]
fn tokens_that_leave_the_format_are_refused_and_change_nothing() {
    let mut c = start(&spec());
    let err = feed(&mut c, "<root").unwrap_err();
    assert!(matches!(err, ConstrainError::TokenNotAllowed { .. }), "{err}");
    assert!(err.to_string().contains("does not keep the output a prefix"));
    feed(&mut c, ANALYSIS).unwrap();
    feed(&mut c, ROOT).unwrap();
    for wrong in [
        "<Action ID=\"PLACE_ON_TOP\"",
        "<Action ID=\"GRAB\"",
        "<Action ID=\"GRASP\" obj=\"chair\"",
        "<Action ID=\"GRASP\" obj=\"cup_2\"",
        "<Action ID=\"GRASP\"/>",
        "<Action ID=\"RELEASE\" obj=\"cup\"",
        "<Condition ID=\"IS_OPEN\"",
        "<Timeout msec=\"-1\"",
        "<!-- a -- b -->",
        "<!-- a -->\n      <!-- b -->",
        "<Action ID=\"RELEASE\" />\n      <!-- done -->\n    </Sequence>",
        "</Sequence>",
    ] {
        let mut probe = factory().compile(&spec()).unwrap().start();
        feed(&mut probe, ANALYSIS).unwrap();
        feed(&mut probe, ROOT).unwrap();
        assert!(feed(&mut probe, wrong).is_err(), "{wrong} was accepted");
    }
    feed(&mut c, "<Action ID=\"GRASP\" obj=\"cup\"/>").unwrap();
    assert_eq!(
        c.commit(u32::MAX).unwrap_err(),
        ConstrainError::TokenNotAllowed { token: u32::MAX, text: String::new() }
    );
}

#[test]
fn numbered_instances_conditions_and_typed_decorators_when_the_spec_allows_them() {
    let mut spec = spec();
    spec.objects = Some(ObjectList::new(["cup", "table"], true));
    spec.allowed_conditions = vec!["IS_REACHABLE".into()];
    spec.tree_format = TreeFormat::V4;
    spec.require_scene_analysis = false;
    let mut c = start(&spec);
    feed(
        &mut c,
        "<root BTCPP_format=\"4\" main_tree_to_execute=\"MainTree\">\n<BehaviorTree ID=\"MainTree\">\n<Fallback>\n",
    )
    .unwrap();
    feed(&mut c, "<Condition ID=\"IS_REACHABLE\" obj=\"cup_2\"/>\n").unwrap();
    feed(
        &mut c,
        "<RetryUntilSuccessful num_attempts=\"3\">\n<Timeout msec=\"15000\">\n<Action ID=\"GRASP\" obj=\"cup_12\" />",
    )
    .unwrap();
    feed(&mut c, "\n</Timeout>\n</RetryUntilSuccessful>\n<Sequence><Action ID=\"NAVIGATE_TO\" obj=\"table\"/></Sequence>\n</Fallback>\n</BehaviorTree>\n</root>\n").unwrap();
    assert!(c.is_accepting());
    let mut linear = spec.clone();
    linear.structure = Structure::linear();
    let mut c = start(&linear);
    feed(&mut c, "<root BTCPP_format=\"4\" main_tree_to_execute=\"MainTree\"><BehaviorTree ID=\"MainTree\"><Sequence>")
        .unwrap();
    assert!(feed(&mut c, "<Timeout").is_err(), "a linear tree has no decorators");
    assert!(feed(&mut c, "<Sequence>").is_err(), "nor nested controls");
}

#[test]
fn the_mask_and_logits_agree_with_commit() {
    let mut c = start(&spec());
    feed(&mut c, ANALYSIS).unwrap();
    feed(&mut c, ROOT).unwrap();
    let size = factory().vocabulary().size();
    let mut logits = vec![1.0; size];
    c.apply(&mut logits).unwrap();
    let mask = c.allowed_mask().unwrap().to_vec();
    let allowed: Vec<u32> = (0..size as u32).filter(|&t| mask[t as usize / 32] >> (t % 32) & 1 == 1).collect();
    assert!(!allowed.is_empty() && allowed.len() < size / 2, "{} of {size} allowed", allowed.len());
    for t in 0..size as u32 {
        assert_eq!(logits[t as usize].is_finite(), allowed.contains(&t), "token {t}");
    }
    let refused = (0..size as u32).find(|t| !allowed.contains(t)).unwrap();
    assert!(c.commit(refused).is_err());
    c.commit(allowed[0]).unwrap();
    assert_eq!(c.apply(&mut [0.0; 3]).unwrap_err(), ConstrainError::LogitsLength { got: 3, expected: size });
}

#[test]
fn finish_closes_any_prefix_into_a_valid_conformant_tree() {
    let actions = ["NAVIGATE_TO", "GRASP", "RELEASE"].map(String::from);
    let validator =
        Validator::new(Registry::pal_v1(), Options { allowed_actions: Some(actions.into()), allowed_conditions: None });
    let prefixes = [
        String::new(),
        "scene_analysis:\n  target: [\"cup\", \"pl".into(),
        format!("{ANALYSIS}{ROOT}"),
        format!("{ANALYSIS}{ROOT}<!-- Grasp the"),
        format!("{ANALYSIS}{ROOT}<Action ID=\"GRASP\" obj=\"ta"),
        format!("{ANALYSIS}{ROOT}<Fallback>\n<RetryUntilSuccessful num_attempts=\"1"),
    ];
    for prefix in prefixes {
        let mut c = start(&spec());
        feed(&mut c, &prefix).unwrap();
        let tail = c.finish().unwrap();
        assert!(c.is_finished());
        let text = format!("{prefix}{}", factory().vocabulary().decode(&tail));
        let report = validator.validate_model_output(&text);
        assert!(report.xml_valid && report.btcpp_valid && report.conformant, "{text}\n{:?}", report.diagnostics);
        assert!(bt_core::extract::extract_scene_analysis(&text).is_ok(), "{text}");
    }
}

#[test]
fn finish_within_takes_tokens_back_until_the_completion_fits_the_budget() {
    let actions = ["NAVIGATE_TO", "GRASP", "RELEASE"].map(String::from);
    let validator =
        Validator::new(Registry::pal_v1(), Options { allowed_actions: Some(actions.into()), allowed_conditions: None });
    let vocabulary = factory().vocabulary();
    let prefix = format!("{ANALYSIS}{ROOT}<!-- Go to the cup first, then grasp it and carry it over to the table -->");
    let ids = vocabulary.tokenize(&prefix);
    let mut unbounded = start(&spec());
    feed(&mut unbounded, &prefix).unwrap();
    let full = unbounded.finish().unwrap();
    let needed = ids.len() + full.iter().filter(|&&t| t != 0).count();
    // A budget with room to spare needs no rollback; tighter ones take tokens back.
    for budget in [needed + 10, needed, needed - 5, needed - 40] {
        let mut c = start(&spec());
        feed(&mut c, &prefix).unwrap();
        let finish = c.finish_within(ids.len(), budget).unwrap().expect("a shorter answer fits");
        assert!(c.is_finished());
        assert_eq!(finish.rollback == 0, budget >= needed, "budget {budget} of {needed}");
        let kept = &ids[..ids.len() - finish.rollback];
        let content: Vec<u32> = finish.tokens.iter().copied().filter(|&t| t != 0).collect();
        assert!(kept.len() + content.len() <= budget, "{} + {} > {budget}", kept.len(), content.len());
        let text = format!("{}{}", vocabulary.decode(kept), vocabulary.decode(&content));
        let report = validator.validate_model_output(&text);
        assert!(report.xml_valid && report.btcpp_valid && report.conformant, "{text}\n{:?}", report.diagnostics);
    }
    // Below the shortest complete answer nothing fits, and the constraint is left as it was.
    let mut c = start(&spec());
    feed(&mut c, &prefix).unwrap();
    assert_eq!(c.finish_within(ids.len(), 3).unwrap(), None);
    assert!(!c.is_finished());
    assert_eq!(c.finish().unwrap(), full);
}

#[test]
fn the_grammar_text_names_what_the_spec_allows() {
    let compiled = factory().compile(&spec()).unwrap();
    let grammar = compiled.grammar();
    assert!(grammar.contains(r#""<Action ID=\"GRASP\"" " obj=\"" OBJECT "\"" SELF_CLOSE"#), "{grammar}");
    assert!(grammar.contains(r#""<Action ID=\"RELEASE\"" SELF_CLOSE"#));
    assert!(grammar.contains(r#"OBJECT: ("cup" | "table")"#));
    assert!(
        grammar.contains(r#"DECORATOR_0_OPEN: "<RetryUntilSuccessful" " num_attempts=\"" /[1-9][0-9]{0,6}/"#),
        "{grammar}"
    );
    assert!(!grammar.contains("PLACE_ON_TOP") && !grammar.contains("Condition"));
    assert_eq!(bt_constrain::grammar::lark(&spec(), &Registry::pal_v1()).unwrap(), grammar);
    assert!(bt_constrain::grammar::lark(&ConstraintSpec::new(["GRAB"]), &Registry::pal_v1()).is_err());
}

#[test]
fn generations_can_run_on_other_threads_than_the_factory() {
    fn shared<T: Send + Sync>() {}
    shared::<ConstraintFactory>();
    shared::<bt_constrain::CompiledConstraint>();
    let compiled = factory().compile(&spec()).unwrap();
    let handle = std::thread::spawn(move || {
        let mut c = compiled.start();
        feed(&mut c, ANALYSIS).is_ok()
    });
    assert!(handle.join().unwrap());
}

#[test]
fn listed_subtrees_are_referenced_from_the_main_tree_and_defined_after_it() {
    let mut spec = spec();
    spec.structure.subtrees = vec!["ApproachTable".into()];
    assert!(feed(&mut start(&spec), &format!("{ANALYSIS}{ROOT}<SubTree ID=\"Other\"")).is_err());
    let main_end = END.trim_end_matches("\n</root>");
    let main = format!(
        "{ANALYSIS}{ROOT}<!-- Execute subtree ApproachTable -->\n      <SubTree ID=\"ApproachTable\" />{main_end}"
    );
    let mut c = start(&spec);
    feed(&mut c, &main).unwrap();
    assert!(feed(&mut start(&spec), &format!("{main}\n</root>")).is_err(), "the listed subtree must be defined");
    let definition =
        "\n  <BehaviorTree ID=\"ApproachTable\">\n    <Sequence>\n      <Action ID=\"NAVIGATE_TO\" obj=\"table\" />";
    feed(&mut c, definition).unwrap();
    assert!(
        feed(&mut start(&spec), &format!("{main}{definition}<SubTree")).is_err(),
        "definitions reference no subtree"
    );
    let tail = factory().vocabulary().decode(&c.finish().unwrap());
    let text = format!("{main}{definition}{tail}");
    let report = Validator::new(Registry::pal_v1(), Options::default()).validate_model_output(&text);
    assert!(report.xml_valid && report.btcpp_valid && report.conformant, "{text}\n{:?}", report.diagnostics);
    for name in ["MainTree", "Sequence", "2nd", "approach table"] {
        spec.structure.subtrees = vec![name.into()];
        let err = spec.check(&Registry::pal_v1()).unwrap_err();
        assert!(matches!(err, ConstrainError::InvalidSubtree { .. }), "{name}: {err}");
    }
}
