//! One generation: resolve the prompt and scene, plan (draw, verify, repair, choose), print.

use std::ops::ControlFlow;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use bddl_sim::benchmark::Suite;
use bt_cli::Exit;
use bt_judge::{PromptSpec, Scene, Verifier, find_task};
use bt_plan::{Event, PlanOutcome, PlanRequest, Planner, Settings};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use vlm_burn::processing::image::load_image;

use crate::args::GenerateArgs;

/// Runs the command; the exit status says whether the chosen tree passes verification.
pub fn run(args: &GenerateArgs) -> Result<Exit> {
    let model_path = args.model.path()?;
    let (prompt, scene) = resolve_prompt(args)?;
    let settings = Settings { constrain: args.decode.constrained() && !args.raw, ..args.decode.settings() };
    let image = args.image.as_deref().map(load_image).transpose()?;
    let spinner = spinner(args, "loading model");
    let load_start = Instant::now();
    let model = args.model.open()?;
    let load_time = load_start.elapsed();
    if image.is_some() && !model.takes_images() {
        bail!("{} is a text-only model ({}); drop --image", model_path.display(), model.kind);
    }
    let planner = Planner::new(model);
    let verifier = Verifier::new(&prompt, scene);
    let request = PlanRequest { prompt, image, settings };
    let mut on_event = |event: Event<'_>| {
        match event {
            Event::Started { index, repair } => {
                let what = if repair { "repairing" } else { "generating" };
                spinner.set_message(format!("candidate {index}: {what}"));
                if args.verbose {
                    spinner.suspend(|| eprintln!("--- candidate {index}{} ---", if repair { " (repair)" } else { "" }));
                }
            }
            Event::Token { index, count, token } => {
                spinner.set_message(format!("candidate {index}: {count} tokens"));
                if args.verbose
                    && let Ok(piece) = planner.model().tokenizer.decode(&[token], true)
                {
                    spinner.suspend(|| eprint!("{piece}"));
                }
            }
            Event::Verified { index, verdict, .. } => {
                if args.verbose {
                    spinner.suspend(|| eprintln!("\ncandidate {index}: {}", verdict.summary()));
                }
            }
        }
        ControlFlow::Continue(())
    };
    let outcome = planner.plan(&request, &verifier, &mut on_event)?;
    spinner.finish_and_clear();
    if let Some(path) = &args.groot {
        write_groot(outcome.chosen().xml(), path)?;
    }
    print(args, model_path, &outcome, load_time, verifier.scene().map(|s| s.name.as_str()))?;
    Ok(if outcome.chosen().passes() { Exit::Success } else { Exit::Failure })
}

/// The prompt and, when the symbolic state is known, the scene.
fn resolve_prompt(args: &GenerateArgs) -> Result<(PromptSpec, Option<Scene>)> {
    if let Some(name) = &args.task {
        let suite = Suite::behavior1k().context("loading the embedded BEHAVIOR-1K suite")?;
        let task = find_task(&suite, name)?;
        return Ok((PromptSpec::benchmark(task, args.prompt)?, Some(Scene::from_task(task))));
    }
    let instruction = args.instruction.as_deref().unwrap_or_default();
    let prompt = if args.raw {
        if instruction.trim().is_empty() {
            bail!("--instruction is empty");
        }
        PromptSpec::raw(instruction)
    } else {
        PromptSpec::student(instruction, &args.actions, &args.conditions, &args.objects)?
    };
    let scene = match &args.scene {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
            Some(Scene::from_json(&path.display().to_string(), &text)?)
        }
        None => None,
    };
    Ok((prompt, scene))
}

fn print(
    args: &GenerateArgs,
    model: &std::path::Path,
    outcome: &PlanOutcome,
    load_time: Duration,
    scene: Option<&str>,
) -> Result<()> {
    let chosen = outcome.chosen();
    if args.json {
        let mut value = outcome.report(scene, Some(load_time.as_secs_f64()));
        if let Some(id) = value.pointer_mut("/validation/id") {
            *id = json!(model.display().to_string());
        }
        println!("{}", serde_json::to_string_pretty(&value)?);
        return Ok(());
    }
    println!("{}", chosen.raw);
    eprintln!();
    for c in &outcome.candidates {
        let how = match (c.seed, c.temperature) {
            (Some(seed), Some(t)) => format!("seed {seed}, T={t}"),
            _ => "greedy".to_owned(),
        };
        let repair = c.repair_of.map(|i| format!(", repair of {i}")).unwrap_or_default();
        eprintln!(
            "candidate {} ({how}{repair}): {} tokens in {:.1} s ({:.1} tokens/s): {}",
            c.index,
            c.token_ids.len(),
            c.prefill_s + c.decode_s,
            c.decode_tokens_per_s(),
            c.verdict.summary()
        );
    }
    eprintln!("chose candidate {}: {}", outcome.chosen, outcome.explanation());
    let v = &chosen.verdict;
    eprintln!("xml_valid={} btcpp_valid={} conformant={}", v.xml_valid, v.btcpp_valid, v.conformant);
    for problem in v.problems() {
        eprintln!("  {problem}");
    }
    Ok(())
}

/// Writes the chosen tree for Groot2; an answer without a tree is an error (nothing written).
fn write_groot(xml: Option<&str>, path: &std::path::Path) -> Result<()> {
    let xml = xml.context("--groot: the chosen answer has no tree to write")?;
    let text = bt_core::groot::to_groot(xml, &bt_core::Registry::pal_v1()).context("--groot")?;
    std::fs::write(path, text).with_context(|| format!("--groot: cannot write {}", path.display()))
}

fn spinner(args: &GenerateArgs, message: &'static str) -> ProgressBar {
    if args.json && !args.verbose {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new_spinner();
    bar.set_style(ProgressStyle::with_template("{spinner} {msg} [{elapsed}]").expect("static template"));
    bar.enable_steady_tick(Duration::from_millis(120));
    bar.set_message(message);
    bar
}
