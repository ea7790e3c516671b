//! `bt-gen serve`: load the model on the server's model thread and serve until Ctrl-C.

use std::time::Duration;

use anyhow::Result;
use bt_plan::Planner;

use crate::args::ServeArgs;

/// Runs the server; returns when it stops.
pub fn run(args: &ServeArgs) -> Result<()> {
    if !(args.read_timeout_s > 0.0 && args.read_timeout_s <= 3600.0) {
        anyhow::bail!("--read-timeout-s must be in (0, 3600], not {}", args.read_timeout_s);
    }
    if !(args.max_image_mpx > 0.0 && args.max_image_mpx <= 1024.0) {
        anyhow::bail!("--max-image-mpx must be in (0, 1024], not {}", args.max_image_mpx);
    }
    let limits = bt_serve::Limits {
        max_body_bytes: args.max_body_mib.max(1) * 1024 * 1024,
        request_timeout: Duration::from_secs(args.timeout_s.max(1)),
        read_timeout: Duration::from_secs_f64(args.read_timeout_s),
        max_connections: args.max_connections.max(1),
        input: bt_serve::InputLimits {
            max_prompt_bytes: args.max_prompt_kib.max(1) * 1024,
            max_image_pixels: (args.max_image_mpx * 1e6) as u64,
        },
    };
    let access = bt_serve::Access { any_host: args.allow_remote, allowed_origins: args.allow_origins.clone() };
    let path = args.model.path()?.to_owned();
    args.model.device()?;
    let model = args.model.clone();
    let name = args.model.display_name();
    eprintln!("bt-gen: loading {}", path.display());
    bt_serve::run(
        args.bind,
        access,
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
