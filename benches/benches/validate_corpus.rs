//! Throughput of bt-validate on the whole teacher corpus (1,622 trees), the reference point for
//! "≥ 10× BehaviorTree.CPP's load throughput" (compare with `python/btcpp_throughput.py`).

use bt_validate::{Options, Validator};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

fn corpus() -> Vec<String> {
    let path = mmbt_benches::reference_data("teacher_corpus.jsonl");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .map(|l| {
            let record = serde_json::from_str::<serde_json::Value>(l).expect("JSONL");
            record["conformance_xml"].as_str().expect("xml").to_owned()
        })
        .collect()
}

fn validate_corpus(c: &mut Criterion) {
    let (name, trees) = ("teacher_corpus", corpus());
    let validator = Validator::new(bt_core::Registry::pal_v1(), Options::default());
    let mut group = c.benchmark_group("validate_corpus");
    group.throughput(Throughput::Elements(trees.len() as u64));
    group.bench_function(name, |b| {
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
    group.bench_function(format!("{name}/full_strict_check"), |b| {
        b.iter(|| trees.iter().filter(|t| bt_validate::checks::strict::full_check(t).is_none()).count());
    });
    group.finish();
}

criterion_group!(benches, validate_corpus);
criterion_main!(benches);
