//! # bt-judge
//!
//! Everything that judges an answer without a model, shared by the planner (bt-plan), the server
//! (bt-serve), the benchmark (bt-eval) and the simulator CLI: the benchmark's prompt conditions
//! ([`prompting`]), the prompt and its lists ([`prompt`]), the symbolic scene a tree is dry-run
//! in ([`scene`]), the verdict on one answer and the choice among several ([`verify`]), and one
//! answer as one benchmark attempt ([`episode`]).
//!
//! From model text to a judgement the answer's tree is extracted once and parsed once
//! (bt-validate's [`check_model_output`](bt_validate::Validator::check_model_output)); the object
//! check reads that parse.
//!
//! ```
//! use bt_judge::{PromptSpec, Verifier};
//!
//! let prompt = PromptSpec::student("pick up the cup", &["NAVIGATE_TO".into(), "GRASP".into()], &[], &["cup".into()])?;
//! let verdict = Verifier::new(&prompt, None).verify(r#"<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree">
//!     <Sequence><Action ID="NAVIGATE_TO" obj="cup"/><Action ID="GRASP" obj="mug"/></Sequence></BehaviorTree></root>"#);
//! assert!(verdict.btcpp_valid && verdict.conformant && !verdict.passes());
//! assert_eq!(verdict.unlisted_objects, ["mug"]);
//! # Ok::<(), bt_judge::JudgeError>(())
//! ```
//!
//! **Invariant:** no burn, no model, no I/O, no printing; problems in an answer are data
//! ([`Verdict`], [`Outcome`]), never errors.

pub mod episode;
pub mod error;
pub mod prompt;
pub mod prompting;
pub mod scene;
pub mod verify;

pub use episode::{Outcome, Run, Runner};
pub use error::{JudgeError, Result};
pub use prompt::{PromptSpec, find_task};
pub use prompting::Prompting;
pub use scene::Scene;
pub use verify::{ChoiceReason, DryRun, Score, Verdict, Verifier, choose, dry_run_episode};
