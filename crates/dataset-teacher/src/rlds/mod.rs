//! Reading Open X-Embodiment episodes from prepared TFDS (RLDS) directories, and writing
//! synthetic ones.

pub mod dataset;
pub mod episode;
pub mod example;
pub mod keys;
pub mod synth;
pub mod tfrecord;

pub use dataset::{DatasetError, EpisodeRef, TfdsDataset, discover};
pub use episode::{Episode, EpisodeError};
pub use keys::{DatasetKeys, KeyTable};
pub use tfrecord::RecordError;
