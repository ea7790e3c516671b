//! QLoRA fine-tuning: records → tokenised examples with their answer span → teacher-forced
//! loss → AdamW on the LoRA matrices only, the base weights (f32 or NF4) frozen.

pub mod adamw;
pub mod example;
pub mod record;
pub mod trainer;

pub use adamw::{AdamW, AdamWConfig, linear_schedule};
pub use example::TrainExample;
pub use record::TrainRecord;
pub use trainer::{RunState, StepReport, TrainConfig, TrainError, Trainer, latest_checkpoint};
