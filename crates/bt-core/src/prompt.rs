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

/// One entry of a prompt's `Allowed Actions: [...]` or `Allowed Conditions: [...]` list, as
/// written: `PLACE_ON_TOP(obj, surface)`, `RELEASE()`, or a bare `IS_VISIBLE`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Signature {
    /// The node ID.
    pub id: String,
    /// The parameter names in order; `None` for a bare ID written without parentheses.
    pub params: Option<Vec<String>>,
}

impl Signature {
    /// The entries of a list's inner text (`A(obj), B(obj, surface), C`), split at the commas
    /// outside parentheses; empty entries are dropped.
    pub fn parse_list(list: &str) -> Vec<Self> {
        let (mut items, mut depth, mut start) = (Vec::new(), 0usize, 0);
        for (i, c) in list.char_indices() {
            match c {
                '(' => depth += 1,
                ')' => depth = depth.saturating_sub(1),
                ',' if depth == 0 => {
                    items.push(&list[start..i]);
                    start = i + 1;
                }
                _ => {}
            }
        }
        items.push(&list[start..]);
        items.into_iter().map(str::trim).filter(|s| !s.is_empty()).map(Self::parse).collect()
    }

    /// One entry: `ID(a, b)`, `ID()` or `ID` (text after the closing parenthesis is ignored).
    pub fn parse(text: &str) -> Self {
        let text = text.trim();
        match text.split_once('(') {
            None => Self { id: text.to_owned(), params: None },
            Some((id, rest)) => {
                let inner = rest.split(')').next().unwrap_or(rest);
                let params = inner.split(',').map(str::trim).filter(|p| !p.is_empty()).map(str::to_owned).collect();
                Self { id: id.trim().to_owned(), params: Some(params) }
            }
        }
    }

    /// Whether this names a library action with the library's number of parameters: then a tree
    /// writes the library's parameter names, whatever the prompt calls them (the benchmark
    /// prompts write `PLACE_INSIDE(destination)`, their trees `obj`; and `FOLD()` is written
    /// without its `obj`, see [`PARAMETERLESS_IN_PROMPTS`]). A synonym or another number of
    /// parameters is the prompt's own declaration.
    pub fn is_library_action(&self, library: &PrimitiveLibrary) -> bool {
        library.primitives.get(&self.id).is_some_and(|spec| {
            PARAMETERLESS_IN_PROMPTS.contains(&self.id.as_str()) || spec.params.len() == self.param_names().len()
        })
    }

    /// The parameter names, none for a bare ID.
    pub fn param_names(&self) -> &[String] {
        self.params.as_deref().unwrap_or_default()
    }

    /// Whether a tree node can be written from this signature: the ID is a letter followed by
    /// letters, digits and `_`; every parameter is a lowercase attribute name other than `name`
    /// (BT.CPP's own attribute), none twice. The error says what is wrong.
    pub fn check(&self) -> Result<(), &'static str> {
        let identifier = |s: &str, first: fn(&char) -> bool, rest: fn(&char) -> bool| {
            s.chars().next().is_some_and(|c| first(&c)) && s.chars().all(|c| rest(&c) || c == '_')
        };
        if !identifier(&self.id, char::is_ascii_alphabetic, char::is_ascii_alphanumeric) {
            return Err("an ID is a letter followed by letters, digits and '_'");
        }
        let params = self.param_names();
        for (i, p) in params.iter().enumerate() {
            let lower = |c: &char| c.is_ascii_lowercase() || c.is_ascii_digit();
            if !identifier(p, char::is_ascii_lowercase, lower) || p == "name" {
                return Err(
                    "a parameter is a lowercase letter followed by lowercase letters, digits and '_', not 'name'",
                );
            }
            if params[..i].contains(p) {
                return Err("a parameter is named twice");
            }
        }
        Ok(())
    }
}

impl std::fmt::Display for Signature {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.params {
            None => f.write_str(&self.id),
            Some(params) => write!(f, "{}({})", self.id, params.join(", ")),
        }
    }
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
    fn signatures_parse_and_print_as_written() {
        let list = Signature::parse_list(" PLACE_ON_TOP(obj, surface), RELEASE(),IS_VISIBLE , ");
        let written: Vec<String> = list.iter().map(ToString::to_string).collect();
        assert_eq!(written, ["PLACE_ON_TOP(obj, surface)", "RELEASE()", "IS_VISIBLE"]);
        assert_eq!(list[0].param_names(), ["obj", "surface"]);
        assert_eq!(list[2].params, None);
        assert!(list.iter().all(|s| s.check().is_ok()));
        let library = PrimitiveLibrary::pal_v1();
        let library_form: Vec<bool> = Signature::parse_list(
            "GRASP(obj), GRAB(obj), PLACE_ON_TOP(obj, surface), FOLD(), RELEASE(), PLACE_INSIDE(destination)",
        )
        .iter()
        .map(|s| s.is_library_action(&library))
        .collect();
        assert_eq!(library_form, [true, false, false, true, true, true]);
        for (bad, reason) in [
            ("9LIVES(obj)", "an ID is"),
            ("GRAB(Obj)", "lowercase"),
            ("GRAB(name)", "not 'name'"),
            ("GRAB(obj, obj)", "twice"),
            ("GR AB(obj)", "an ID is"),
            ("GRAB(obj=\"x\")", "lowercase"),
        ] {
            let err = Signature::parse(bad).check().unwrap_err();
            assert!(err.contains(reason), "{bad}: {err}");
        }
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
