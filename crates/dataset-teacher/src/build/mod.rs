//! Building the base dataset: plan, frames, teacher, append-only store; sharding and merging.

pub mod config;
pub mod merge;
pub mod plan;
pub mod run;
pub mod store;

pub use config::BuildConfig;
pub use plan::{Plan, ShardSpec};
pub use run::{BuildError, BuildOptions, BuildSummary, build, build_with};
