//! `bt-sim`: run behaviour trees in the symbolic BEHAVIOR-1K world of the paper's 15 tasks.

mod args;
mod sim;

use args::{Args, Command};
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = Args::parse();
    let result = match &args.command {
        Command::Run(a) => sim::run(a),
        Command::Batch(a) => sim::batch(a),
        Command::Tasks(a) => sim::tasks(a),
        Command::Plan(a) => sim::plan(a),
    };
    bt_cli::finish("bt-sim", result)
}
