//! Key frames of an episode: candidates, selection, the teacher's contact sheet and the
//! student's frames.

pub mod embed;
mod font;
pub mod select;
pub mod sheet;

pub use embed::{FrameEmbedder, ThumbnailEmbedder};

use crate::rlds::{Episode, EpisodeError};
use image::RgbImage;

/// JPEG quality of every frame and sheet written.
pub const JPEG_QUALITY: u8 = 95;

/// The nine key frames of an episode.
#[derive(Debug, Clone)]
pub struct KeyFrames {
    /// Their step indices, ascending (repeats for episodes shorter than nine steps).
    pub indices: Vec<usize>,
    /// The frames, as JPEG-decoded pixels (the reference re-reads its saved JPEGs).
    pub frames: Vec<RgbImage>,
}

impl KeyFrames {
    /// Selects the key frames of `episode` with `embedder` (consulted only when there are more
    /// than nine candidates: K-center greedy keeps every candidate otherwise).
    pub fn select(episode: &Episode, embedder: &dyn FrameEmbedder) -> Result<Self, EpisodeError> {
        let candidates = select::candidates(episode.len());
        if candidates.is_empty() {
            return Err(EpisodeError::NoFrames("the episode has no steps".into()));
        }
        let decode = |index: usize| episode.frame(index).map(|frame| jpeg_round_trip(&frame));
        if candidates.len() <= select::K {
            let frames = candidates.iter().map(|&i| decode(i)).collect::<Result<Vec<_>, _>>()?;
            return Ok(Self { indices: candidates, frames });
        }
        let mut decoded = candidates.iter().map(|&i| decode(i)).collect::<Result<Vec<_>, _>>()?;
        let picked = select::kcenter_greedy(&embedder.embed(&decoded), select::K);
        let indices = picked.iter().map(|&p| candidates[p]).collect();
        let frames = picked.iter().map(|&p| std::mem::take(&mut decoded[p])).collect();
        Ok(Self { indices, frames })
    }

    /// The teacher's 3×3 contact sheet, JPEG-encoded.
    pub fn contact_sheet_jpeg(&self) -> Vec<u8> {
        encode_jpeg(&sheet::contact_sheet(&self.frames))
    }

    /// Student frame `n` (0: base records, 1: structurally augmented ones), JPEG-encoded.
    pub fn student_frame_jpeg(&self, n: usize) -> Vec<u8> {
        encode_jpeg(&self.frames[n.min(self.frames.len() - 1)])
    }
}

/// Encodes at [`JPEG_QUALITY`].
pub fn encode_jpeg(image: &RgbImage) -> Vec<u8> {
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, JPEG_QUALITY)
        .encode_image(image)
        .expect("encoding to memory cannot fail");
    out
}

fn jpeg_round_trip(image: &RgbImage) -> RgbImage {
    image::load_from_memory_with_format(&encode_jpeg(image), image::ImageFormat::Jpeg)
        .expect("a JPEG just written decodes")
        .to_rgb8()
}
