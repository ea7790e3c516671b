//! Where the checks put what they find. Of each code only the first [`MAX_PER_CODE`] findings
//! are kept; the rest are counted, so a tree of millions of offending nodes costs memory for a few
//! hundred findings, not for millions, and the verdicts still see every error.

use crate::codes::{Code, Severity};
use crate::diagnostic::Diagnostic;

/// Findings of one code kept in a report; verdicts count them all.
pub const MAX_PER_CODE: usize = 200;

/// The findings of one validation, in the order the checks made them.
#[derive(Debug)]
pub struct Findings {
    kept: Vec<Diagnostic>,
    /// Findings recorded per code, indexed by the code's place in [`Code::ALL`].
    per_code: [usize; Code::ALL.len()],
    errors: usize,
}

impl Default for Findings {
    fn default() -> Self {
        Self { kept: Vec::new(), per_code: [0; Code::ALL.len()], errors: 0 }
    }
}

impl Findings {
    /// Records `diagnostic`: kept while its code has fewer than [`MAX_PER_CODE`], else counted.
    pub fn push(&mut self, diagnostic: Diagnostic) {
        if diagnostic.is_error() {
            self.errors += 1;
        }
        let seen = &mut self.per_code[diagnostic.code as usize];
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
        let mut dropped: Vec<(Code, usize)> = Code::ALL
            .iter()
            .zip(self.per_code)
            .filter(|&(_, n)| n > MAX_PER_CODE)
            .map(|(&code, n)| (code, n - MAX_PER_CODE))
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
    fn each_code_counts_in_its_own_place() {
        for (place, &code) in Code::ALL.iter().enumerate() {
            assert_eq!(code as usize, place, "{}", code.as_str());
        }
    }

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
