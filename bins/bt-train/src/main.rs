//! `bt-train`: LoRA fine-tuning of a local VLM on the dataset's records, with checkpoints,
//! resume, eval loss, a step history and a loss curve.

mod args;
mod output;
mod run;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = args::Args::parse();
    match run::run(&args) {
        Ok(status) => status,
        Err(error) => {
            eprintln!("bt-train: error: {error:#}");
            ExitCode::from(2)
        }
    }
}
