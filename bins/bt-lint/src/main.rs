//! `bt-lint`: judge BehaviorTree.CPP XML and raw model outputs as BehaviorTree.CPP 4.8.2 would.

mod args;
mod inputs;
mod jsonl;
mod lint;
mod outputs;
mod png;
mod render;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = args::Args::parse();
    bt_cli::finish("bt-lint", lint::run(&args))
}
