//! `bt-train` end to end on the tiny SmolVLM2 and `data/fixtures/train/`: what a run writes,
//! bit-exact resume after an interruption, data-parallel replicas, and refusals of bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use vlm_burn::lora::LoraAdapter;

fn workspace(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..").join(rel)
}

fn model() -> PathBuf {
    workspace("data/fixtures/tiny_vlms/smolvlm2_tiny")
}

fn train_data() -> PathBuf {
    workspace("data/fixtures/train/train.jsonl")
}

/// Runs `bt-train --model <tiny> --data <fixture> --out <out>` with small settings and `extra`.
fn bt_train(out: &Path, data: &Path, extra: &[&str]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_bt-train"));
    cmd.arg("--model").arg(model()).arg("--data").arg(data).arg("--out").arg(out);
    cmd.args([
        "--rank",
        "4",
        "--alpha",
        "8",
        "--batch-size",
        "2",
        "--epochs",
        "2",
        "--lr",
        "5e-3",
        "--warmup-ratio",
        "0",
    ]);
    cmd.args(extra);
    cmd.output().expect("bt-train runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn assert_ok(o: &Output) {
    assert!(o.status.success(), "bt-train failed ({:?}):\n{}", o.status.code(), stderr(o));
}

/// The `history.jsonl` reports.
fn history(out: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(out.join("history.jsonl")).unwrap();
    text.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

fn losses(out: &Path) -> Vec<f64> {
    history(out).iter().map(|r| r["loss"].as_f64().unwrap()).collect()
}

#[test]
fn a_run_writes_the_adapter_history_checkpoints_and_the_loss_curve() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let eval = workspace("data/fixtures/train/eval.jsonl");
    let o = bt_train(
        &out,
        &train_data(),
        &["--max-steps", "3", "--eval", eval.to_str().unwrap(), "--eval-every", "2", "--save-every", "2", "--json"],
    );
    assert_ok(&o);

    let adapter = LoraAdapter::read(&out.join("adapter")).expect("the final adapter is a PEFT directory");
    assert_eq!(adapter.config.r, 4);
    assert_eq!(adapter.config.lora_alpha, 8.0);
    assert!(!adapter.modules.is_empty());
    assert!(adapter.modules.values().any(|m| m.b.iter().any(|&v| v != 0.0)), "training moved the B matrices off zero");

    let reports = history(&out);
    assert_eq!(reports.iter().map(|r| r["step"].as_u64().unwrap()).collect::<Vec<_>>(), [1, 2, 3]);
    let evals: Vec<bool> = reports.iter().map(|r| r["eval_loss"].is_f64()).collect();
    assert_eq!(evals, [false, true, true], "eval every 2 steps and at the end");
    assert!(reports.iter().all(|r| r["tokens"].as_u64().unwrap() > 0 && r["loss"].as_f64().unwrap().is_finite()));

    // stdout: one JSON line per step, then the summary.
    let stdout = String::from_utf8(o.stdout).unwrap();
    let lines: Vec<serde_json::Value> = stdout.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 4);
    assert_eq!(lines[..3], reports[..]);
    let summary = &lines[3]["summary"];
    assert_eq!(summary["steps"], 3);
    assert_eq!(summary["final_eval_loss"], reports[2]["eval_loss"]);
    assert!(summary["answer_tokens_per_second"].as_f64().unwrap() > 0.0);

    for step in [2, 3] {
        let checkpoint = out.join(format!("checkpoint-{step}"));
        LoraAdapter::read(&checkpoint).unwrap();
        assert!(checkpoint.join("optimizer.safetensors").is_file() && checkpoint.join("trainer_state.json").is_file());
    }
    // The final adapter is the last checkpoint's.
    assert_eq!(
        std::fs::read(out.join("adapter/adapter_model.safetensors")).unwrap(),
        std::fs::read(out.join("checkpoint-3/adapter_model.safetensors")).unwrap()
    );
    let png = std::fs::read(out.join("loss.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");

    // A second run into the same directory without --resume would overwrite it: refused.
    let again = bt_train(&out, &train_data(), &["--max-steps", "1"]);
    assert_eq!(again.status.code(), Some(2));
    assert!(stderr(&again).contains("--resume"), "{}", stderr(&again));
}

#[test]
fn resuming_an_interrupted_run_gives_the_adapter_of_a_straight_run() {
    let dir = tempfile::tempdir().unwrap();
    let straight = dir.path().join("straight");
    assert_ok(&bt_train(&straight, &train_data(), &["--max-steps", "4"]));

    let resumed = dir.path().join("resumed");
    let none = bt_train(&resumed, &train_data(), &["--max-steps", "4", "--resume"]);
    assert_eq!(none.status.code(), Some(2));
    assert!(stderr(&none).contains("no checkpoint"), "{}", stderr(&none));

    assert_ok(&bt_train(&resumed, &train_data(), &["--max-steps", "2"]));
    assert_eq!(losses(&resumed).len(), 2);
    // Another data order or other adapters would break the run: refused, naming the setting.
    let changed = bt_train(&resumed, &train_data(), &["--max-steps", "4", "--resume", "--seed", "7"]);
    assert_eq!(changed.status.code(), Some(2));
    assert!(stderr(&changed).contains("seed"), "{}", stderr(&changed));
    let other_rank = bt_train(&resumed, &train_data(), &["--max-steps", "4", "--resume", "--rank", "8"]);
    assert_eq!(other_rank.status.code(), Some(2));
    assert!(stderr(&other_rank).contains("rank 4"), "{}", stderr(&other_rank));
    let other_base = bt_train(&resumed, &train_data(), &["--max-steps", "4", "--resume", "--base", "f32"]);
    assert_eq!(other_base.status.code(), Some(2));
    assert!(stderr(&other_base).contains("--base"), "{}", stderr(&other_base));

    assert_ok(&bt_train(&resumed, &train_data(), &["--max-steps", "4", "--resume"]));
    for file in ["adapter_model.safetensors", "adapter_config.json"] {
        assert_eq!(
            std::fs::read(resumed.join("adapter").join(file)).unwrap(),
            std::fs::read(straight.join("adapter").join(file)).unwrap(),
            "{file}: 2 + 2 steps equal 4 straight steps, byte for byte"
        );
    }
    assert_eq!(losses(&resumed), losses(&straight));
    assert_eq!(history(&resumed).len(), 4);

    // The optimiser settings may change on resume (a lower learning rate after a divergence):
    // accepted, said, and used from the next step on.
    let lowered = dir.path().join("lowered");
    assert_ok(&bt_train(&lowered, &train_data(), &["--max-steps", "2"]));
    let o = bt_train(&lowered, &train_data(), &["--max-steps", "3", "--lr", "1e-3", "--resume"]);
    assert_ok(&o);
    assert!(stderr(&o).contains("learning_rate 0.001"), "{}", stderr(&o));
    let lr = |out: &Path| history(out).iter().map(|r| r["learning_rate"].as_f64().unwrap()).collect::<Vec<_>>();
    let (straight_lr, lowered_lr) = (lr(&straight), lr(&lowered));
    assert_eq!(lowered_lr[..2], straight_lr[..2]);
    assert!((lowered_lr[2] / straight_lr[2] - 0.2).abs() < 1e-12, "5e-3 → 1e-3: {lowered_lr:?} vs {straight_lr:?}");
}

#[test]
fn a_checkpoint_of_another_model_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    assert_ok(&bt_train(&out, &train_data(), &["--max-steps", "1"]));
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_bt-train"));
    cmd.arg("--model").arg(workspace("data/fixtures/tiny_vlms/gemma3_tiny")).arg("--data").arg(train_data());
    cmd.arg("--out").arg(&out).args(["--rank", "4", "--alpha", "8", "--batch-size", "2", "--epochs", "2"]);
    let o = cmd.args(["--lr", "5e-3", "--warmup-ratio", "0", "--max-steps", "2", "--resume"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no adapter for"), "{}", stderr(&o));
    assert_eq!(losses(&out).len(), 1, "the refused run left the history alone");
}

#[test]
fn two_replicas_follow_the_loss_curve_of_one() {
    let dir = tempfile::tempdir().unwrap();
    let curves: Vec<Vec<f64>> = ["1", "2"]
        .iter()
        .map(|n| {
            let out = dir.path().join(format!("devices-{n}"));
            assert_ok(&bt_train(&out, &train_data(), &["--max-steps", "3", "--batch-size", "4", "--devices", n]));
            losses(&out)
        })
        .collect();
    eprintln!("--devices 1: {:?}\n--devices 2: {:?}", curves[0], curves[1]);
    assert_eq!(curves[0].len(), 3);
    for (one, two) in curves[0].iter().zip(&curves[1]) {
        assert!((one - two).abs() <= 1e-5 * one.abs(), "{one} vs {two}");
    }
}

#[test]
fn a_malformed_record_is_reported_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(train_data()).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines.insert(2, "");
    lines.insert(3, r#"{"messages": [{"role": "user", "content": "no answer"}]}"#);
    let data = dir.path().join("malformed.jsonl");
    std::fs::write(&data, lines.join("\n")).unwrap();
    let o = bt_train(&dir.path().join("run"), &data, &["--max-steps", "1"]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(err.contains("line 4") && err.contains("assistant"), "{err}");
}

#[test]
fn an_unreadable_image_is_reported_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(train_data()).unwrap().replacen("gradient_64x64.png", "missing.png", 1);
    let data = dir.path().join("bad-image.jsonl");
    std::fs::write(&data, text).unwrap();
    let o = bt_train(&dir.path().join("run"), &data, &["--max-steps", "1"]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(err.contains("line 1") && err.contains("missing.png"), "{err}");
}

#[test]
fn missing_inputs_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let o = bt_train(&dir.path().join("run"), &dir.path().join("nope.jsonl"), &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("nope.jsonl"), "{}", stderr(&o));

    let mut cmd = Command::new(env!("CARGO_BIN_EXE_bt-train"));
    cmd.arg("--model")
        .arg(dir.path().join("no-model"))
        .arg("--data")
        .arg(train_data())
        .arg("--out")
        .arg(dir.path().join("run"));
    let o = cmd.output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no-model"), "{}", stderr(&o));
}

#[test]
fn divergence_stops_at_the_step_and_keeps_what_was_saved() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // Warm-up makes step 1 an update at lr 0; step 2 at lr 5e29 sends the adapters to ~1e29,
    // finite but too large to run: the check before saving refuses it.
    let args = ["--max-steps", "4", "--lr", "1e30", "--warmup-ratio", "0.5", "--save-every", "1"];
    let o = bt_train(&out, &train_data(), &args);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("step 2") && err.contains("checkpoint-1"), "{err}");
    assert_eq!(losses(&out).len(), 2, "both steps ran; the second one's update was not kept");
    let kept = LoraAdapter::read(&out.join("checkpoint-1")).unwrap();
    assert!(kept.modules.values().all(|m| m.a.iter().chain(&m.b).all(|v| v.abs() < 1.0)), "checkpoint-1 is sane");
    assert!(!out.join("checkpoint-2").exists() && !out.join("adapter").exists());
    // Resuming from it at a sane learning rate trains on.
    let o = bt_train(&out, &train_data(), &["--max-steps", "3", "--warmup-ratio", "0.5", "--resume"]);
    assert_ok(&o);
    assert_eq!(losses(&out).len(), 3);

    // Without warm-up the very first update is too large: nothing is saved at all.
    let out = dir.path().join("at-once");
    let o = bt_train(&out, &train_data(), &["--max-steps", "4", "--lr", "1e30", "--save-every", "1"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("step 1") && err.contains("no checkpoint was saved"), "{err}");
    assert!(!out.join("checkpoint-1").exists() && !out.join("adapter").exists());
}

#[test]
fn a_resume_on_other_records_or_another_base_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    assert_ok(&bt_train(&out, &train_data(), &["--max-steps", "1"]));
    // The eval file has other records of the same format.
    let other = workspace("data/fixtures/train/eval.jsonl");
    let o = bt_train(&out, &other, &["--max-steps", "2", "--resume"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("other records"), "{}", stderr(&o));
    // The same model with a byte added to its config is another base.
    let base = dir.path().join("base");
    std::fs::create_dir(&base).unwrap();
    for entry in std::fs::read_dir(model()).unwrap() {
        let path = entry.unwrap().path();
        if path.is_file() {
            std::fs::copy(&path, base.join(path.file_name().unwrap())).unwrap();
        }
    }
    let config = base.join("config.json");
    let text = std::fs::read_to_string(&config).unwrap();
    std::fs::write(&config, format!("{text}\n")).unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_bt-train"));
    cmd.arg("--model").arg(&base).arg("--data").arg(train_data()).arg("--out").arg(&out);
    cmd.args(["--rank", "4", "--alpha", "8", "--batch-size", "2", "--epochs", "2", "--lr", "5e-3"]);
    let o = cmd.args(["--warmup-ratio", "0", "--max-steps", "2", "--resume"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("another base model"), "{}", stderr(&o));
    assert_eq!(losses(&out).len(), 1, "the refused runs left the history alone");
}
