//! The simulation metrics: success rate on the first attempt, Pass@k and BT validity, per task
//! and over a set of tasks.
//!
//! One task (for one model and prompting) has numbered attempts, 1, 2, 3, … ([`TaskAttempts`]),
//! each with a success flag (the BDDL goal holds at the end) and a BT-validity flag.
//!
//! | metric | per task | edge cases |
//! |---|---|---|
//! | **SR** ([`TaskAttempts::first_attempt`]) | attempt 1 succeeded | no attempt 1: undefined (the task leaves the SR average), even when later attempts exist |
//! | **Pass@k, the paper's** ([`TaskAttempts::pass_any`]) | any of attempts 1..=k succeeded | attempts numbered above k are ignored; missing attempts count as not successful; none of 1..=k present: undefined |
//! | **Pass@k, unbiased** ([`TaskAttempts::pass_unbiased`], [`pass_at_k`]) | 1 − C(n−c, k) / C(n, k) over all `n` attempts with `c` successes (Chen et al. 2021): the probability that k attempts drawn without replacement contain a success | undefined when n < k or k = 0; equals the paper's when n = k |
//! | **BT-valid** | per attempt: the tree loads; per task ([`TaskAttempts::first_attempt_valid`]): attempt 1's tree loads | per task: no attempt 1: undefined, as for SR |
//!
//! This is how the reference's `experiments/sync_results.py` computed them: SR from
//! `experiment_1` alone, Pass@3 from whichever of `experiment_{1,2,3}` exist. Over tasks
//! ([`summarize_tasks`]): SR and Pass@k (paper) are the share of tasks, among those where they are
//! defined, that score 1 (a [`Ratio`]: 9/15); the unbiased Pass@k is the mean over the tasks where
//! it is defined; BT-valid is reported both as the share of all attempts and as the share of tasks
//! whose attempt 1 is BT-valid (the paper's denominator is the tasks, like SR's).
//!
//! The paper's Table II groups the 15 tasks into three difficulty classes by their number
//! ([`paper_difficulty`]); the reference's experiment tracker has its own low / medium / high
//! classes, which the suite carries.
//!
//! ```
//! use metrics::sim::{AttemptOutcome, TaskAttempts, pass_at_k};
//!
//! let mut t = TaskAttempts::default();
//! t.insert(1, AttemptOutcome { success: false, bt_valid: true }).unwrap();
//! t.insert(3, AttemptOutcome { success: true, bt_valid: true }).unwrap();
//! assert_eq!(t.first_attempt(), Some(false));
//! assert_eq!(t.pass_any(3), Some(true));   // attempt 2 is missing: not a success
//! assert_eq!(t.pass_any(2), Some(false));  // attempt 3 is not among the first 2
//! assert_eq!(t.pass_unbiased(3), None);    // n = 2 < k = 3
//! assert_eq!(t.pass_unbiased(1), Some(0.5));
//! assert!(t.insert(3, AttemptOutcome { success: false, bt_valid: false }).is_err());
//! assert!((pass_at_k(5, 2, 2).unwrap() - 0.7).abs() < 1e-12); // 1 − C(3,2)/C(5,2) = 1 − 3/10
//! ```

use crate::stats::{MeanStd, Ratio, mean_std};
use serde::Serialize;
use std::collections::BTreeMap;

/// What one attempt gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct AttemptOutcome {
    /// The goal held at the end of the episode.
    pub success: bool,
    /// The tree was a valid behaviour tree.
    pub bt_valid: bool,
}

/// An attempt number given twice (or attempt 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BadAttempt(pub u32);

impl std::fmt::Display for BadAttempt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0 == 0 {
            write!(f, "attempts are numbered from 1")
        } else {
            write!(f, "attempt {} is given twice", self.0)
        }
    }
}

impl std::error::Error for BadAttempt {}

/// The numbered attempts of one task.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize)]
pub struct TaskAttempts {
    attempts: BTreeMap<u32, AttemptOutcome>,
}

impl TaskAttempts {
    /// Records attempt `number` (1-based); an attempt 0 or one already recorded is refused.
    pub fn insert(&mut self, number: u32, outcome: AttemptOutcome) -> Result<(), BadAttempt> {
        if number == 0 || self.attempts.contains_key(&number) {
            return Err(BadAttempt(number));
        }
        self.attempts.insert(number, outcome);
        Ok(())
    }

    /// The attempts in number order.
    pub fn iter(&self) -> impl Iterator<Item = (u32, &AttemptOutcome)> {
        self.attempts.iter().map(|(n, o)| (*n, o))
    }

    /// Attempt `number`, if recorded.
    pub fn get(&self, number: u32) -> Option<&AttemptOutcome> {
        self.attempts.get(&number)
    }

    /// How many attempts.
    pub fn len(&self) -> usize {
        self.attempts.len()
    }

    /// No attempt at all.
    pub fn is_empty(&self) -> bool {
        self.attempts.is_empty()
    }

    /// How many attempts succeeded.
    pub fn successes(&self) -> usize {
        self.attempts.values().filter(|o| o.success).count()
    }

    /// SR: whether attempt 1 succeeded; `None` without an attempt 1.
    pub fn first_attempt(&self) -> Option<bool> {
        self.attempts.get(&1).map(|o| o.success)
    }

    /// Per-task BT validity: whether attempt 1's tree is BT-valid; `None` without an attempt 1.
    pub fn first_attempt_valid(&self) -> Option<bool> {
        self.attempts.get(&1).map(|o| o.bt_valid)
    }

    /// The paper's Pass@k: whether any of attempts 1..=k succeeded; `None` when none of them exists.
    pub fn pass_any(&self, k: u32) -> Option<bool> {
        let mut first_k = self.attempts.range(1..=k).peekable();
        first_k.peek()?;
        Some(first_k.any(|(_, o)| o.success))
    }

    /// The unbiased Pass@k estimate over all attempts ([`pass_at_k`]); `None` when fewer than `k`.
    pub fn pass_unbiased(&self, k: u32) -> Option<f64> {
        pass_at_k(self.len(), self.successes(), k as usize)
    }
}

/// The unbiased Pass@k estimator for `n` samples with `c` successes: 1 − C(n−c, k) / C(n, k),
/// computed as 1 − ∏_{i=n−c+1}^{n} (1 − k/i) to stay exact for large `n`. `None` when `n < k`,
/// `k = 0` or `c > n`.
pub fn pass_at_k(n: usize, c: usize, k: usize) -> Option<f64> {
    if k == 0 || n < k || c > n {
        return None;
    }
    if n - c < k {
        return Some(1.0);
    }
    let none_of_k: f64 = (n - c + 1..=n).map(|i| 1.0 - k as f64 / i as f64).product();
    Some(1.0 - none_of_k)
}

/// The simulation metrics over a set of tasks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SimSummary {
    /// Tasks with at least one attempt.
    pub tasks: usize,
    /// Attempts, all tasks together.
    pub attempts: usize,
    /// BT-valid attempts, of all attempts.
    pub bt_valid: Ratio,
    /// Tasks whose attempt 1 is BT-valid, of the tasks that have an attempt 1.
    pub bt_valid_tasks: Ratio,
    /// Tasks whose attempt 1 succeeded, of the tasks that have an attempt 1.
    pub sr: Ratio,
    /// Tasks with a success among attempts 1..=k, of the tasks with any of them.
    pub pass_any: Ratio,
    /// The unbiased Pass@k, averaged over the tasks with at least k attempts.
    pub pass_unbiased: Option<MeanStd>,
    /// The k of Pass@k.
    pub k: u32,
}

/// Aggregates tasks (see the [module docs](self)).
pub fn summarize_tasks<'a>(tasks: impl IntoIterator<Item = &'a TaskAttempts>, k: u32) -> SimSummary {
    let mut s = SimSummary {
        tasks: 0,
        attempts: 0,
        bt_valid: Ratio::default(),
        bt_valid_tasks: Ratio::default(),
        sr: Ratio::default(),
        pass_any: Ratio::default(),
        pass_unbiased: None,
        k,
    };
    let mut unbiased = Vec::new();
    for task in tasks.into_iter().filter(|t| !t.is_empty()) {
        s.tasks += 1;
        s.attempts += task.len();
        for (_, o) in task.iter() {
            s.bt_valid.add(o.bt_valid);
        }
        if let Some(sr) = task.first_attempt() {
            s.sr.add(sr);
        }
        if let Some(valid) = task.first_attempt_valid() {
            s.bt_valid_tasks.add(valid);
        }
        if let Some(pass) = task.pass_any(k) {
            s.pass_any.add(pass);
        }
        unbiased.extend(task.pass_unbiased(k));
    }
    s.pass_unbiased = mean_std(unbiased);
    s
}

/// The paper's Table II difficulty classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PaperDifficulty {
    /// Tasks 00, 01, 05, 06, 15, 16, 18.
    Easy,
    /// Tasks 07, 09, 12, 17, 19.
    Medium,
    /// Tasks 02, 13, 14.
    Hard,
}

impl PaperDifficulty {
    /// The three, in table order.
    pub const ALL: [PaperDifficulty; 3] = [PaperDifficulty::Easy, PaperDifficulty::Medium, PaperDifficulty::Hard];
}

impl std::fmt::Display for PaperDifficulty {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PaperDifficulty::Easy => "easy",
            PaperDifficulty::Medium => "medium",
            PaperDifficulty::Hard => "hard",
        })
    }
}

/// The paper's class of the BEHAVIOR-1K task numbered `task` (its folder prefix: 0 for
/// `00_turning_on_radio`); `None` for a task the paper does not classify.
pub fn paper_difficulty(task: u32) -> Option<PaperDifficulty> {
    match task {
        0 | 1 | 5 | 6 | 15 | 16 | 18 => Some(PaperDifficulty::Easy),
        7 | 9 | 12 | 17 | 19 => Some(PaperDifficulty::Medium),
        2 | 13 | 14 => Some(PaperDifficulty::Hard),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task(outcomes: &[(u32, bool, bool)]) -> TaskAttempts {
        let mut t = TaskAttempts::default();
        for &(n, success, bt_valid) in outcomes {
            t.insert(n, AttemptOutcome { success, bt_valid }).expect("distinct");
        }
        t
    }

    #[test]
    fn unbiased_estimator_by_hand() {
        assert_eq!(pass_at_k(3, 0, 3), Some(0.0));
        assert_eq!(pass_at_k(3, 1, 3), Some(1.0));
        assert!((pass_at_k(3, 1, 1).unwrap() - 1.0 / 3.0).abs() < 1e-12);
        // n = 4, c = 1, k = 2: 1 − C(3,2)/C(4,2) = 1 − 3/6.
        assert_eq!(pass_at_k(4, 1, 2), Some(0.5));
        // n = 10, c = 3, k = 3: 1 − C(7,3)/C(10,3) = 1 − 35/120.
        assert!((pass_at_k(10, 3, 3).unwrap() - (1.0 - 35.0 / 120.0)).abs() < 1e-12);
        assert_eq!(pass_at_k(2, 1, 3), None);
        assert_eq!(pass_at_k(2, 1, 0), None);
        assert_eq!(pass_at_k(2, 3, 1), None);
        assert_eq!(pass_at_k(200, 200, 100), Some(1.0));
    }

    #[test]
    fn missing_and_extra_attempts() {
        let t = task(&[(2, true, true), (3, false, true)]);
        assert_eq!((t.first_attempt(), t.pass_any(3)), (None, Some(true)));
        let t = task(&[(4, true, true)]);
        assert_eq!(t.pass_any(3), None);
        assert_eq!(TaskAttempts::default().pass_any(3), None);
        assert_eq!(task(&[]).first_attempt(), None);
        let mut t = task(&[(1, true, true)]);
        assert_eq!(t.insert(0, AttemptOutcome { success: true, bt_valid: true }), Err(BadAttempt(0)));
        assert_eq!(t.insert(1, AttemptOutcome { success: true, bt_valid: true }), Err(BadAttempt(1)));
        assert_eq!(BadAttempt(1).to_string(), "attempt 1 is given twice");
    }

    #[test]
    fn summary_by_hand() {
        let tasks = [
            task(&[(1, true, true), (2, true, true), (3, true, true)]), // SR 1, Pass 1, unbiased 1
            task(&[(1, false, false), (2, true, true), (3, false, true)]), // SR 0, Pass 1, unbiased 1
            task(&[(1, false, false), (2, false, false), (3, false, true)]), // SR 0, Pass 0, unbiased 0
            task(&[(2, true, true)]),                                   // no SR, Pass 1, unbiased undefined
            task(&[]),                                                  // ignored
        ];
        let s = summarize_tasks(&tasks, 3);
        assert_eq!((s.tasks, s.attempts), (4, 10));
        assert_eq!(s.bt_valid, Ratio::new(7, 10));
        // Per task, attempt 1: valid, invalid, invalid; the fourth task has no attempt 1.
        assert_eq!(s.bt_valid_tasks, Ratio::new(1, 3));
        assert_eq!(s.sr, Ratio::new(1, 3));
        assert_eq!(s.pass_any, Ratio::new(3, 4));
        let u = s.pass_unbiased.unwrap();
        assert!((u.mean - 2.0 / 3.0).abs() < 1e-12 && u.n == 3);
        let s1 = summarize_tasks(&tasks, 1);
        assert_eq!(s1.pass_any, Ratio::new(1, 3)); // = SR when k = 1 and every attempt 1 exists
        assert_eq!(s1.pass_unbiased.unwrap().n, 4);
    }

    #[test]
    fn paper_classes_cover_the_fifteen_tasks() {
        let suite = [0, 1, 2, 5, 6, 7, 9, 12, 13, 14, 15, 16, 17, 18, 19];
        let count = |class| suite.iter().filter(|&&t| paper_difficulty(t) == Some(class)).count();
        assert_eq!(
            (count(PaperDifficulty::Easy), count(PaperDifficulty::Medium), count(PaperDifficulty::Hard)),
            (7, 5, 3)
        );
        assert_eq!(paper_difficulty(2), Some(PaperDifficulty::Hard));
        assert_eq!(paper_difficulty(11), None);
        assert_eq!(PaperDifficulty::Medium.to_string(), "medium");
    }
}
