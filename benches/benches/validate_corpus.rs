//! Throughput of bt-validate on the whole teacher corpus (1,622 trees), the reference point for
//! "≥ 10× BehaviorTree.CPP's load throughput" (compare with `python/btcpp_throughput.py`).
//! Falls back to the committed case corpus when ../shared/data is absent.

use bt_validate::{Options, Validator};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::path::Path;

fn corpus() -> (String, Vec<String>) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let teacher = root.join("../shared/data/teacher_corpus.jsonl");
    let (name, path, field) = if teacher.exists() {
        ("teacher_corpus", teacher, "conformance_xml")
    } else {
        eprintln!("../shared/data is absent: benchmarking the committed case corpus instead");
        ("case_corpus", root.join("crates/bt-validate/tests/fixtures/cases.jsonl"), "xml")
    };
    let text = std::fs::read_to_string(&path).expect("corpus readable");
    let trees = text
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).expect("JSONL")[field].as_str().expect("xml").to_owned())
        .collect();
    (name.to_owned(), trees)
}

fn validate_corpus(c: &mut Criterion) {
    let (name, trees) = corpus();
    let validator = Validator::new(bt_core::Registry::pal_v1(), Options::default());
    let mut group = c.benchmark_group("validate_corpus");
    group.throughput(Throughput::Elements(trees.len() as u64));
    group.bench_function(&name, |b| {
        b.iter(|| trees.iter().filter(|t| validator.validate(t).btcpp_valid).count());
    });
    // The validator is shared by reference across threads: every core works on its own share.
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    group.bench_function(format!("{name}/{threads}_threads"), |b| {
        b.iter(|| {
            let chunk = trees.len().div_ceil(threads);
            std::thread::scope(|s| {
                let handles: Vec<_> = trees
                    .chunks(chunk)
                    .map(|part| s.spawn(|| part.iter().filter(|t| validator.validate(t).btcpp_valid).count()))
                    .collect();
                handles.into_iter().map(|h| h.join().expect("no panic")).sum::<usize>()
            })
        });
    });
    let registry = bt_core::Registry::pal_v1();
    group.bench_function(format!("{name}/parse_only"), |b| {
        b.iter(|| trees.iter().filter(|t| bt_core::parse(t, &registry).is_ok()).count());
    });
    group.bench_function(format!("{name}/roxmltree_strict_xml"), |b| {
        b.iter(|| trees.iter().filter(|t| bt_validate::checks::strict::full_check(t).is_none()).count());
    });
    group.finish();
}

criterion_group!(benches, validate_corpus);
criterion_main!(benches);
