//! `bt-data mock-teacher`.

use crate::Outcome;
use crate::error::Error;
use dataset_teacher::teacher::mock::{MockOptions, MockTeacher};
use std::path::PathBuf;
use std::sync::Arc;

/// Serve recorded teacher outputs as an OpenAI-compatible endpoint (POST /v1/chat/completions),
/// with injected faults at a rate, until interrupted.
#[derive(clap::Args)]
pub struct Args {
    /// The teacher corpus (teacher_corpus.jsonl).
    #[arg(long)]
    corpus: PathBuf,
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:8089")]
    bind: String,
    /// Probability of an injected fault per request.
    #[arg(long, default_value_t = 0.0)]
    fault_rate: f64,
    /// Seed of the fault draws.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Seconds an injected timeout stalls.
    #[arg(long, default_value_t = 30.0, value_parser = crate::config::seconds)]
    stall_s: f64,
}

/// Serves until Ctrl-C, then counts what was served.
pub fn run(args: Args) -> Result<Outcome, Error> {
    let records = dataset_teacher::corpus::read_corpus(&args.corpus)?;
    let options = MockOptions {
        fault_rate: args.fault_rate,
        seed: args.seed,
        stall: std::time::Duration::from_secs_f64(args.stall_s),
        ..MockOptions::default()
    };
    let teacher = Arc::new(MockTeacher::new(records, options));
    let runtime = tokio::runtime::Runtime::new().map_err(Error::io("starting the async runtime"))?;
    runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind(&args.bind).await.map_err(Error::io(&args.bind))?;
        let addr = listener.local_addr().map_err(Error::io(&args.bind))?;
        eprintln!("mock teacher listening on http://{addr}/v1 (fault rate {})", args.fault_rate);
        tokio::select! {
            served = dataset_teacher::teacher::mock::serve(listener, teacher.clone()) => {
                served.map_err(Error::io(addr))?;
            }
            _ = tokio::signal::ctrl_c() => {}
        }
        Ok::<(), Error>(())
    })?;
    Ok(Outcome::Done(format!("served {} requests; faults injected: {:?}", teacher.requests(), teacher.faults())))
}
