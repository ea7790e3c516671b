//! One RLDS episode read from its flattened features: the instruction and the camera frames.

use super::example::{FeatureMap, FeatureValue};
use super::keys::DatasetKeys;
use image::RgbImage;

/// At most this many leading steps are used per episode.
pub const MAX_FRAMES: usize = 1000;

/// Aliases tried after the configured instruction key.
const INSTRUCTION_ALIASES: [&str; 3] =
    ["language_instruction", "natural_language_instruction", "task/language_instruction"];

/// Cameras tried when the configured one is absent.
const CAMERA_FALLBACKS: [&str; 4] = ["image", "wrist_image", "hand_image", "image2"];

/// Why an episode's content could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EpisodeError {
    /// The record is not a `tf.train.Example`.
    #[error("not a tf.train.Example: {0}")]
    Decode(String),
    /// No camera feature with frames.
    #[error("no frames: none of the features {0} is present")]
    NoFrames(String),
    /// A frame is neither JPEG nor PNG, or does not decode.
    #[error("frame {index}: {message}")]
    BadFrame {
        /// Step index.
        index: usize,
        /// What is wrong.
        message: String,
    },
}

/// An episode's instruction and encoded frames.
#[derive(Debug, Clone)]
pub struct Episode {
    /// The first non-empty instruction string, stripped (empty when there is none).
    pub instruction: String,
    /// The camera the frames come from.
    pub camera: String,
    /// Encoded frames (JPEG or PNG), at most [`MAX_FRAMES`].
    pub encoded_frames: Vec<Vec<u8>>,
}

impl Episode {
    /// Decodes a serialized `tf.train.Example` episode with the dataset's keys.
    pub fn from_record(bytes: &[u8], keys: &DatasetKeys) -> Result<Self, EpisodeError> {
        let features = super::example::decode_example(bytes).map_err(|e| EpisodeError::Decode(e.to_string()))?;
        Self::from_features(features, keys)
    }

    /// Reads an episode from its feature map.
    pub fn from_features(mut features: FeatureMap, keys: &DatasetKeys) -> Result<Self, EpisodeError> {
        let instruction = resolve_instruction(&features, keys.instruction_key.as_deref());
        let cameras: Vec<&str> = std::iter::once(keys.camera()).chain(CAMERA_FALLBACKS).collect();
        let (camera, frames) = cameras
            .iter()
            .find_map(|camera| match features.remove(&format!("steps/observation/{camera}")) {
                Some(FeatureValue::Bytes(frames)) if !frames.is_empty() => Some((camera.to_string(), frames)),
                _ => None,
            })
            .ok_or_else(|| {
                EpisodeError::NoFrames(
                    cameras.iter().map(|c| format!("steps/observation/{c}")).collect::<Vec<_>>().join(", "),
                )
            })?;
        let mut encoded_frames = frames;
        encoded_frames.truncate(MAX_FRAMES);
        Ok(Self { instruction, camera, encoded_frames })
    }

    /// Number of frames (T).
    pub fn len(&self) -> usize {
        self.encoded_frames.len()
    }

    /// Whether the episode has no frames.
    pub fn is_empty(&self) -> bool {
        self.encoded_frames.is_empty()
    }

    /// Decodes frame `index` to RGB (grey and alpha are converted).
    pub fn frame(&self, index: usize) -> Result<RgbImage, EpisodeError> {
        let bytes = &self.encoded_frames[index];
        let bad = |message: String| EpisodeError::BadFrame { index, message };
        let format = match bytes.get(..4) {
            Some([0xff, 0xd8, 0xff, _]) => image::ImageFormat::Jpeg,
            Some([0x89, b'P', b'N', b'G']) => image::ImageFormat::Png,
            _ => return Err(bad("neither JPEG nor PNG (unknown magic number)".into())),
        };
        let decoded = image::load_from_memory_with_format(bytes, format).map_err(|e| bad(e.to_string()))?;
        Ok(decoded.to_rgb8())
    }
}

/// The instruction as the reference loader finds it: the configured key, then the aliases, at
/// episode level; then, step by step, each candidate as a step field and inside `observation`.
pub fn resolve_instruction(features: &FeatureMap, configured: Option<&str>) -> String {
    let configured = configured.map(|k| k.strip_prefix("steps/").unwrap_or(k));
    let candidates: Vec<&str> = configured.into_iter().chain(INSTRUCTION_ALIASES).collect();
    let episode_level = candidates.iter().find_map(|key| first_text(features.get(*key), 0));
    if let Some(text) = episode_level {
        return text;
    }
    let steps = candidates
        .iter()
        .flat_map(|c| [format!("steps/{c}"), format!("steps/observation/{c}")])
        .filter_map(|key| match features.get(&key) {
            Some(FeatureValue::Bytes(values)) => Some(values.len()),
            _ => None,
        })
        .max()
        .unwrap_or(0);
    for step in 0..steps {
        for candidate in &candidates {
            for key in [format!("steps/{candidate}"), format!("steps/observation/{candidate}")] {
                if let Some(text) = first_text(features.get(&key), step) {
                    return text;
                }
            }
        }
    }
    String::new()
}

/// Entry `index` of a bytes feature as stripped text (UTF-8, else Latin-1), if non-empty.
fn first_text(value: Option<&FeatureValue>, index: usize) -> Option<String> {
    let Some(FeatureValue::Bytes(values)) = value else { return None };
    let bytes = values.get(index)?;
    let text = match std::str::from_utf8(bytes) {
        Ok(text) => text.to_owned(),
        Err(_) => bytes.iter().map(|&b| b as char).collect(),
    };
    let text = text.trim();
    (!text.is_empty()).then(|| text.to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bytes(values: &[&str]) -> FeatureValue {
        FeatureValue::Bytes(values.iter().map(|v| v.as_bytes().to_vec()).collect())
    }

    #[test]
    fn instruction_comes_from_the_first_non_empty_step_in_either_convention() {
        let mut features = FeatureMap::new();
        features.insert("steps/observation/natural_language_instruction".into(), bytes(&["", "  pick up the cup "]));
        assert_eq!(resolve_instruction(&features, None), "pick up the cup");
        features.insert("steps/language_instruction".into(), bytes(&["", "open drawer"]));
        // Step 1 is scanned candidate by candidate: the configured key first.
        assert_eq!(resolve_instruction(&features, Some("steps/language_instruction")), "open drawer");
        // Episode level wins over steps.
        features.insert("language_instruction".into(), bytes(&["stack blocks"]));
        assert_eq!(resolve_instruction(&features, None), "stack blocks");
        // Latin-1 fallback for bytes that are not UTF-8.
        let mut latin = FeatureMap::new();
        latin.insert("steps/language_instruction".into(), FeatureValue::Bytes(vec![b"caf\xe9".to_vec()]));
        assert_eq!(resolve_instruction(&latin, None), "café");
    }
}
