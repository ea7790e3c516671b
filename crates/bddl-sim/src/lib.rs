//! # bddl-sim
//!
//! Symbolic BEHAVIOR-1K support for mmbt:
//!
//! - [`bddl`]: a parser for BDDL *problem* files (`(define (problem …) (:domain …) (:objects …)
//!   (:init …) (:goal …))`) that reads them the way bddl 3.6.0's `parsing.py` does, quirks
//!   included, into a typed AST;
//! - [`world`]: the symbolic state built from a problem's `:init` (instances, kinematic relations,
//!   rooms, flags), cheap to clone per episode;
//! - [`goal`]: goal evaluation on a world with bddl's semantics and its per-condition report;
//! - [`grounding`]: tree object names (`can_of_soda_1`, `trash_can`) to world instances;
//! - [`primitives`]: the 22 primitives' preconditions and effects under data-driven [`primitives::Rules`];
//! - [`episode`]: one whole episode (world, grounding, primitives, the bt-exec executor, goal) as the
//!   authors ran it.
//!
//! ```
//! use bddl_sim::bddl::{parse_problem, Formula};
//!
//! let problem = parse_problem("(define (problem demo-0) (:domain omnigibson)
//!     (:objects apple.n.01_1 - apple.n.01  table.n.02_1 - table.n.02)
//!     (:init (ontop apple.n.01_1 table.n.02_1))
//!     (:goal (and (not (ontop ?apple.n.01_1 ?table.n.02_1)))))")?;
//! assert_eq!(problem.name, "demo-0");
//! assert_eq!(problem.goal_conditions().len(), 1);
//! assert!(matches!(problem.goal_conditions()[0], Formula::Not(_)));
//! # Ok::<(), bddl_sim::bddl::BddlError>(())
//! ```
//!
//! **Invariant:** no I/O, no panics on any input, deterministic.

pub mod bddl;
pub mod benchmark;
pub mod episode;
pub mod goal;
pub mod grounding;
pub mod planner;
pub mod primitives;
pub mod world;
