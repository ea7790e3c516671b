//! `bt-gen serve`: load the model on the server's model thread and serve until Ctrl-C.

use std::time::Duration;

use anyhow::Result;
use bt_plan::Planner;
use vlm_burn::checkpoint::ChatModel;

use crate::args::ServeArgs;

/// Runs the server; returns when it stops.
pub fn run(args: &ServeArgs) -> Result<()> {
    let limits = bt_serve::Limits {
        max_body_bytes: args.max_body_mib.max(1) * 1024 * 1024,
        request_timeout: Duration::from_secs(args.timeout_s.max(1)),
    };
    let path = args.model.clone();
    let options = args.weights.load_options();
    let device = args.weights.device()?;
    let name = path.file_stem().map_or_else(|| "model".to_owned(), |s| s.to_string_lossy().into_owned());
    eprintln!("bt-gen: loading {}", path.display());
    bt_serve::run(
        args.bind,
        args.allow_remote,
        limits,
        args.queue,
        name,
        move || {
            ChatModel::open_with(&path, device, &options)
                .map(Planner::new)
                .map_err(|e| format!("{}: {e}", path.display()))
        },
        |addr| eprintln!("bt-gen: listening on http://{addr}"),
    )?;
    Ok(())
}
