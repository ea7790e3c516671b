//! The reference loader against the recorded runs of `data/reference/b1k_calibration.jsonl`: a run
//! recorded with `ticks == 0` and no `error` is exactly a tree the authors' executor could not
//! parse (docs/simulator.md, "Executor"), so it must be exactly a tree [`load_text`] rejects in Reference mode.

use super::*;
use serde_json::Value;

struct AllSucceed;

impl Leaves for AllSucceed {
    fn action(&mut self, _: &LeafCall<'_>) -> Status {
        Status::Success
    }

    fn condition(&mut self, _: &LeafCall<'_>) -> Status {
        Status::Success
    }
}

#[test]
fn reference_load_failures_are_exactly_the_recorded_zero_tick_runs() {
    let path = std::env::var("MMBT_B1K_CALIBRATION").unwrap_or_else(|_| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/reference/b1k_calibration.jsonl").to_owned()
    });
    let Ok(text) = std::fs::read_to_string(&path) else {
        eprintln!("SKIPPED: {path} is absent; the reference loader was not checked against the recorded runs");
        return;
    };
    let (mut checked, mut rejected, mut no_result) = (0, 0, 0);
    let mut mismatches = Vec::new();
    for (line_no, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let record: Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("line {}: {e}", line_no + 1));
        let name = ["task", "model_dir", "experiment"]
            .map(|k| {
                record
                    .get(k)
                    .map_or_else(|| "?".to_owned(), |v| v.as_str().map_or_else(|| v.to_string(), str::to_owned))
            })
            .join("/");
        let Some(result) = record.get("result").filter(|r| !r.is_null()) else {
            no_result += 1;
            continue;
        };
        let xml = record.get("bt_xml").and_then(Value::as_str).unwrap_or_default();
        let ticks = result.get("ticks").and_then(Value::as_u64);
        let crashed = result.get("error").is_some_and(|e| !e.is_null());
        let bt_success = result.get("bt_success").and_then(Value::as_bool) == Some(true);
        let recorded_load_failure = ticks == Some(0) && !crashed;
        let run = run_text(xml, &ExecOptions::new(ExecMode::Reference), &mut AllSucceed);
        checked += 1;
        if let Some(error) = run.load_error() {
            rejected += 1;
            eprintln!("{name}: rejected: {error}");
        }
        let ours = run.load_error().is_some();
        if ours != recorded_load_failure {
            mismatches.push(format!("{name}: recorded ticks {ticks:?}, ours {:?}", run.outcome));
        }
        if !ours {
            assert_eq!(run.ticks, 1, "{name}: a tree of synchronous leaves completes in one tick");
            assert!(run.bt_success(), "{name}: all-SUCCESS leaves must make a loaded tree succeed");
        }
        if bt_success {
            assert!(!ours, "{name}: recorded bt_success but rejected");
        }
    }
    eprintln!("calibration: {checked} runs checked, {rejected} rejected, {no_result} without a result");
    assert!(mismatches.is_empty(), "{} mismatches:\n{}", mismatches.len(), mismatches.join("\n"));
    assert!(checked > 0);
}
