//! Findings: a code, a message, where in the input, and a hint where one exists.

use crate::codes::{Code, Severity};
use bt_core::Span;
use serde::Serialize;
use std::borrow::Cow;

/// One finding about one input.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Diagnostic {
    /// The rule.
    #[serde(serialize_with = "code_str")]
    pub code: Code,
    /// Severity (usually the code's).
    pub severity: Severity,
    /// What is wrong, in BT.CPP's terms where BT.CPP has a message.
    pub message: Cow<'static, str>,
    /// Byte range in the input.
    pub span: Span,
    /// 1-based line of `span.start` in the input.
    pub line: usize,
    /// 1-based column (characters) of `span.start`.
    pub column: usize,
    /// How to fix it, where we know.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub help: Option<Cow<'static, str>>,
}

fn code_str<S: serde::Serializer>(code: &Code, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(code.as_str())
}

impl Diagnostic {
    /// A finding with the code's severity; line and column are filled in by the validator.
    pub fn new(code: Code, span: Span, message: impl Into<Cow<'static, str>>) -> Self {
        Self { code, severity: code.severity(), message: message.into(), span, line: 0, column: 0, help: None }
    }

    /// This finding with a fix hint.
    pub fn with_help(mut self, help: impl Into<Cow<'static, str>>) -> Self {
        self.help = Some(help.into());
        self
    }

    /// This finding with `help` when there is one.
    pub fn with_help_opt(mut self, help: Option<String>) -> Self {
        self.help = help.map(Cow::Owned);
        self
    }

    /// Whether this finding fails a verdict.
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}
