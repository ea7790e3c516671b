//! `bt-gen`: ask a local vision-language model for a scene analysis and a verified
//! BehaviorTree.CPP tree, or serve the model over HTTP (`bt-gen serve`).

mod args;
mod batch;
mod run;
mod serve;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = args::Args::parse();
    let result = match &args.command {
        Some(args::Command::Serve(serve)) => serve::run(serve).map(|()| bt_cli::Exit::Success),
        None => match (&args.generate.jsonl, &args.generate.out) {
            (Some(prompts), Some(out)) => batch::run(&args.generate, prompts, out),
            _ => run::run(&args.generate),
        },
    };
    bt_cli::finish("bt-gen", result)
}
