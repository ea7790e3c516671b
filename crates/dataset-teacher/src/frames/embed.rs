//! Frame embeddings for key-frame selection.

use image::RgbImage;
use image::imageops::FilterType;

/// Maps frames to embedding vectors (any length, the same for every frame).
pub trait FrameEmbedder: Send + Sync {
    /// One embedding per frame, in order.
    fn embed(&self, frames: &[RgbImage]) -> Vec<Vec<f32>>;
}

/// The weights-free default: each frame shrunk to a 16×16 colour thumbnail (triangle filter,
/// ignoring the aspect ratio), scaled to [−1, 1] as MobileNetV2's input is, and flattened to 768
/// values. Cosine similarity on it compares layout and colour, which is what telling the phases
/// of an episode apart needs; it is used when no backbone weights are given.
#[derive(Debug, Clone, Copy, Default)]
pub struct ThumbnailEmbedder;

/// Side of the default embedding's thumbnail.
pub const THUMBNAIL_SIDE: u32 = 16;

impl FrameEmbedder for ThumbnailEmbedder {
    fn embed(&self, frames: &[RgbImage]) -> Vec<Vec<f32>> {
        frames
            .iter()
            .map(|frame| {
                let small = image::imageops::resize(frame, THUMBNAIL_SIDE, THUMBNAIL_SIDE, FilterType::Triangle);
                small.as_raw().iter().map(|&v| f32::from(v) / 127.5 - 1.0).collect()
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thumbnails_are_768_values_in_the_unit_range() {
        let white = RgbImage::from_pixel(40, 30, image::Rgb([255, 255, 255]));
        let black = RgbImage::from_pixel(40, 30, image::Rgb([0, 0, 0]));
        let rows = ThumbnailEmbedder.embed(&[white, black]);
        assert_eq!(rows[0].len(), 768);
        assert!(rows[0].iter().all(|&v| v == 1.0));
        assert!(rows[1].iter().all(|&v| v == -1.0));
    }
}
