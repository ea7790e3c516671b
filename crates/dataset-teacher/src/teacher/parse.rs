//! Reading the teacher's answers as the reference does.

/// The content of the first markdown fence of `text` (its info string, such as `yaml`, dropped),
/// if there is one.
fn first_fence(text: &str) -> Option<&str> {
    let start = text.find("```")?;
    let after = &text[start + 3..];
    let body_start = after.find('\n').map_or(after.len(), |i| i + 1);
    let info = after[..body_start].trim();
    let body = if info.chars().all(|c| c.is_ascii_alphanumeric()) { &after[body_start..] } else { after };
    Some(body.find("```").map_or(body, |end| &body[..end]))
}

/// The scene analysis of an answer: the first fence's content if any, else the text from the
/// first `scene_analysis:` (or legacy `semantic_state:`) marker, else the text; stripped.
/// `None` when that is empty.
pub fn scene_analysis(answer: &str) -> Option<String> {
    let text = match first_fence(answer) {
        Some(fenced) => fenced,
        None => ["scene_analysis:", "semantic_state:"]
            .iter()
            .find_map(|marker| answer.find(marker).map(|i| &answer[i..]))
            .unwrap_or(answer),
    };
    let text = text.trim();
    (!text.is_empty()).then(|| text.to_owned())
}

/// The tree of an Architect answer: inside the first fence if there is one, from the first
/// `<root` to the last `</root>`; without `<root`, from the first `<BehaviorTree` to the last
/// `</BehaviorTree>` (or the end). `None` when there is neither.
pub fn architect_xml(answer: &str) -> Option<String> {
    let text = first_fence(answer).filter(|f| f.contains("<root") || f.contains("<BehaviorTree")).unwrap_or(answer);
    let span = |open: &str, close: &str| {
        let start = text.find(open)?;
        let end = text.rfind(close).filter(|&e| e >= start).map_or(text.len(), |e| e + close.len());
        Some(text[start..end].trim().to_owned())
    };
    span("<root", "</root>").or_else(|| span("<BehaviorTree", "</BehaviorTree>"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_analysis_comes_from_a_fence_or_the_marker() {
        assert_eq!(
            scene_analysis("Sure!\n```yaml\nscene_analysis:\n  target: \"cup\"\n```\nbye").as_deref(),
            Some("scene_analysis:\n  target: \"cup\"")
        );
        assert_eq!(
            scene_analysis("Here:\nscene_analysis:\n  target: x\n").as_deref(),
            Some("scene_analysis:\n  target: x")
        );
        assert_eq!(scene_analysis("  \n"), None);
    }

    #[test]
    fn the_tree_runs_from_the_first_root_to_the_last_close() {
        let answer = "```xml\n<root a=\"1\"><BehaviorTree/></root>\n```";
        assert_eq!(architect_xml(answer).as_deref(), Some("<root a=\"1\"><BehaviorTree/></root>"));
        assert_eq!(
            architect_xml("x <BehaviorTree ID=\"M\"><Sequence/></BehaviorTree> y").as_deref(),
            Some("<BehaviorTree ID=\"M\"><Sequence/></BehaviorTree>")
        );
        assert_eq!(architect_xml("no tree here"), None);
    }
}
