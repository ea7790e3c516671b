//! Short hand-written plans on real paper tasks (bddl 3.6.0 problems via `BDDL_ACTIVITY_DIR`, each
//! skipped with a message when unset; mappings from `data/reference/b1k_calibration.jsonl`):
//! grounding + primitives + goal evaluation under both rule sets.

mod common;

use bddl_sim::bddl::{Problem, parse_problem};
use bddl_sim::episode::mapping_from_json;
use bddl_sim::goal::evaluate_goal;
use bddl_sim::grounding::{AliasFile, Grounder};
use bddl_sim::primitives::{ActionFailure, Reason, Robot, Rules, apply_id};
use bddl_sim::world::World;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The problem, world and grounder of a task, or `None` (with a message) without the data.
fn setup(task: &str) -> Option<(Problem, World, Grounder)> {
    let Ok(dir) = std::env::var("BDDL_ACTIVITY_DIR") else {
        eprintln!("SKIP: BDDL_ACTIVITY_DIR is not set (point it at bddl 3.6.0's activity_definitions)");
        return None;
    };
    let calibration = common::reference_text("b1k_calibration.jsonl");
    let mapping: Vec<(String, String)> = calibration
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find(|r| r["task"] == task)
        .and_then(|r| mapping_from_json(r.get("mapping")).expect("recorded mappings are objects of strings"))
        .expect("the task has a recorded mapping");
    let activity = task.split_once('_').map_or(task, |(_, a)| a);
    let text = std::fs::read_to_string(Path::new(&dir).join(activity).join("problem0.bddl")).expect("problem file");
    let problem = parse_problem(&text).expect("parses");
    let world = World::from_problem_with_scope(&problem, mapping.iter().map(|(k, _)| k.as_str())).expect("builds");
    let aliases = std::fs::read_to_string(root().join("data/benchmarks/behavior1k/aliases.json")).expect("aliases");
    let table = AliasFile::from_json(&aliases).expect("parses").task(task).cloned();
    let grounder = Grounder::new(&world, table, Some(mapping));
    Some((problem, world, grounder))
}

/// Runs `(ID, name)` actions, returning each outcome.
fn play(
    world: &mut World,
    grounder: &Grounder,
    rules: &Rules,
    plan: &[(&str, &str)],
) -> Vec<Result<(), ActionFailure>> {
    let mut robot = Robot::default();
    plan.iter()
        .map(|&(id, name)| {
            let target = grounder.resolve(name).ok().map(|g| g.obj);
            apply_id(world, &mut robot, id, target, rules)
        })
        .collect()
}

fn success(problem: &Problem, world: &World, rules: &Rules) -> bool {
    evaluate_goal(problem, world, &rules.eval_options()).expect("evaluates").success
}

#[test]
fn turning_on_radio() {
    let Some((problem, world, grounder)) = setup("00_turning_on_radio") else { return };
    for rules in [Rules::omnigibson(), Rules::strict()] {
        let mut w = world.clone();
        let out = play(&mut w, &grounder, &rules, &[("NAVIGATE_TO", "radio"), ("TOGGLE_ON", "radio")]);
        assert!(out.iter().all(Result::is_ok), "{out:?}");
        assert!(success(&problem, &w, &rules));
    }
    // Without navigating, only the strict rules object.
    let mut w = world.clone();
    let out = play(&mut w, &grounder, &Rules::strict(), &[("TOGGLE_ON", "radio_receiver")]);
    assert_eq!(out[0].as_ref().map_err(|e| e.reason.clone()), Err(Reason::OutOfReach));
    let mut w = world;
    assert!(play(&mut w, &grounder, &Rules::omnigibson(), &[("TOGGLE_ON", "radio_receiver")])[0].is_ok());
    assert!(success(&problem, &w, &Rules::omnigibson()));
}

#[test]
fn setting_mousetraps_needs_place_under_and_forn_at_least() {
    let Some((problem, world, grounder)) = setup("05_setting_mousetraps") else { return };
    let mut plan = Vec::new();
    for n in ["mousetrap_1", "mousetrap_2", "mousetrap_3", "mousetrap_4"] {
        plan.extend([("NAVIGATE_TO", n), ("GRASP", n), ("NAVIGATE_TO", "sink"), ("PLACE_NEXT_TO", "sink")]);
    }
    let task_rules = Rules::omnigibson_for_task("05_setting_mousetraps");
    let mut w = world.clone();
    assert!(play(&mut w, &grounder, &task_rules, &plan).iter().all(Result::is_ok));
    assert!(success(&problem, &w, &task_rules), "4 traps under the sink count as at least 2");
    let mut exact = task_rules.clone();
    exact.forn = bddl_sim::goal::ForN::Exactly;
    assert!(!success(&problem, &w, &exact), "bddl's exact count fails with 4");
    // Strict: next to the sink, on the floor, exact count: also 4 → fails.
    let mut w = world;
    let strict = Rules::strict();
    assert!(play(&mut w, &grounder, &strict, &plan).iter().all(Result::is_ok));
    assert!(!success(&problem, &w, &strict));
}

#[test]
fn loading_the_car_uses_the_camera_join() {
    let Some((problem, world, grounder)) = setup("13_loading_the_car") else { return };
    let plan = [
        ("NAVIGATE_TO", "tennis_racket"),
        ("GRASP", "tennis_racket"),
        ("NAVIGATE_TO", "car"),
        ("PLACE_INSIDE", "car"),
        ("NAVIGATE_TO", "container"),
        ("GRASP", "container"),
        ("NAVIGATE_TO", "car"),
        ("PLACE_INSIDE", "car"),
    ];
    let rules = Rules::omnigibson_for_task("13_loading_the_car");
    let mut w = world.clone();
    assert!(play(&mut w, &grounder, &rules, &plan).iter().all(Result::is_ok));
    assert!(success(&problem, &w, &rules), "closed car takes objects and the camera joins the container");
    let mut w = world.clone();
    play(&mut w, &grounder, &Rules::omnigibson(), &plan);
    assert!(!success(&problem, &w, &Rules::omnigibson()), "without the join the camera stays on the table");
    let mut w = world;
    let out = play(&mut w, &grounder, &Rules::strict(), &plan);
    assert_eq!(out[3].as_ref().map_err(|e| e.reason.clone()), Err(Reason::ContainerClosed));
}
