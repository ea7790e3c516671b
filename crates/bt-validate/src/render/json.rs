//! The JSON shape of a report, a public contract: `{"id","xml_valid","btcpp_valid","conformant",
//! "diagnostics":[{"code","severity","message","line","column","help"?}]}`.

use crate::Report;
use crate::codes::Severity;
use serde::Serialize;

/// One report as JSON.
#[derive(Debug, Serialize)]
pub struct JsonReport<'a> {
    /// The input's id (the file name when none was given).
    pub id: &'a str,
    /// See [`Report::xml_valid`].
    pub xml_valid: bool,
    /// See [`Report::btcpp_valid`].
    pub btcpp_valid: bool,
    /// See [`Report::conformant`].
    pub conformant: bool,
    /// The findings.
    pub diagnostics: Vec<JsonDiagnostic<'a>>,
}

/// One finding as JSON.
#[derive(Debug, Serialize)]
pub struct JsonDiagnostic<'a> {
    /// Stable code (`E009`).
    pub code: &'static str,
    /// Kebab-case rule name.
    pub name: &'static str,
    /// `error`, `warning` or `info`.
    pub severity: Severity,
    /// The message.
    pub message: &'a str,
    /// 1-based line in the input.
    pub line: usize,
    /// 1-based column in the input.
    pub column: usize,
    /// Fix hint.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub help: Option<&'a str>,
}

impl<'a> JsonReport<'a> {
    /// The JSON view of `report` for input `id`.
    pub fn new(id: &'a str, report: &'a Report) -> Self {
        Self {
            id,
            xml_valid: report.xml_valid,
            btcpp_valid: report.btcpp_valid,
            conformant: report.conformant,
            diagnostics: report
                .diagnostics
                .iter()
                .map(|d| JsonDiagnostic {
                    code: d.code.as_str(),
                    name: d.code.name(),
                    severity: d.severity,
                    message: &d.message,
                    line: d.line,
                    column: d.column,
                    help: d.help.as_deref(),
                })
                .collect(),
        }
    }
}
