//! The command line: help for every subcommand, exit status 2 with a message on bad input, and
//! `paper-splits` end to end.

use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_bt-data");

fn bt_data(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn every_subcommand_has_help_and_build_names_the_key_variable() {
    let subcommands = ["build", "stats", "augment", "split", "merge", "paper-splits", "synth-rlds", "mock-teacher"];
    let overview = bt_data(&["--help"]);
    assert!(overview.status.success());
    for subcommand in subcommands {
        assert!(text(&overview.stdout).contains(subcommand), "{subcommand} is listed");
        let help = bt_data(&[subcommand, "--help"]);
        let stdout = text(&help.stdout);
        assert!(help.status.success() && stdout.contains("Usage: bt-data"), "{subcommand}: {stdout}");
    }
    let build = text(&bt_data(&["build", "--help"]).stdout);
    assert!(build.contains("OPENAI_API_KEY"), "{build}");
    assert!(text(&bt_data(&["build", "-h"]).stdout).contains("OPENAI_API_KEY"));
}

#[test]
fn missing_directories_and_files_exit_2_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing");
    let missing = missing.to_str().unwrap();
    let empty = dir.path().to_str().unwrap();
    for (args, expected) in [
        (vec!["stats", missing], format!("bt-data: {missing}: no such directory")),
        (vec!["split", "--out", missing], format!("bt-data: {missing}: no such directory")),
        (vec!["augment", "--out", missing], format!("bt-data: {missing}: no such directory")),
        (vec!["stats", empty], format!("bt-data: {empty}/episodes.manifest.jsonl does not exist")),
        (vec!["split", "--out", empty, "--lexical"], format!("bt-data: {empty}/episodes_lexical.manifest.jsonl")),
        (vec!["paper-splits", missing, "--out", empty], format!("bt-data: {missing}: No such file")),
    ] {
        let output = bt_data(&args);
        let stderr = text(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.starts_with(&expected), "{args:?}: {stderr}");
        assert!(stderr.matches("No such file").count() <= 1, "the cause is named once: {stderr}");
    }
    assert!(!dir.path().join("missing").exists(), "nothing was created");
    let usage = bt_data(&["build", "--rlds", empty, "--out", empty, "--timeout-s=-1"]);
    assert_eq!(usage.status.code(), Some(2));
    assert!(text(&usage.stderr).contains("--timeout-s"), "{}", text(&usage.stderr));
}

#[test]
fn paper_splits_writes_the_training_and_evaluation_files() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("splits.jsonl");
    let record = |split: &str, subset: &str, episode: &str| {
        serde_json::json!({"split": split, "subset": subset, "dataset": "toy", "episode": episode,
            "instruction": "pick", "student_prompt": "Instruction: pick\nAllowed Actions: [GRASP(obj)]\n",
            "scene_analysis": "scene_analysis:\n  target: \"cup\"", "xml": "<root/>"})
        .to_string()
    };
    let lines = [record("train", "linear", "e0"), record("test", "linear", "e1"), record("test", "decorator", "e1")];
    std::fs::write(&input, lines.join("\n")).unwrap();
    let out = dir.path().join("out");
    let output = bt_data(&["paper-splits", input.to_str().unwrap(), "--out", out.to_str().unwrap(), "--json"]);
    assert!(output.status.success(), "{}", text(&output.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let files: Vec<(String, u64)> = summary["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| (f["path"].as_str().unwrap().rsplit('/').next().unwrap().to_owned(), f["lines"].as_u64().unwrap()))
        .collect();
    let expected = [("test.jsonl", 2), ("train.jsonl", 1), ("test_gold.jsonl", 2), ("test_prompts.jsonl", 2)];
    assert_eq!(files, expected.map(|(name, n)| (name.to_owned(), n)));
    assert_eq!(summary["records"]["test"], serde_json::json!({"linear": 1, "decorator": 1}));
    let gold = std::fs::read_to_string(out.join("test_gold.jsonl")).unwrap();
    assert_eq!(
        gold.lines().next().unwrap(),
        "{\"id\": \"toy/e1/linear\", \"subset\": \"linear\", \"xml\": \"<root/>\"}"
    );

    let plain = bt_data(&["paper-splits", input.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let report = text(&plain.stdout);
    assert!(
        report.starts_with("test: 2 records (1 linear, 1 decorator)\ntrain: 1 records (1 linear)\nwrote "),
        "{report}"
    );
}
