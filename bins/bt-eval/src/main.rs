//! `bt-eval`: score behaviour-tree predictions with the paper's metrics — offline structural
//! metrics against reference trees, simulation success in the symbolic BEHAVIOR-1K world, and the
//! benchmark table of a planner (whole, or in shards joined by `merge`) — as markdown, CSV or JSON tables and PNG/SVG figures.

mod args;
mod bench;
mod episodes;
mod input;
mod merge;
mod offline;
mod output;
mod plot;
mod report;
mod shard;
mod sim;
mod vlm;

use args::{Args, Command};
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = Args::parse();
    let result = match &args.command {
        Command::Offline(a) => offline::run(a),
        Command::Sim(a) => sim::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Merge(a) => merge::run(a),
    };
    bt_cli::finish("bt-eval", result)
}
