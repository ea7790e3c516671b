//! Printing the tables, the progress bar, and the exit status.

use crate::args::{FormatArg, OutputArgs};
use anyhow::{Context, Result};
use bt_cli::Exit;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use metrics::table::{Format, Table, render};
use serde_json::{Map, Value};
use std::io::{IsTerminal, Write};

fn format(format: FormatArg) -> Format {
    match format {
        FormatArg::Markdown => Format::Markdown,
        FormatArg::Csv => Format::Csv,
        FormatArg::Json => Format::Json,
    }
}

/// Prints `tables` on standard output in the requested format (`extra`: more top-level JSON
/// fields). A closed pipe is not an error.
pub fn emit(tables: &[Table], output: &OutputArgs, extra: Map<String, Value>) -> Result<()> {
    let text = render(tables, format(output.format), extra);
    let mut stdout = std::io::stdout().lock();
    match stdout.write_all(text.as_bytes()).and_then(|()| stdout.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other.context("writing the tables"),
    }
}

/// A progress bar on standard error, hidden with `--quiet` or when standard error is not a terminal.
pub fn progress(len: usize, quiet: bool, what: &str) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(len as u64), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {msg} ({elapsed})") {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_prefix(what.to_owned());
    bar
}

/// The exit status for `skipped` lines; nothing scored at all is an error.
pub fn finish(scored: usize, skipped: usize, what: &str) -> Result<Exit> {
    if scored == 0 {
        anyhow::bail!("no {what} could be scored ({skipped} input line(s) skipped)");
    }
    Ok(if skipped > 0 { Exit::Failure } else { Exit::Success })
}
