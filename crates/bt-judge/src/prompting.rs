//! The benchmark's two prompt conditions.

use std::fmt;

use serde::Serialize;

/// Chain-of-thought or zero-shot: which of a benchmark task's prompts the model is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Prompting {
    /// Chain of thought: the prompt adds a `Workflow:` hint.
    Cot,
    /// Zero-shot.
    #[serde(rename = "zs")]
    #[cfg_attr(feature = "clap", value(name = "zs", alias = "zero-shot"))]
    ZeroShot,
}

impl Prompting {
    /// Both, in table order.
    pub const ALL: [Prompting; 2] = [Prompting::Cot, Prompting::ZeroShot];

    /// `cot`, or `zs` / `zero-shot` / `zero_shot` / `zeroshot` (any case, surrounding blanks ignored).
    pub fn parse(text: &str) -> Option<Prompting> {
        match text.trim().to_ascii_lowercase().as_str() {
            "cot" => Some(Prompting::Cot),
            "zs" | "zero-shot" | "zero_shot" | "zeroshot" => Some(Prompting::ZeroShot),
            _ => None,
        }
    }

    /// The suite's key (`cot`, `zs`).
    pub fn key(self) -> &'static str {
        match self {
            Prompting::Cot => "cot",
            Prompting::ZeroShot => "zs",
        }
    }
}

impl fmt::Display for Prompting {
    /// `cot` or `zero-shot`, as the tables print it.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Prompting::Cot => "cot",
            Prompting::ZeroShot => "zero-shot",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        for (text, p) in [("cot", Prompting::Cot), (" ZS ", Prompting::ZeroShot), ("zero_shot", Prompting::ZeroShot)] {
            assert_eq!(Prompting::parse(text), Some(p), "{text}");
        }
        assert_eq!(Prompting::parse("few-shot"), None);
        assert_eq!((Prompting::ZeroShot.key(), Prompting::ZeroShot.to_string()), ("zs", "zero-shot".to_owned()));
        assert_eq!(serde_json::to_string(&Prompting::ALL).unwrap(), r#"["cot","zs"]"#);
    }
}
