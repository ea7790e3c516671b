//! Parses every problem file shipped by the PyPI package bddl 3.6.0.
//!
//! The activity directory (`…/site-packages/bddl/activity_definitions`) comes from
//! `BDDL_ACTIVITY_DIR` (`.ci/run` installs bddl and sets it); the test is skipped without it.

mod common;

use bddl_sim::bddl::{Formula, Problem, parse_problem};
use common::problem_files;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Files that bddl 3.6.0 itself reads but that are malformed, with the reason. None so far: the
/// two oddities of the corpus (a stray `\` in wash_a_baseball_cap, a second goal expression in
/// loading_the_car) are skipped by bddl and land in `Problem::ignored`.
const KNOWN_MALFORMED: &[(&str, &str)] = &[];

/// The connective names a formula uses, for the summary.
fn connectives(f: &Formula, out: &mut std::collections::BTreeMap<&'static str, usize>) {
    let (name, children): (&'static str, Vec<&Formula>) = match f {
        Formula::Atom(_) => ("atom", vec![]),
        Formula::Not(e) => ("not", vec![e]),
        Formula::And(v) => ("and", v.iter().collect()),
        Formula::Or(v) => ("or", v.iter().collect()),
        Formula::Imply(a, b) => ("imply", vec![a, b]),
        Formula::ForAll { body, .. } => ("forall", vec![body]),
        Formula::Exists { body, .. } => ("exists", vec![body]),
        Formula::ForN { body, .. } => ("forn", vec![body]),
        Formula::ForPairs { body, .. } => ("forpairs", vec![body]),
        Formula::ForNPairs { body, .. } => ("fornpairs", vec![body]),
    };
    *out.entry(name).or_default() += 1;
    for c in children {
        connectives(c, out);
    }
}

#[test]
fn every_bddl_3_6_0_problem_file_parses() {
    let Some(dir) = std::env::var_os("BDDL_ACTIVITY_DIR").map(PathBuf::from) else {
        eprintln!("SKIPPED: set BDDL_ACTIVITY_DIR to bddl 3.6.0's activity_definitions directory (.ci/run does)");
        return;
    };
    if !dir.is_dir() {
        eprintln!("SKIPPED: BDDL_ACTIVITY_DIR={} is not a directory", dir.display());
        return;
    }
    let files = problem_files(&dir).expect("activity directory readable");
    assert!(files.len() >= 1000, "bddl 3.6.0 ships 1016 problem files, found {} in {}", files.len(), dir.display());
    let texts: Vec<(String, String)> = files
        .iter()
        .map(|f| {
            let activity = f.parent().and_then(Path::file_name).and_then(|n| n.to_str()).unwrap_or("").to_owned();
            (activity, std::fs::read_to_string(f).unwrap_or_else(|e| panic!("{}: {e}", f.display())))
        })
        .collect();

    let start = Instant::now();
    let results: Vec<Result<Problem, _>> = texts.iter().map(|(_, t)| parse_problem(t)).collect();
    let elapsed = start.elapsed();

    let mut parsed = 0;
    let mut rejected = Vec::new();
    let mut expected_failures = 0;
    let mut used = std::collections::BTreeMap::new();
    for ((activity, _), result) in texts.iter().zip(&results) {
        let known = KNOWN_MALFORMED.iter().find(|(a, _)| a == activity);
        match (result, known) {
            (Ok(p), None) => {
                parsed += 1;
                connectives(&p.goal, &mut used);
                assert!(!p.objects.is_empty() && !p.init.is_empty(), "{activity}: empty objects or init");
                for i in &p.ignored {
                    eprintln!("note: {activity}: {}: ignored {}", i.pos, i.what);
                }
            }
            (Err(e), Some((_, why))) => {
                expected_failures += 1;
                eprintln!("known malformed: {activity}: {e} ({why})");
            }
            (Ok(_), Some(_)) => {
                rejected.push(format!("{activity}: listed as malformed but parses; drop it from the list"))
            }
            (Err(e), None) => rejected.push(format!("{activity}: {e}")),
        }
    }
    for r in &rejected {
        eprintln!("rejected: {r}");
    }
    eprintln!(
        "parsed {parsed} / {} problem files ({expected_failures} known malformed) in {:.1} ms, {:.0} files/s; goal constructs: {used:?}",
        files.len(),
        elapsed.as_secs_f64() * 1e3,
        files.len() as f64 / elapsed.as_secs_f64().max(1e-9),
    );
    assert!(rejected.is_empty(), "{} file(s) rejected:\n{}", rejected.len(), rejected.join("\n"));
    assert_eq!(parsed + expected_failures, files.len());
    assert_eq!(parsed, files.len() - KNOWN_MALFORMED.len());
}

/// Cut and mutated corpus files must give errors (with a position inside the text), never panics.
#[test]
fn mutated_corpus_files_never_panic() {
    let Some(dir) = std::env::var_os("BDDL_ACTIVITY_DIR").map(PathBuf::from).filter(|d| d.is_dir()) else {
        eprintln!("SKIPPED: set BDDL_ACTIVITY_DIR to bddl 3.6.0's activity_definitions directory (.ci/run does)");
        return;
    };
    let files = problem_files(&dir).expect("activity directory readable");
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = move |n: usize| {
        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        usize::try_from(seed >> 33).unwrap_or(0) % n.max(1)
    };
    for file in files.iter().step_by(20) {
        let text = std::fs::read_to_string(file).expect("readable");
        let chars: Vec<char> = text.chars().collect();
        let last_close = chars.iter().rposition(|&c| c == ')').expect("a problem ends in `)`");
        for _ in 0..40 {
            let cut: String = chars[..next(last_close + 1)].iter().collect();
            let e = parse_problem(&cut).expect_err("a prefix without the last `)` is incomplete");
            assert!(e.pos.line as usize <= cut.lines().count() + 1, "{}: {e}", file.display());
            let mut mutated = chars.clone();
            let at = next(mutated.len());
            mutated[at] = ['(', ')', ';', '-', '?', ' ', 'x'][next(7)];
            let _ = parse_problem(&mutated.iter().collect::<String>());
        }
    }
}
