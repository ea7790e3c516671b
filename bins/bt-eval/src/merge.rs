//! `bt-eval merge`: the `--format json` outputs of `bench --shard 1/N` … `N/N` joined into the
//! tables of the whole run.
//!
//! Each file must be a `bench` JSON document with its run description, its shard and its
//! episodes. All must describe the same run and the same number of shards, every shard must come
//! exactly once, and each shard's episodes must be exactly its units in order; anything else is an
//! error naming the files. The joined episodes are then printed by [`crate::bench::emit`] as shard
//! 1/1, which is what the unsharded run prints.

use crate::args::MergeArgs;
use crate::bench::{self, BenchResult, RunInfo, unplanned_in_order};
use crate::report::episode_from_json;
use crate::shard::Shard;
use anyhow::{Context, Result, bail};
use bddl_sim::benchmark::Suite;
use bt_cli::Exit;
use bt_cli::input::{display_name, read_text};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};

/// One shard file, read.
struct ShardFile {
    name: String,
    run: RunInfo,
    shard: Shard,
    result: BenchResult,
}

fn read_shard(path: &std::path::Path) -> Result<ShardFile> {
    let name = display_name(path);
    let not_bench = || format!("{name} is not the JSON output of `bt-eval bench --format json`");
    let doc: Value = serde_json::from_str(&read_text(path)?).with_context(not_bench)?;
    if doc.get("command").and_then(Value::as_str) != Some("bench") {
        bail!(not_bench());
    }
    let run: RunInfo = serde_json::from_value(doc.get("run").cloned().unwrap_or(Value::Null))
        .with_context(|| format!("{name}: no readable run description (`run`); was it written by this bt-eval?"))?;
    let shard_field = |key: &str| doc.get("shard").and_then(|s| s.get(key)).and_then(Value::as_u64);
    let (Some(index), Some(count)) = (shard_field("index"), shard_field("count")) else {
        bail!("{name}: no shard (`shard.index`, `shard.count`)");
    };
    let shard: Shard = format!("{index}/{count}").parse().map_err(|e| anyhow::anyhow!("{name}: shard {e}"))?;
    let episodes = doc
        .get("episodes")
        .and_then(Value::as_array)
        .with_context(|| format!("{name}: no `episodes`"))?
        .iter()
        .enumerate()
        .map(|(i, e)| episode_from_json(e).map_err(|m| anyhow::anyhow!("{name}: episode {}: {m}", i + 1)))
        .collect::<Result<Vec<_>>>()?;
    let unplanned: Vec<String> = serde_json::from_value(doc.get("unplanned").cloned().unwrap_or(Value::Null))
        .with_context(|| format!("{name}: no `unplanned` list"))?;
    let result = BenchResult { run: run.clone(), shard, episodes, unplanned };
    Ok(ShardFile { name, run, shard, result })
}

/// The first field in which two run descriptions differ, with both values.
fn difference(a: &RunInfo, b: &RunInfo) -> Option<(String, String, String)> {
    let (Value::Object(a), Value::Object(b)) = (serde_json::json!(a), serde_json::json!(b)) else { return None };
    a.iter().find(|(k, v)| b.get(*k) != Some(*v)).map(|(k, v)| (k.clone(), v.to_string(), b[k].to_string()))
}

/// Checks that `file`'s episodes are exactly the units of its shard.
fn check_units(file: &ShardFile) -> Result<()> {
    let units = file.run.units();
    let slice = &units[file.shard.range(units.len())];
    let episodes = &file.result.episodes;
    if episodes.len() != slice.len() {
        bail!(
            "{}: shard {} of this run has {} work unit(s), the file {} episode(s)",
            file.name,
            file.shard,
            slice.len(),
            episodes.len()
        );
    }
    for (n, (e, &(task, prompting, attempt))) in episodes.iter().zip(slice).enumerate() {
        let expected = (&file.run.tasks[task], prompting, attempt);
        if (&e.task, e.prompting, e.attempt) != expected || e.model != file.run.model {
            bail!(
                "{}: episode {} is {} / {} / attempt {} of `{}`, expected {} / {} / attempt {} of `{}`",
                file.name,
                n + 1,
                e.task,
                e.prompting,
                e.attempt,
                e.model,
                expected.0,
                expected.1,
                expected.2,
                file.run.model
            );
        }
    }
    Ok(())
}

/// `bt-eval merge`.
pub fn run(args: &MergeArgs) -> Result<Exit> {
    let suite = Suite::behavior1k().context("loading the embedded BEHAVIOR-1K suite")?;
    let files = args.shards.iter().map(|p| read_shard(p)).collect::<Result<Vec<_>>>()?;
    let first = &files[0];
    let mut by_index: BTreeMap<usize, &ShardFile> = BTreeMap::new();
    for file in &files {
        if let Some((field, theirs, ours)) = difference(&first.run, &file.run) {
            bail!(
                "{} and {} are shards of different runs: `{field}` is {theirs} in the first, {ours} in the second",
                first.name,
                file.name
            );
        }
        if file.shard.count != first.shard.count {
            bail!(
                "{} is shard {} but {} is shard {}: shards of one run have the same count",
                first.name,
                first.shard,
                file.name,
                file.shard
            );
        }
        if let Some(other) = by_index.insert(file.shard.index, file) {
            bail!("{} and {} are both shard {}: each shard must be given once", other.name, file.name, file.shard);
        }
        for task in &file.run.tasks {
            suite.task(task).map_err(|e| anyhow::anyhow!("{}: {e}", file.name))?;
        }
        check_units(file)?;
    }
    let count = first.shard.count;
    let missing: Vec<String> =
        (1..=count).filter(|i| !by_index.contains_key(i)).map(|i| format!("{i}/{count}")).collect();
    if !missing.is_empty() {
        bail!("shard(s) {} of the run are missing (given: {})", missing.join(", "), files.len());
    }
    let unplanned: BTreeSet<String> = files.iter().flat_map(|f| f.result.unplanned.iter().cloned()).collect();
    let merged = BenchResult {
        run: first.run.clone(),
        shard: Shard::WHOLE,
        episodes: by_index.values().flat_map(|f| f.result.episodes.iter().cloned()).collect(),
        unplanned: unplanned_in_order(&first.run.tasks, &unplanned),
    };
    bench::emit(&suite, &merged, &args.output)?;
    if !args.output.quiet {
        eprintln!("bt-eval: {} shard(s) merged, {} attempt(s)", files.len(), merged.episodes.len());
    }
    Ok(Exit::Success)
}
