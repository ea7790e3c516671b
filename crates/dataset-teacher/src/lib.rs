//! # dataset-teacher
//!
//! From Open X-Embodiment episodes to the multimodal behaviour-tree dataset:
//!
//! * [`rlds`]: TFDS/RLDS directories (TFRecord framing with masked CRC32C, `tf.train.Example`,
//!   the per-dataset key table), and a synthetic dataset writer;
//! * [`frames`]: stride-10 candidates, K-center greedy selection on frame embeddings, the 3×3
//!   contact sheet and the student frames;
//! * [`teacher`]: an OpenAI-compatible client, Scene Analysis then Architect with the
//!   Conformance Validator (bt-validate) and re-asks, and a mock teacher replaying a corpus;
//! * [`build`]: the resumable, concurrent, shardable build loop over an append-only store;
//! * [`augment`]: lexical augmentation (replayable byte for byte);
//! * [`records`], [`split`], [`stats`]: the two-turn training records, the split by source
//!   dataset, and the report;
//! * [`paper`]: the paper's published split file turned into training records and the offline
//!   evaluation's reference and prompt files.
//!
//! See `docs/dataset.md` for the pipeline, the output layout and the reliability guarantees.

pub mod augment;
pub mod build;
pub mod corpus;
pub mod file_error;
pub mod frames;
pub mod paper;
pub mod records;
pub mod rlds;
pub mod split;
pub mod stats;
pub mod teacher;
