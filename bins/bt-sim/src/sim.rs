//! The subcommands.

use crate::args::{BatchArgs, PlanArgs, RunArgs, TasksArgs};
use anyhow::{Context, Result, bail};
use bddl_sim::bddl::{Binder, Formula};
use bddl_sim::benchmark::{Suite, Task};
use bddl_sim::episode::{EpisodeResult, EpisodeSetup, mapping_from_json, run_episode};
use bddl_sim::planner::{self, PlanOptions};
use bt_cli::input::read_text;
use bt_cli::{Exit, ModeArg, RulesArg};
use serde_json::{Map, Value, json};
use std::io::Write;

fn setup(task: &Task, rules: RulesArg, exec: ModeArg, mapping: Option<Vec<(String, String)>>) -> EpisodeSetup {
    EpisodeSetup { mode: exec.exec_mode(), mapping, ..task.setup(task.rules_for(rules.rule_set())) }
}

fn suite() -> Result<Suite> {
    Suite::behavior1k().context("loading the embedded BEHAVIOR-1K suite")
}

/// A goal condition in BDDL notation.
pub fn render(f: &Formula) -> String {
    let binder = |b: &Binder| format!("(?{} - {})", b.variable, b.category);
    let list = |head: &str, es: &[Formula]| format!("({head} {})", es.iter().map(render).collect::<Vec<_>>().join(" "));
    match f {
        Formula::Atom(a) => {
            format!("({} {})", a.predicate, a.args.iter().map(|x| format!("?{x}")).collect::<Vec<_>>().join(" "))
        }
        Formula::Not(e) => format!("(not {})", render(e)),
        Formula::And(es) => list("and", es),
        Formula::Or(es) => list("or", es),
        Formula::Imply(a, b) => format!("(imply {} {})", render(a), render(b)),
        Formula::ForAll { binder: b, body } => format!("(forall {} {})", binder(b), render(body)),
        Formula::Exists { binder: b, body } => format!("(exists {} {})", binder(b), render(body)),
        Formula::ForN { count, binder: b, body } => format!("(forn ({count}) {} {})", binder(b), render(body)),
        Formula::ForPairs { first, second, body } => {
            format!("(forpairs {} {} {})", binder(first), binder(second), render(body))
        }
        Formula::ForNPairs { count, first, second, body } => {
            format!("(fornpairs ({count}) {} {} {})", binder(first), binder(second), render(body))
        }
    }
}

fn failure_json(result: &EpisodeResult) -> Value {
    result.failure.as_ref().map_or(Value::Null, |f| json!({"action": f.action, "obj": f.obj, "reason": f.reason}))
}

/// `bt-sim run`.
pub fn run(args: &RunArgs) -> Result<Exit> {
    let suite = suite()?;
    let task = suite.task(&args.task)?;
    let xml = read_text(&args.bt)?;
    let result = run_episode(&task.problem, &xml, &setup(task, args.rules, args.mode, None));
    let mut out = std::io::stdout().lock();
    if args.json {
        let mut value = serde_json::to_value(&result).context("serialising the result")?;
        if let Value::Object(map) = &mut value {
            map.insert("task".into(), json!(task.id));
            if !args.trace {
                map.remove("trace");
            }
        }
        writeln!(out, "{value}")?;
    } else {
        let conditions = task.problem.goal_conditions();
        let name = |i: &usize| conditions.get(*i).map_or_else(|| format!("#{i}"), |c| format!("#{i} {}", render(c)));
        writeln!(out, "task:        {} ({}, {})", task.id, task.activity, task.difficulty)?;
        writeln!(out, "success:     {}", result.success)?;
        writeln!(out, "bt status:   {} ({} ticks; {})", result.bt_status, result.ticks, result.outcome)?;
        writeln!(out, "satisfied:   {}/{}", result.satisfied.len(), result.satisfied.len() + result.unsatisfied.len())?;
        for i in &result.satisfied {
            writeln!(out, "  + {}", name(i))?;
        }
        for i in &result.unsatisfied {
            writeln!(out, "  - {}", name(i))?;
        }
        match &result.failure {
            Some(f) => writeln!(out, "first failure: {} {}: {}", f.action, f.obj.as_deref().unwrap_or("-"), f.reason)?,
            None => writeln!(out, "first failure: none")?,
        }
        if let Some(e) = &result.load_error {
            writeln!(out, "load error:  {e}")?;
        }
        if let Some(e) = &result.error {
            writeln!(out, "error:       {e}")?;
        }
        if result.aborted {
            writeln!(out, "aborted:     a simulator crash ended the episode")?;
        }
        if args.trace {
            writeln!(out, "trace:")?;
            for (n, s) in result.trace.iter().enumerate() {
                let obj = match (&s.obj, &s.grounded) {
                    (Some(o), Some(g)) if o != g => format!("{o} -> {g}"),
                    (Some(o), _) => o.clone(),
                    (None, Some(g)) => g.clone(),
                    (None, None) => "-".into(),
                };
                let status = if s.short_circuit {
                    "SUCCESS (goal short-circuit)".to_owned()
                } else if s.success {
                    "SUCCESS".to_owned()
                } else {
                    format!("FAILURE: {}", s.reason.as_deref().unwrap_or(""))
                };
                writeln!(out, "  {:>3}. {} {obj} [{}] {status}", n + 1, s.action, s.path)?;
            }
        }
    }
    if let Some(e) = &result.error {
        bail!("{e}");
    }
    Ok(if result.success { Exit::Success } else { Exit::Failure })
}

/// One batch record: its task, tree and mapping; the rest is passed through.
fn batch_line(suite: &Suite, line: &str, args: &BatchArgs) -> Result<Value> {
    let value: Value = serde_json::from_str(line).context("not JSON")?;
    let Value::Object(mut record) = value else { bail!("not a JSON object") };
    let name = record.get("task").context("no `task`")?.as_str().context("`task` is not a string")?;
    let task = suite.task(name)?;
    let xml = record.remove("bt_xml").context("no `bt_xml`")?;
    let xml = xml.as_str().context("`bt_xml` is not a string")?;
    let mapping = mapping_from_json(record.get("mapping")).map_err(anyhow::Error::msg)?;
    let result = run_episode(&task.problem, xml, &setup(task, args.rules, args.mode, mapping));
    if let Some(e) = &result.error {
        bail!("task {}: {e}", task.id);
    }
    let mut out: Map<String, Value> = record;
    out.insert("success".into(), json!(result.success));
    out.insert("bt_status".into(), json!(result.bt_status));
    out.insert("satisfied".into(), json!(result.satisfied));
    out.insert("unsatisfied".into(), json!(result.unsatisfied));
    out.insert("ticks".into(), json!(result.ticks));
    out.insert("failure".into(), failure_json(&result));
    if let Some(e) = &result.load_error {
        out.insert("load_error".into(), json!(e));
    }
    Ok(Value::Object(out))
}

/// `bt-sim batch`.
pub fn batch(args: &BatchArgs) -> Result<Exit> {
    let suite = suite()?;
    let text = read_text(&args.jsonl)?;
    let mut out = std::io::stdout().lock();
    let mut malformed = 0usize;
    for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        match batch_line(&suite, line, args) {
            Ok(value) => writeln!(out, "{value}")?,
            Err(e) => {
                malformed += 1;
                let message = format!("{e:#}");
                eprintln!("bt-sim: error: line {}: {message}", n + 1);
                writeln!(out, "{}", json!({"line": n + 1, "error": message}))?;
            }
        }
    }
    if malformed > 0 {
        eprintln!("bt-sim: {malformed} malformed line(s)");
        return Ok(Exit::Error);
    }
    Ok(Exit::Success)
}

/// `bt-sim tasks`.
pub fn tasks(args: &TasksArgs) -> Result<Exit> {
    let suite = suite()?;
    let mut out = std::io::stdout().lock();
    for t in suite.tasks() {
        if args.json {
            let value = json!({
                "id": t.id,
                "difficulty": t.difficulty,
                "activity": t.activity,
                "goal_conditions": t.problem.goal_conditions().len(),
            });
            writeln!(out, "{value}")?;
        } else {
            writeln!(out, "{:<44} {:<7} {}", t.id, t.difficulty.to_string(), t.activity)?;
        }
    }
    Ok(Exit::Success)
}

/// `bt-sim plan`: the planner's linear tree on stdout, a summary (and its replay) on stderr.
pub fn plan(args: &PlanArgs) -> Result<Exit> {
    let suite = suite()?;
    let task = suite.task(&args.task)?;
    let rules = task.rules_for(args.rules.rule_set());
    let options = PlanOptions { max_nodes: args.max_nodes, ..PlanOptions::default() };
    let found = planner::plan(&task.problem, &rules, &options).with_context(|| format!("plan: task {}", task.id))?;
    let xml = found.to_xml();
    let replay = run_episode(&task.problem, &xml, &task.setup(rules));
    println!("{}", xml.trim_end());
    eprintln!(
        "bt-sim: {}: {} steps ({} states expanded); replay: success {}",
        task.id,
        found.steps.len(),
        found.expanded,
        replay.success
    );
    Ok(if replay.success { Exit::Success } else { Exit::Failure })
}
