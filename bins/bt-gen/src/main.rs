//! `bt-gen`: ask a local vision-language model for a scene analysis and a BehaviorTree.CPP tree.

mod args;
mod constrain;
mod run;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = args::Args::parse();
    match run::run(&args) {
        Ok(status) => status,
        Err(error) => {
            eprintln!("bt-gen: error: {error:#}");
            ExitCode::from(2)
        }
    }
}
