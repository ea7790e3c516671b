//! Structural augmentation: the code's choices, the teacher's answer validated and turned into
//! an augmented record, and the resumable pass.

use dataset_teacher::augment::run::structural_pass;
use dataset_teacher::augment::structural::{
    Selection, StructuralConfig, TextTeacher, augment_record, select_decorator, select_episodes,
};
use dataset_teacher::build::store::{Store, committed};
use dataset_teacher::records::{EpisodeRecord, Source};
use dataset_teacher::teacher::Usage;
use std::collections::BTreeMap;
use std::sync::Mutex;

const BASE: &str = "<root main_tree_to_execute=\"MainTree\">\n  <BehaviorTree ID=\"MainTree\">\n    <Sequence>\n      <!-- Navigate to green_bottle -->\n      <Action ID=\"NAVIGATE_TO\" obj=\"green_bottle\"/>\n      <!-- Grasp green_bottle -->\n      <Action ID=\"GRASP\" obj=\"green_bottle\"/>\n    </Sequence>\n  </BehaviorTree>\n</root>";

/// The spec's augmented example (asu_table_top, mixed/condition_timeout_retry), as the
/// reference re-serialised it.
const AUGMENTED: &str = "<root main_tree_to_execute=\"MainTree\">
  <BehaviorTree ID=\"MainTree\">
    <Sequence>
      <!-- Navigate to green_bottle -->
      <Action ID=\"NAVIGATE_TO\" obj=\"green_bottle\" />
      <!-- Check green_bottle is reachable before GRASP -->
      <Condition ID=\"IS_REACHABLE\" obj=\"green_bottle\" />
      <!-- Retry GRASP green_bottle up to 3 attempts -->
      <RetryUntilSuccessful num_attempts=\"3\">
        <!-- Timeout: GRASP green_bottle within 15s -->
        <Timeout msec=\"15000\">
          <!-- Grasp green_bottle -->
          <Action ID=\"GRASP\" obj=\"green_bottle\" />
        </Timeout>
      </RetryUntilSuccessful>
    </Sequence>
  </BehaviorTree>
</root>
";

fn answer(xml: &str) -> String {
    let indented: String = xml.lines().map(|l| format!("  {l}\n")).collect();
    format!(
        "```yaml\ndecorator_type: condition_timeout_retry\nmodified_prompt_md: |\n  Instruction: Pick green bottle. Check if reachable, use a 15 second timeout, and retry grasping up to 3 times.\n  Allowed Actions: [NAVIGATE_TO(obj), GRASP(obj)]\n  Allowed Conditions: [IS_REACHABLE]\n  * Constraints: Robustness: Check condition, then wrap GRASP with Timeout (msec=\"15000\") and RetryUntilSuccessful (num_attempts=\"3\").\nmodified_bt_xml: |\n{indented}```\n"
    )
}

/// Answers from a queue, then the last answer forever; counts prompts.
struct Scripted {
    answers: Mutex<Vec<String>>,
    prompts: Mutex<Vec<String>>,
}

impl Scripted {
    fn new(answers: Vec<String>) -> Self {
        Self { answers: Mutex::new(answers), prompts: Mutex::new(Vec::new()) }
    }
}

impl TextTeacher for Scripted {
    async fn ask(&self, system: &str, prompt: &str) -> Result<(String, Usage), String> {
        assert!(system.contains("BehaviorTree.CPP"));
        self.prompts.lock().unwrap().push(prompt.to_owned());
        let mut answers = self.answers.lock().unwrap();
        let answer = if answers.len() > 1 { answers.remove(0) } else { answers[0].clone() };
        Ok((answer, Usage { requests: 1, prompt_tokens: 10, completion_tokens: 5 }))
    }
}

fn record(key_index: usize, dataset: &str) -> EpisodeRecord {
    let episode = format!("episode_{key_index:03}");
    EpisodeRecord {
        key: format!("{dataset}/{episode}"),
        dataset: dataset.into(),
        episode: episode.clone(),
        split: "train".into(),
        source: Source::Base,
        instruction: "pick green bottle".into(),
        student_prompt: "Instruction: pick green bottle\nAllowed Actions: [GRASP(obj), NAVIGATE_TO(obj)]\n".into(),
        scene_analysis: "scene_analysis:\n  target: \"green_bottle\"".into(),
        architect_xml: BASE.into(),
        conformance_xml: BASE.into(),
        student_image: format!("images/{dataset}/{episode}/frame0.jpg"),
        teacher_image: format!("images/{dataset}/{episode}/contact_sheet.jpg"),
        frame_indices: vec![],
        rejected: vec![],
        usage: Usage::default(),
        augmentation: None,
    }
}

fn the_spec_selection() -> Selection {
    Selection {
        decorator_type: "mixed".into(),
        subtype: Some("condition_timeout_retry".into()),
        components: vec!["condition".into(), "timeout".into(), "retry".into()],
        target_index: 1,
        action_id: "GRASP".into(),
        obj: "green_bottle".into(),
        num_attempts: Some(3),
        msec: Some(15000),
        condition_id: Some("IS_REACHABLE".into()),
        valid_fallbacks: vec![],
        subtree_name: None,
    }
}

#[test]
fn the_teachers_answer_becomes_the_reference_record_with_re_derived_allowed_lists() {
    let teacher = Scripted::new(vec![answer(&AUGMENTED.replace(" />", "/>"))]);
    let config = StructuralConfig::embedded();
    let base = record(22, "asu_table_top_converted_externally_to_rlds_0.1.0");
    let augmented = tokio_test(augment_record(&base, &the_spec_selection(), &teacher, &config, 42)).unwrap();
    assert_eq!(augmented.conformance_xml, AUGMENTED);
    assert_eq!(augmented.source, Source::Augmented);
    assert_eq!(
        augmented.student_image,
        "images/asu_table_top_converted_externally_to_rlds_0.1.0/episode_022/frame1.jpg"
    );
    assert_eq!(
        augmented.instruction,
        "Pick green bottle. Check if reachable, use a 15 second timeout, and retry grasping up to 3 times."
    );
    let lines: Vec<&str> = augmented.student_prompt.lines().collect();
    assert_eq!(lines.len(), 4);
    assert!(
        lines[1] == "Allowed Actions: [NAVIGATE_TO(obj), GRASP(obj)]"
            || lines[1] == "Allowed Actions: [GRASP(obj), NAVIGATE_TO(obj)]"
    );
    assert_eq!(lines[2], "Allowed Conditions: [IS_REACHABLE]");
    assert!(lines[3].starts_with("* Constraints: Robustness:"));
    let prompt = &teacher.prompts.lock().unwrap()[0];
    assert!(
        prompt.contains("<Timeout msec=\"15000\"> (15 seconds)") && prompt.contains("num_attempts=\"3\""),
        "{prompt}"
    );
}

#[test]
fn an_answer_that_loses_an_action_or_a_decorator_is_re_asked_with_the_reason_kept() {
    let lost = answer(
        &AUGMENTED
            .replace("<Action ID=\"GRASP\" obj=\"green_bottle\" />", "<Action ID=\"PUSH\" obj=\"green_bottle\" />"),
    );
    let teacher = Scripted::new(vec![lost, "no yaml here".into(), answer(AUGMENTED)]);
    let config = StructuralConfig::embedded();
    let augmented = tokio_test(augment_record(&record(1, "d"), &the_spec_selection(), &teacher, &config, 42)).unwrap();
    assert_eq!(
        augmented.rejected,
        ["the augmented tree lost GRASP(obj=\"green_bottle\")", "no modified_bt_xml in the answer"]
    );
    assert_eq!(augmented.usage.requests, 3);
    let never = Scripted::new(vec![answer(BASE)]);
    let (reasons, _) =
        tokio_test(augment_record(&record(1, "d"), &the_spec_selection(), &never, &config, 42)).unwrap_err();
    assert_eq!(reasons.len(), 3);
    assert!(reasons[0].starts_with("the augmented tree has no Condition"), "{reasons:?}");
}

#[test]
fn decorator_choices_follow_the_mix_and_the_compatibility_tables() {
    let config = StructuralConfig::embedded();
    let actions: Vec<(String, String)> = [
        ("NAVIGATE_TO", "cup"),
        ("GRASP", "cup"),
        ("NAVIGATE_TO", "table"),
        ("PLACE_ON_TOP", "table"),
        ("RELEASE", ""),
    ]
    .iter()
    .map(|(a, b)| (a.to_string(), b.to_string()))
    .collect();
    let mut kinds: BTreeMap<String, usize> = BTreeMap::new();
    let draws = 3000;
    for seed in 0..draws {
        let selection = select_decorator(&actions, &config, &mut dataset_teacher::augment::lexical::rng_for(seed, "k"));
        *kinds.entry(selection.decorator_type.clone()).or_default() += 1;
        assert_ne!(selection.action_id, "RELEASE");
        if selection.subtype.is_none() && selection.decorator_type != "subtree" {
            let allowed = &config.compatibility[&selection.action_id];
            assert!(allowed.contains(&selection.decorator_type), "{selection:?}");
        }
        if selection.components.contains(&"fallback".to_string()) {
            assert!(!selection.valid_fallbacks.is_empty(), "{selection:?}");
        }
        if selection.components.contains(&"retry".to_string()) {
            assert!((2..=5).contains(&selection.num_attempts.unwrap()));
        }
        if selection.decorator_type == "subtree" {
            assert_eq!((selection.target_index, selection.subtree_name.as_deref()), (0, Some("ApproachCup")));
        }
    }
    // The configured mix, 12 % per single kind and 40 % mixed, except that timeout_fallback (10 %
    // of mixed) fits no action of this tree and falls back to a single retry, as in the reference.
    for (kind, expected) in [
        ("retry", 0.16),
        ("timeout", 0.12),
        ("fallback", 0.12),
        ("condition", 0.12),
        ("subtree", 0.12),
        ("mixed", 0.36),
    ] {
        let share = kinds[kind] as f64 / draws as f64;
        assert!((share - expected).abs() < 0.03, "{kind}: {share} vs {expected} ({kinds:?})");
    }
}

#[test]
fn episode_selection_is_seeded_without_replacement_and_favours_rare_instructions() {
    let config = StructuralConfig::embedded();
    let mut records: Vec<EpisodeRecord> = (0..40).map(|i| record(i, "common")).collect();
    for (i, r) in records.iter_mut().enumerate().take(4) {
        r.instruction = format!("rare instruction {i}");
    }
    let refs: Vec<&EpisodeRecord> = records.iter().collect();
    let mut rare_picked = 0;
    for seed in 0..50 {
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
        let chosen = select_episodes(&refs, 8, &config, &mut rng);
        let mut unique = chosen.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), 8);
        rare_picked += chosen.iter().filter(|&&i| i < 4).count();
    }
    // A rare record scores 0.6 + 0.3/40 + 0.02 against 0.6/36 + 0.3/40 + 0.02 for a common one.
    assert!(rare_picked > 150, "{rare_picked} of 200 rare slots");
}

#[test]
fn the_pass_augments_half_of_each_split_logs_failures_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let mut store = Store::open(dir.path(), "episodes", false).unwrap();
    for i in 0..10 {
        let r = record(i, "toy");
        store.append(&r.key, &r).unwrap();
    }
    drop(store);
    let config = StructuralConfig::embedded();
    // The scripted answer only fits the condition+timeout+retry selections: others fail.
    let teacher = Scripted::new(vec![answer(AUGMENTED)]);
    let first = tokio_test(structural_pass(dir.path(), &teacher, 42, &config)).unwrap();
    assert_eq!(first.chosen, 5);
    assert_eq!(first.succeeded + first.failed, 5);
    let failures = std::fs::read_to_string(dir.path().join("augment_failures.jsonl")).unwrap();
    assert_eq!(failures.lines().count(), first.failed);
    let again = tokio_test(structural_pass(dir.path(), &teacher, 42, &config)).unwrap();
    // Committed ones are skipped; failed ones are asked again (and fail again the same way).
    assert_eq!(
        (again.chosen, again.already_done, again.succeeded, again.failed),
        (5, first.succeeded, 0, first.failed)
    );
    let augmented: Vec<EpisodeRecord> = committed(dir.path(), "augmented").unwrap();
    assert_eq!(augmented.len(), first.succeeded);
    assert!(augmented.iter().all(|r| r.conformance_xml == AUGMENTED));
}

fn tokio_test<F: Future>(future: F) -> F::Output {
    tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap().block_on(future)
}
