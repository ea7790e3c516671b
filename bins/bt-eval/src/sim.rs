//! `bt-eval sim`: run recorded or predicted trees in the symbolic world and score them.

use crate::args::{PreferArg, SimArgs};
use crate::episodes::{Episode, Recorded};
use crate::input::{Field, Issues, Record, records, seconds, text_field};
use crate::output;
use crate::report;
use anyhow::{Context, Result};
use bddl_sim::benchmark::Suite;
use bddl_sim::episode::mapping_from_json;
use bt_cli::Exit;
use bt_cli::input::{display_name, read_text};
use bt_judge::{Prompting, Runner};
use serde_json::{Map, Value, json};
use std::collections::HashMap;

/// Tree fields (what a run executes).
const TREE: [&str; 3] = ["bt_xml", "xml", "tree"];
/// Raw model text fields.
const OUTPUT: [&str; 4] = ["output", "vlm_output", "text", "raw"];

/// `experiment_2`, `2` or `"2"` → 2.
fn attempt_number(value: &Value) -> Option<u32> {
    match value {
        Value::Number(n) => n.as_u64().and_then(|n| u32::try_from(n).ok()),
        Value::String(s) => {
            let s = s.trim();
            let digits = s.strip_prefix("experiment_").or_else(|| s.strip_prefix("attempt_")).unwrap_or(s);
            digits.parse().ok()
        }
        _ => None,
    }
    .filter(|&n| n >= 1)
}

fn required<'a>(r: &'a Map<String, Value>, names: &[&'static str], what: &str) -> Result<&'a str, String> {
    match text_field(r, names)? {
        Field::Text(s) if !s.trim().is_empty() => Ok(s),
        _ => Err(format!("no `{}` ({what})", names[0])),
    }
}

/// One line's attempt, before it is run.
struct Line<'a> {
    task: &'a bddl_sim::benchmark::Task,
    model: String,
    prompting: Prompting,
    attempt: u32,
    text: String,
    mapping: Option<Vec<(String, String)>>,
    recorded: Option<Recorded>,
    time: Option<f64>,
}

fn parse_line<'a>(suite: &'a Suite, r: &Map<String, Value>, prefer: PreferArg) -> Result<Line<'a>, String> {
    let name = required(r, &["task"], "the task")?;
    let task = suite.task(name).map_err(|e| e.to_string())?;
    let model = required(r, &["model", "model_dir"], "the model")?.to_owned();
    let prompting = required(r, &["prompting", "condition"], "cot or zero-shot")?;
    let prompting =
        Prompting::parse(prompting).ok_or_else(|| format!("unknown prompting `{prompting}` (expected cot or zs)"))?;
    let attempt = match ["attempt", "experiment"].iter().find_map(|k| r.get(*k)) {
        None => return Err("no `attempt` (a number from 1, or `experiment`: \"experiment_N\")".into()),
        Some(v) => attempt_number(v).ok_or_else(|| format!("`attempt` {v} is not a number from 1"))?,
    };
    let tree = text_field(r, &TREE)?;
    let output = text_field(r, &OUTPUT)?;
    let text = match (tree, output, prefer) {
        (Field::Absent, Field::Absent, _) => return Err("no tree (`bt_xml`) and no model output (`output`)".into()),
        (Field::Text(t), _, PreferArg::Tree) | (_, Field::Text(t), PreferArg::Output) => t,
        (Field::Text(t), _, _) | (_, Field::Text(t), _) => t,
        // Both null: the model answered nothing; that is an attempt that cannot load.
        _ => "",
    }
    .to_owned();
    let mapping = mapping_from_json(r.get("mapping"))?;
    let result = r.get("result").and_then(Value::as_object);
    let recorded = result.and_then(|res| {
        let success = res.get("success")?.as_bool()?;
        let ticks = res.get("ticks").and_then(Value::as_u64).unwrap_or(0);
        Some(Recorded { success, loaded: ticks >= 1 })
    });
    let time = seconds(r, &["time", "inference_time", "seconds"])
        .or_else(|| result.and_then(|res| seconds(res, &["inference_time"])));
    Ok(Line { task, model, prompting, attempt, text, mapping, recorded, time })
}

/// `bt-eval sim`.
pub fn run(args: &SimArgs) -> Result<Exit> {
    let suite = Suite::behavior1k().context("loading the embedded BEHAVIOR-1K suite")?;
    let runner = Runner::new(
        crate::offline::validator(args.library.as_deref())?,
        args.sim.rules.rule_set(),
        args.sim.mode.exec_mode(),
    );
    let file = display_name(&args.pred);
    let text = read_text(&args.pred)?;
    let mut issues = Issues::new(args.output.quiet);
    let lines: Vec<(usize, Record)> = records(&text).collect();
    let bar = output::progress(lines.len(), args.output.quiet, "sim");
    let mut episodes: Vec<Episode> = Vec::new();
    let mut seen: HashMap<(String, Prompting, String, u32), usize> = HashMap::new();
    for (n, record) in lines {
        bar.inc(1);
        let line = match record.and_then(|r| parse_line(&suite, &r, args.prefer)) {
            Ok(line) => line,
            Err(message) => {
                bar.suspend(|| issues.skip(&file, n, message));
                continue;
            }
        };
        let key = (line.model.clone(), line.prompting, line.task.id.clone(), line.attempt);
        if let Some(first) = seen.get(&key) {
            let message = format!(
                "attempt {} of {} / {} / {} is given twice (first on line {first})",
                line.attempt, line.model, line.prompting, line.task.id
            );
            bar.suspend(|| issues.skip(&file, n, message));
            continue;
        }
        let run = match runner.run(line.task, &line.text, line.mapping) {
            Ok(run) => run,
            Err(message) => {
                bar.suspend(|| issues.skip(&file, n, message));
                continue;
            }
        };
        seen.insert(key, n);
        let attempt = (line.model, line.prompting, line.attempt);
        episodes.push(Episode::scored(line.task, attempt, &run, line.recorded, line.time));
    }
    bar.finish_and_clear();
    if episodes.is_empty() {
        anyhow::bail!("no attempt could be scored ({} input line(s) skipped)", issues.skipped());
    }
    let mut notes = vec![format!(
        "Episodes run in bddl-sim under the {} rules, {} tick semantics; the {} of each line is run.",
        runner.rules(),
        match args.sim.mode {
            bt_cli::ModeArg::Reference => "reference-executor",
            bt_cli::ModeArg::Btcpp => "BehaviorTree.CPP",
        },
        match args.prefer {
            PreferArg::Tree => "tree (`bt_xml`; the raw output where there is none)",
            PreferArg::Output => "raw output (its tree extracted; `bt_xml` where there is none)",
        }
    )];
    notes.extend(issues.note());
    let tables = report::tables(&suite, &episodes, args.sim.k, args.sim.difficulty, &notes);
    if let Some(dir) = &args.output.plot {
        crate::plot::sim(dir, &suite, &episodes, args.sim.k, args.sim.difficulty)?;
    }
    let mut extra = Map::new();
    extra.insert("command".into(), json!("sim"));
    extra.insert("rules".into(), json!(runner.rules()));
    extra.insert("k".into(), json!(args.sim.k));
    extra.insert("scored".into(), json!(episodes.len()));
    extra.insert("skipped".into(), issues.to_json());
    extra.insert("episodes".into(), report::episodes_json(&episodes));
    output::emit(&tables, &args.output, extra)?;
    issues.summary(episodes.len(), "attempt(s)");
    output::finish(episodes.len(), issues.skipped(), "attempt")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attempt_numbers() {
        assert_eq!(attempt_number(&json!("experiment_2")), Some(2));
        assert_eq!(attempt_number(&json!(3)), Some(3));
        assert_eq!(attempt_number(&json!("1")), Some(1));
        assert_eq!(attempt_number(&json!(0)), None);
        assert_eq!(attempt_number(&json!("experiment_x")), None);
        assert_eq!(attempt_number(&json!(true)), None);
    }
}
