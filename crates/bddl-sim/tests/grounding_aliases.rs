//! The reference's alias tables (`data/benchmarks/behavior1k/aliases.json`) against the bddl 3.6.0
//! problems (`BDDL_ACTIVITY_DIR`, skipped with a message when unset) and the recorded mappings
//! (`data/reference/b1k_calibration.jsonl`).

mod common;

use bddl_sim::bddl::{instance_synset, is_wildcard, parse_problem};
use bddl_sim::grounding::{AliasFile, AliasValue, Grounder, Rule};
use bddl_sim::world::World;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn aliases() -> AliasFile {
    let path = root().join("data/benchmarks/behavior1k/aliases.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    AliasFile::from_json(&text).expect("the shipped alias file parses")
}

/// `00_turning_on_radio` → `turning_on_radio`.
fn activity(task: &str) -> &str {
    task.split_once('_').map_or(task, |(_, rest)| rest)
}

fn problem_text(dir: &Path, task: &str) -> Option<String> {
    std::fs::read_to_string(dir.join(activity(task)).join("problem0.bddl")).ok()
}

fn values(v: &AliasValue) -> Vec<&str> {
    match v {
        AliasValue::One(s) => vec![s.as_str()],
        AliasValue::Many(l) => l.iter().map(String::as_str).collect(),
    }
}

/// A value without a synset part is a raw scene name (task 16's `door_bexenl_0`).
fn is_scene_name(value: &str) -> bool {
    !value.contains(".n.") && !value.contains(".v.")
}

/// The alias values that are neither declared instances, expansions of a declared wildcard, nor
/// raw scene names, found against bddl 3.6.0 when this was written: the reference's tables for
/// these tasks follow another version of the problem. None of them is one of the 15 paper tasks.
const KNOWN_UNDECLARED: &[(&str, &str)] = &[
    ("27_sorting_household_items", "basket.n.01_1"),
    ("27_sorting_household_items", "basket.n.01_2"),
    ("27_sorting_household_items", "box__of__sanitary_napkin.n.01_1"),
    ("27_sorting_household_items", "cup.n.01_1"),
    ("27_sorting_household_items", "shelf.n.01_1"),
    ("27_sorting_household_items", "sink.n.01_1"),
    ("27_sorting_household_items", "soap_dispenser.n.01_1"),
    ("27_sorting_household_items", "tube__of__toothpaste.n.01_1"),
    ("45_cook_hot_dogs", "microwave.n.02_1"),
];

#[test]
fn the_alias_file_has_the_fifty_tasks_and_only_strings() {
    let file = aliases();
    assert_eq!(file.iter().count(), 50);
    for (task, table) in file.iter() {
        assert!(!table.is_empty(), "{task}");
        for (name, v) in table.iter() {
            assert!(!values(v).is_empty(), "{task}: {name} has an empty list");
        }
    }
}

#[test]
fn every_alias_value_is_declared_in_the_tasks_problem() {
    let Ok(dir) = std::env::var("BDDL_ACTIVITY_DIR") else {
        eprintln!("SKIP: BDDL_ACTIVITY_DIR is not set (point it at bddl 3.6.0's activity_definitions)");
        return;
    };
    let dir = PathBuf::from(dir);
    let (mut missing, mut undeclared, mut scene, mut checked) = (Vec::new(), Vec::new(), Vec::new(), 0);
    let mut expansions = Vec::new();
    for (task, table) in aliases().iter() {
        let Some(text) = problem_text(&dir, task) else {
            missing.push(task.to_owned());
            continue;
        };
        let problem = parse_problem(&text).unwrap_or_else(|e| panic!("{task}: {e}"));
        let declared: BTreeSet<&str> = problem.instances().map(|(n, _)| n).filter(|n| !is_wildcard(n)).collect();
        let wildcards: BTreeSet<&str> =
            problem.instances().map(|(n, _)| n).filter(|n| is_wildcard(n)).map(instance_synset).collect();
        for (name, v) in table.iter() {
            for value in values(v) {
                checked += 1;
                if declared.contains(value) {
                    continue;
                }
                if wildcards.contains(instance_synset(value)) {
                    expansions.push(format!("{task}: {name} → {value}"));
                    continue;
                }
                if is_scene_name(value) {
                    scene.push(format!("{task}: {name} → {value}"));
                } else {
                    undeclared.push((task.to_owned(), value.to_owned(), name.to_owned()));
                }
            }
        }
    }
    eprintln!(
        "checked {checked} alias values; wildcard expansions: {expansions:?}; raw scene names: {scene:?}; \
         tasks without a problem file: {missing:?}"
    );
    for (task, value, name) in &undeclared {
        eprintln!("UNDECLARED: {task}: alias `{name}` → `{value}`");
    }
    assert!(missing.is_empty(), "tasks without a problem file: {missing:?}");
    let unexpected: Vec<_> =
        undeclared.iter().filter(|(t, v, _)| !KNOWN_UNDECLARED.contains(&(t.as_str(), v.as_str()))).collect();
    assert!(unexpected.is_empty(), "alias values not declared in their task's problem: {unexpected:?}");
}

/// Task → mapping (BDDL instance → scene name) from the calibration records.
fn mappings() -> BTreeMap<String, Vec<(String, String)>> {
    let text = common::reference_text("b1k_calibration.jsonl");
    let mut out = BTreeMap::new();
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let record: serde_json::Value = serde_json::from_str(line).expect("calibration line is JSON");
        let (Some(task), Some(mapping)) = (record["task"].as_str(), record["mapping"].as_object()) else { continue };
        let pairs = mapping.iter().filter_map(|(k, v)| Some((k.clone(), v.as_str()?.to_owned()))).collect();
        out.entry(task.to_owned()).or_insert(pairs);
    }
    out
}

#[test]
fn recorded_tasks_ground_aliases_suffixes_scene_names_and_categories() {
    let mappings = mappings();
    let Ok(dir) = std::env::var("BDDL_ACTIVITY_DIR") else {
        eprintln!("SKIP: BDDL_ACTIVITY_DIR is not set (point it at bddl 3.6.0's activity_definitions)");
        return;
    };
    let file = aliases();
    let (mut grounded, mut shadowed) = (0, Vec::new());
    for (task, mapping) in &mappings {
        let text = problem_text(Path::new(&dir), task).unwrap_or_else(|| panic!("{task}: no problem file"));
        let problem = parse_problem(&text).unwrap_or_else(|e| panic!("{task}: {e}"));
        let world = World::from_problem_with_scope(&problem, mapping.iter().map(|(k, _)| k.as_str()))
            .unwrap_or_else(|e| panic!("{task}: {e}"));
        let table = file.task(task).cloned();
        let grounder = Grounder::new(&world, table.clone(), Some(mapping.clone()));
        for (inst, scene_name) in mapping {
            let hit = grounder.resolve(inst).unwrap_or_else(|e| panic!("{task}: {e}"));
            assert_eq!((world.name(hit.obj), hit.rule), (inst.as_str(), Rule::Instance));
            // Rule 2 comes first, so a scene name that looks like `ALIAS_N` is taken by the alias
            // (`can_of_soda_115`, scene name of can _1, clamps to the list's last can).
            let hit = grounder.resolve(scene_name).unwrap_or_else(|e| panic!("{task}: {e}"));
            if hit.rule == Rule::SceneName {
                assert_eq!(world.name(hit.obj), inst.as_str());
            } else {
                assert!(matches!(hit.rule, Rule::AliasSuffix | Rule::Alias), "{task}: {scene_name}");
                shadowed.push(format!("{task}: {scene_name} → {}", world.name(hit.obj)));
            }
            grounded += 2;
        }
        for (name, v) in table.iter().flat_map(|t| t.iter()) {
            let first = values(v)[0];
            match grounder.resolve(name) {
                Ok(hit) => {
                    assert_eq!(world.name(hit.obj), first, "{task}: {name}");
                    // `easter_egg_2` is itself an alias, but the suffix rule on `easter_egg` comes first
                    // (and agrees).
                    assert!(matches!(hit.rule, Rule::Alias | Rule::AliasSuffix), "{task}: {name}");
                    grounded += 1;
                }
                Err(e) => assert!(is_scene_name(first), "{task}: {e}"),
            }
            if let AliasValue::Many(list) = v {
                let last = format!("{name}_{}", list.len() + 5);
                let hit = grounder.resolve(&last).unwrap_or_else(|e| panic!("{task}: {e}"));
                assert_eq!(world.name(hit.obj), list[list.len() - 1].as_str(), "{task}: {last} clamps");
            }
        }
    }
    eprintln!(
        "grounded {grounded} names over {} recorded tasks; scene names taken by an alias: {shadowed:?}",
        mappings.len()
    );
    assert!(shadowed.contains(&"01_picking_up_trash: can_of_soda_115 → can__of__soda.n.01_3".to_owned()));
    // Names that the recorded runs resolved by category.
    let resolve = |task: &str, name: &str| {
        let mapping = &mappings[task];
        let text = problem_text(Path::new(&dir), task).expect("problem");
        let problem = parse_problem(&text).expect("parses");
        let world = World::from_problem_with_scope(&problem, mapping.iter().map(|(k, _)| k.as_str())).expect("builds");
        let grounder = Grounder::new(&world, file.task(task).cloned(), Some(mapping.clone()));
        grounder.resolve(name).map(|h| (world.name(h.obj).to_owned(), h.rule))
    };
    assert_eq!(
        resolve("02_putting_away_Halloween_decorations", "cauldron.n.01_1"),
        Ok(("caldron.n.01_1".into(), Rule::Category))
    );
    assert_eq!(resolve("19_outfit_a_basic_toolbox", "countertop"), Ok(("tabletop.n.01_1".into(), Rule::Category)));
    assert!(
        resolve("18_tidying_bedroom", "nightstand")
            .is_ok_and(|(n, r)| n.starts_with("table.n.02_") && r == Rule::Category)
    );
    assert_eq!(resolve("01_picking_up_trash", "can_of_soda_2"), Ok(("can__of__soda.n.01_2".into(), Rule::AliasSuffix)));
    assert!(resolve("19_outfit_a_basic_toolbox", "table").is_err());
    assert!(resolve("16_moving_boxes_to_storage", "door").is_err(), "a door outside the scope");
}
