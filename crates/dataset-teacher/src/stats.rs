//! The dataset report: counts per dataset and split, primitives, tree sizes, augmentation mix,
//! failures and teacher usage.

use crate::augment::run::EPISODES_LEXICAL;
use crate::build::run::{EPISODES, FAILURES, FailureRecord};
use crate::build::store::{StoreError, committed, require_records};
use crate::records::{EpisodeRecord, action_ids, action_occurrences};
use crate::split::AUGMENTED;
use crate::teacher::Usage;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

/// Counts of one dataset.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DatasetCounts {
    /// Its split.
    pub split: String,
    /// Base records.
    pub base: usize,
    /// Augmented records.
    pub augmented: usize,
}

/// The report on a build directory.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stats {
    /// Per dataset id.
    pub datasets: BTreeMap<String, DatasetCounts>,
    /// Primitive → (occurrences, records containing it), over base records.
    pub primitives: BTreeMap<String, (usize, usize)>,
    /// Actions per base tree → trees.
    pub tree_sizes: BTreeMap<usize, usize>,
    /// Decorator kind → augmented records.
    pub decorators: BTreeMap<String, usize>,
    /// Lexical transform type → changed actions.
    pub lexical: BTreeMap<String, usize>,
    /// Base records whose tree the lexical pass changed.
    pub lexical_changed: usize,
    /// Failure stage → episodes logged failed (a later run may have redone them).
    pub failures: BTreeMap<String, usize>,
    /// Architect answers rejected before acceptance, over base records.
    pub architect_rejections: usize,
    /// Teacher usage over the records.
    pub usage: Usage,
}

impl Stats {
    /// Reads the records of `out`, which must hold a build's `episodes` records.
    pub fn of_dir(out: &Path) -> Result<Self, StoreError> {
        require_records(out, EPISODES)?;
        let base: Vec<EpisodeRecord> = committed(out, EPISODES)?;
        let augmented: Vec<EpisodeRecord> = committed(out, AUGMENTED)?;
        let lexical: Vec<EpisodeRecord> = committed(out, EPISODES_LEXICAL)?;
        let mut stats = Stats::default();
        for record in &base {
            let counts = stats.datasets.entry(record.dataset.clone()).or_default();
            counts.split = record.split.clone();
            counts.base += 1;
            let occurrences = action_occurrences(&record.conformance_xml);
            *stats.tree_sizes.entry(occurrences.len()).or_default() += 1;
            for id in &occurrences {
                stats.primitives.entry(id.clone()).or_default().0 += 1;
            }
            for id in action_ids(&record.conformance_xml) {
                stats.primitives.entry(id).or_default().1 += 1;
            }
            stats.architect_rejections += record.rejected.len();
            stats.usage.add(record.usage);
        }
        for record in &augmented {
            let counts = stats.datasets.entry(record.dataset.clone()).or_default();
            counts.split = record.split.clone();
            counts.augmented += 1;
            let kind = record.augmentation.as_ref().and_then(|a| a["decorator_type"].as_str()).unwrap_or("unknown");
            *stats.decorators.entry(kind.to_owned()).or_default() += 1;
            stats.usage.add(record.usage);
        }
        for record in &lexical {
            if let Some(changes) = record.augmentation.as_ref().and_then(|a| a["lexical"].as_array()) {
                stats.lexical_changed += 1;
                for change in changes {
                    let kind = change["transform_type"].as_str().unwrap_or("unknown");
                    *stats.lexical.entry(kind.to_owned()).or_default() += 1;
                }
            }
        }
        let failures_path = out.join(format!("{FAILURES}.jsonl"));
        if let Ok(text) = std::fs::read_to_string(&failures_path) {
            for failure in text.lines().filter_map(|l| serde_json::from_str::<FailureRecord>(l).ok()) {
                *stats.failures.entry(failure.stage).or_default() += 1;
            }
        }
        Ok(stats)
    }
}

impl std::fmt::Display for Stats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut text = String::new();
        let total_base: usize = self.datasets.values().map(|c| c.base).sum();
        let total_aug: usize = self.datasets.values().map(|c| c.augmented).sum();
        let _ = writeln!(text, "records: {} ({} base + {} augmented)", total_base + total_aug, total_base, total_aug);
        let mut per_split: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
        for counts in self.datasets.values() {
            let entry = per_split.entry(&counts.split).or_default();
            entry.0 += counts.base;
            entry.1 += counts.augmented;
        }
        for (split, (b, a)) in &per_split {
            let _ = writeln!(text, "  {split}: {} = {b} base + {a} augmented", b + a);
        }
        let _ = writeln!(
            text,
            "\nper dataset:\n  {:<70} {:>5} {:>5} {:>5} {:>7}",
            "dataset", "split", "base", "aug", "records"
        );
        for (dataset, c) in &self.datasets {
            let _ = writeln!(
                text,
                "  {dataset:<70} {:>5} {:>5} {:>5} {:>7}",
                c.split,
                c.base,
                c.augmented,
                c.base + c.augmented
            );
        }
        let _ = writeln!(text, "\nprimitives (occurrences, records) over base trees:");
        let mut primitives: Vec<_> = self.primitives.iter().collect();
        primitives.sort_by(|a, b| b.1.0.cmp(&a.1.0).then(a.0.cmp(b.0)));
        for (id, (n, records)) in primitives {
            let _ = writeln!(text, "  {id:<28} {n:>6} {records:>6}");
        }
        let trees: usize = self.tree_sizes.values().sum();
        let actions: usize = self.tree_sizes.iter().map(|(size, n)| size * n).sum();
        let _ = writeln!(text, "\nactions per base tree (mean {:.2}):", actions as f64 / trees.max(1) as f64);
        let sizes: Vec<String> = self.tree_sizes.iter().map(|(size, n)| format!("{size}:{n}")).collect();
        let _ = writeln!(text, "  {}", sizes.join(", "));
        let _ = writeln!(text, "\naugmentation mix:");
        let decorators: Vec<String> = self.decorators.iter().map(|(k, n)| format!("{k} {n}")).collect();
        let _ = writeln!(
            text,
            "  structural: {}",
            if decorators.is_empty() { "none".into() } else { decorators.join(", ") }
        );
        let lexical: Vec<String> = self.lexical.iter().map(|(k, n)| format!("{k} {n}")).collect();
        let _ = writeln!(
            text,
            "  lexical: {} trees changed; {}",
            self.lexical_changed,
            if lexical.is_empty() { "no changes".into() } else { lexical.join(", ") }
        );
        let failures: Vec<String> = self.failures.iter().map(|(k, n)| format!("{k} {n}")).collect();
        let _ = writeln!(
            text,
            "\nfailures logged: {}",
            if failures.is_empty() { "none".into() } else { failures.join(", ") }
        );
        let _ = writeln!(text, "architect answers rejected and re-asked: {}", self.architect_rejections);
        let _ = write!(
            text,
            "teacher usage: {} requests, {} prompt + {} completion tokens",
            self.usage.requests, self.usage.prompt_tokens, self.usage.completion_tokens
        );
        f.write_str(&text)
    }
}
