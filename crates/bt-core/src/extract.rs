//! Extraction from free model text: the `scene_analysis:` block and the XML tree.
//!
//! Model answers look like `scene_analysis:` + five YAML keys, a `Plan:` line, then the tree, often
//! inside markdown fences and with prose around. [`extract_tree`] finds the tree: markdown fence
//! lines are dropped, then the text runs from the **last** `<root` to the first `</root>` after it
//! (to the end when the answer was cut off); with no `<root` at all, from the first `<BehaviorTree`
//! to the last `</BehaviorTree>`. [`extract_scene_analysis`] reads the YAML block; it accepts the
//! subset of YAML models write there: one `key: value` per line, values plain, `"double"` (JSON
//! escapes) or `'single'` quoted.

use crate::span::Span;
use serde::Serialize;

/// The five fields of the scene analysis, in the order the prompt asks for them.
pub const SCENE_FIELDS: [&str; 5] =
    ["target", "destination", "expanded_instruction", "scene_context", "expected_sequence"];

/// The model's scene analysis.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize)]
pub struct SceneAnalysis {
    /// The object acted upon (`"butter_dairy"`).
    pub target: String,
    /// Where it goes; empty when the task has no destination.
    pub destination: String,
    /// The instruction restated in full.
    pub expanded_instruction: String,
    /// What the scene shows.
    pub scene_context: String,
    /// The steps expected, in prose.
    pub expected_sequence: String,
}

/// A tree found in model text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExtractedTree {
    /// The XML text.
    pub xml: String,
    /// Where the tree starts and ends in the original text (fence lines inside it included).
    pub span: Span,
}

/// Both parts of a model answer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelAnswer {
    /// The scene analysis.
    pub scene_analysis: SceneAnalysis,
    /// The tree.
    pub tree: ExtractedTree,
}

/// Why a part of the answer could not be extracted. Lines are 1-based lines of the input.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ExtractError {
    /// No `<root` and no `<BehaviorTree` in the text.
    #[error("no behavior tree found: the text contains neither '<root' nor '<BehaviorTree'")]
    NoTree,
    /// No `scene_analysis:` line.
    #[error("no 'scene_analysis:' block found")]
    NoSceneAnalysis,
    /// A required field is absent.
    #[error("scene_analysis (line {line}) lacks the field '{field}'")]
    MissingField {
        /// The field.
        field: &'static str,
        /// Line of `scene_analysis:`.
        line: usize,
    },
    /// A field appears twice.
    #[error("line {line}: scene_analysis field '{field}' appears twice")]
    DuplicateField {
        /// The field.
        field: String,
        /// Line of the second occurrence.
        line: usize,
    },
    /// A key that is not one of the five.
    #[error(
        "line {line}: '{field}' is not a scene_analysis field (expected one of target, destination, expanded_instruction, scene_context, expected_sequence)"
    )]
    UnknownField {
        /// The key.
        field: String,
        /// Its line.
        line: usize,
    },
    /// A line that is not `key: value`, or a quoted value that does not close.
    #[error("line {line}: malformed scene_analysis entry: {reason}")]
    Malformed {
        /// The line.
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

/// Reads both the scene analysis and the tree.
pub fn extract(text: &str) -> Result<ModelAnswer, ExtractError> {
    Ok(ModelAnswer { scene_analysis: extract_scene_analysis(text)?, tree: extract_tree(text)? })
}

/// Whether `text` is a bare tree (its first non-blank character is `<`) rather than model text
/// whose tree must be extracted: the one rule every judge of an answer applies.
pub fn is_bare_tree(text: &str) -> bool {
    text.trim_start().starts_with('<')
}

/// The tree of an answer: a [bare tree](is_bare_tree) as it is, otherwise [`extract_tree`]'s.
/// `None` when there is no tree.
pub fn tree_text(text: &str) -> Option<std::borrow::Cow<'_, str>> {
    if is_bare_tree(text) {
        Some(std::borrow::Cow::Borrowed(text))
    } else {
        extract_tree(text).ok().map(|t| std::borrow::Cow::Owned(t.xml))
    }
}

fn is_fence(line: &str) -> bool {
    line.trim().starts_with("```")
}

/// Finds the tree in model text (see the module documentation for the rule).
pub fn extract_tree(text: &str) -> Result<ExtractedTree, ExtractError> {
    // The text without fence lines, and where each kept line started in the original.
    let mut stripped = String::with_capacity(text.len());
    let mut origins: Vec<(usize, usize)> = Vec::new();
    let mut offset = 0;
    for line in text.split('\n') {
        if !is_fence(line) {
            if !origins.is_empty() {
                stripped.push('\n');
            }
            origins.push((stripped.len(), offset));
            stripped.push_str(line);
        }
        offset += line.len() + 1;
    }
    let to_original = |at: usize| {
        let i = origins.partition_point(|&(s, _)| s <= at).saturating_sub(1);
        origins.get(i).map_or(at, |&(s, o)| o + (at - s))
    };
    let (start, end) = match last_root_start(&stripped) {
        Some(start) => {
            let end = stripped[start..].find("</root>").map_or(stripped.len(), |e| start + e + "</root>".len());
            (start, end)
        }
        None => {
            let start = stripped.find("<BehaviorTree").ok_or(ExtractError::NoTree)?;
            let end = stripped
                .rfind("</BehaviorTree>")
                .filter(|&e| e >= start)
                .map_or(stripped.len(), |e| e + "</BehaviorTree>".len());
            (start, end)
        }
    };
    Ok(ExtractedTree {
        xml: stripped[start..end].to_owned(),
        span: Span::new(to_original(start), to_original(end.saturating_sub(1)) + 1),
    })
}

fn last_root_start(text: &str) -> Option<usize> {
    text.match_indices("<root")
        .map(|(i, _)| i)
        .filter(|&i| text.as_bytes().get(i + 5).is_none_or(|&b| b.is_ascii_whitespace() || b == b'>' || b == b'/'))
        .last()
}

/// Reads the `scene_analysis:` block.
pub fn extract_scene_analysis(text: &str) -> Result<SceneAnalysis, ExtractError> {
    let lines: Vec<&str> = text.lines().collect();
    let (header, header_indent) = lines
        .iter()
        .enumerate()
        .find_map(|(i, line)| {
            let trimmed = line.trim_start();
            let rest = trimmed.strip_prefix("scene_analysis:")?;
            rest.trim().is_empty().then_some((i, line.len() - trimmed.len()))
        })
        .ok_or(ExtractError::NoSceneAnalysis)?;
    let mut fields: [Option<String>; 5] = Default::default();
    for (i, line) in lines.iter().enumerate().skip(header + 1) {
        let number = i + 1;
        let trimmed = line.trim_start();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        let indent = line.len() - trimmed.len();
        if indent <= header_indent || is_fence(line) {
            break;
        }
        let Some((key, value)) = trimmed.split_once(':') else {
            return Err(ExtractError::Malformed {
                line: number,
                reason: format!("expected 'key: value', found {trimmed:?}"),
            });
        };
        let key = key.trim();
        let Some(slot) = SCENE_FIELDS.iter().position(|f| *f == key) else {
            return Err(ExtractError::UnknownField { field: key.to_owned(), line: number });
        };
        if fields[slot].is_some() {
            return Err(ExtractError::DuplicateField { field: key.to_owned(), line: number });
        }
        fields[slot] = Some(scalar(value.trim()).map_err(|reason| ExtractError::Malformed { line: number, reason })?);
    }
    let mut take =
        |i: usize| fields[i].take().ok_or(ExtractError::MissingField { field: SCENE_FIELDS[i], line: header + 1 });
    Ok(SceneAnalysis {
        target: take(0)?,
        destination: take(1)?,
        expanded_instruction: take(2)?,
        scene_context: take(3)?,
        expected_sequence: take(4)?,
    })
}

/// A YAML flow scalar on one line.
fn scalar(raw: &str) -> Result<String, String> {
    if raw.starts_with('"') {
        let end = closing_double_quote(raw).ok_or("the double-quoted value does not close on its line")?;
        let value: String =
            serde_json::from_str(&raw[..=end]).map_err(|e| format!("bad escape in double-quoted value: {e}"))?;
        trailing(&raw[end + 1..])?;
        Ok(value)
    } else if let Some(body) = raw.strip_prefix('\'') {
        let mut value = String::new();
        let mut chars = body.char_indices().peekable();
        while let Some((i, c)) = chars.next() {
            if c == '\'' {
                if chars.peek().is_some_and(|&(_, n)| n == '\'') {
                    chars.next();
                    value.push('\'');
                    continue;
                }
                trailing(&body[i + 1..])?;
                return Ok(value);
            }
            value.push(c);
        }
        Err("the single-quoted value does not close on its line".into())
    } else {
        let plain = raw.find(" #").map_or(raw, |i| &raw[..i]).trim_end();
        Ok(plain.to_owned())
    }
}

fn closing_double_quote(raw: &str) -> Option<usize> {
    let mut escaped = false;
    for (i, c) in raw.char_indices().skip(1) {
        match c {
            '\\' if !escaped => escaped = true,
            '"' if !escaped => return Some(i),
            _ => escaped = false,
        }
    }
    None
}

fn trailing(rest: &str) -> Result<(), String> {
    let rest = rest.trim();
    if rest.is_empty() || rest.starts_with('#') {
        Ok(())
    } else {
        Err(format!("unexpected text after the quoted value: {rest:?}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ANSWER: &str = "Sure! Here is the plan.\n```yaml\nscene_analysis:\n  target: \"butter_dairy\"\n  destination: ''\n  expanded_instruction: \"Pick up the \\\"butter\\\"\"\n  scene_context: plain text # note\n  expected_sequence: 'it''s easy'\n```\nPlan:\n```xml\n<root main_tree_to_execute=\"MainTree\">\n  <BehaviorTree ID=\"MainTree\">\n    <Action ID=\"GRASP\" obj=\"butter_dairy\"/>\n  </BehaviorTree>\n</root>\n```\nDone.";

    #[test]
    fn reads_both_parts_through_fences_and_prose() {
        let answer = extract(ANSWER).unwrap();
        assert_eq!(answer.scene_analysis.target, "butter_dairy");
        assert_eq!(answer.scene_analysis.destination, "");
        assert_eq!(answer.scene_analysis.expanded_instruction, "Pick up the \"butter\"");
        assert_eq!(answer.scene_analysis.scene_context, "plain text");
        assert_eq!(answer.scene_analysis.expected_sequence, "it's easy");
        assert!(answer.tree.xml.starts_with("<root main_tree_to_execute"));
        assert!(answer.tree.xml.ends_with("</root>"));
        assert_eq!(&ANSWER[answer.tree.span.start..answer.tree.span.end], answer.tree.xml);
    }

    #[test]
    fn the_last_root_wins_and_a_cut_off_tree_runs_to_the_end() {
        let text = "<root>old</root> then <rootless> <root>\n<BehaviorTree>";
        let tree = extract_tree(text).unwrap();
        assert_eq!(tree.xml, "<root>\n<BehaviorTree>");
        assert!(tree_text("I cannot help with that.").is_none());
        assert_eq!(tree_text("  <root/>").as_deref(), Some("  <root/>"));
        assert!(is_bare_tree("\n <root/>") && !is_bare_tree("Plan:\n<root/>"));
        assert_eq!(extract_tree("no xml here"), Err(ExtractError::NoTree));
        assert_eq!(extract_tree("x <BehaviorTree ID='A'/> y").unwrap().xml, "<BehaviorTree ID='A'/> y");
    }

    #[test]
    fn scene_analysis_errors_are_precise() {
        assert_eq!(extract_scene_analysis("Plan:\n<root/>"), Err(ExtractError::NoSceneAnalysis));
        let missing = "scene_analysis:\n  target: x\n  destination: y\nPlan:";
        assert_eq!(
            extract_scene_analysis(missing),
            Err(ExtractError::MissingField { field: "expanded_instruction", line: 1 })
        );
        let unknown = "scene_analysis:\n  target: x\n  mood: happy\n";
        assert!(matches!(extract_scene_analysis(unknown), Err(ExtractError::UnknownField { line: 3, .. })));
        let open = "scene_analysis:\n  target: \"x\n";
        assert!(matches!(extract_scene_analysis(open), Err(ExtractError::Malformed { line: 2, .. })));
        let twice = "scene_analysis:\n  target: x\n  target: y\n";
        assert!(matches!(extract_scene_analysis(twice), Err(ExtractError::DuplicateField { line: 3, .. })));
    }
}
