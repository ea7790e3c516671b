//! The teacher's prompt templates, kept as data files (`data/dataset/prompts/`), and their
//! rendering by plain `{key}` replacement.

use std::path::Path;

/// The Scene Analysis template (`{instruction}`).
pub const SCENE_ANALYSIS: &str = include_str!("../../../../data/dataset/prompts/scene_analysis.md");
/// The Architect template (`{instruction}`, `{scene_analysis}`).
pub const ARCHITECT: &str = include_str!("../../../../data/dataset/prompts/architect.md");
/// The fixed system prompt of every training record (bt-core owns it: bt-gen builds the same prompt).
pub use bt_core::prompt::STUDENT_SYSTEM_PROMPT;

/// The two teacher templates.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Prompts {
    /// Scene Analysis.
    pub scene_analysis: String,
    /// Architect.
    pub architect: String,
}

impl Default for Prompts {
    fn default() -> Self {
        Self { scene_analysis: SCENE_ANALYSIS.into(), architect: ARCHITECT.into() }
    }
}

impl Prompts {
    /// Reads `scene_analysis.md` and `architect.md` from `dir`.
    pub fn from_dir(dir: &Path) -> std::io::Result<Self> {
        Ok(Self {
            scene_analysis: std::fs::read_to_string(dir.join("scene_analysis.md"))?,
            architect: std::fs::read_to_string(dir.join("architect.md"))?,
        })
    }
}

/// Replaces every `{key}` of `template` by its value, in the order given.
pub fn render(template: &str, values: &[(&str, &str)]) -> String {
    values.iter().fold(template.to_owned(), |text, (key, value)| text.replace(&format!("{{{key}}}"), value))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn templates_carry_their_placeholders_and_render_plainly() {
        assert_eq!(SCENE_ANALYSIS.matches("{instruction}").count(), 2);
        assert!(ARCHITECT.contains("{scene_analysis}"));
        assert_eq!(STUDENT_SYSTEM_PROMPT.len(), 1129);
        assert_eq!(render("a {x} b {x} {y}", &[("x", "1"), ("y", "{x}")]), "a 1 b 1 {x}");
    }
}
