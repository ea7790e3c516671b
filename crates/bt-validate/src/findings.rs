//! Where the checks put what they find. Of each code only the first [`MAX_PER_CODE`] findings
//! are kept; the rest are counted, so a tree of millions of offending nodes costs memory for a few
//! hundred findings, not for millions, and the verdicts still see every error.

use std::collections::HashMap;

use crate::codes::{Code, Severity};
use crate::diagnostic::Diagnostic;

/// Findings of one code kept in a report; verdicts count them all.
pub const MAX_PER_CODE: usize = 200;

/// The findings of one validation, in the order the checks made them.
#[derive(Debug, Default)]
pub struct Findings {
    kept: Vec<Diagnostic>,
    per_code: HashMap<Code, usize>,
    errors: usize,
}

impl Findings {
    /// Records `diagnostic`: kept while its code has fewer than [`MAX_PER_CODE`], else counted.
    pub fn push(&mut self, diagnostic: Diagnostic) {
        if diagnostic.is_error() {
            self.errors += 1;
        }
        let seen = self.per_code.entry(diagnostic.code).or_default();
        *seen += 1;
        if *seen <= MAX_PER_CODE {
            self.kept.push(diagnostic);
        }
    }

    /// Errors recorded so far, kept or only counted.
    pub fn errors(&self) -> usize {
        self.errors
    }

    /// The kept findings, in order. Every code recorded has at least its first finding here.
    pub fn iter(&self) -> std::slice::Iter<'_, Diagnostic> {
        self.kept.iter()
    }

    /// The kept findings followed, for each code that had more, by one note counting the rest
    /// (sorted by code).
    pub fn into_diagnostics(self) -> Vec<Diagnostic> {
        let mut out = self.kept;
        let mut dropped: Vec<(Code, usize)> = self
            .per_code
            .into_iter()
            .filter(|&(_, n)| n > MAX_PER_CODE)
            .map(|(code, n)| (code, n - MAX_PER_CODE))
            .collect();
        dropped.sort_by_key(|&(code, _)| code.as_str());
        for (code, more) in dropped {
            let mut note = Diagnostic::new(
                code,
                bt_core::Span::point(0),
                format!("{more} more {} ({}) findings not shown", code.as_str(), code.name()),
            );
            note.severity = Severity::Info;
            out.push(note);
        }
        out
    }
}

impl Extend<Diagnostic> for Findings {
    fn extend<I: IntoIterator<Item = Diagnostic>>(&mut self, items: I) {
        for d in items {
            self.push(d);
        }
    }
}

impl IntoIterator for Findings {
    type Item = Diagnostic;
    type IntoIter = std::vec::IntoIter<Diagnostic>;

    /// The kept findings (without the counting notes).
    fn into_iter(self) -> Self::IntoIter {
        self.kept.into_iter()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn past_the_cap_findings_are_counted_not_kept() {
        let mut findings = Findings::default();
        for i in 0..(MAX_PER_CODE + 5) {
            findings.push(Diagnostic::new(Code::UnknownNode, bt_core::Span::point(i), format!("node {i}")));
        }
        findings.push(Diagnostic::new(Code::MissingFormat, bt_core::Span::point(0), "no format"));
        assert_eq!(findings.iter().count(), MAX_PER_CODE + 1);
        assert_eq!(
            findings.errors(),
            MAX_PER_CODE + 5 + usize::from(Code::MissingFormat.severity() == Severity::Error)
        );
        let all = findings.into_diagnostics();
        let note = all.last().unwrap();
        assert_eq!((note.code, note.severity), (Code::UnknownNode, Severity::Info));
        assert!(note.message.starts_with("5 more "), "{}", note.message);
    }
}
