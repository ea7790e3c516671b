//! Resolving the arguments and running the validator over the inputs.

use crate::args::{Args, Color, Extract};
use crate::inputs::{self, Input, InputError, Item};
use crate::outputs;
use crate::render::{self, Style};
use anyhow::{Context, Result};
use bt_cli::Exit;
use bt_core::{PrimitiveLibrary, Registry};
use bt_validate::render::json::JsonReport;
use bt_validate::{Code, Options, Validator};
use rayon::prelude::*;
use std::borrow::Cow;
use std::io::{IsTerminal, Write};

/// Runs bt-lint.
pub fn run(args: &Args) -> Result<Exit> {
    if args.rules {
        return print_rules();
    }
    let library = match &args.library {
        Some(path) => PrimitiveLibrary::from_path(path)?,
        None => PrimitiveLibrary::pal_v1(),
    };
    let registry = Registry::new(library).context("the primitive library clashes with BehaviorTree.CPP's builtins")?;
    let options = Options {
        allowed_actions: args.allowed.as_ref().map(|a| a.iter().map(|s| s.trim().to_owned()).collect()),
        allowed_conditions: args.allowed_conditions.as_ref().map(|a| a.iter().map(|s| s.trim().to_owned()).collect()),
    };
    if let Some(allowed) = &options.allowed_actions
        && let Some(unknown) = allowed.iter().find(|a| !registry.library().primitives.contains_key(*a))
    {
        anyhow::bail!("--allowed names '{unknown}', which is not a primitive of the library");
    }
    let validator = Validator::new(registry, options);
    let style = Style {
        color: match args.color {
            Color::Always => true,
            Color::Never => false,
            Color::Auto => std::io::stdout().is_terminal() && std::env::var_os("NO_COLOR").is_none(),
        },
        quiet: args.quiet,
        verbose: args.verbose,
    };

    let mut reader = inputs::Reader::new(&args.files, args.jsonl);
    let writes_files = args.groot.is_some() || args.render.is_some();
    let mut tally = Tally::default();
    let mut single = None;
    if writes_files {
        // One input only: every batch is read before anything is judged, to count them.
        let mut batches = Vec::new();
        while let Some(batch) = reader.next_batch(Vec::new())? {
            batches.push(batch);
        }
        let count: usize = batches.iter().map(|b| b.items().len()).sum();
        if count != 1 {
            anyhow::bail!(
                "--groot and --render write one file from one input, but there are {count} inputs; run bt-lint once per tree"
            );
        }
        for batch in &batches {
            if !write_parts(&judge_batch(args, &validator, &style, &batch.items()), &mut tally)? {
                return Ok(Exit::Failure);
            }
        }
        single = batches.into_iter().find(|batch| !batch.items().is_empty());
    } else {
        // Each batch is judged in parallel while the next is read and the one before is
        // written: the output keeps the input order and neither reading nor writing holds the
        // judges up for long.
        let mut current = reader.next_batch(Vec::new())?;
        let (mut pending, mut spare) = (Vec::new(), Vec::new());
        while let Some(batch) = current {
            let (next, (written, judged)) = rayon::join(
                || reader.next_batch(spare),
                || {
                    rayon::join(
                        || write_parts(&pending, &mut tally),
                        || judge_batch(args, &validator, &style, &batch.items()),
                    )
                },
            );
            if !written? {
                return Ok(Exit::Failure);
            }
            (current, pending, spare) = (next?, judged, batch.into_spare());
        }
        if !write_parts(&pending, &mut tally)? {
            return Ok(Exit::Failure);
        }
    }
    let Tally { total, clean, failed: failed_inputs } = tally;
    let mut file_error = None;
    if let Some(batch) = &single
        && let Some(Ok(input)) = batch.items().first().map(inputs::load)
    {
        let extract = extracts(args, &input);
        file_error = write_files(args, &input.id, input.content.bytes(), extract, validator.registry()).err();
    }
    let mut stdout = std::io::stdout().lock();
    if !args.json {
        let _ = writeln!(stdout, "{}", render::summary(total, clean, failed_inputs, &style));
    }
    if let Some(error) = file_error {
        return Err(error);
    }
    Ok(if failed_inputs > 0 {
        Exit::Error
    } else if clean == total {
        Exit::Success
    } else {
        Exit::Failure
    })
}

/// Inputs one parallel task judges, their reports rendered into one buffer.
const CHUNK: usize = 16;

/// The counts the exit status and the summary line are made from.
#[derive(Default)]
struct Tally {
    /// Inputs judged.
    total: usize,
    /// Inputs BT.CPP-valid and conformant.
    clean: usize,
    /// Inputs that could not be judged.
    failed: usize,
}

/// The reports of consecutive inputs, rendered, and the errors of those that could not be judged.
struct Part {
    /// The reports, in input order.
    out: Vec<u8>,
    /// Each error with the length `out` had when it came (so that it is printed in its place).
    errors: Vec<(usize, String)>,
    /// Inputs judged.
    judged: usize,
    /// Inputs BT.CPP-valid and conformant.
    clean: usize,
}

/// Writes the parts in order, each error message to standard error in its place; `false` when
/// standard output is closed (a broken pipe).
fn write_parts(parts: &[Part], tally: &mut Tally) -> Result<bool> {
    let mut stdout = std::io::stdout().lock();
    for part in parts {
        let mut from = 0;
        for (at, message) in &part.errors {
            if !write_out(&mut stdout, &part.out[from..*at])? {
                return Ok(false);
            }
            from = *at;
            eprintln!("bt-lint: error: {message}");
        }
        if !write_out(&mut stdout, &part.out[from..])? {
            return Ok(false);
        }
        tally.total += part.judged;
        tally.clean += part.clean;
        tally.failed += part.errors.len();
    }
    Ok(true)
}

fn write_out(stdout: &mut std::io::StdoutLock<'_>, bytes: &[u8]) -> Result<bool> {
    match stdout.write_all(bytes).and_then(|()| stdout.flush()) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(false),
        Err(e) => Err(e).context("cannot write the report"),
    }
}

/// Judges a batch's inputs in parallel, their reports in input order.
fn judge_batch(args: &Args, validator: &Validator, style: &Style, items: &[Item<'_>]) -> Vec<Part> {
    items.par_chunks(CHUNK).map(|chunk| judge_chunk(args, validator, style, chunk)).collect()
}

/// Judges consecutive inputs and renders their reports into one [`Part`].
fn judge_chunk(args: &Args, validator: &Validator, style: &Style, chunk: &[Item<'_>]) -> Part {
    let mut part = Part { out: Vec::with_capacity(chunk.len() * 512), errors: Vec::new(), judged: 0, clean: 0 };
    for item in chunk {
        match inputs::load(item) {
            Ok(input) => {
                let clean = judge(args, validator, style, &input, &mut part.out);
                part.judged += 1;
                part.clean += usize::from(clean);
            }
            Err(InputError(message)) => part.errors.push((part.out.len(), message)),
        }
    }
    part
}

/// Whether the input is judged on the tree extracted from its text.
fn extracts(args: &Args, input: &Input<'_>) -> bool {
    match args.extract {
        Extract::Auto => !input.is_xml,
        Extract::Always => true,
        Extract::Never => false,
    }
}

/// Validates one input and renders its report to `out` as `--json` or the human form asks;
/// whether the tree is BT.CPP-valid and conformant.
fn judge(args: &Args, validator: &Validator, style: &Style, input: &Input<'_>, out: &mut Vec<u8>) -> bool {
    let extract = extracts(args, input);
    let text = input.content.text();
    let report = match text {
        Ok(text) if extract && args.extract == Extract::Always => validator.validate_extracted(text),
        Ok(text) if extract => validator.validate_model_output(text),
        Ok(text) => validator.validate(text),
        Err(_) => validator.validate_bytes(input.content.bytes()),
    };
    if args.json {
        serde_json::to_writer(&mut *out, &JsonReport::new(&input.id, &report)).expect("a report serialises");
        out.push(b'\n');
    } else {
        let source = match text {
            Ok(text) => Cow::Borrowed(text),
            Err(_) => String::from_utf8_lossy(input.content.bytes()),
        };
        out.extend_from_slice(render::human(&input.id, &source, &report, style).as_bytes());
    }
    report.btcpp_valid && report.conformant
}

/// Writes what `--groot` and `--render` ask for from one input: its XML, or the tree extracted
/// from it where the report was made on the extracted tree.
fn write_files(args: &Args, id: &str, bytes: &[u8], extract: bool, registry: &Registry) -> Result<()> {
    let text = std::str::from_utf8(bytes).with_context(|| format!("{id} is not UTF-8 text"))?;
    let extracted;
    let xml = if extract && (args.extract == Extract::Always || !text.trim_start().starts_with('<')) {
        extracted = bt_core::extract::extract_tree(text).with_context(|| format!("{id}: no tree to write"))?;
        extracted.xml.as_str()
    } else {
        text
    };
    if let Some(path) = &args.groot {
        outputs::write_groot(xml, registry, path).with_context(|| format!("{id}: --groot"))?;
    }
    if let (Some(picture), Some(path)) = (args.render, &args.out) {
        outputs::write_picture(xml, registry, picture, path).with_context(|| format!("{id}: --render"))?;
    }
    Ok(())
}

fn print_rules() -> Result<Exit> {
    let mut stdout = std::io::stdout().lock();
    for code in Code::ALL {
        writeln!(
            stdout,
            "{}  {:<20} {:<8} {}",
            code.as_str(),
            code.name(),
            format!("{:?}", code.severity()).to_lowercase(),
            code.summary()
        )?;
    }
    Ok(Exit::Success)
}
