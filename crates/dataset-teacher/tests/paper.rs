//! The paper's split file into training records and offline evaluation files: byte for byte on a
//! hand-made fixture, and on the reference file (data/reference, skipped when absent) equal to the
//! files the reference's formula produced.

use dataset_teacher::paper::{PaperError, Subset, read_paper_splits, write_paper_files};
use dataset_teacher::teacher::prompts::STUDENT_SYSTEM_PROMPT;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

fn shared_data(name: &str) -> Option<PathBuf> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/reference").join(name);
    if path.exists() {
        Some(path)
    } else {
        eprintln!("SKIPPED: {} is absent", path.display());
        None
    }
}

/// JSON string escaping as Python's `json.dumps(..., ensure_ascii=False)` does it for the
/// characters these texts hold.
fn escaped(text: &str) -> String {
    text.replace('\\', "\\\\").replace('"', "\\\"").replace('\n', "\\n")
}

const TREE: &str = "<root main_tree_to_execute=\"MainTree\">\n  <BehaviorTree ID=\"MainTree\">\n    <Sequence>\n      <!-- Grasp café cup -->\n      <Action ID=\"GRASP\" obj=\"cup\" />\n    </Sequence>\n  </BehaviorTree>\n</root>";
const SCENE: &str = "scene_analysis:\n  target: \"cup\"\n  destination: \"\"";

fn fixture_line(split: &str, subset: &str, episode: &str, prompt: &str) -> String {
    serde_json::json!({
        "split": split, "subset": subset, "dataset": "toy_0.1.0", "episode": episode,
        "instruction": "pick up the café cup", "student_prompt": prompt, "scene_analysis": SCENE, "xml": TREE,
    })
    .to_string()
}

#[test]
fn the_embedded_system_prompt_is_the_reference_text_byte_for_byte() {
    let Some(path) = shared_data("student_system_prompt.txt") else { return };
    assert_eq!(STUDENT_SYSTEM_PROMPT.as_bytes(), std::fs::read(path).unwrap().as_slice());
}

#[test]
fn records_and_evaluation_files_are_written_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("splits.jsonl");
    let linear = "Instruction: pick up the café cup\nAllowed Actions: [GRASP(obj)]\n";
    let decorated =
        "Instruction: pick up the café cup \"twice\"\nAllowed Actions: [GRASP(obj)]\n* Constraints: Retry.\n";
    let lines = [
        fixture_line("train", "linear", "episode_000", linear),
        fixture_line("test", "linear", "episode_001", linear),
        String::new(),
        fixture_line("test", "decorator", "episode_001", decorated),
        fixture_line("train", "decorator", "episode_000", decorated),
    ];
    std::fs::write(&input, lines.join("\n") + "\n").unwrap();
    let out = dir.path().join("out");
    let summary = write_paper_files(&read_paper_splits(&input).unwrap(), &out).unwrap();

    let system = escaped(STUDENT_SYSTEM_PROMPT);
    let answer = format!("{}\\nPlan:\\n{}", escaped(SCENE), escaped(TREE));
    let record = |prompt: &str| {
        let prompt = escaped(prompt.strip_suffix('\n').unwrap());
        format!(
            "{{\"messages\": [{{\"role\": \"user\", \"content\": [{{\"type\": \"text\", \"text\": \"{system}\\n\\n{prompt}\"}}]}}, {{\"role\": \"assistant\", \"content\": [{{\"type\": \"text\", \"text\": \"{answer}\"}}]}}]}}\n"
        )
    };
    let read = |name: &str| std::fs::read_to_string(out.join(name)).unwrap();
    assert_eq!(read("train.jsonl"), record(linear) + &record(decorated));
    assert_eq!(read("test.jsonl"), record(linear) + &record(decorated));
    assert!(read("train.jsonl").contains("café"), "non-ASCII text is written as is");
    assert_eq!(
        read("test_gold.jsonl"),
        format!(
            "{{\"id\": \"toy_0.1.0/episode_001/linear\", \"subset\": \"linear\", \"xml\": \"{tree}\"}}\n{{\"id\": \"toy_0.1.0/episode_001/decorator\", \"subset\": \"decorator\", \"xml\": \"{tree}\"}}\n",
            tree = escaped(TREE)
        )
    );
    let prompts: Vec<serde_json::Value> =
        read("test_prompts.jsonl").lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(prompts.len(), 2);
    assert_eq!(prompts[1]["id"], "toy_0.1.0/episode_001/decorator");
    assert_eq!(prompts[1]["student_prompt"], decorated);
    assert_eq!(prompts[1]["prompt"], format!("{STUDENT_SYSTEM_PROMPT}\n\n{}", decorated.trim_end_matches('\n')));
    assert_eq!(summary.records["test"][&Subset::Decorator], 1);
    let names: Vec<&str> = summary.files.iter().map(|f| f.path.file_name().unwrap().to_str().unwrap()).collect();
    assert_eq!(names, ["test.jsonl", "train.jsonl", "test_gold.jsonl", "test_prompts.jsonl"]);
}

#[test]
fn bad_split_files_are_refused_with_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("splits.jsonl");
    let prompt = "Instruction: x\nAllowed Actions: [GRASP(obj)]\n";
    let one = fixture_line("test", "linear", "episode_000", prompt);
    let cases = [
        (format!("{one}\n{one}\n"), "splits.jsonl:2: test record toy_0.1.0/episode_000/linear is also on line 1"),
        (
            format!("{one}\n{}\n", fixture_line("test", "nested", "episode_001", prompt)),
            "splits.jsonl:2: unknown variant `nested`",
        ),
        (format!("{one}\n{{\"split\": \"test\"}}\n"), "splits.jsonl:2: missing field `subset`"),
        ("\n\n".to_owned(), "splits.jsonl: no record"),
    ];
    for (text, expected) in cases {
        std::fs::write(&input, text).unwrap();
        let error = read_paper_splits(&input).unwrap_err().to_string();
        assert!(error.contains(expected), "{error}");
    }
    assert!(matches!(read_paper_splits(&dir.path().join("absent.jsonl")), Err(PaperError::Read { .. })));
}

#[test]
fn the_reference_split_file_gives_the_files_the_reference_formula_gave() {
    let Some(path) = shared_data("paper_splits.jsonl") else { return };
    let dir = tempfile::tempdir().unwrap();
    let summary = write_paper_files(&read_paper_splits(&path).unwrap(), dir.path()).unwrap();
    let sha256 = |name: &str| {
        let digest = Sha256::digest(std::fs::read(dir.path().join(name)).unwrap());
        digest.iter().map(|b| format!("{b:02x}")).collect::<String>()
    };
    // The SHA-256 of the training and test records the reference's formula wrote from this file
    // (the files a training run of the paper's adapter reads).
    assert_eq!(sha256("train.jsonl"), "969776ac14ea0921039954ec94a985787a428f1c78fd51b88c51eb8b82ed124d");
    assert_eq!(sha256("test.jsonl"), "68a366967628a4a97d473652e3282def61fe77c59625308a04e0c751fd2311cc");
    let lines: Vec<(String, usize)> =
        summary.files.iter().map(|f| (f.path.file_name().unwrap().to_string_lossy().into_owned(), f.lines)).collect();
    let expected = [("test.jsonl", 228), ("train.jsonl", 2205), ("test_gold.jsonl", 228), ("test_prompts.jsonl", 228)];
    assert_eq!(lines, expected.map(|(name, n)| (name.to_owned(), n)));
    assert_eq!(summary.records["test"][&Subset::Linear], 152);
    assert_eq!(summary.records["test"][&Subset::Decorator], 76);
    let ids = |name: &str| -> Vec<String> {
        let text = std::fs::read_to_string(dir.path().join(name)).unwrap();
        text.lines().map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["id"].to_string()).collect()
    };
    assert_eq!(ids("test_gold.jsonl"), ids("test_prompts.jsonl"));
}
