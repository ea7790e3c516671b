//! `bt-gen --jsonl PROMPTS --out ANSWERS`: many requests with the model loaded once.
//!
//! Every input line is read and resolved before the model loads, so a bad line stops the run
//! at once with its line number. Answers are appended to --out one line at a time (written
//! and flushed whole), in input order; a rerun keeps what --out holds and answers only the ids
//! it lacks. A last line cut short by a kill is dropped and that request answered again.

use std::collections::HashSet;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::ops::ControlFlow;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use bddl_sim::benchmark::Suite;
use bt_cli::Exit;
use bt_judge::{PromptSpec, Prompting, Scene, Verifier, find_task};
use bt_plan::{Event, PlanRequest, Planner};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Deserialize;
use serde_json::json;

use crate::args::GenerateArgs;

/// One input line (other fields, such as the `subset` of `bt-data paper-splits`' prompt files,
/// are ignored).
#[derive(Debug, Deserialize)]
struct Line {
    id: serde_json::Value,
    student_prompt: Option<String>,
    instruction: Option<String>,
    actions: Option<Vec<String>>,
    conditions: Option<Vec<String>>,
    objects: Option<Vec<String>>,
    task: Option<String>,
    prompting: Option<String>,
}

/// A resolved request.
struct Job {
    id: String,
    prompt: PromptSpec,
    scene: Option<Scene>,
}

/// Runs the batch; exit 0 when every request was answered, 1 when some failed (named on
/// stderr; a rerun retries them).
pub fn run(args: &GenerateArgs, prompts: &Path, out: &Path) -> Result<Exit> {
    let jobs = read_jobs(prompts)?;
    let done = answered_ids(out)?;
    let todo: Vec<&Job> = jobs.iter().filter(|j| !done.contains(&j.id)).collect();
    eprintln!(
        "bt-gen: {} requests, {} already answered in {}, {} to go",
        jobs.len(),
        jobs.len() - todo.len(),
        out.display(),
        todo.len()
    );
    if todo.is_empty() {
        return Ok(Exit::Success);
    }
    let model = args.model.open()?;
    let planner = Planner::new(model);
    let mut file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(out)
        .with_context(|| format!("cannot open {}", out.display()))?;
    let bar = if args.json { ProgressBar::hidden() } else { ProgressBar::new(todo.len() as u64) };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} [{elapsed} < {eta}] {msg}").expect("static template"),
    );
    let settings = args.decode.settings();
    let mut failed = 0;
    for job in todo {
        let request = PlanRequest { prompt: job.prompt.clone(), image: None, settings: settings.clone() };
        let verifier = Verifier::new(&job.prompt, job.scene.clone());
        let start = Instant::now();
        let outcome = planner.plan(&request, &verifier, &mut |event| {
            if let Event::Token { index, count, .. } = event {
                bar.set_message(format!("{}: candidate {index}, {count} tokens", job.id));
            }
            ControlFlow::Continue(())
        });
        let outcome = match outcome {
            Ok(outcome) => outcome,
            Err(e) => {
                failed += 1;
                bar.suspend(|| eprintln!("bt-gen: {}: {e}", job.id));
                bar.inc(1);
                continue;
            }
        };
        let chosen = outcome.chosen();
        let line = json!({
            "id": job.id,
            "output": chosen.raw,
            "seconds": start.elapsed().as_secs_f64(),
            "prompt_tokens": chosen.prompt_tokens,
            "chosen": outcome.chosen,
            "reason": outcome.reason,
            "candidate": chosen.report(),
        });
        let mut text = serde_json::to_string(&line)?;
        text.push('\n');
        file.write_all(text.as_bytes())
            .and_then(|()| file.flush())
            .with_context(|| format!("cannot write {}", out.display()))?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    if failed > 0 {
        eprintln!("bt-gen: {failed} requests failed; rerun the same command to retry them");
        return Ok(Exit::Failure);
    }
    Ok(Exit::Success)
}

/// Reads and resolves every input line; the first bad one is an error naming its line.
fn read_jobs(path: &Path) -> Result<Vec<Job>> {
    let file = File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut suite = None;
    let mut seen = HashSet::new();
    let mut jobs = Vec::new();
    for (n, line) in BufReader::new(file).lines().enumerate() {
        let line = line.with_context(|| format!("cannot read {}", path.display()))?;
        if line.trim().is_empty() {
            continue;
        }
        let at = || format!("{}:{}", path.display(), n + 1);
        let parsed: Line = serde_json::from_str(&line).with_context(|| format!("{}: not a request line", at()))?;
        let job = resolve(parsed, &mut suite).with_context(at)?;
        if !seen.insert(job.id.clone()) {
            bail!("{}: the id {:?} appears twice", at(), job.id);
        }
        jobs.push(job);
    }
    Ok(jobs)
}

fn resolve(line: Line, suite: &mut Option<Suite>) -> Result<Job> {
    let id = match line.id {
        serde_json::Value::String(s) => s,
        serde_json::Value::Number(n) => n.to_string(),
        other => bail!("the id must be a string or a number, not {other}"),
    };
    let objects = line.objects.unwrap_or_default();
    // An episode prompt is the paper's own text; its instruction, if also given, is only a label.
    let (prompt, scene) = match (line.student_prompt, line.task, line.instruction) {
        (Some(text), None, _) => (PromptSpec::episode(&text, &objects)?, None),
        (None, None, Some(instruction)) => {
            let actions = line.actions.context("a line with `instruction` needs `actions`")?;
            (PromptSpec::student(&instruction, &actions, &line.conditions.unwrap_or_default(), &objects)?, None)
        }
        (None, Some(name), None) => {
            let suite = match suite {
                Some(s) => s,
                None => suite.insert(Suite::behavior1k().context("loading the embedded BEHAVIOR-1K suite")?),
            };
            let task = find_task(suite, &name)?;
            let prompting = line.prompting.as_deref().unwrap_or("cot");
            let kind = Prompting::parse(prompting)
                .with_context(|| format!("prompting must be `cot` or `zs`, not {prompting:?}"))?;
            (PromptSpec::benchmark(task, kind)?, Some(Scene::from_task(task)))
        }
        _ => bail!("a line needs one of `student_prompt`, `instruction` (with `actions`) or `task`"),
    };
    Ok(Job { id, prompt, scene })
}

/// The ids --out already answers. A last line without its newline (a run killed while writing)
/// is cut off so that the next answer starts on a line of its own.
fn answered_ids(out: &Path) -> Result<HashSet<String>> {
    let text = match std::fs::read_to_string(out) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(HashSet::new()),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", out.display())),
    };
    let complete = text.rfind('\n').map_or(0, |i| i + 1);
    if complete < text.len() {
        eprintln!("bt-gen: {}: dropping an unfinished last line (the run was interrupted)", out.display());
        OpenOptions::new()
            .write(true)
            .open(out)
            .and_then(|f| f.set_len(complete as u64))
            .with_context(|| format!("cannot repair {}", out.display()))?;
    }
    let mut ids = HashSet::new();
    for (n, line) in text[..complete].lines().enumerate() {
        let value: serde_json::Value = serde_json::from_str(line)
            .with_context(|| format!("{}:{}: not an answer line; fix or remove it", out.display(), n + 1))?;
        match &value["id"] {
            serde_json::Value::String(s) => ids.insert(s.clone()),
            serde_json::Value::Number(n) => ids.insert(n.to_string()),
            _ => bail!("{}:{}: an answer line without an id", out.display(), n + 1),
        };
    }
    Ok(ids)
}
