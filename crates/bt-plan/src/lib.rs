//! # bt-plan
//!
//! From a request to one checked behaviour tree: the prompt and its lists ([`prompt`]), the
//! symbolic scene a tree is dry-run in ([`scene`]), verification and the choice rule
//! ([`verify`]), and the loop that draws candidates from a model, repairs once and chooses
//! ([`planner`]). bt-gen (command line and server) and bt-eval's `bench --planner vlm` both go
//! through [`Planner::plan`].
//!
//! ```
//! use bt_plan::{PromptSpec, Verifier};
//!
//! let prompt = PromptSpec::student("pick up the cup", &["NAVIGATE_TO".into(), "GRASP".into()], &[], &["cup".into()])?;
//! let verdict = Verifier::new(&prompt, None).verify(r#"<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree">
//!     <Sequence><Action ID="NAVIGATE_TO" obj="cup"/><Action ID="GRASP" obj="mug"/></Sequence></BehaviorTree></root>"#);
//! assert!(verdict.btcpp_valid && verdict.conformant && !verdict.passes());
//! assert_eq!(verdict.unlisted_objects, ["mug"]);
//! # Ok::<(), bt_plan::PlanError>(())
//! ```
//!
//! **Invariant:** no I/O (files are read by the binaries), no printing; problems in a generated
//! tree are data ([`Verdict`]), never errors.

mod constrain;
pub mod error;
pub mod planner;
pub mod prompt;
pub mod scene;
pub mod verify;

pub use error::{PlanError, Result};
pub use planner::{Candidate, Event, PlanOutcome, PlanRequest, Planner, Settings};
pub use prompt::{BenchmarkPrompt, PromptSpec, find_task};
pub use scene::Scene;
pub use verify::{ChoiceReason, DryRun, Score, Verdict, Verifier, choose, dry_run_episode};
