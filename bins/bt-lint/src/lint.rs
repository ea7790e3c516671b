//! Resolving the arguments and running the validator over the inputs.

use crate::args::{Args, Color, Extract};
use crate::inputs::{self, InputError};
use crate::outputs;
use crate::render::{self, Style};
use anyhow::{Context, Result};
use bt_cli::Exit;
use bt_core::{PrimitiveLibrary, Registry};
use bt_validate::render::json::JsonReport;
use bt_validate::{Code, Options, Validator};
use rayon::prelude::*;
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

    let inputs = inputs::read(&args.files, args.jsonl)?;
    let writes_files = args.groot.is_some() || args.render.is_some();
    if writes_files && inputs.len() != 1 {
        anyhow::bail!(
            "--groot and --render write one file from one input, but there are {} inputs; run bt-lint once per tree",
            inputs.len()
        );
    }

    let mut stdout = std::io::stdout().lock();
    let (mut total, mut clean, mut failed_inputs) = (0usize, 0usize, 0usize);
    let mut file_error = None;
    for batch in inputs.chunks(BATCH) {
        // Judged in parallel, written in input order.
        let judged: Vec<Judged> = batch.par_iter().map(|input| judge(args, &validator, &style, input)).collect();
        for (input, judged) in batch.iter().zip(judged) {
            let (text, is_clean, extract) = match judged {
                Judged::Failed(message) => {
                    eprintln!("bt-lint: error: {message}");
                    failed_inputs += 1;
                    continue;
                }
                Judged::Report { text, clean, extract } => (text, clean, extract),
            };
            total += 1;
            clean += usize::from(is_clean);
            if let Err(e) = stdout.write_all(&text) {
                if e.kind() == std::io::ErrorKind::BrokenPipe {
                    return Ok(Exit::Failure);
                }
                return Err(e).context("cannot write the report");
            }
            if writes_files && let Ok(input) = input {
                file_error = write_files(args, &input.id, &input.bytes, extract, validator.registry()).err();
            }
        }
    }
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

/// Inputs judged at once (in parallel) before their reports are written.
const BATCH: usize = 4096;

/// One input's report, rendered.
enum Judged {
    /// The input could not be judged (an unreadable file, a bad JSONL line).
    Failed(String),
    /// The rendered report, whether the tree is BT.CPP-valid and conformant, and whether it was
    /// judged on the tree extracted from the text.
    Report { text: Vec<u8>, clean: bool, extract: bool },
}

/// Validates one input and renders its report as `--json` or the human form asks.
fn judge(args: &Args, validator: &Validator, style: &Style, input: &Result<inputs::Input, InputError>) -> Judged {
    let input = match input {
        Ok(input) => input,
        Err(InputError(message)) => return Judged::Failed(message.clone()),
    };
    let extract = match args.extract {
        Extract::Auto => !input.is_xml,
        Extract::Always => true,
        Extract::Never => false,
    };
    let report = match std::str::from_utf8(&input.bytes) {
        Ok(text) if extract && args.extract == Extract::Always => validator.validate_extracted(text),
        Ok(text) if extract => validator.validate_model_output(text),
        _ => validator.validate_bytes(&input.bytes),
    };
    let text = if args.json {
        let mut line = serde_json::to_vec(&JsonReport::new(&input.id, &report)).expect("a report serialises");
        line.push(b'\n');
        line
    } else {
        render::human(&input.id, &String::from_utf8_lossy(&input.bytes), &report, style).into_bytes()
    };
    Judged::Report { text, clean: report.btcpp_valid && report.conformant, extract }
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
