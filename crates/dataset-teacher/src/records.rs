//! The dataset's records: the per-episode record the pipeline stores, the student prompt, and
//! the two-turn training conversation.

use crate::teacher::Usage;
use bt_core::PrimitiveLibrary;
use bt_core::prompt::student_user_text;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Where an episode's record comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// A teacher-annotated episode.
    Base,
    /// A structurally augmented copy of a base episode.
    Augmented,
}

/// One annotated episode, as stored in `episodes.jsonl` (or `augmented.jsonl`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// `<dataset>/<episode>`, unique within a file.
    pub key: String,
    /// Dataset id (`jaco_play_0.1.0`).
    pub dataset: String,
    /// Episode id (`episode_000`).
    pub episode: String,
    /// `train` or `val`.
    pub split: String,
    /// Base or augmented.
    pub source: Source,
    /// The instruction (augmented: with the decorator request appended).
    pub instruction: String,
    /// The student prompt: `Instruction:` and `Allowed Actions:` lines (and more for augmented).
    pub student_prompt: String,
    /// The scene analysis YAML block.
    pub scene_analysis: String,
    /// The tree the Architect wrote.
    pub architect_xml: String,
    /// The tree after the conformance check (the same text: the check never edits).
    pub conformance_xml: String,
    /// The student image, relative to the output directory.
    pub student_image: String,
    /// The teacher image (contact sheet), relative to the output directory.
    pub teacher_image: String,
    /// Step indices of the nine key frames.
    #[serde(default)]
    pub frame_indices: Vec<usize>,
    /// Why earlier Architect answers were rejected.
    #[serde(default)]
    pub rejected: Vec<String>,
    /// Tokens the teacher used for this record.
    #[serde(default)]
    pub usage: Usage,
    /// For augmented records: the decorator kind, target and parameters.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub augmentation: Option<serde_json::Value>,
}

/// A stable 64-bit FNV-1a hash, for per-episode seeds.
pub fn stable_hash(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// `ID(params)`: the primitive's parameter names from the library (`RELEASE()`), `(obj)` for
/// names the library does not know.
pub fn signature(library: &PrimitiveLibrary, id: &str) -> String {
    let params = match library.primitives.get(id).or_else(|| library.conditions.get(id)) {
        Some(spec) => spec.params.keys().cloned().collect::<Vec<_>>().join(", "),
        None => "obj".into(),
    };
    format!("{id}({params})")
}

/// Every Action ID occurrence of a tree (`<Action ID="…"`), in document order.
pub fn action_occurrences(xml: &str) -> Vec<String> {
    xml.match_indices("<Action ")
        .filter_map(|(i, _)| xml[i..].split("ID=\"").nth(1).and_then(|v| v.split('"').next()).map(str::to_owned))
        .collect()
}

/// The distinct Action IDs of a tree in document order.
pub fn action_ids(xml: &str) -> Vec<String> {
    let mut ids: Vec<String> = Vec::new();
    for id in action_occurrences(xml) {
        if !ids.contains(&id) {
            ids.push(id);
        }
    }
    ids
}

/// The student prompt of a base episode: `Instruction: …` and `Allowed Actions: […]` listing
/// the tree's distinct actions in an order shuffled with `seed`, newline-terminated.
pub fn student_prompt(instruction: &str, xml: &str, library: &PrimitiveLibrary, seed: u64) -> String {
    let mut ids = action_ids(xml);
    ids.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    let signatures: Vec<String> = ids.iter().map(|id| signature(library, id)).collect();
    format!("Instruction: {instruction}\nAllowed Actions: [{}]\n", signatures.join(", "))
}

/// A two-turn training conversation.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChatRecord {
    /// User turn, then assistant turn.
    pub messages: Vec<ChatMessage>,
}

/// One turn.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChatMessage {
    /// `user` or `assistant`.
    pub role: String,
    /// Its parts.
    pub content: Vec<ChatPart>,
}

/// A part of a turn.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ChatPart {
    /// `{"type": "text", "text": …}`.
    Text {
        /// The text.
        text: String,
    },
    /// `{"type": "image", "image": <path relative to the split directory>}`.
    Image {
        /// The path.
        image: String,
    },
}

/// A two-turn conversation: the user text (then the image, if any) and the answer, as given.
pub fn conversation(user_text: String, image: Option<&str>, answer: String) -> ChatRecord {
    let mut user = vec![ChatPart::Text { text: user_text }];
    user.extend(image.map(|image| ChatPart::Image { image: image.into() }));
    ChatRecord {
        messages: vec![
            ChatMessage { role: "user".into(), content: user },
            ChatMessage { role: "assistant".into(), content: vec![ChatPart::Text { text: answer }] },
        ],
    }
}

/// The answer of a training record: the scene analysis, `Plan:` on its own line, the tree.
pub fn answer_text(scene_analysis: &str, tree: &str) -> String {
    format!("{scene_analysis}\nPlan:\n{tree}")
}

/// The two-turn training conversation of a record, with `image` as the image path:
/// user = the student user text (system prompt, a blank line, the student prompt without its
/// final newline), then the image; assistant = scene analysis, `Plan:`, tree (both stripped).
pub fn chat_record(record: &EpisodeRecord, image: &str) -> ChatRecord {
    conversation(
        student_user_text(&record.student_prompt),
        Some(image),
        answer_text(record.scene_analysis.trim(), record.conformance_xml.trim()),
    )
}

/// Serialises as Python's `json.dumps(value, ensure_ascii=False)`: `", "` and `": "` separators.
pub fn python_json(value: &impl Serialize) -> String {
    let mut out = Vec::new();
    let mut serializer = serde_json::Serializer::with_formatter(&mut out, PythonFormatter);
    value.serialize(&mut serializer).expect("JSON values serialize");
    String::from_utf8(out).expect("serde_json writes UTF-8")
}

struct PythonFormatter;

impl serde_json::ser::Formatter for PythonFormatter {
    fn begin_array_value<W: ?Sized + std::io::Write>(&mut self, writer: &mut W, first: bool) -> std::io::Result<()> {
        if first { Ok(()) } else { writer.write_all(b", ") }
    }

    fn begin_object_key<W: ?Sized + std::io::Write>(&mut self, writer: &mut W, first: bool) -> std::io::Result<()> {
        if first { Ok(()) } else { writer.write_all(b", ") }
    }

    fn begin_object_value<W: ?Sized + std::io::Write>(&mut self, writer: &mut W) -> std::io::Result<()> {
        writer.write_all(b": ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TREE: &str = "<root main_tree_to_execute=\"MainTree\">\n  <BehaviorTree ID=\"MainTree\">\n    <Sequence>\n      <!-- Navigate to cup -->\n      <Action ID=\"NAVIGATE_TO\" obj=\"cup\"/>\n      <Action ID=\"RELEASE\"/>\n      <Action ID=\"NAVIGATE_TO\" obj=\"table\"/>\n    </Sequence>\n  </BehaviorTree>\n</root>";

    #[test]
    fn the_student_prompt_lists_each_action_once_with_its_parameters() {
        let prompt = student_prompt("drop the cup", TREE, &PrimitiveLibrary::pal_v1(), 7);
        let listed = prompt.lines().nth(1).unwrap();
        assert!(
            listed == "Allowed Actions: [NAVIGATE_TO(obj), RELEASE()]"
                || listed == "Allowed Actions: [RELEASE(), NAVIGATE_TO(obj)]"
        );
        assert!(prompt.starts_with("Instruction: drop the cup\n") && prompt.ends_with("]\n"));
    }

    #[test]
    fn chat_records_have_the_reference_shape_and_separators() {
        let record = EpisodeRecord {
            key: "d/episode_000".into(),
            dataset: "d".into(),
            episode: "episode_000".into(),
            split: "train".into(),
            source: Source::Base,
            instruction: "drop the cup".into(),
            student_prompt: "Instruction: drop the cup\nAllowed Actions: [RELEASE()]\n".into(),
            scene_analysis: "scene_analysis:\n  target: \"cup\"\n".into(),
            architect_xml: TREE.into(),
            conformance_xml: TREE.into(),
            student_image: "images/d/episode_000/frame0.jpg".into(),
            teacher_image: "images/d/episode_000/contact_sheet.jpg".into(),
            frame_indices: vec![],
            rejected: vec![],
            usage: Usage::default(),
            augmentation: None,
        };
        let line = python_json(&chat_record(&record, "images/d/episode_000/frame0.jpg"));
        let system = bt_core::prompt::STUDENT_SYSTEM_PROMPT.replace('"', "\\\"").replace('\n', "\\n");
        let expected = format!(
            "{{\"messages\": [{{\"role\": \"user\", \"content\": [{{\"type\": \"text\", \"text\": \"{system}\\n\\nInstruction: drop the cup\\nAllowed Actions: [RELEASE()]\"}}, {{\"type\": \"image\", \"image\": \"images/d/episode_000/frame0.jpg\"}}]}}, {{\"role\": \"assistant\", \"content\": [{{\"type\": \"text\", \"text\": \"scene_analysis:\\n  target: \\\"cup\\\"\\nPlan:\\n{}\"}}]}}]}}",
            TREE.replace('"', "\\\"").replace('\n', "\\n")
        );
        assert_eq!(line, expected);
    }
}
