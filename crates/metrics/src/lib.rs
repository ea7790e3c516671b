//! # metrics
//!
//! The paper's metrics, defined once, with the reference implementation's conventions where the
//! paper's text leaves them open (each module says which convention it follows and why):
//!
//! * [`offline`] — a predicted tree against the reference tree of the same sample: **XML
//!   validity**, **BT-CPP validity** in two readings (bt-validate's: BehaviorTree.CPP 4.8.2
//!   would load it; the reference's: every `BehaviorTree` has an `ID` and exactly one child),
//!   **structural compliance** (equal decorator-tag sets: the paper's five tags
//!   {RetryUntilSuccessful, Fallback, Condition, Timeout, SubTree} by default, the reference code's
//!   nine as [`structure::TagSet::Reference`]), **action Jaccard** over distinct primitives with
//!   three averaging conventions (over the outputs valid in each BT-CPP reading only — the
//!   reference reports its own reading's — and over all outputs with invalid = 0), counts on
//!   the linear and decorator subsets, time mean ± std.
//! * [`sim`] — simulation episodes grouped by task: **SR** (first attempt), **Pass@k** (the
//!   paper's "any success among the first k attempts", and the unbiased estimator for n ≥ k
//!   samples), **BT-valid** per attempt and per task; the paper's Table II difficulty classes.
//! * [`structure`] — what the structural metrics read from a tree (tag set, action set, Jaccard).
//! * [`stats`] — ratios and mean ± population std.
//! * [`table`] — result tables rendered as markdown, CSV or JSON.
//! * [`plot`] — figures (bars, heatmaps, training loss curves) as PNG and SVG with an embedded
//!   font; used by `bt-eval --plot` and `bt-train`.
//!
//! Each module's documentation states its definitions and edge cases (empty sets, invalid XML,
//! missing attempts); the tests check them on hand-computed examples.
//!
//! ## Input formats (as `bt-eval` reads them)
//!
//! Offline, JSON Lines joined on `id`: gold lines `{"id": .., "xml": .., "subset": "linear" |
//! "decorator"}` (aliases `bt_xml` / `tree` for the tree; without `subset` the subset is inferred
//! from the tree's tags), prediction lines `{"id": .., "output": ..}` where `output` is the raw
//! model text or an XML tree (aliases `text`, `raw`, `vlm_output`, `xml`, `bt_xml`), with an
//! optional `time` (seconds; alias `inference_time`).
//!
//! Simulation: lines `{"task", "model", "prompting", "attempt", "output" | "bt_xml", ...}`; the
//! calibration records' `model_dir` and `experiment` (`"experiment_2"`) are aliases of `model` and
//! `attempt`.
//!
//! **Invariant:** no printing, and no I/O outside [`plot`]'s `write_*` functions, which write
//! the figure files they are given; every function is deterministic.

pub mod offline;
pub mod plot;
pub mod sim;
pub mod stats;
pub mod structure;
pub mod table;
