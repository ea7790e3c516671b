//! Episodes per second: the calibration corpus's recorded trees replayed in the symbolic world
//! (`bddl_sim::episode::run_episode`, OmniGibson rules, each record's mapping), on one core.
//! Uses the records of `data/reference/b1k_calibration.jsonl` whose task is in the embedded
//! 15-task suite.

use bddl_sim::benchmark::Suite;
use bddl_sim::episode::{EpisodeSetup, mapping_from_json, run_episode};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

struct Episode {
    task: usize,
    xml: String,
    setup: EpisodeSetup,
}

fn episodes(suite: &Suite) -> Vec<Episode> {
    let path = mmbt_benches::reference_data("b1k_calibration.jsonl");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .filter_map(|line| serde_json::from_str::<serde_json::Value>(line).ok())
        .filter_map(|record| {
            let task_name = record["task"].as_str()?;
            let task = suite.tasks().iter().position(|t| t.id == task_name)?;
            let xml = record["bt_xml"].as_str()?.to_owned();
            let mut setup = suite.tasks()[task].setup(suite.tasks()[task].rules());
            setup.mapping = mapping_from_json(record.get("mapping")).ok()?;
            Some(Episode { task, xml, setup })
        })
        .collect()
}

fn sim_episode(c: &mut Criterion) {
    let suite = Suite::behavior1k().expect("the embedded suite loads");
    let episodes = episodes(&suite);
    let mut group = c.benchmark_group("sim_episode");
    group.throughput(Throughput::Elements(episodes.len() as u64));
    group.bench_function(format!("calibration_replay/{}_episodes", episodes.len()), |b| {
        b.iter(|| {
            episodes.iter().filter(|e| run_episode(&suite.tasks()[e.task].problem, &e.xml, &e.setup).success).count()
        });
    });
    group.finish();
}

criterion_group!(benches, sim_episode);
criterion_main!(benches);
