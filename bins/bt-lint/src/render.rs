//! Human-readable output: rustc-style snippets (annotate-snippets) and a verdict line per input.

use annotate_snippets::{AnnotationKind, Group, Level, Renderer, Snippet};
use bt_validate::{Report, Severity};
use std::fmt::Write;

/// Output settings.
pub struct Style {
    /// Use ANSI colours.
    pub color: bool,
    /// Errors only.
    pub quiet: bool,
    /// Notes too.
    pub verbose: bool,
}

impl Style {
    fn shows(&self, severity: Severity) -> bool {
        match severity {
            Severity::Error => true,
            Severity::Warning => !self.quiet,
            Severity::Info => self.verbose,
        }
    }

    fn paint(&self, text: &str, ansi: &str) -> String {
        if self.color { format!("\x1b[{ansi}m{text}\x1b[0m") } else { text.to_owned() }
    }
}

/// The diagnostics of one input and its verdict line.
pub fn human(id: &str, source: &str, report: &Report, style: &Style) -> String {
    let renderer = if style.color { Renderer::styled() } else { Renderer::plain() };
    let mut out = String::new();
    for d in report.diagnostics.iter().filter(|d| style.shows(d.severity)) {
        let level = match d.severity {
            Severity::Error => Level::ERROR,
            Severity::Warning => Level::WARNING,
            Severity::Info => Level::NOTE,
        };
        let end = d.span.end.max(d.span.start).min(source.len());
        let start = d.span.start.min(end);
        let label = format!("{} ({})", d.code.name(), d.code.as_str());
        let mut group: Group<'_> = level.clone().primary_title(d.message.as_ref()).id(d.code.as_str()).element(
            Snippet::source(source)
                .path(id)
                .annotation(AnnotationKind::Primary.span(start..end.max(start)).label(label)),
        );
        if let Some(help) = &d.help {
            group = group.element(Level::HELP.message(help.as_ref()));
        }
        let _ = writeln!(out, "{}\n", renderer.render(&[group]));
    }
    let mark = |ok: bool| if ok { style.paint("yes", "32") } else { style.paint("no", "31") };
    let _ = writeln!(
        out,
        "{id}: xml_valid {}, btcpp_valid {}, conformant {}",
        mark(report.xml_valid),
        mark(report.btcpp_valid),
        mark(report.conformant)
    );
    out
}

/// The closing line.
pub fn summary(total: usize, clean: usize, unreadable: usize, style: &Style) -> String {
    let mut line = format!("{total} input(s): {clean} load in BehaviorTree.CPP and conform, {} do not", total - clean);
    if unreadable > 0 {
        let _ = write!(line, ", {unreadable} could not be read");
    }
    if clean == total && unreadable == 0 { style.paint(&line, "32") } else { style.paint(&line, "1") }
}
