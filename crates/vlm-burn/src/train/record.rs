//! The dataset's training records: one JSON object per line, a user turn (text and an image
//! path relative to the file's directory) and an assistant turn (the answer).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{Result, VlmError};

/// One two-turn conversation to learn from.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainRecord {
    /// The user turn's text parts, in order.
    pub user_text: String,
    /// Whether the image comes before the text in the user turn.
    pub image_first: bool,
    /// The image file, resolved against the records file's directory.
    pub image: Option<PathBuf>,
    /// The assistant's answer: the tokens the loss is taken on.
    pub answer: String,
}

#[derive(Deserialize)]
struct Line {
    messages: Vec<Message>,
}

#[derive(Deserialize)]
struct Message {
    role: String,
    content: Content,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum Content {
    Text(String),
    Parts(Vec<Part>),
}

#[derive(Deserialize)]
struct Part {
    #[serde(rename = "type")]
    kind: String,
    #[serde(default)]
    text: Option<String>,
    #[serde(default)]
    image: Option<String>,
}

impl TrainRecord {
    /// Parses one JSONL line; `base` is the directory image paths are relative to.
    pub fn parse(line: &str, base: &Path) -> std::result::Result<Self, String> {
        let parsed: Line = serde_json::from_str(line).map_err(|e| format!("not a conversation record: {e}"))?;
        let mut user_text = String::new();
        let mut image = None;
        let mut image_first = false;
        let mut answer = None;
        for m in parsed.messages {
            let parts = match m.content {
                Content::Text(t) => vec![Part { kind: "text".into(), text: Some(t), image: None }],
                Content::Parts(p) => p,
            };
            match m.role.as_str() {
                "system" | "user" => {
                    for p in parts {
                        match (p.kind.as_str(), p.text, p.image) {
                            ("text", Some(t), _) => {
                                if !user_text.is_empty() {
                                    user_text.push_str("\n\n");
                                }
                                user_text.push_str(&t);
                            }
                            ("image", _, Some(path)) => {
                                if image.is_some() {
                                    return Err("more than one image (one per record is supported)".into());
                                }
                                image_first = user_text.is_empty();
                                image = Some(base.join(path));
                            }
                            (kind, ..) => return Err(format!("a `{kind}` part without its value")),
                        }
                    }
                }
                "assistant" => {
                    let text: Vec<String> = parts.into_iter().filter_map(|p| p.text).collect();
                    answer = Some(text.join("\n"));
                }
                other => return Err(format!("unknown role `{other}`")),
            }
        }
        let answer = answer.filter(|a| !a.trim().is_empty()).ok_or("no assistant answer")?;
        if user_text.is_empty() {
            return Err("no user text".into());
        }
        Ok(TrainRecord { user_text, image_first, image, answer })
    }

    /// Reads a JSONL file; a bad line is an error naming the file and line.
    pub fn read_jsonl(path: &Path) -> Result<Vec<TrainRecord>> {
        let text = std::fs::read_to_string(path).map_err(|e| VlmError::io(path, e))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let mut records = Vec::new();
        for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            let record = TrainRecord::parse(line, base)
                .map_err(|m| VlmError::bad_config(path, format!("line {}: {m}", i + 1)))?;
            records.push(record);
        }
        if records.is_empty() {
            return Err(VlmError::bad_config(path, "no records"));
        }
        Ok(records)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dataset_shape_parses() {
        let line = r#"{"messages": [{"role": "user", "content": [{"type": "text", "text": "ROLE: planner\n\nInstruction: x"}, {"type": "image", "image": "images/d/e/frame0.jpg"}]}, {"role": "assistant", "content": [{"type": "text", "text": "scene_analysis:\nPlan:\n<root/>"}]}]}"#;
        let r = TrainRecord::parse(line, Path::new("/data/train")).unwrap();
        assert_eq!(r.user_text, "ROLE: planner\n\nInstruction: x");
        assert_eq!(r.image.as_deref(), Some(Path::new("/data/train/images/d/e/frame0.jpg")));
        assert!(!r.image_first);
        assert_eq!(r.answer, "scene_analysis:\nPlan:\n<root/>");
    }

    #[test]
    fn broken_records_say_why() {
        let base = Path::new(".");
        assert!(TrainRecord::parse("{", base).unwrap_err().contains("not a conversation"));
        let no_answer = r#"{"messages": [{"role": "user", "content": "hi"}]}"#;
        assert!(TrainRecord::parse(no_answer, base).unwrap_err().contains("assistant"));
        let bad_role = r#"{"messages": [{"role": "robot", "content": "hi"}]}"#;
        assert!(TrainRecord::parse(bad_role, base).unwrap_err().contains("robot"));
    }
}
