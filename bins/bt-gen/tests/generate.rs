//! `bt-gen` on the tiny random SmolVLM2: sampling several candidates, verification against a
//! benchmark task's strict dry run, the documented choice rule, and bad input.

mod common;

use common::{bt_gen, tiny_model};
use serde_json::Value;

fn run_json(args: &[&str]) -> (i32, Value) {
    let model = tiny_model();
    let out = bt_gen().arg("--model").arg(model.path()).args(args).arg("--json").output().expect("run bt-gen");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let value = serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("not JSON ({e}); stderr: {}", String::from_utf8_lossy(&out.stderr)));
    (out.status.code().expect("exit code"), value)
}

/// The documented rule, restated: the first candidate that passes, else the best score
/// (valid, conformant, loads, completes, fewer failed steps, more successful steps), ties to the
/// earlier.
fn expected_choice(candidates: &[Value]) -> usize {
    if let Some(i) = candidates.iter().position(|c| c["passes"] == true) {
        return i;
    }
    let key = |c: &Value| {
        let s = &c["score"];
        let b = |k: &str| s[k].as_bool().unwrap();
        let n = |k: &str| s[k].as_u64().unwrap() as i64;
        (b("valid"), b("conformant"), b("loads"), b("completed"), -n("failed_steps"), n("succeeded_steps"))
    };
    let mut best = 0;
    for (i, c) in candidates.iter().enumerate() {
        if key(c) > key(&candidates[best]) {
            best = i;
        }
    }
    best
}

#[test]
fn samples_are_seeded_verified_and_chosen_by_the_documented_rule() {
    let (code, out) =
        run_json(&["--task", "12_preparing_lunch_box", "--samples", "3", "--seed", "5", "--max-new-tokens", "300"]);
    let verification = &out["verification"];
    let candidates = verification["candidates"].as_array().unwrap();
    assert!(!candidates.is_empty() && candidates.len() <= 3);
    for (i, c) in candidates.iter().enumerate() {
        assert_eq!(c["index"], i);
        assert_eq!(c["seed"], 5 + i as u64, "candidate i uses seed + i");
        assert_eq!(c["temperature"].as_f64().unwrap() as f32, 0.7, "several samples default to T=0.7");
        // Constrained output is always a valid, conformant tree, and every candidate is dry-run.
        assert_eq!(
            (c["verdict"]["btcpp_valid"].as_bool(), c["verdict"]["conformant"].as_bool()),
            (Some(true), Some(true)),
            "{c}"
        );
        let run = &c["verdict"]["dry_run"];
        assert_eq!(run["rules"], "strict");
        assert_eq!(run["scene"], "12_preparing_lunch_box");
        let failed = run["failed_steps"].as_u64().unwrap();
        assert_eq!(failed as usize, run["failures"].as_array().unwrap().len());
        if failed > 0 {
            assert_eq!(c["passes"], false, "a failed precondition rejects the tree: {c}");
            assert!(c["summary"].as_str().unwrap().starts_with("fails: this action fails in the scene"), "{c}");
        }
        // Drawing stops at the first candidate that passes.
        if c["passes"] == true {
            assert_eq!(i, candidates.len() - 1);
        }
    }
    assert_eq!(verification["chosen"], expected_choice(candidates));
    let chosen = &candidates[verification["chosen"].as_u64().unwrap() as usize];
    assert_eq!(out["xml"], chosen["xml"]);
    assert_eq!(code, if chosen["passes"] == true { 0 } else { 1 });
    let reason = if chosen["passes"] == true { "first_passing" } else { "best_score" };
    assert_eq!(verification["reason"], reason);
}

#[test]
fn max_new_tokens_is_a_hard_cap_and_a_constrained_answer_is_completed_inside_it() {
    for (cap, constrain) in [(1, true), (30, true), (30, false), (250, true)] {
        let cap_text = cap.to_string();
        let mut args = vec!["--task", "12_preparing_lunch_box", "--max-new-tokens", &cap_text];
        if !constrain {
            args.push("--no-constrain");
        }
        let (_, out) = run_json(&args);
        let c = &out["verification"]["candidates"][0];
        let tokens = c["tokens"].as_u64().unwrap();
        assert!(tokens <= cap, "{tokens} tokens for --max-new-tokens {cap}");
        // 250 tokens hold the shortest complete answer to this task; 30 do not.
        assert_eq!(c["verdict"]["btcpp_valid"] == true, cap == 250, "{c}");
    }
}

/// A scene description: a mug on a table, far from the robot; `cup` and `table` are aliases.
const CUP_SCENE: &str = r#"{"problem": "(define (problem cup-0) (:domain omnigibson) (:objects mug.n.04_1 - mug.n.04 table.n.02_1 - table.n.02 floor.n.01_1 - floor.n.01 agent.n.01_1 - agent.n.01) (:init (ontop mug.n.04_1 table.n.02_1) (inroom table.n.02_1 kitchen) (inroom floor.n.01_1 kitchen) (ontop agent.n.01_1 floor.n.01_1)) (:goal (and (ontop ?mug.n.04_1 ?floor.n.01_1))))",
  "aliases": {"cup": "mug.n.04_1", "table": "table.n.02_1"}}"#;

#[test]
fn a_tree_that_violates_strict_preconditions_is_rejected_and_repaired_once() {
    // The random model spends its budget (220 tokens, a little above the shortest complete
    // answer) in the scene analysis, so the grammar completes the tree within it with the first allowed action on the first object: GRASP cup, without navigating to
    // it first, which the strict rules refuse. No candidate passes: all three are drawn, the
    // choice is the best score with ties to the earliest, and --repair adds one more turn.
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("cup.json");
    std::fs::write(&scene, CUP_SCENE).unwrap();
    let scene = scene.to_str().unwrap();
    let args =
        ["--instruction", "put the cup on the floor", "--actions", "GRASP,NAVIGATE_TO", "--objects", "cup,table"];
    let (code, out) = run_json(
        &[&args[..], &["--scene", scene, "--samples", "3", "--seed", "7", "--max-new-tokens", "220", "--repair"]]
            .concat(),
    );
    assert_eq!(code, 1, "the chosen tree does not pass");
    let verification = &out["verification"];
    let candidates = verification["candidates"].as_array().unwrap();
    assert_eq!(candidates.len(), 4, "three samples and one repair");
    for (i, c) in candidates.iter().enumerate() {
        assert_eq!(c["seed"], 7 + i as u64);
        assert_eq!(c["passes"], false);
        let run = &c["verdict"]["dry_run"];
        assert_eq!((run["loads"].as_bool(), run["completed"].as_bool()), (Some(true), Some(false)), "{c}");
        assert!(run["failures"][0].as_str().unwrap().starts_with("GRASP cup: "), "{run}");
    }
    assert_eq!(candidates[3]["repair_of"], 0);
    assert!(candidates.iter().all(|c| c["tokens"].as_u64().unwrap() <= 220), "the budget is a hard cap");
    assert_eq!(verification["reason"], "best_score");
    assert_eq!(verification["chosen"], expected_choice(candidates));
    assert_eq!(verification["chosen"], 0, "equal scores: the earliest");
}

#[test]
fn groot_writes_the_chosen_tree_with_its_node_models() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tree.xml");
    let (_, out) = run_json(&["--task", "01", "--max-new-tokens", "300", "--groot", path.to_str().unwrap()]);
    let written = std::fs::read_to_string(&path).unwrap();
    let xml = out["xml"].as_str().expect("a constrained answer has a tree");
    assert_eq!(written, bt_core::groot::to_groot(xml, &bt_core::Registry::pal_v1()).unwrap());
    assert!(written.contains("BTCPP_format=\"4\"") && written.contains("<TreeNodesModel>"), "{written}");
}

#[test]
fn one_greedy_sample_without_repair_is_one_candidate() {
    let (_, out) = run_json(&["--task", "01", "--prompt", "zs", "--max-new-tokens", "80", "--no-constrain"]);
    let candidates = out["verification"]["candidates"].as_array().unwrap();
    assert_eq!(candidates.len(), 1);
    assert!(candidates[0]["seed"].is_null(), "one sample without a temperature is greedy");
    assert_eq!(out["constrained"], false);
}

fn fails_with(args: &[&str], needle: &str) {
    let model = tiny_model();
    let out = bt_gen().arg("--model").arg(model.path()).args(args).output().expect("run bt-gen");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(stderr.contains(needle), "{args:?}: {stderr}");
}

#[test]
fn bad_input_is_a_clear_error() {
    fails_with(&["--instruction", "x", "--actions", ""], "action list is empty");
    fails_with(&["--instruction", "x", "--actions", "NAVIGATE_TO,FLY"], "'FLY' is not in the primitive library");
    fails_with(
        &["--instruction", "x", "--actions", "GRASP", "--objects", "cup,the mug"],
        "object name \"the mug\" is invalid",
    );
    fails_with(&["--task", "no_such_task"], "known tasks: 00_turning_on_radio, 01_picking_up_trash");
    fails_with(&["--instruction", "x", "--actions", "GRASP", "--samples", "0"], "samples must be between 1 and");
    fails_with(
        &["--instruction", "x", "--actions", "GRASP", "--temperature", "-1"],
        "temperature must be 0 (greedy) or more",
    );
    let dir = tempfile::tempdir().unwrap();
    let broken = dir.path().join("broken.png");
    std::fs::write(&broken, b"\x89PNG\r\n\x1a\nnot really").unwrap();
    fails_with(&["--instruction", "x", "--actions", "GRASP", "--image", broken.to_str().unwrap()], "broken.png");
    let scene = dir.path().join("scene.json");
    std::fs::write(&scene, r#"{"problem": "(define"}"#).unwrap();
    fails_with(&["--instruction", "x", "--actions", "GRASP", "--scene", scene.to_str().unwrap()], "scene description");
    // The cause is printed once, not repeated by the error chain.
    let long = "pick up the apple ".repeat(2500);
    fails_with(&["--instruction", &long, "--actions", "GRASP"], "model's context is 8192");
    let out =
        bt_gen().arg("--model").arg(tiny_model().path()).args(["--instruction", &long, "--actions", "GRASP"]).output();
    let stderr = String::from_utf8_lossy(&out.expect("run bt-gen").stderr).into_owned();
    assert_eq!(stderr.matches("model's context is").count(), 1, "{stderr}");
    // An unreadable model names the file and the OS's reason once.
    let missing = tempfile::tempdir().unwrap();
    let out = bt_gen().arg("--model").arg(missing.path()).args(["--instruction", "x", "--actions", "GRASP"]).output();
    let out = out.expect("run bt-gen");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("config.json"), "{stderr}");
    assert_eq!(stderr.matches("No such file or directory").count(), 1, "{stderr}");
    if !cfg!(feature = "wgpu") {
        fails_with(&["--instruction", "x", "--actions", "GRASP", "--device", "wgpu"], "rebuild with `--features wgpu`");
    }
}

#[test]
fn batch_mode_answers_every_line_once_in_order_and_resumes() {
    let model = tiny_model();
    let dir = tempfile::tempdir().unwrap();
    let prompts = dir.path().join("prompts.jsonl");
    let lines = [
        r#"{"id": "a", "subset": "decorator", "student_prompt": "Instruction: pick the cup.\nAllowed Actions: [NAVIGATE_TO(obj), GRASP(obj)]\nAllowed Conditions: [IS_VISIBLE]\n"}"#,
        r#"{"id": 7, "instruction": "open the door", "actions": ["NAVIGATE_TO", "OPEN"], "objects": ["door"]}"#,
        r#"{"id": "lexical", "instruction": "grab the cup", "student_prompt": "Instruction: grab the cup\nAllowed Actions: [GRAB(obj), PLACE_ON_TOP(obj, surface)]\n"}"#,
        r#"{"id": "task", "task": "01", "prompting": "zs"}"#,
    ];
    std::fs::write(&prompts, lines.join("\n") + "\n").unwrap();
    let out = dir.path().join("answers.jsonl");
    let run = || {
        bt_gen()
            .arg("--model")
            .arg(model.path())
            .arg("--jsonl")
            .arg(&prompts)
            .arg("--out")
            .arg(&out)
            .args(["--max-new-tokens", "24"])
            .output()
            .expect("run bt-gen")
    };
    let first = run();
    assert_eq!(first.status.code(), Some(0), "{}", String::from_utf8_lossy(&first.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    let answers: Vec<Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let ids: Vec<&str> = answers.iter().map(|a| a["id"].as_str().unwrap()).collect();
    assert_eq!(ids, ["a", "7", "lexical", "task"]);
    for a in &answers {
        assert!(a["output"].is_string() && a["seconds"].as_f64().unwrap() > 0.0, "{a}");
        assert!(a["candidate"]["tokens"].as_u64().unwrap() > 0, "{a}");
    }
    // Every list is constrained: library primitives, and a synonym list by its own signatures.
    let constrained: Vec<bool> = answers.iter().map(|a| a["candidate"]["constrained"].as_bool().unwrap()).collect();
    assert_eq!(constrained, [true, true, true, true]);

    // A run killed while writing leaves half a line: it is dropped and that request redone;
    // complete lines are kept byte for byte and not redone.
    let kept: String = text.lines().take(2).map(|l| format!("{l}\n")).collect();
    std::fs::write(&out, format!("{kept}{{\"id\": \"lexical\", \"outp")).unwrap();
    let second = run();
    assert_eq!(second.status.code(), Some(0), "{}", String::from_utf8_lossy(&second.stderr));
    let resumed = std::fs::read_to_string(&out).unwrap();
    assert!(resumed.starts_with(&kept));
    let ids: Vec<String> =
        resumed.lines().map(|l| serde_json::from_str::<Value>(l).unwrap()["id"].as_str().unwrap().to_owned()).collect();
    assert_eq!(ids, ["a", "7", "lexical", "task"]);
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(stderr.contains("2 already answered") && stderr.contains("unfinished last line"), "{stderr}");

    // Bad lines stop the run before the model loads, naming the line.
    std::fs::write(&prompts, format!("{}\n{}\n", lines[0], lines[0])).unwrap();
    fails_with(
        &["--jsonl", prompts.to_str().unwrap(), "--out", dir.path().join("x.jsonl").to_str().unwrap()],
        "prompts.jsonl:2: the id \"a\" appears twice",
    );
    std::fs::write(&prompts, "{\"id\": 1, \"instruction\": \"x\"}\n").unwrap();
    fails_with(
        &["--jsonl", prompts.to_str().unwrap(), "--out", dir.path().join("x.jsonl").to_str().unwrap()],
        "prompts.jsonl:1: a line with `instruction` needs `actions`",
    );
}
