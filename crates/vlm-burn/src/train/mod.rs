//! QLoRA fine-tuning: records → tokenised examples with their answer span → teacher-forced
//! loss → AdamW on the LoRA matrices only, the base weights (f32 or NF4) frozen.

pub mod adamw;
pub mod example;
pub mod record;
pub mod trainer;

pub use adamw::{linear_schedule, AdamW, AdamWConfig};
pub use example::{answer_loss_sum, TrainExample};
pub use record::TrainRecord;
pub use trainer::{latest_checkpoint, StepReport, TrainConfig, TrainError, Trainer};
