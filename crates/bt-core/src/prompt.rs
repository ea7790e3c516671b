//! The student prompt the models are fine-tuned on (the reference's `SYSTEM_PROMPT` and
//! per-episode `prompt.md`): the training user text is the system prompt, a blank line, then
//! `Instruction: …` and `Allowed Actions: [ID(params), …]` (and optionally
//! `Allowed Conditions: […]`). A fine-tuned adapter expects exactly this text.

use crate::library::PrimitiveLibrary;

/// The fixed system prompt of every training record (1,129 characters, no trailing newline).
pub const STUDENT_SYSTEM_PROMPT: &str = include_str!("../data/student_system_prompt.txt");

/// Primitives the reference's prompts list without parameters although their trees give `obj`
/// (a stale PAL signature in all 50 base and 15 augmented prompts that use them): a fine-tuned
/// adapter has only ever seen `FOLD()` and `UNFOLD()`.
pub const PARAMETERLESS_IN_PROMPTS: [&str; 2] = ["FOLD", "UNFOLD"];

/// `ID(param, …)` with the library's parameter names in order (`RELEASE()`); an ID the
/// library does not know is written with `(obj)`, the shape of every other primitive.
pub fn signature(library: &PrimitiveLibrary, id: &str) -> String {
    if PARAMETERLESS_IN_PROMPTS.contains(&id) {
        return format!("{id}()");
    }
    let params = match library.primitives.get(id).or_else(|| library.conditions.get(id)) {
        Some(spec) => spec.params.keys().cloned().collect::<Vec<_>>().join(", "),
        None => "obj".into(),
    };
    format!("{id}({params})")
}

/// The per-episode prompt: `Instruction:` and `Allowed Actions:` lines (plus
/// `Allowed Conditions:` when some are given), each newline-terminated, in the order given.
/// Actions are written as signatures (`GRASP(obj)`), conditions as bare IDs (`IS_VISIBLE`):
/// that is how every training record lists them, and an adapter must see the same form.
pub fn episode_prompt(library: &PrimitiveLibrary, instruction: &str, actions: &[&str], conditions: &[&str]) -> String {
    let signatures = actions.iter().map(|id| signature(library, id)).collect::<Vec<_>>().join(", ");
    let mut text = format!("Instruction: {instruction}\nAllowed Actions: [{signatures}]\n");
    if !conditions.is_empty() {
        text.push_str(&format!("Allowed Conditions: [{}]\n", conditions.join(", ")));
    }
    text
}

/// The training user text: system prompt, a blank line, the episode prompt without its final
/// newline.
pub fn student_user_text(episode_prompt: &str) -> String {
    format!("{STUDENT_SYSTEM_PROMPT}\n\n{}", episode_prompt.strip_suffix('\n').unwrap_or(episode_prompt))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference data file `name`: `data/reference/<name>`, or `$MMBT_REFERENCE_DATA/<name>`
    /// when that variable names another copy.
    fn reference_text(name: &str) -> String {
        let dir = std::env::var_os("MMBT_REFERENCE_DATA").map_or_else(
            || std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/reference"),
            std::path::PathBuf::from,
        );
        let path = dir.join(name);
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }

    #[test]
    fn system_prompt_is_the_reference_text() {
        assert_eq!(STUDENT_SYSTEM_PROMPT.chars().count(), 1129);
        assert!(STUDENT_SYSTEM_PROMPT.starts_with("ROLE: Embodied Planner\n"));
        assert!(!STUDENT_SYSTEM_PROMPT.ends_with('\n'));
    }

    #[test]
    fn episode_prompt_lists_signatures_in_the_given_order() {
        let library = PrimitiveLibrary::pal_v1();
        let prompt = episode_prompt(&library, "put the cup in the sink", &["NAVIGATE_TO", "RELEASE", "GRASP"], &[]);
        assert_eq!(
            prompt,
            "Instruction: put the cup in the sink\nAllowed Actions: [NAVIGATE_TO(obj), RELEASE(), GRASP(obj)]\n"
        );
        let user = student_user_text(&prompt);
        assert!(user.ends_with("CONSTRAINTS:\n1. Analysis First: You MUST output the scene_analysis block before the XML.\n2. Consistency: The XML must follow the analysis (target/destination).\n3. Schema: Output ONLY the keys shown above; do NOT add extra keys.\n4. Strict Compliance: Use ONLY actions from Allowed Actions. Never hallucinate or invent actions not in the list.\n\nInstruction: put the cup in the sink\nAllowed Actions: [NAVIGATE_TO(obj), RELEASE(), GRASP(obj)]"));
    }

    #[test]
    fn reproduces_every_teacher_corpus_prompt() {
        let text = reference_text("teacher_corpus.jsonl");
        let library = PrimitiveLibrary::pal_v1();
        let mut checked = 0;
        for line in text.lines() {
            let record: serde_json::Value = serde_json::from_str(line).unwrap();
            let prompt = record["student_prompt"].as_str().unwrap();
            let instruction = prompt.lines().next().unwrap().strip_prefix("Instruction: ").unwrap();
            let list = prompt.lines().nth(1).unwrap().strip_prefix("Allowed Actions: [").unwrap().trim_end_matches(']');
            let ids: Vec<&str> = list.split("), ").map(|s| s.split('(').next().unwrap()).collect();
            assert_eq!(episode_prompt(&library, instruction, &ids, &[]), prompt);
            checked += 1;
        }
        assert_eq!(checked, 1622);
    }

    #[test]
    fn writes_actions_and_conditions_as_the_paper_training_records_do() {
        let text = reference_text("paper_splits.jsonl");
        let library = PrimitiveLibrary::pal_v1();
        let (mut checked, mut with_conditions) = (0, 0);
        for line in text.lines() {
            let record: serde_json::Value = serde_json::from_str(line).unwrap();
            let prompt = record["student_prompt"].as_str().unwrap();
            let lines: Vec<&str> = prompt.lines().collect();
            let instruction = lines[0].strip_prefix("Instruction: ").unwrap();
            let ids = |line: &str, prefix: &str| -> Option<Vec<String>> {
                let list = line.strip_prefix(prefix)?.strip_suffix(']')?;
                Some(list.split(", ").map(|s| s.split('(').next().unwrap_or(s).to_string()).collect())
            };
            // A few augmented prompts were garbled by the teacher (a tree line inside the list).
            let Some(actions) = ids(lines[1], "Allowed Actions: [") else {
                continue;
            };
            // Two-parameter and synonym signatures come from lexical augmentation, not the library.
            if lines[1]
                != format!(
                    "Allowed Actions: [{}]",
                    actions.iter().map(|a| signature(&library, a)).collect::<Vec<_>>().join(", ")
                )
            {
                continue;
            }
            let conditions = match lines.get(2) {
                Some(l) if l.starts_with("Allowed Conditions: [") => {
                    ids(l, "Allowed Conditions: [").unwrap_or_default()
                }
                _ => Vec::new(),
            };
            let (a, c): (Vec<&str>, Vec<&str>) =
                (actions.iter().map(String::as_str).collect(), conditions.iter().map(String::as_str).collect());
            let expected: String = lines[..2 + usize::from(!c.is_empty())].iter().map(|l| format!("{l}\n")).collect();
            assert_eq!(episode_prompt(&library, instruction, &a, &c), expected);
            checked += 1;
            with_conditions += usize::from(!c.is_empty());
        }
        assert!(checked > 2000, "only {checked} prompts were comparable");
        assert_eq!(with_conditions, 167, "every record with an Allowed Conditions line is compared");
    }
}
