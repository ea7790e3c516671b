//! # bt-plan
//!
//! The model loop: draws candidate answers from a model (grammar-constrained through
//! bt-constrain), has bt-judge verify each, repairs once and chooses ([`planner`]). bt-gen
//! (command line and server) and bt-eval's `bench --planner vlm` both go through
//! [`Planner::plan`]; what a request asks and how an answer is judged (prompts, scenes,
//! verdicts) is bt-judge's.
//!
//! **Invariant:** no I/O (files are read by the binaries), no printing; problems in a generated
//! tree are data ([`bt_judge::Verdict`]), never errors.

mod constrain;
pub mod error;
pub mod planner;

pub use constrain::constraint_spec;
pub use error::{PlanError, Result};
pub use planner::{Candidate, Event, PlanOutcome, PlanRequest, Planner, Settings};
