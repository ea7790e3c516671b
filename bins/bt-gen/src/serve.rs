//! `bt-gen serve`: load the model on the server's model thread and serve until Ctrl-C.

use std::time::Duration;

use anyhow::Result;
use bt_plan::Planner;

use crate::args::ServeArgs;

/// Runs the server; returns when it stops.
pub fn run(args: &ServeArgs) -> Result<()> {
    let limits = bt_serve::Limits {
        max_body_bytes: args.max_body_mib.max(1) * 1024 * 1024,
        request_timeout: Duration::from_secs(args.timeout_s.max(1)),
    };
    let path = args.model.path()?.to_owned();
    args.model.device()?;
    let model = args.model.clone();
    let name = args.model.display_name();
    eprintln!("bt-gen: loading {}", path.display());
    bt_serve::run(
        args.bind,
        args.allow_remote,
        limits,
        args.queue,
        name,
        move || model.open().map(Planner::new).map_err(|e| format!("{:#}", anyhow::Error::from(e))),
        |addr| {
            eprintln!("bt-gen: listening on http://{addr}");
            eprintln!("bt-gen: the playground is at http://{addr}/");
        },
    )?;
    Ok(())
}
