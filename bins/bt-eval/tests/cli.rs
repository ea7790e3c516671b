//! End-to-end tests of the `bt-eval` binary: `bench` with no arguments (the README's main
//! command), `offline` and `sim` on the examples in `data/examples/eval/` (with hand-computed
//! numbers and their bad lines), `sim` on the reference calibration runs when
//! `data/reference/` is present, the three output formats and the figures, and a sharded bench
//! merged back (the same bytes as the whole run).

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn example(name: &str) -> String {
    root().join("data/examples/eval").join(name).to_string_lossy().into_owned()
}

fn bt_eval(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bt-eval")).args(args).current_dir(root()).output().expect("bt-eval runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn json(out: &Output) -> Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(&out.stdout)))
}

/// The row of table `title` whose `column` is `value`.
fn row<'a>(doc: &'a Value, title: &str, column: &str, value: &str) -> &'a Value {
    let table = doc["tables"].as_array().expect("tables").iter().find(|t| t["title"] == title).expect(title);
    table["rows"].as_array().expect("rows").iter().find(|r| r[column] == value).expect(value)
}

fn ratio(v: &Value) -> (u64, u64) {
    (v["count"].as_u64().expect("count"), v["total"].as_u64().expect("total"))
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bt-eval-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn bench_with_no_arguments_solves_every_task() {
    let start = std::time::Instant::now();
    let out = bt_eval(&["bench"]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", text(&out.stderr));
    for prompting in ["cot", "zero-shot"] {
        let line = format!(
            "| symbolic | {prompting} | 15 | 45 | 100.0 % (45/45) | 100.0 % (15/15) | 100.0 % (15/15) | 100.0 % (15/15) | 1.000 ± 0.000 |"
        );
        assert!(stdout.contains(&line), "{line}\n{stdout}");
    }
    assert!(stdout.contains("### SR and Pass@k by difficulty class"), "{stdout}");
    // The paper's Table II classes: easy 7, medium 5, hard 3 tasks.
    for (class, n) in [("easy", 7), ("medium", 5), ("hard", 3)] {
        let line =
            format!("| symbolic | cot | {class} | {n} | 100.0 % ({n}/{n}) | 100.0 % ({n}/{n}) | 100.0 % ({n}/{n}) |");
        assert!(stdout.contains(&line), "{line}\n{stdout}");
    }
    assert!(stdout.contains("| 14_carrying_in_groceries | hard | ✓✓✓ | ✓✓✓ |"), "{stdout}");
    assert!(!stdout.contains("recorded"), "{stdout}");
    assert!(text(&out.stderr).contains("90 attempt(s) run"), "{}", text(&out.stderr));
    // Deterministic: the same bytes again.
    assert_eq!(bt_eval(&["bench"]).stdout, out.stdout);
    assert!(start.elapsed().as_secs() < 30, "bench took {:?}", start.elapsed());
}

#[test]
fn bench_formats_and_the_random_planner() {
    let out = bt_eval(&["bench", "--format", "json", "--attempts", "1"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let doc = json(&out);
    assert_eq!((doc["command"].as_str(), doc["scored"].as_u64()), (Some("bench"), Some(30)));
    let main = row(&doc, "Simulation: BT-valid, SR and Pass@k per model × prompting", "prompting", "cot");
    assert_eq!(ratio(&main["SR (first attempt)"]), (15, 15));
    assert_eq!(main["Pass@3 (unbiased estimator)"], Value::Null); // 1 attempt < k = 3
    assert_eq!(doc["episodes"].as_array().map(Vec::len), Some(30));

    let out = bt_eval(&["bench", "--format", "csv", "-q"]);
    let csv = text(&out.stdout);
    assert!(csv.starts_with("# Simulation: BT-valid, SR and Pass@k per model × prompting\n"), "{csv}");
    assert!(
        csv.contains("\nsymbolic,cot,15,45,1.0000,45,45,1.0000,15,15,1.0000,15,15,1.0000,15,15,1.0000,0.0000,15\n"),
        "{csv}"
    );
    assert!(text(&out.stderr).is_empty(), "--quiet: {}", text(&out.stderr));

    let random = |seed: &str| bt_eval(&["bench", "--planner", "random", "--seed", seed, "--format", "json", "-q"]);
    let (a, b, c) = (random("7"), random("7"), random("8"));
    assert_eq!(a.status.code(), Some(0), "{}", text(&a.stderr));
    assert_eq!(a.stdout, b.stdout, "seeded: the same trees");
    assert_ne!(json(&a)["episodes"], json(&c)["episodes"]);
    let doc = json(&a);
    assert_eq!(doc["planner"], "random");
    let sr = ratio(
        &row(&doc, "Simulation: BT-valid, SR and Pass@k per model × prompting", "prompting", "cot")["SR (first attempt)"],
    );
    assert!(sr.0 < 15 && sr.1 == 15, "{sr:?}");
}

#[test]
fn offline_on_the_examples() {
    let (pred, gold) = (example("pred.jsonl"), example("gold.jsonl"));
    let out = bt_eval(&["offline", "--pred", &pred, "--gold", &gold]);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    // Lines were skipped: exit 1, the tables still printed.
    assert_eq!(out.status.code(), Some(1), "{stdout}{stderr}");
    // By hand: 4 scored samples. ep1 (raw text, RELEASE missing: J 3/4), ep2 (PULL_OPEN: XML-valid,
    // not BT-CPP valid), ep3 (identical: J 1), ep4 (broken XML).
    // ep2's PULL_OPEN is no PAL node: invalid for mmbt, valid in the reference's reading (J 1/3).
    // Reference-valid Jaccard: (3/4 + 1/3 + 1) / 3 = 0.694, population std 0.275.
    assert!(
        stdout.contains(
            "| all | 4 | 75.0 % (3/4) | 50.0 % (2/4) | 75.0 % (3/4) | 75.0 % (3/4) | 100.0 % (2/2) | 100.0 % (3/3) \
             | 0.875 ± 0.125 | 0.694 ± 0.275 | 0.438 ± 0.446 | 14.19 ± 4.02 |"
        ),
        "{stdout}"
    );
    assert!(
        stdout.contains("| linear | 2 | 100.0 % (2/2) | 50.0 % (1/2) | 100.0 % (2/2) | 100.0 % (2/2) |"),
        "{stdout}"
    );
    assert!(
        stdout.contains("| decorator | 2 | 50.0 % (1/2) | 50.0 % (1/2) | 50.0 % (1/2) | 50.0 % (1/2) |"),
        "{stdout}"
    );
    // The five distinct references scored against themselves: every column at its ceiling.
    assert!(
        stdout.contains(
            "| gold as prediction | 5 | 100.0 % (5/5) | 100.0 % (5/5) | 100.0 % (5/5) | 100.0 % (5/5) | 100.0 % (5/5) \
             | 100.0 % (5/5) | 1.000 ± 0.000 | 1.000 ± 0.000 | 1.000 ± 0.000 | – |"
        ),
        "{stdout}"
    );
    assert!(stdout.contains("3/4 of all samples (linear 2/2, decorator 1/2)"), "{stdout}");
    for expected in [
        "gold.jsonl:6: duplicate id `ep1_pick_cup` (first on line 1); skipped",
        "pred.jsonl:6: duplicate id `ep3_apple_retry` (first on line 3); skipped",
        "pred.jsonl:7: malformed JSON",
        "pred.jsonl:5: id `ep9_not_in_gold` has no reference in",
        "gold.jsonl:5: id `ep5_no_prediction` has no prediction in",
        "4 sample(s) scored, 5 input line(s) skipped",
    ] {
        assert!(stderr.contains(expected), "{expected}\n{stderr}");
    }

    let out = bt_eval(&["offline", "--pred", &pred, "--gold", &gold, "--format", "json", "--missing", "invalid", "-q"]);
    let doc = json(&out);
    let all = row(&doc, "Offline structural metrics", "subset", "all");
    assert_eq!(all["n"], 5);
    assert_eq!(ratio(&all["BT-CPP valid (mmbt)"]), (2, 5));
    assert_eq!(ratio(&all["BT-CPP valid (reference)"]), (3, 5));
    let jaccard_valid = &all["action Jaccard, BT-CPP-valid (mmbt) only"];
    assert_eq!((jaccard_valid["mean"].as_f64(), jaccard_valid["n"].as_u64()), (Some(0.875), Some(2)));
    let jaccard_all = &all["action Jaccard, all outputs (invalid = 0)"];
    assert_eq!((jaccard_all["mean"].as_f64(), jaccard_all["n"].as_u64()), (Some(0.35), Some(5)));
    assert_eq!(doc["skipped"].as_array().map(Vec::len), Some(4));
    let samples = doc["samples"].as_array().expect("samples");
    let ep2 = samples.iter().find(|s| s["id"] == "ep2_open_drawer").expect("ep2");
    assert_eq!((ep2["xml_valid"].as_bool(), ep2["btcpp_valid"].as_bool()), (Some(true), Some(false)));
    assert_eq!(ep2["btcpp_valid_reference"].as_bool(), Some(true));
    assert!(text(&out.stderr).contains("4 input line(s) skipped"), "{}", text(&out.stderr));
}

#[test]
fn offline_help_documents_the_formats() {
    let out = bt_eval(&["offline", "--help"]);
    let help = text(&out.stdout);
    assert!(help.contains("GOLD lines") && help.contains("PRED lines") && help.contains("vlm_output"), "{help}");
    assert!(help.contains("--tags") && help.contains("--missing"), "{help}");
}

#[test]
fn sim_on_the_examples() {
    let out = bt_eval(&["sim", "--pred", &example("sim.jsonl")]);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert_eq!(out.status.code(), Some(1), "{stdout}{stderr}");
    // cot: radio attempt 1 succeeds, attempt 2 (TURN_ON) does not; water (raw text) succeeds.
    assert!(
        stdout.contains("| demo | cot | 2 | 3 | 66.7 % (2/3) | 100.0 % (2/2) | 100.0 % (2/2) | 100.0 % (2/2) | – |"),
        "{stdout}"
    );
    assert!(
        stdout.contains("| demo | zero-shot | 2 | 2 | 0.0 % (0/2) | 0.0 % (0/2) | 0.0 % (0/2) | 0.0 % (0/2) | – |"),
        "{stdout}"
    );
    assert!(stdout.contains("| 00_turning_on_radio | easy | ✓✗ | ✗ |"), "{stdout}");
    // Table II: 00 is easy, 17 medium.
    assert!(stdout.contains("| demo | cot | easy | 1 | 100.0 % (1/1) | 100.0 % (1/1) | 100.0 % (1/1) |"), "{stdout}");
    assert!(stdout.contains("| demo | cot | medium | 1 | 100.0 % (1/1) |"), "{stdout}");
    // The tracker's classes on request.
    let out = bt_eval(&["sim", "--pred", &example("sim.jsonl"), "--difficulty", "tracker", "-q"]);
    let stdout = text(&out.stdout);
    assert!(stdout.contains("| 00_turning_on_radio | low | ✓✗ | ✗ |"), "{stdout}");
    assert!(stdout.contains("| demo | cot | low | 2 | 100.0 % (2/2) |"), "{stdout}");
    for expected in [
        "sim.jsonl:6: attempt 1 of demo / cot / 17_bringing_water is given twice (first on line 4); skipped",
        "sim.jsonl:7: unknown task `99_making_tea`",
        "sim.jsonl:8: no `attempt`",
        "sim.jsonl:9: malformed JSON",
        "5 attempt(s) scored, 4 input line(s) skipped",
    ] {
        assert!(stderr.contains(expected), "{expected}\n{stderr}");
    }
    let out = bt_eval(&["sim", "--pred", "/nonexistent/runs.jsonl"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("reading /nonexistent/runs.jsonl"), "{}", text(&out.stderr));
}

#[test]
fn sim_reproduces_the_calibration_runs() {
    let path = root().join("data/reference/b1k_calibration.jsonl");
    if !path.exists() {
        eprintln!("SKIPPED: {} is absent; the calibration runs were not scored", path.display());
        return;
    }
    let out = bt_eval(&["sim", "--pred", &path.to_string_lossy(), "--format", "json", "-q"]);
    assert_eq!(out.status.code(), Some(1), "task 11 is not in the suite: 2 lines skipped");
    let doc = json(&out);
    assert_eq!((doc["scored"].as_u64(), doc["skipped"].as_array().map(Vec::len)), (Some(103), Some(2)));
    let title = "mmbt beside the recorded outcomes of the same trees";
    let expect = [
        ("adapter", (13, 15), (13, 15), (14, 15)),
        ("gpt5", (15, 15), (15, 15), (15, 15)),
        ("smolvlm2", (0, 15), (0, 15), (0, 15)),
    ];
    for (model, sr, sr_recorded, pass) in expect {
        let r = row(&doc, title, "model", model);
        assert_eq!(ratio(&r["SR (mmbt)"]), sr, "{model}");
        assert_eq!(ratio(&r["SR (recorded)"]), sr_recorded, "{model}");
        assert_eq!(ratio(&r["Pass@3 (mmbt)"]), pass, "{model}");
    }
    let qwen = row(&doc, title, "model", "qwen25");
    assert_eq!((ratio(&qwen["SR (mmbt)"]), ratio(&qwen["SR (recorded)"])), ((11, 15), (10, 15)));
    let same: u64 = doc["tables"]
        .as_array()
        .and_then(|ts| ts.iter().find(|t| t["title"] == title))
        .and_then(|t| t["rows"].as_array())
        .map(|rows| rows.iter().map(|r| ratio(&r["same success"]).0).sum())
        .unwrap_or(0);
    assert_eq!(same, 101, "the two recorded OmniGibson runs disagree on physics noise (docs/results.md)");
}

#[test]
fn offline_ceilings_on_the_paper_test_split() {
    let path = root().join("data/reference/paper_splits.jsonl");
    if !path.exists() {
        eprintln!("SKIPPED: {} is absent; the gold ceilings were not measured", path.display());
        return;
    }
    // The 228 test references (Table I's), as their own predictions.
    let dir = temp_dir("ceilings");
    std::fs::create_dir_all(&dir).expect("temp dir");
    let gold: Vec<String> = std::fs::read_to_string(&path)
        .expect("read")
        .lines()
        .enumerate()
        .filter_map(|(i, line)| {
            let r: Value = serde_json::from_str(line).expect("JSON");
            (r["split"] == "test")
                .then(|| serde_json::json!({"id": i, "xml": r["xml"], "subset": r["subset"]}).to_string())
        })
        .collect();
    let file = dir.join("gold.jsonl");
    std::fs::write(&file, gold.join("\n")).expect("write");
    let file = file.to_string_lossy();
    let out = bt_eval(&["offline", "--gold", &file, "--pred", &file, "--format", "json", "-q"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let doc = json(&out);
    let ceiling = row(&doc, "Offline structural metrics", "subset", "gold as prediction");
    assert_eq!(ceiling["n"], 228);
    // 85 of the test trees use lexical synonyms (GRAB, MOVE_TO) that BT.CPP with the PAL library
    // rejects; the reference's shape check accepts all 228.
    assert_eq!(ratio(&ceiling["BT-CPP valid (mmbt)"]), (143, 228));
    assert_eq!(ratio(&ceiling["BT-CPP valid (reference)"]), (228, 228));
    assert_eq!(ratio(&ceiling["structural compliance"]), (228, 228));
    assert_eq!(
        ratio(&row(&doc, "Offline structural metrics", "subset", "linear")["structural compliance"]),
        (152, 152)
    );
    assert_eq!(
        ratio(&row(&doc, "Offline structural metrics", "subset", "decorator")["structural compliance"]),
        (76, 76)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn figures_are_written() {
    let dir = temp_dir("plots");
    let out = bt_eval(&["bench", "--attempts", "1", "-q", "--plot", &dir.to_string_lossy()]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let off = dir.join("offline");
    let out = bt_eval(&[
        "offline",
        "--pred",
        &example("pred.jsonl"),
        "--gold",
        &example("gold.jsonl"),
        "-q",
        "--plot",
        &off.to_string_lossy(),
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    for file in [dir.join("sr"), dir.join("tasks"), off.join("offline")] {
        let png = std::fs::read(file.with_extension("png")).expect("png written");
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000, "{}", file.display());
        let svg = std::fs::read_to_string(file.with_extension("svg")).expect("svg written");
        assert!(svg.starts_with("<svg") && svg.contains("<text"), "{}", file.display());
    }
    let svg = std::fs::read_to_string(dir.join("tasks.svg")).expect("svg");
    assert!(svg.contains("19_outfit_a_basic_toolbox (medium)") && svg.contains("1/1"), "the heatmap has labels");
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(feature = "vlm")]
#[path = "../../bt-gen/tests/common/tiny_model.rs"]
mod tiny_model;

#[cfg(feature = "vlm")]
#[test]
fn bench_with_a_model_planner() {
    let dir = tiny_model::tiny_model();
    let model = dir.path().to_str().expect("utf-8 path");
    let args = ["bench", "--planner", "vlm", "--model", model, "--max-new-tokens", "300", "--format", "json", "-q"];
    let out = bt_eval(&[&args[..], &["--tasks", "00,turning_on_radio,01", "--attempts", "2"]].concat());
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let doc = json(&out);
    assert_eq!(doc["planner"], "vlm");
    assert_eq!(doc["scored"], 8, "2 tasks (00 named twice) × 2 prompts × 2 attempts");
    for e in doc["episodes"].as_array().expect("episodes") {
        assert!(e["model"].as_str().expect("model").ends_with("-vlm (constrained)"), "{e}");
        assert_eq!(e["bt_valid"], true, "constrained trees load: {e}");
        assert!(e["time"].as_f64().expect("timed") > 0.0);
    }
    let out = bt_eval(&[&args[..], &["--tasks", "05", "--attempts", "1", "--no-constrain"]].concat());
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let doc = json(&out);
    assert_eq!(doc["scored"], 2);
    assert!(doc["episodes"][0]["model"].as_str().expect("model").ends_with("(unconstrained)"));

    // Greedy attempts answer alike: the first attempt's answer and time stand for the others.
    let out = bt_eval(&[&args[..], &["--tasks", "05", "--attempts", "3", "--temperature", "0"]].concat());
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let doc = json(&out);
    assert_eq!(doc["scored"], 6);
    for prompting in ["cot", "zero-shot"] {
        let attempts: Vec<&Value> =
            doc["episodes"].as_array().expect("episodes").iter().filter(|e| e["prompting"] == prompting).collect();
        assert_eq!(attempts.len(), 3, "{prompting}");
        for e in &attempts[1..] {
            assert_eq!(
                (&e["time"], &e["bt_valid"], &e["failure"]),
                (&attempts[0]["time"], &attempts[0]["bt_valid"], &attempts[0]["failure"])
            );
        }
    }

    let out = Command::new(env!("CARGO_BIN_EXE_bt-eval"))
        .args(["bench", "--planner", "vlm"])
        .env_remove("MMBT_MODEL")
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("--planner vlm needs --model"), "{}", text(&out.stderr));
    let out = bt_eval(&[&args[..], &["--tasks", "nope"]].concat());
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("known tasks: 00_turning_on_radio"), "{}", text(&out.stderr));
}

#[cfg(not(feature = "vlm"))]
#[test]
fn the_model_planner_needs_the_feature() {
    let out = bt_eval(&["bench", "--planner", "vlm", "--model", "/nonexistent/model", "--tasks", "00"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = text(&out.stderr);
    assert!(stderr.contains("built without the model planner") && stderr.contains("--features vlm"), "{stderr}");
    assert!(out.stdout.is_empty());
    let help = text(&bt_eval(&["bench", "--help"]).stdout);
    assert!(help.contains("vlm") && help.contains("--features vlm"), "{help}");
}

/// Runs `bt-eval bench ARGS --shard i/n` for every shard into files, returning their paths.
fn shard_files(dir: &Path, args: &[&str], count: usize) -> Vec<String> {
    std::fs::create_dir_all(dir).expect("temp dir");
    (1..=count)
        .map(|i| {
            let spec = format!("{i}/{count}");
            let out = bt_eval(&[args, &["--shard", &spec, "--format", "json", "-q"]].concat());
            assert_eq!(out.status.code(), Some(0), "{spec}: {}", text(&out.stderr));
            let path = dir.join(format!("shard-{i}-of-{count}.json"));
            std::fs::write(&path, &out.stdout).expect("write shard");
            path.to_string_lossy().into_owned()
        })
        .collect()
}

#[test]
fn shards_merge_into_the_unsharded_run() {
    let dir = temp_dir("shards");
    for (name, args) in [("symbolic", vec!["bench"]), ("random", vec!["bench", "--planner", "random", "--seed", "5"])] {
        let files = shard_files(&dir.join(name), &args, 3);
        // Each shard runs its own third of the 90 units.
        let sizes: Vec<usize> = files
            .iter()
            .map(|f| {
                let doc: Value = serde_json::from_str(&std::fs::read_to_string(f).expect("read")).expect("JSON");
                doc["episodes"].as_array().map_or(0, Vec::len)
            })
            .collect();
        assert_eq!(sizes, [30, 30, 30], "{name}");
        // In any order.
        let given = [files[2].as_str(), files[0].as_str(), files[1].as_str()];
        for format in ["json", "markdown", "csv"] {
            let whole = bt_eval(&[&args[..], &["--format", format, "-q"]].concat());
            let merged = bt_eval(&[&["merge"][..], &given, &["--format", format, "-q"]].concat());
            assert_eq!(merged.status.code(), Some(0), "{name} {format}: {}", text(&merged.stderr));
            assert!(
                merged.stdout == whole.stdout,
                "{name} {format}:\n{}\n---\n{}",
                text(&merged.stdout),
                text(&whole.stdout)
            );
        }
        // More shards than a task has units, and the whole run as shard 1/1, merge too.
        let seven = shard_files(&dir.join(format!("{name}-7")), &args, 7);
        let refs: Vec<&str> = seven.iter().map(String::as_str).collect();
        let merged = bt_eval(&[&["merge"][..], &refs, &["--format", "json", "-q"]].concat());
        assert_eq!(
            merged.stdout,
            bt_eval(&[&args[..], &["--format", "json", "-q"]].concat()).stdout,
            "{name} 7 shards"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_shards_are_refused() {
    for spec in ["0/3", "4/3", "1/0", "garbage", "1/x", "-1/3", ""] {
        let out = bt_eval(&["bench", &format!("--shard={spec}")]);
        assert_eq!(out.status.code(), Some(2), "{spec}");
        assert!(text(&out.stderr).contains("--shard"), "{spec}: {}", text(&out.stderr));
        assert!(out.stdout.is_empty(), "{spec}");
    }
    assert!(text(&bt_eval(&["bench", "--shard", "4/3"]).stderr).contains("numbered from 1 to the count"));

    let dir = temp_dir("bad-shards");
    let quick = ["bench", "--planner", "random", "--attempts", "1", "--tasks", "00,01"];
    let three = shard_files(&dir.join("three"), &quick, 3);
    let two = shard_files(&dir.join("two"), &quick, 2);
    let other_seed = shard_files(&dir.join("seed"), &[&quick[..], &["--seed", "9"]].concat(), 3);
    let symbolic = shard_files(&dir.join("symbolic"), &["bench", "--attempts", "1", "--tasks", "00,01"], 3);
    let merge = |files: &[&str]| {
        let out = bt_eval(&[&["merge", "-q"][..], files].concat());
        assert_eq!(out.status.code(), Some(2), "{files:?}: {}", text(&out.stdout));
        assert!(out.stdout.is_empty());
        text(&out.stderr)
    };
    let (a, b, c) = (three[0].as_str(), three[1].as_str(), three[2].as_str());
    assert!(merge(&[a, b, a, c]).contains("are both shard 1/3"));
    assert!(merge(&[a, c]).contains("shard(s) 2/3 of the run are missing"));
    assert!(merge(&[a, &two[1]]).contains("shards of one run have the same count"));
    assert!(merge(&[a, b, &other_seed[2]]).contains("are shards of different runs: `generation`"));
    assert!(merge(&[a, b, &symbolic[2]]).contains("are shards of different runs"));
    // A tampered shard: an episode dropped, or another task's.
    let mut doc: Value = serde_json::from_str(&std::fs::read_to_string(b).expect("read")).expect("JSON");
    let moved = doc["episodes"][0].clone();
    doc["episodes"].as_array_mut().expect("episodes").clear();
    let short = dir.join("short.json");
    std::fs::write(&short, doc.to_string()).expect("write");
    assert!(merge(&[a, &short.to_string_lossy(), c]).contains("has 1 work unit(s), the file 0 episode(s)"));
    let mut wrong = moved;
    wrong["task"] = Value::from("05_setting_mousetraps");
    doc["episodes"] = Value::Array(vec![wrong]);
    std::fs::write(&short, doc.to_string()).expect("write");
    assert!(merge(&[a, &short.to_string_lossy(), c]).contains("episode 1 is 05_setting_mousetraps"));
    // Not a bench document at all.
    let sim = dir.join("sim.json");
    std::fs::write(&sim, bt_eval(&["sim", "--pred", &example("sim.jsonl"), "--format", "json", "-q"]).stdout)
        .expect("write");
    assert!(merge(&[&sim.to_string_lossy()]).contains("is not the JSON output of `bt-eval bench --format json`"));
    assert!(merge(&["/nonexistent/shard.json"]).contains("reading /nonexistent/shard.json"));
    let _ = std::fs::remove_dir_all(&dir);
}
