//! Offline end to end: synthetic RLDS episodes with corpus instructions, through the mock
//! teacher replaying data/reference/teacher_corpus.jsonl, into records equal to the recorded ones.

use dataset_teacher::build::store::committed;
use dataset_teacher::build::{BuildConfig, BuildOptions, ShardSpec, build};
use dataset_teacher::corpus::{CorpusRecord, read_corpus};
use dataset_teacher::records::EpisodeRecord;
use dataset_teacher::rlds::synth::{SynthOptions, corpus_episodes, write_datasets};
use dataset_teacher::teacher::mock::{MockOptions, MockServer, MockTeacher};
use std::path::Path;
use std::time::Duration;

const CORPUS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/reference/teacher_corpus.jsonl");

fn corpus() -> Option<Vec<CorpusRecord>> {
    if !Path::new(CORPUS).exists() {
        eprintln!("skipped: {CORPUS} is absent");
        return None;
    }
    Some(read_corpus(Path::new(CORPUS)).unwrap())
}

/// A temporary directory with `episodes` synthetic episodes drawn from the corpus with `seed`
/// under `rlds/`, and the output directory `out/` to be.
struct Setup {
    dir: tempfile::TempDir,
    rlds: std::path::PathBuf,
    out: std::path::PathBuf,
}

fn setup(corpus: &[CorpusRecord], episodes: usize, seed: u64) -> Setup {
    let dir = tempfile::tempdir().unwrap();
    let (rlds, out) = (dir.path().join("rlds"), dir.path().join("out"));
    write_datasets(&rlds, &corpus_episodes(corpus, episodes, seed), &SynthOptions { seed, ..SynthOptions::default() })
        .unwrap();
    Setup { dir, rlds, out }
}

fn options(rlds: &Path, out: &Path, url: String, resume: bool) -> BuildOptions {
    let mut config = BuildConfig { concurrency: 8, ..BuildConfig::default() };
    config.teacher.base_url = url;
    config.teacher.timeout_s = 30.0;
    config.teacher.retry_base_sleep_s = 0.01;
    BuildOptions { rlds: rlds.into(), out: out.into(), shard: ShardSpec::ALL, resume, progress: false, config }
}

/// Every record equals the first corpus record with its instruction.
fn assert_recorded(records: &[EpisodeRecord], corpus: &[CorpusRecord]) {
    for record in records {
        let recorded = corpus.iter().find(|c| c.instruction == record.instruction).unwrap();
        assert_eq!(record.scene_analysis, recorded.scene_analysis, "{}", record.key);
        assert_eq!(record.conformance_xml, recorded.conformance_xml, "{}", record.key);
        assert_eq!(record.architect_xml, recorded.architect_xml, "{}", record.key);
        let listed = record.student_prompt.lines().nth(1).unwrap();
        let mut ids: Vec<&str> =
            listed.trim_start_matches("Allowed Actions: [").trim_end_matches(']').split(", ").collect();
        let mut recorded_ids: Vec<&str> = recorded
            .student_prompt
            .lines()
            .nth(1)
            .unwrap()
            .trim_start_matches("Allowed Actions: [")
            .trim_end_matches(']')
            .split(", ")
            .collect();
        ids.sort_unstable();
        recorded_ids.sort_unstable();
        // Same action set; the recorded prompts list FOLD()/UNFOLD() with a stale signature.
        if !recorded.student_prompt.contains("FOLD()") {
            assert_eq!(ids, recorded_ids, "{}", record.key);
        }
    }
}

#[test]
fn records_built_through_the_mock_equal_the_recorded_teacher_outputs() {
    let Some(corpus) = corpus() else { return };
    let Setup { rlds, out, .. } = &setup(&corpus, 24, 7);
    let mock = MockServer::start("127.0.0.1:0", MockTeacher::new(corpus.clone(), MockOptions::default())).unwrap();
    let summary = build(&options(rlds, out, mock.base_url(), false)).unwrap();
    eprintln!("clean run: {summary}");
    assert_eq!((summary.planned, summary.succeeded, summary.failed), (24, 24, 0));
    assert_eq!(summary.usage.requests, 48);
    let records: Vec<EpisodeRecord> = committed(out, "episodes").unwrap();
    assert_eq!(records.len(), 24);
    assert_recorded(&records, &corpus);
    for record in &records {
        assert!(out.join(&record.student_image).is_file() && out.join(&record.teacher_image).is_file());
    }
    // Nothing left to do on resume.
    let again = build(&options(rlds, out, mock.base_url(), true)).unwrap();
    assert_eq!((again.already_done, again.succeeded, again.usage.requests), (24, 0, 0));
}

#[test]
fn injected_faults_are_retried_or_logged_and_resuming_completes_the_set() {
    let Some(corpus) = corpus() else { return };
    let Setup { rlds, out, .. } = &setup(&corpus, 30, 11);
    let fault_options =
        MockOptions { fault_rate: 0.4, seed: 5, stall: Duration::from_millis(800), ..MockOptions::default() };
    let mock = MockServer::start("127.0.0.1:0", MockTeacher::new(corpus.clone(), fault_options)).unwrap();
    let mut runs = Vec::new();
    let mut resume = false;
    while runs.len() < 10 {
        // Shorter than the mock's stall, so that stalls are client timeouts.
        let mut faulty = options(rlds, out, mock.base_url(), resume);
        faulty.config.teacher.timeout_s = 0.5;
        let summary = build(&faulty).unwrap();
        resume = true;
        let complete = summary.already_done + summary.succeeded == summary.planned;
        runs.push(summary);
        if complete {
            break;
        }
    }
    let faults = mock.teacher.faults();
    eprintln!("{} runs; faults injected {faults:?} over {} requests", runs.len(), mock.teacher.requests());
    for run in &runs {
        eprintln!("  {}", run.to_string().replace('\n', "; "));
    }
    // About seven of each transport fault are expected; non-conforming trees (Architect calls
    // only) about three, so their absence is possible and only checked when they happened.
    assert!(faults.iter().take(4).all(|(_, n)| *n > 0), "every transport fault kind was injected: {faults:?}");
    let records: Vec<EpisodeRecord> = committed(out, "episodes").unwrap();
    let mut keys: Vec<&str> = records.iter().map(|r| r.key.as_str()).collect();
    keys.sort_unstable();
    keys.dedup();
    assert_eq!((records.len(), keys.len()), (30, 30), "all episodes, none twice");
    assert_recorded(&records, &corpus);
    // Rejected Architect answers are recorded with their reason, in the record or the failure log.
    let failures = std::fs::read_to_string(out.join("failures.jsonl")).unwrap_or_default();
    let rejected: Vec<&String> = records.iter().flat_map(|r| &r.rejected).collect();
    if faults[4].1 > 0 {
        let in_records = rejected.iter().any(|r| r.contains("TELEPORT_"));
        assert!(in_records || failures.contains("TELEPORT_"), "{rejected:?}\n{failures}");
    }
    let logged = runs.iter().map(|r| r.failed).sum::<usize>();
    assert_eq!(failures.lines().count(), logged);
}

#[test]
fn an_unreachable_teacher_fails_every_episode_with_reasons_and_a_resume_redoes_them() {
    let Some(corpus) = corpus() else { return };
    let Setup { rlds, out, .. } = &setup(&corpus, 6, 3);
    let always = MockOptions { fault_rate: 1.0, seed: 1, stall: Duration::from_millis(800), ..MockOptions::default() };
    let broken = MockServer::start("127.0.0.1:0", MockTeacher::new(corpus.clone(), always)).unwrap();
    let mut failing = options(rlds, out, broken.base_url(), false);
    failing.config.teacher.max_retries = 0;
    failing.config.teacher.timeout_s = 0.5;
    failing.config.architect_attempts = 1;
    let summary = build(&failing).unwrap();
    assert_eq!((summary.succeeded, summary.failed), (0, 6));
    let failures: Vec<serde_json::Value> = std::fs::read_to_string(out.join("failures.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(failures.len(), 6);
    for failure in &failures {
        let reason = failure["reasons"][0].as_str().unwrap();
        let known = ["HTTP 429", "HTTP 500", "timed out", "malformed response"];
        assert!(failure["stage"] == "scene_analysis" && known.iter().any(|k| reason.contains(k)), "{failure}");
    }
    assert!(committed::<EpisodeRecord>(out, "episodes").unwrap().is_empty());

    let healthy = MockServer::start("127.0.0.1:0", MockTeacher::new(corpus.clone(), MockOptions::default())).unwrap();
    let summary = build(&options(rlds, out, healthy.base_url(), true)).unwrap();
    assert_eq!((summary.succeeded, summary.failed), (6, 0));
    assert_recorded(&committed::<EpisodeRecord>(out, "episodes").unwrap(), &corpus);
}

#[test]
fn shards_partition_the_plan_and_merge_joins_them_in_plan_order() {
    let Some(corpus) = corpus() else { return };
    let Setup { dir, rlds, out } = &setup(&corpus, 9, 21);
    let merged = dir.path().join("merged");
    let mock = MockServer::start("127.0.0.1:0", MockTeacher::new(corpus.clone(), MockOptions::default())).unwrap();
    let mut total = 0;
    for index in 0..3 {
        let mut shard = options(rlds, out, mock.base_url(), true);
        shard.shard = ShardSpec { index, count: 3 };
        let summary = build(&shard).unwrap();
        assert_eq!(summary.succeeded, 3);
        let records: Vec<EpisodeRecord> = committed(out, &format!("episodes.shard-{index}-of-3")).unwrap();
        total += records.len();
    }
    assert_eq!(total, 9);
    let summary = dataset_teacher::build::merge::merge(std::slice::from_ref(out), &merged).unwrap();
    assert_eq!((summary.records, summary.files, summary.duplicates), (9, 3, 0));
    let records: Vec<EpisodeRecord> = committed(&merged, "episodes").unwrap();
    let plan: dataset_teacher::build::Plan =
        serde_json::from_str(&std::fs::read_to_string(out.join("plan.json")).unwrap()).unwrap();
    let keys: Vec<String> = records.iter().map(|r| r.key.clone()).collect();
    assert_eq!(keys, plan.episodes.iter().map(|e| e.key()).collect::<Vec<_>>());
    assert!(merged.join(&records[0].student_image).is_file());
    assert_recorded(&records, &corpus);
}
