//! End-to-end tests of the `bt-sim` binary on the embedded suite and a sample of recorded runs
//! (`tests/fixtures/calibration_sample.jsonl`: calibration records whose trees we replay, two
//! malformed lines, one hand-made failing tree).

use serde_json::Value;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name)
}

fn bt_sim(args: &[&str], stdin: Option<&str>) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_bt-sim"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("bt-sim starts");
    // bt-sim may exit (on an unknown task) before reading its input: a broken pipe is fine then.
    if let Err(e) = child.stdin.take().expect("stdin").write_all(stdin.unwrap_or("").as_bytes()) {
        assert_eq!(e.kind(), std::io::ErrorKind::BrokenPipe, "{e}");
    }
    child.wait_with_output().expect("bt-sim finishes")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The first successful record of `task` in the fixture, as (xml, record).
fn recorded_tree(task: &str) -> String {
    let sample = std::fs::read_to_string(fixture("calibration_sample.jsonl")).expect("fixture");
    sample
        .lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .find(|r| r["task"] == task && r["recorded_success"] == true)
        .and_then(|r| r["bt_xml"].as_str().map(str::to_owned))
        .expect("a successful record")
}

#[test]
fn run_a_recorded_good_tree() {
    let dir = std::env::temp_dir().join(format!("bt-sim-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("water.xml");
    std::fs::write(&file, recorded_tree("17_bringing_water")).expect("written");
    let file = file.to_str().expect("utf-8 path");

    let out = bt_sim(&["run", "--task", "bringing_water", "--bt", file, "--trace"], None);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", text(&out.stderr));
    assert!(stdout.contains("success:     true"), "{stdout}");
    assert!(stdout.contains("bt status:   SUCCESS"), "{stdout}");
    assert!(stdout.contains("first failure: none"), "{stdout}");
    assert!(stdout.contains("trace:") && stdout.contains("NAVIGATE_TO"), "{stdout}");

    let out = bt_sim(&["run", "--task", "17_bringing_water", "--bt", file, "--json"], None);
    let v: Value = serde_json::from_str(text(&out.stdout).trim()).expect("one JSON object");
    assert_eq!((v["success"].as_bool(), v["bt_status"].as_str()), (Some(true), Some("SUCCESS")));
    assert_eq!(v["task"], "17_bringing_water");
    assert!(v.get("trace").is_none());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_reads_stdin_and_reports_the_first_failure() {
    let xml = r#"<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>
        <Action ID="NAVIGATE_TO" obj="radio"/><Action ID="TOGGLE_ON" obj="stereo"/></Sequence></BehaviorTree></root>"#;
    let out = bt_sim(&["run", "--task", "00", "--bt", "-"], Some(xml));
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("success:     false"), "{stdout}");
    assert!(stdout.contains("first failure: TOGGLE_ON stereo: unknown object `stereo`"), "{stdout}");
    assert!(stdout.contains("  - #0 (toggled_on ?radio_receiver.n.01_1)"), "{stdout}");
    let out = bt_sim(&["run", "--task", "00", "--bt", "-", "--rules", "strict", "--json"], Some(xml));
    let v: Value = serde_json::from_str(text(&out.stdout).trim()).expect("JSON");
    assert_eq!(v["failure"]["action"], "TOGGLE_ON");
}

#[test]
fn batch_runs_every_good_line_and_flags_malformed_ones() {
    let path = fixture("calibration_sample.jsonl");
    let out = bt_sim(&["batch", "--jsonl", path.to_str().expect("utf-8")], None);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("line 3: not JSON"), "{stderr}");
    assert!(stderr.contains("line 5: unknown task `not_a_task`"), "{stderr}");
    let results: Vec<Value> = stdout.lines().map(|l| serde_json::from_str(l).expect("JSON line")).collect();
    assert_eq!(results.len(), 10);
    let (errors, runs): (Vec<&Value>, Vec<&Value>) = results.iter().partition(|r| r.get("error").is_some());
    assert_eq!(errors.iter().map(|e| e["line"].as_u64()).collect::<Vec<_>>(), vec![Some(3), Some(5)]);
    for r in &runs {
        assert_eq!(r["success"], r["recorded_success"], "{r}");
        assert!(r.get("bt_xml").is_none(), "{r}");
        assert!(r.get("prompting").is_some() || r.get("id").is_some(), "other fields are passed through: {r}");
        for key in ["bt_status", "satisfied", "unsatisfied", "ticks", "failure"] {
            assert!(r.get(key).is_some(), "{key} missing in {r}");
        }
    }
    let handmade = runs.iter().find(|r| r["id"] == "handmade-1").expect("passed through");
    assert_eq!(handmade["failure"]["action"], "TOGGLE_ON");
    assert_eq!(handmade["failure"]["obj"], "stereo");

    let good: String = std::fs::read_to_string(&path)
        .expect("fixture")
        .lines()
        .filter(|l| serde_json::from_str::<Value>(l).is_ok_and(|v| v["task"] != "not_a_task"))
        .map(|l| format!("{l}\n"))
        .collect();
    let out = bt_sim(&["batch", "--jsonl", "-", "--rules", "strict"], Some(&good));
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert_eq!(text(&out.stdout).lines().count(), 8);
}

#[test]
fn tasks_lists_the_suite() {
    let out = bt_sim(&["tasks"], None);
    assert_eq!(out.status.code(), Some(0));
    let stdout = text(&out.stdout);
    assert_eq!(stdout.lines().count(), 15);
    assert!(stdout.lines().next().is_some_and(|l| l.starts_with("00_turning_on_radio") && l.contains("low")));
    let out = bt_sim(&["tasks", "--json"], None);
    let rows: Vec<Value> = text(&out.stdout).lines().map(|l| serde_json::from_str(l).expect("JSON")).collect();
    assert_eq!(rows.len(), 15);
    assert_eq!(
        (rows[14]["id"].as_str(), rows[14]["difficulty"].as_str()),
        (Some("19_outfit_a_basic_toolbox"), Some("medium"))
    );
}

#[test]
fn unknown_task_is_an_error_with_suggestions() {
    let out = bt_sim(&["run", "--task", "loading_teh_car", "--bt", "-"], Some("<root/>"));
    assert_eq!(out.status.code(), Some(2));
    let stderr = text(&out.stderr);
    assert!(stderr.contains("unknown task `loading_teh_car`") && stderr.contains("13_loading_the_car"), "{stderr}");
}

#[test]
fn missing_tree_file_is_an_io_error() {
    let out = bt_sim(&["run", "--task", "00", "--bt", "/nonexistent/tree.xml"], None);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("/nonexistent/tree.xml"));
}

#[test]
fn plan_prints_a_tree_that_run_accepts() {
    let out = bt_sim(&["plan", "--task", "turning_on_radio"], None);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let xml = text(&out.stdout);
    assert!(xml.contains(r#"<Action ID="TOGGLE_ON" obj="radio_receiver.n.01_1"/>"#), "{xml}");
    assert!(text(&out.stderr).contains("replay: success true"));
    let out = bt_sim(&["run", "--task", "00", "--bt", "-", "--rules", "strict"], Some(&xml));
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stdout));
}
