//! The real `bt-data` binary killed with SIGKILL at random points and resumed: no record lost,
//! none duplicated, the API key nowhere in outputs; then augment, split and stats on the result.

use dataset_teacher::build::store::committed;
use dataset_teacher::corpus::CorpusRecord;
use dataset_teacher::records::EpisodeRecord;
use dataset_teacher::rlds::synth::DEFAULT_INSTRUCTIONS;
use dataset_teacher::teacher::mock::{MockOptions, MockServer, MockTeacher};
use rand::{Rng, SeedableRng};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_bt-data");
const SECRET: &str = "sk-test-never-print-me-4242";
const EPISODES: usize = 40;

/// A small corpus for the built-in synthetic instructions.
fn corpus() -> Vec<CorpusRecord> {
    DEFAULT_INSTRUCTIONS
        .iter()
        .enumerate()
        .map(|(i, instruction)| {
            let obj = format!("object_{i}");
            CorpusRecord {
                split: "train".into(),
                dataset: "synthetic_tabletop_0.1.0".into(),
                episode: format!("episode_{i:03}"),
                instruction: (*instruction).into(),
                student_prompt: format!("Instruction: {instruction}\nAllowed Actions: [NAVIGATE_TO(obj), GRASP(obj)]\n"),
                scene_analysis: format!("scene_analysis:\n  target: \"{obj}\"\n  destination: \"\"\n  expanded_instruction: \"{instruction}\"\n  scene_context: \"On the table.\"\n  expected_sequence: \"Go and pick it.\""),
                architect_xml: format!("<root main_tree_to_execute=\"MainTree\">\n  <BehaviorTree ID=\"MainTree\">\n    <Sequence>\n      <!-- Navigate to {obj} -->\n      <Action ID=\"NAVIGATE_TO\" obj=\"{obj}\"/>\n      <!-- Grasp {obj} -->\n      <Action ID=\"GRASP\" obj=\"{obj}\"/>\n    </Sequence>\n  </BehaviorTree>\n</root>"),
                conformance_xml: String::new(),
            }
        })
        .collect()
}

fn bt_data(args: &[&str]) -> std::process::Output {
    Command::new(BIN).args(args).env("OPENAI_API_KEY", SECRET).output().unwrap()
}

fn files_containing(dir: &Path, needle: &str, found: &mut Vec<String>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() && !path.is_symlink() {
            files_containing(&path, needle, found);
        } else if path.is_file() && String::from_utf8_lossy(&std::fs::read(&path).unwrap()).contains(needle) {
            found.push(path.display().to_string());
        }
    }
}

#[test]
fn sigkill_at_random_points_then_resume_loses_and_duplicates_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (rlds, out) = (dir.path().join("rlds"), dir.path().join("out"));
    let synth =
        bt_data(&["synth-rlds", "--out", rlds.to_str().unwrap(), "--episodes", &EPISODES.to_string(), "--seed", "3"]);
    assert!(synth.status.success(), "{}", String::from_utf8_lossy(&synth.stderr));

    let options =
        MockOptions { latency: Duration::from_millis(15), fault_rate: 0.1, seed: 9, stall: Duration::from_millis(600) };
    let mock = MockServer::start("127.0.0.1:0", MockTeacher::new(corpus(), options)).unwrap();
    let url = mock.base_url();
    let build_args = |resume: bool| {
        let mut args =
            vec!["build", "--rlds", rlds.to_str().unwrap(), "--teacher-url", &url, "--out", out.to_str().unwrap()];
        args.extend(["--concurrency", "4", "--quiet", "--timeout-s", "1.5", "--retry-base-sleep-s", "0.01"]);
        if resume {
            args.push("--resume");
        }
        args.into_iter().map(str::to_owned).collect::<Vec<_>>()
    };

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2026);
    let mut outputs = Vec::new();
    let mut kills = Vec::new();
    for attempt in 0..5 {
        let mut child = Command::new(BIN)
            .args(build_args(attempt > 0))
            .env("OPENAI_API_KEY", SECRET)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let after = Duration::from_millis(rng.random_range(300..3500));
        std::thread::sleep(after);
        child.kill().unwrap(); // SIGKILL on Unix
        let output = child.wait_with_output().unwrap();
        let committed_now = committed::<EpisodeRecord>(&out, "episodes").map(|r| r.len()).unwrap_or(0);
        kills.push((after.as_millis(), committed_now));
        outputs.push(output);
    }
    let started = Instant::now();
    let mut finals = 0;
    let last = loop {
        let output = Command::new(BIN).args(build_args(true)).env("OPENAI_API_KEY", SECRET).output().unwrap();
        finals += 1;
        let done = committed::<EpisodeRecord>(&out, "episodes").unwrap().len();
        // Status 1: episodes failed for good in this run (logged; the next resume retries them).
        let expected = if done == EPISODES { 0 } else { 1 };
        assert_eq!(output.status.code(), Some(expected), "{}", String::from_utf8_lossy(&output.stderr));
        if done == EPISODES || finals == 5 {
            break output;
        }
        outputs.push(output);
    };
    eprintln!(
        "kills at (ms, records committed): {kills:?}; final runs {finals} in {:.2} s",
        started.elapsed().as_secs_f64()
    );
    eprintln!("{}", String::from_utf8_lossy(&last.stdout));

    // A corrupt manifest line mid-file: only its record is redone.
    let manifest = out.join("episodes.manifest.jsonl");
    let text = std::fs::read_to_string(&manifest).unwrap();
    let corrupted: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| if i == 4 { l.replace("\"end\"", "\"e#d\"") } else { l.into() })
        .collect();
    std::fs::write(&manifest, corrupted.join("\n") + "\n").unwrap();
    let repaired = Command::new(BIN).args(build_args(true)).env("OPENAI_API_KEY", SECRET).output().unwrap();
    let report = String::from_utf8_lossy(&repaired.stdout).into_owned();
    assert!(report.contains("corrupt manifest line(s) 5 removed"), "{report}");
    assert!(report.contains("records: 1 new, 39 from earlier runs; 0 failed"), "{report}");
    outputs.push(repaired);

    let records: Vec<EpisodeRecord> = committed(&out, "episodes").unwrap();
    let mut keys: Vec<&str> = records.iter().map(|r| r.key.as_str()).collect();
    keys.sort_unstable();
    keys.dedup();
    assert_eq!((records.len(), keys.len()), (EPISODES, EPISODES), "every episode once");
    let expected: Vec<String> = (0..EPISODES).map(|i| format!("synthetic_tabletop_0.1.0/episode_{i:03}")).collect();
    assert_eq!(keys, expected.iter().map(String::as_str).collect::<Vec<_>>());
    let lines = std::fs::read_to_string(out.join("episodes.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), EPISODES + 1, "no stray lines but the redone record's first copy");
    let corpus = corpus();
    for record in &records {
        let recorded = corpus.iter().find(|c| c.instruction == record.instruction).unwrap();
        assert_eq!(
            (&record.scene_analysis, &record.conformance_xml),
            (&recorded.scene_analysis, &recorded.architect_xml)
        );
    }

    for (args, expect) in [
        (vec!["augment", "--out", out.to_str().unwrap()], "lexical episodes_lexical: 40 records, 20 transformed"),
        (vec!["split", "--out", out.to_str().unwrap()], "train 40"),
        (vec!["stats", out.to_str().unwrap()], "records: 40 (40 base + 0 augmented)"),
    ] {
        let output = bt_data(&args);
        let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
        assert!(
            output.status.success() && stdout.contains(expect),
            "{args:?}: {stdout}{}",
            String::from_utf8_lossy(&output.stderr)
        );
        outputs.push(output);
    }
    let training = std::fs::read_to_string(out.join("dataset/train/train_e2e.jsonl")).unwrap();
    assert_eq!(training.lines().count(), EPISODES);
    assert!(out.join("dataset/train/images/synthetic_tabletop_0.1.0/episode_000/frame0.jpg").is_file());

    let mut leaked = Vec::new();
    files_containing(&out, SECRET, &mut leaked);
    assert!(leaked.is_empty(), "the key is in {leaked:?}");
    for output in outputs.iter().chain([&last]) {
        assert!(
            !String::from_utf8_lossy(&output.stdout).contains(SECRET)
                && !String::from_utf8_lossy(&output.stderr).contains(SECRET)
        );
    }
}

#[test]
fn bad_arguments_and_missing_inputs_fail_with_a_message() {
    let output = bt_data(&[
        "build",
        "--rlds",
        "/nonexistent/rlds",
        "--teacher-url",
        "http://127.0.0.1:9/v1",
        "--out",
        "/nonexistent/out",
        "--shard",
        "3/2",
    ]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("the index must be below the count"));
    let dir = tempfile::tempdir().unwrap();
    let output = bt_data(&[
        "build",
        "--rlds",
        dir.path().to_str().unwrap(),
        "--teacher-url",
        "http://127.0.0.1:9/v1",
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.starts_with("bt-data: no TFDS dataset"), "{stderr}");
}
