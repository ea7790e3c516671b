//! Builds the initial [`World`] of every problem file shipped by bddl 3.6.0 and evaluates its goal.
//!
//! The activity directory comes from `BDDL_ACTIVITY_DIR` (as in `bddl_corpus.rs`); the test is
//! skipped without it. An initial state is a sampling recipe, so almost no goal holds in it.

mod common;

use bddl_sim::bddl::parse_problem;
use bddl_sim::goal::{EvalOptions, ForN, evaluate_goal};
use bddl_sim::world::World;
use common::problem_files;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[test]
fn every_initial_state_evaluates_its_goal() {
    let Some(dir) = std::env::var_os("BDDL_ACTIVITY_DIR").map(PathBuf::from).filter(|d| d.is_dir()) else {
        eprintln!("SKIPPED: set BDDL_ACTIVITY_DIR to bddl 3.6.0's activity_definitions directory (.ci/run does)");
        return;
    };
    let files = problem_files(&dir).expect("activity directory readable");
    assert!(files.len() >= 1000, "bddl 3.6.0 ships 1016 problem files, found {}", files.len());
    let at_least = EvalOptions { forn: ForN::AtLeast, ..EvalOptions::default() };
    let (mut evaluated, mut conditions, mut satisfied_conditions) = (0usize, 0usize, 0usize);
    let (mut build_time, mut clone_time, mut eval_time) = (Duration::ZERO, Duration::ZERO, Duration::ZERO);
    let (mut max_steps, mut max_steps_at) = (0u64, String::new());
    let mut already = Vec::new();
    let mut notes = 0usize;
    let mut forn_differs = 0usize;
    let mut failures = Vec::new();
    for file in &files {
        let label = file.strip_prefix(&dir).unwrap_or(file).display().to_string();
        let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{label}: {e}"));
        let problem = parse_problem(&text).unwrap_or_else(|e| panic!("{label}: {e}"));
        let start = Instant::now();
        let world = match World::from_problem(&problem) {
            Ok(w) => w,
            Err(e) => {
                failures.push(format!("{label}: world: {e}"));
                continue;
            }
        };
        build_time += start.elapsed();
        let start = Instant::now();
        let clones: Vec<World> = (0..10).map(|_| world.clone()).collect();
        clone_time += start.elapsed();
        assert!(clones.iter().all(|c| c == &world), "{label}: a clone equals its original");
        notes += world.notes().len();
        for n in world.notes() {
            eprintln!("note: {label}: {n}");
        }
        let start = Instant::now();
        let report = evaluate_goal(&problem, &world, &EvalOptions::default());
        let lenient = evaluate_goal(&problem, &world, &at_least);
        eval_time += start.elapsed();
        match (report, lenient) {
            (Ok(r), Ok(l)) => {
                evaluated += 1;
                let n = problem.goal_conditions().len();
                assert_eq!(r.satisfied.len() + r.unsatisfied.len(), n, "{label}");
                assert!(r.satisfied.iter().chain(&r.unsatisfied).all(|&i| i < n), "{label}");
                assert_eq!(r.success, r.unsatisfied.is_empty(), "{label}");
                forn_differs += usize::from(l.satisfied != r.satisfied);
                conditions += n;
                satisfied_conditions += r.satisfied.len();
                if r.steps > max_steps {
                    (max_steps, max_steps_at) = (r.steps, label.clone());
                }
                if r.success {
                    already.push(label.clone());
                }
            }
            (Err(e), _) | (_, Err(e)) => failures.push(format!("{label}: goal: {e}")),
        }
    }
    for f in &failures {
        eprintln!("failed: {f}");
    }
    for a in &already {
        eprintln!("goal already holds initially: {a}");
    }
    eprintln!(
        "evaluated {evaluated} / {} problems: {} already satisfied initially; {satisfied_conditions} / {conditions} \
         goal conditions hold initially; {notes} build notes; {forn_differs} problem(s) where at-least forn changes a verdict; world build {:.1} µs/problem, clone {:.2} µs, goal evaluation \
         (exact + at-least) {:.1} µs/problem; most nodes visited: {max_steps} ({max_steps_at})",
        files.len(),
        already.len(),
        build_time.as_secs_f64() * 1e6 / evaluated.max(1) as f64,
        clone_time.as_secs_f64() * 1e6 / (10 * evaluated.max(1)) as f64,
        eval_time.as_secs_f64() * 1e6 / evaluated.max(1) as f64,
    );
    assert!(failures.is_empty(), "{} problem(s) failed:\n{}", failures.len(), failures.join("\n"));
    assert_eq!(evaluated, files.len());
    assert!(already.len() * 20 < evaluated, "an initial state is not expected to satisfy its goal");
}
