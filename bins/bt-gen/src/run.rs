//! One generation: build the prompt, generate, extract, validate, print.

use std::collections::BTreeSet;
use std::ops::ControlFlow;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use bt_core::extract::{extract_scene_analysis, extract_tree};
use bt_core::library::PrimitiveLibrary;
use bt_core::prompt::{episode_prompt, student_user_text};
use bt_core::Registry;
use bt_validate::render::json::JsonReport;
use bt_validate::{Options, Validator};
use burn::tensor::Device;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use vlm_burn::checkpoint::{ChatModel, ChatRequest};
use vlm_burn::generate::Sampling;
use vlm_burn::processing::image::load_image;
use vlm_burn::processing::{ChatMessage, ContentPart};

use crate::args::Args;
use crate::constrain::Constrained;

/// Runs the command; the exit status says whether the tree is usable.
pub fn run(args: &Args) -> Result<ExitCode> {
    let library = PrimitiveLibrary::pal_v1();
    check_primitives(&library, args)?;
    let image = args.image.as_deref().map(load_image).transpose()?;
    let spinner = spinner(args, "loading model");
    let load_start = Instant::now();
    let model = ChatModel::open(&args.model, Device::flex())
        .with_context(|| format!("cannot load the model at {}", args.model.display()))?;
    let load_time = load_start.elapsed();
    if image.is_some() && !model.takes_images() {
        bail!("{} is a text-only model ({}); drop --image", args.model.display(), model.kind);
    }
    let user_text = if args.raw {
        args.instruction.clone()
    } else {
        let actions: Vec<&str> = args.actions.iter().map(String::as_str).collect();
        let conditions: Vec<&str> = args.conditions.iter().map(String::as_str).collect();
        student_user_text(&episode_prompt(&library, &args.instruction, &actions, &conditions))
    };
    let mut content = vec![ContentPart::Text(user_text)];
    if image.is_some() {
        content.push(ContentPart::Image);
    }
    let request = ChatRequest {
        messages: vec![ChatMessage { role: "user".into(), content }],
        image,
        max_new_tokens: args.max_new_tokens,
        sampling: match args.temperature {
            Some(temperature) => Sampling::TopP { temperature, top_p: args.top_p, seed: args.seed },
            None => Sampling::Greedy,
        },
    };
    let mut constraint = if args.no_constrain || args.raw {
        None
    } else {
        Some(Constrained::new(&model, &args.actions, &args.conditions, &args.objects)?)
    };
    spinner.set_message("generating");
    let mut count = 0usize;
    let filter = constraint.as_mut().map(|c| c as &mut dyn vlm_burn::generate::LogitsFilter);
    let mut output = model.chat(&request, filter, |token| {
        count += 1;
        spinner.set_message(format!("generating: {count} tokens"));
        if args.verbose {
            if let Ok(piece) = model.tokenizer.decode(&[token], true) {
                spinner.suspend(|| eprint!("{piece}"));
            }
        }
        ControlFlow::Continue(())
    })?;
    spinner.finish_and_clear();
    if args.verbose {
        eprintln!();
    }
    if let Some(c) = constraint.as_mut() {
        let completion = c.complete()?;
        if !completion.is_empty() {
            output.generation.tokens.extend(completion.iter().filter(|t| !model.stop_tokens.contains(t)));
            output.text = model.tokenizer.decode(&output.generation.tokens, true)?;
        }
    }
    let raw = output.text.trim().to_string();
    let allowed: Option<BTreeSet<String>> = (!args.raw).then(|| args.actions.iter().cloned().collect());
    let allowed_conditions = (!args.conditions.is_empty()).then(|| args.conditions.iter().cloned().collect());
    let validator = Validator::new(Registry::pal_v1(), Options { allowed_actions: allowed, allowed_conditions });
    let report = validator.validate_model_output(&raw);
    let scene = extract_scene_analysis(&raw).ok();
    let tree = extract_tree(&raw).ok();
    let unlisted = unlisted_objects(tree.as_ref().map(|t| t.xml.as_str()), &args.objects);
    let usable = report.btcpp_valid && report.conformant && unlisted.is_empty();
    let generation = &output.generation;
    if args.json {
        let value = json!({
            "scene_analysis": scene,
            "xml": tree.as_ref().map(|t| &t.xml),
            "raw": raw,
            "token_ids": generation.tokens,
            "prompt_tokens": generation.prompt_tokens,
            "stop_reason": generation.stop_reason,
            "constrained": constraint.is_some(),
            "timings": {
                "load_s": secs(load_time),
                "prefill_s": secs(generation.prefill_time),
                "decode_s": secs(generation.decode_time),
                "prefill_tokens_per_s": generation.prefill_tokens_per_s(),
                "decode_tokens_per_s": generation.decode_tokens_per_s(),
            },
            "validation": JsonReport::new(&args.model.display().to_string(), &report),
            "unlisted_objects": unlisted,
        });
        println!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        println!("{raw}");
        eprintln!(
            "\n{} tokens in {:.1} s ({:.1} tokens/s after a {:.2} s prefill of {} tokens); xml_valid={} btcpp_valid={} conformant={}",
            generation.tokens.len(),
            secs(generation.prefill_time + generation.decode_time),
            generation.decode_tokens_per_s(),
            secs(generation.prefill_time),
            generation.prompt_tokens,
            report.xml_valid,
            report.btcpp_valid,
            report.conformant,
        );
        for d in report.diagnostics.iter().filter(|d| d.is_error()) {
            eprintln!("  {}: {}", d.code.as_str(), d.message);
        }
        if !unlisted.is_empty() {
            eprintln!("  objects not in --objects: {}", unlisted.join(", "));
        }
    }
    Ok(if usable { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// Refuses empty or unknown action lists before loading a model.
fn check_primitives(library: &PrimitiveLibrary, args: &Args) -> Result<()> {
    if args.raw {
        return Ok(());
    }
    if args.actions.iter().all(|a| a.trim().is_empty()) {
        bail!("--actions is empty: give the allowed primitives, e.g. --actions NAVIGATE_TO,GRASP,RELEASE");
    }
    for action in &args.actions {
        if !library.primitives.contains_key(action) {
            let known: Vec<&str> = library.primitives.keys().map(String::as_str).collect();
            bail!("`{action}` is not an action of the primitive library (known: {})", known.join(", "));
        }
    }
    for condition in &args.conditions {
        if !library.conditions.contains_key(condition) {
            bail!("`{condition}` is not a condition of the primitive library");
        }
    }
    Ok(())
}

/// `obj` values of the tree's actions that are not in `objects` (nothing when no list is given).
fn unlisted_objects(xml: Option<&str>, objects: &[String]) -> Vec<String> {
    let (Some(xml), false) = (xml, objects.is_empty()) else { return Vec::new() };
    let mut out = Vec::new();
    for part in xml.split("obj=\"").skip(1) {
        let value = part.split('"').next().unwrap_or_default().to_string();
        if !objects.contains(&value) && !out.contains(&value) {
            out.push(value);
        }
    }
    out
}

fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}

fn spinner(args: &Args, message: &'static str) -> ProgressBar {
    if args.json && !args.verbose {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new_spinner();
    bar.set_style(ProgressStyle::with_template("{spinner} {msg} [{elapsed}]").expect("static template"));
    bar.enable_steady_tick(Duration::from_millis(120));
    bar.set_message(message);
    bar
}
