//! # bt-validate
//!
//! Judges BehaviorTree.CPP XML the way the paper scores generated trees, with three verdicts:
//!
//! * `xml_valid`: strict XML 1.0 well-formedness (one pass, no tree; roxmltree's verdicts and messages);
//! * `btcpp_valid`: BehaviorTree.CPP 4.8.2's `createTreeFromText` would accept the text with the
//!   primitive library registered: tinyxml2's leniencies and BT.CPP's quirks included (undeclared
//!   attributes rejected, `_`-prefixed ones ignored, typed port values converted at load, unused
//!   trees walked structurally but not instantiated, …). Cross-checked against the real library
//!   (the `behaviortreepy` oracle) on a corpus of hand-written cases and the reference data;
//! * `conformant`: only allowed primitives, with their required parameters and nothing else.
//!
//! Every problem is a [`Diagnostic`] with a stable [`Code`], a span, line and column in the input
//! and a fix hint where one exists. Rules BT.CPP checks only at tick are warnings.
//!
//! ```
//! use bt_validate::{Validator, Options};
//!
//! let validator = Validator::new(bt_core::Registry::pal_v1(), Options::default());
//! let report = validator.validate(r#"<root main_tree_to_execute="MainTree">
//!   <BehaviorTree ID="MainTree"><Sequence>
//!     <Action ID="GRAB" obj="cup"/>
//!   </Sequence></BehaviorTree>
//! </root>"#);
//! assert!(report.xml_valid);
//! assert!(!report.btcpp_valid);
//! let first = &report.diagnostics[1];
//! assert_eq!(first.message, "Node not recognized: GRAB");
//! assert_eq!(first.help.as_deref(), Some("did you mean GRASP? (GRAB is not a primitive of this library)"));
//! ```
//!
//! **Invariant:** rules never print; rendering is the caller's ([`render`] holds the JSON shape).

pub mod checks;
pub mod codes;
pub mod convert;
pub mod diagnostic;
pub mod findings;
pub mod render;
pub mod script;
pub mod suggest;

pub use codes::{Code, Severity, Verdict};
pub use diagnostic::Diagnostic;
pub use findings::{Findings, MAX_PER_CODE};

use bt_core::tree::Document;
use bt_core::{Registry, line_column, line_columns};
use std::collections::BTreeSet;

/// What a tree is allowed to use.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// The allowed Action primitives (a prompt's "Allowed Actions"); `None`: every primitive of the
    /// library.
    pub allowed_actions: Option<BTreeSet<String>>,
    /// The allowed Condition primitives; `None`: every condition of the library.
    pub allowed_conditions: Option<BTreeSet<String>>,
}

/// A model answer as [`Validator::check_model_output`] judged it.
#[derive(Debug, Clone)]
pub struct Checked {
    /// The verdicts; positions refer to the answer.
    pub report: Report,
    /// The tree judged (the answer itself when it is a bare tree); `None` when it has none.
    pub tree: Option<String>,
    /// The tree parsed, when it reads as a `<root>` document.
    pub document: Option<Document<'static>>,
}

/// The verdicts and findings for one input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Report {
    /// Strict XML 1.0 well-formedness.
    pub xml_valid: bool,
    /// BehaviorTree.CPP 4.8.2 would load it.
    pub btcpp_valid: bool,
    /// Only allowed primitives with their required parameters (false when there is no tree).
    pub conformant: bool,
    /// Findings, in BT.CPP's order within each verdict (the first load error is the one BT.CPP
    /// would raise).
    pub diagnostics: Vec<Diagnostic>,
}

impl Report {
    /// The first error that fails `btcpp_valid`, if any.
    pub fn load_error(&self) -> Option<&Diagnostic> {
        self.diagnostics.iter().find(|d| d.is_error() && d.code.verdict() == Verdict::Btcpp)
    }
}

/// A validator for one registry and one set of options; cheap to share across threads.
#[derive(Debug, Clone)]
pub struct Validator {
    registry: Registry,
    options: Options,
}

impl Validator {
    /// A validator for trees that run against `registry`.
    pub fn new(registry: Registry, options: Options) -> Self {
        Self { registry, options }
    }

    /// The registry trees are checked against.
    pub fn registry(&self) -> &Registry {
        &self.registry
    }

    /// Validates raw bytes: invalid UTF-8 is replaced as BT.CPP would read it byte-wise, and makes
    /// the text not well-formed.
    pub fn validate_bytes(&self, bytes: &[u8]) -> Report {
        match std::str::from_utf8(bytes) {
            Ok(text) => self.validate(text),
            Err(error) => {
                let text = String::from_utf8_lossy(bytes);
                let mut report = self.validate(&text);
                report.xml_valid = false;
                let mut d = Diagnostic::new(
                    Code::InvalidUtf8,
                    bt_core::Span::point(error.valid_up_to()),
                    format!("invalid UTF-8 at byte {}", error.valid_up_to()),
                );
                locate(&text, std::slice::from_mut(&mut d));
                report.diagnostics.insert(0, d);
                report
            }
        }
    }

    /// Validates a model's raw answer: a [bare tree](bt_core::extract::is_bare_tree) as it is,
    /// otherwise the tree is extracted first ([`bt_core::extract::extract_tree`]). Positions refer to `text`.
    pub fn validate_model_output(&self, text: &str) -> Report {
        self.check_model_output(text).report
    }

    /// [`Validator::validate_model_output`], keeping the tree it judged and that tree parsed, so
    /// a caller that goes on with the tree extracts and parses it once.
    pub fn check_model_output(&self, text: &str) -> Checked {
        if bt_core::extract::is_bare_tree(text) {
            let (report, document) = self.validate_parsed(text);
            Checked { report, tree: Some(text.to_owned()), document: document.map(Document::into_owned) }
        } else {
            self.check_extracted(text)
        }
    }

    /// Extracts the tree from model text ([`bt_core::extract::extract_tree`]) and validates it;
    /// positions refer to `text`. No tree at all is an `E022` error.
    pub fn validate_extracted(&self, text: &str) -> Report {
        self.check_extracted(text).report
    }

    fn check_extracted(&self, text: &str) -> Checked {
        let tree = match bt_core::extract::extract_tree(text) {
            Ok(tree) => tree,
            Err(e) => {
                let mut d = Diagnostic::new(Code::NoTree, bt_core::Span::point(0), e.to_string())
                    .with_help("the answer must contain <root …> … </root>");
                locate(text, std::slice::from_mut(&mut d));
                let report = Report { xml_valid: false, btcpp_valid: false, conformant: false, diagnostics: vec![d] };
                return Checked { report, tree: None, document: None };
            }
        };
        let (mut report, document) = self.validate_parsed(&tree.xml);
        // The tree is a contiguous slice of `text` unless fence lines were cut out of its middle.
        if text.get(tree.span.start..tree.span.end) == Some(tree.xml.as_str()) {
            for d in &mut report.diagnostics {
                d.span = d.span.shifted(tree.span.start);
            }
            locate(text, &mut report.diagnostics);
        }
        let document = document.map(Document::into_owned);
        Checked { report, tree: Some(tree.xml), document }
    }

    /// Validates one XML text.
    pub fn validate(&self, text: &str) -> Report {
        self.validate_parsed(text).0
    }

    /// Validates one XML text and hands back its document (`None` when it does not parse).
    fn validate_parsed<'t>(&self, text: &'t str) -> (Report, Option<Document<'t>>) {
        let mut diagnostics = Findings::default();
        let parsed = bt_core::xml::parse(text);
        let strict = checks::strict::check(text, parsed.as_ref().ok());
        let xml_valid = strict.is_none();
        let doc = match parsed {
            Ok(xml) => {
                diagnostics.extend(strict);
                match Document::from_xml(xml, &self.registry) {
                    Ok(doc) => Some(doc),
                    Err(e) => {
                        diagnostics.push(
                            Diagnostic::new(Code::MissingRoot, e.span(), e.to_string())
                                .with_help("put the trees inside <root BTCPP_format=\"4\"> … </root>"),
                        );
                        None
                    }
                }
            }
            Err(e) => {
                let help = parse_help(text, &e);
                diagnostics.push(
                    Diagnostic::new(Code::XmlParse, e.span, format!("Error parsing the XML: {e}")).with_help_opt(help),
                );
                None
            }
        };
        if let Some(doc) = &doc {
            if let Some(registered) = checks::structure::check(doc, &self.registry, &mut diagnostics) {
                checks::load::check(doc, &self.registry, &registered, &mut diagnostics);
            }
            checks::conformance::check(doc, &self.registry, &self.options, &mut diagnostics);
        }
        let failed = |verdict: Verdict| diagnostics.iter().any(|d| d.is_error() && d.code.verdict() == verdict);
        let btcpp_valid = doc.is_some() && !failed(Verdict::Btcpp);
        let unknown_nodes = diagnostics.iter().any(|d| d.code == Code::UnknownNode);
        let conformant = doc.is_some() && !failed(Verdict::Conformance) && !unknown_nodes;
        let mut diagnostics = diagnostics.into_diagnostics();
        locate(text, &mut diagnostics);
        (Report { xml_valid, btcpp_valid, conformant, diagnostics }, doc)
    }
}

/// A hint for the tinyxml2 errors models cause most.
fn parse_help(text: &str, error: &bt_core::xml::XmlError) -> Option<String> {
    use bt_core::xml::XmlErrorKind::*;
    match error.kind {
        ParsingText if text[error.span.start..].trim_start().starts_with("```") => Some(
            "remove the markdown fence after the XML (or lint the raw model output, which is extracted first)".into(),
        ),
        ParsingText => Some("nothing but comments may follow the last element".into()),
        ParsingAttribute => Some("attribute values must be quoted and each attribute given once".into()),
        MismatchedElement | Parsing => Some("check that every element is closed, in order".into()),
        _ => None,
    }
}

/// Fills in line and column of each diagnostic.
fn locate(text: &str, diagnostics: &mut [Diagnostic]) {
    if let [d] = diagnostics {
        let at = line_column(text, d.span.start);
        (d.line, d.column) = (at.line, at.column);
        return;
    }
    let offsets: Vec<usize> = diagnostics.iter().map(|d| d.span.start).collect();
    for (d, at) in diagnostics.iter_mut().zip(line_columns(text, &offsets)) {
        d.line = at.line;
        d.column = at.column;
    }
}
