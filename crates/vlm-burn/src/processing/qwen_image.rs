//! Qwen2.5-VL's image processor (transformers `models/qwen2_vl/image_processing_qwen2_vl.py`,
//! `Qwen2VLImageProcessor`) and the prompt expansion of `processing_qwen2_5_vl.py`:
//! `smart_resize` to multiples of `patch_size · merge_size` within a pixel budget, bicubic
//! resize, CLIP normalisation, and patchify into rows of `C·T·P·P` values in merge-block order
//! (each still image repeated `temporal_patch_size` times); `<|image_pad|>` is repeated once per
//! merged patch.

use std::path::Path;

use image::RgbImage;

use super::image::{Normalisation, Resample, normalisation, processor_config, resize};
use crate::config::JsonFile;
use crate::error::{Result, VlmError};

/// The placeholder the chat template emits once per image.
pub const IMAGE_PAD: &str = "<|image_pad|>";

/// CLIP channel means (the processor's default).
pub const CLIP_MEAN: [f32; 3] = [0.481_454_66, 0.457_827_5, 0.408_210_73];
/// CLIP channel standard deviations (`[0.26862954, 0.26130258, 0.27577711]` as f32).
pub const CLIP_STD: [f32; 3] = [0.268_629_54, 0.261_302_6, 0.275_777_1];

/// Largest aspect ratio `smart_resize` accepts.
const MAX_ASPECT: f64 = 200.0;

/// The processor settings.
#[derive(Debug, Clone, PartialEq)]
pub struct QwenImageProcessor {
    /// Fewest pixels after resizing.
    pub min_pixels: usize,
    /// Most pixels after resizing.
    pub max_pixels: usize,
    /// Patch side `P`.
    pub patch_size: usize,
    /// Merge factor `m` (an `m×m` block of patches becomes one LLM token).
    pub merge_size: usize,
    /// Frames per temporal patch `T` (a still image is repeated `T` times).
    pub temporal_patch_size: usize,
    /// Resampling filter.
    pub resample: Resample,
    /// Rescale and normalisation.
    pub norm: Normalisation,
}

/// A preprocessed image: `grid[0]·grid[1]·grid[2]` rows of `row_len` values.
#[derive(Debug, Clone, PartialEq)]
pub struct QwenImage {
    /// The rows, concatenated.
    pub rows: Vec<f32>,
    /// `image_grid_thw`: temporal patches, patch rows, patch columns.
    pub grid: [usize; 3],
    /// Values per row (`3·T·P·P`).
    pub row_len: usize,
}

impl QwenImageProcessor {
    /// Reads the processor config of a model directory (`processor_config.json` of
    /// transformers 5, else the Hub's `preprocessor_config.json`).
    pub fn from_dir(dir: &Path) -> Result<Self> {
        Self::from_file(&processor_config(dir)?)
    }

    /// Reads an image-processor object: `min_pixels` / `max_pixels` (Hub) or
    /// `size.shortest_edge` / `size.longest_edge` (transformers 5; both are pixel counts).
    pub fn from_file(file: &JsonFile) -> Result<Self> {
        let root = file.root();
        for key in ["do_resize", "do_rescale", "do_normalize"] {
            if !root.bool_or(key, true)? {
                return Err(VlmError::Unsupported(format!("{}: `{key}: false`", file.path.display())));
            }
        }
        let size = root.nested_or_self("size");
        let pixels = |key: &str, size_key: &str, default: usize| -> Result<usize> {
            match root.opt_usize(key)? {
                Some(v) => Ok(v),
                None if root.get("size").is_some() => Ok(size.opt_usize(size_key)?.unwrap_or(default)),
                None => Ok(default),
            }
        };
        let processor = QwenImageProcessor {
            min_pixels: pixels("min_pixels", "shortest_edge", 56 * 56)?,
            max_pixels: pixels("max_pixels", "longest_edge", 28 * 28 * 1280)?,
            patch_size: root.opt_usize("patch_size")?.unwrap_or(14),
            merge_size: root.opt_usize("merge_size")?.unwrap_or(2),
            temporal_patch_size: root.opt_usize("temporal_patch_size")?.unwrap_or(2),
            resample: Resample::from_pil(root.opt_usize("resample")?.unwrap_or(3) as u64)?,
            norm: normalisation(file, CLIP_MEAN, CLIP_STD)?,
        };
        if processor.patch_size == 0 || processor.merge_size == 0 || processor.temporal_patch_size == 0 {
            return Err(root.error("patch_size", "and merge_size, temporal_patch_size must be positive"));
        }
        Ok(processor)
    }

    /// The resize target `(height, width)` of an image of `height × width` pixels.
    pub fn target_size(&self, height: usize, width: usize) -> Result<(usize, usize)> {
        smart_resize(height, width, self.patch_size * self.merge_size, self.min_pixels, self.max_pixels)
    }

    /// Resizes, normalises and patchifies one image.
    pub fn preprocess(&self, img: &RgbImage) -> Result<QwenImage> {
        let (h, w) = self.target_size(img.height() as usize, img.width() as usize)?;
        let resized = resize(img, w as u32, h as u32, self.resample);
        let planes = normalise(&resized, &self.norm);
        let p = self.patch_size;
        let grid = [1, h / p, w / p];
        let rows = patchify(&planes, h, w, p, self.merge_size, self.temporal_patch_size);
        Ok(QwenImage { rows, grid, row_len: 3 * self.temporal_patch_size * p * p })
    }

    /// LLM tokens (merged patches) of one image: `t·h·w / m²`.
    pub fn placeholder_tokens(&self, image: &QwenImage) -> usize {
        image.grid.iter().product::<usize>() / (self.merge_size * self.merge_size)
    }

    /// Replaces the `i`-th `<|image_pad|>` of a rendered prompt by as many copies as image `i`
    /// has merged patches; the number of placeholders must equal the number of images.
    pub fn expand_prompt(&self, text: &str, images: &[QwenImage]) -> Result<String> {
        let pieces: Vec<&str> = text.split(IMAGE_PAD).collect();
        if pieces.len() - 1 != images.len() {
            return Err(VlmError::Prompt(format!(
                "the prompt has {} `{IMAGE_PAD}` placeholders but {} images were given",
                pieces.len() - 1,
                images.len()
            )));
        }
        let mut out = String::from(pieces[0]);
        for (image, piece) in images.iter().zip(&pieces[1..]) {
            out.push_str(&IMAGE_PAD.repeat(self.placeholder_tokens(image)));
            out.push_str(piece);
        }
        Ok(out)
    }
}

/// Qwen's `smart_resize`: both sides become multiples of `factor` (Python `round`, i.e. half to
/// even), then are scaled down (floor) or up (ceil) to keep `min_pixels ≤ h·w ≤ max_pixels`.
/// Returns `(height, width)`.
pub fn smart_resize(
    height: usize,
    width: usize,
    factor: usize,
    min_pixels: usize,
    max_pixels: usize,
) -> Result<(usize, usize)> {
    if height == 0 || width == 0 {
        return Err(VlmError::Image("the image is empty".into()));
    }
    let (h, w, f) = (height as f64, width as f64, factor as f64);
    if h.max(w) / h.min(w) > MAX_ASPECT {
        return Err(VlmError::Image(format!(
            "absolute aspect ratio must be smaller than {MAX_ASPECT}, got {width}×{height}"
        )));
    }
    let mut h_bar = (h / f).round_ties_even() * f;
    let mut w_bar = (w / f).round_ties_even() * f;
    if h_bar * w_bar > max_pixels as f64 {
        let beta = (h * w / max_pixels as f64).sqrt();
        h_bar = f.max((h / beta / f).floor() * f);
        w_bar = f.max((w / beta / f).floor() * f);
    } else if h_bar * w_bar < min_pixels as f64 {
        let beta = (min_pixels as f64 / (h * w)).sqrt();
        h_bar = (h * beta / f).ceil() * f;
        w_bar = (w * beta / f).ceil() * f;
    }
    Ok((h_bar as usize, w_bar as usize))
}

/// `[3, H, W]` planes of `(u8 − 255·mean) / (255·std)` in f32, the fused rescale+normalise of
/// the torchvision backend.
fn normalise(img: &RgbImage, norm: &Normalisation) -> Vec<f32> {
    let mut out = Vec::with_capacity(3 * img.width() as usize * img.height() as usize);
    for c in 0..3 {
        let (mean, std) = (norm.mean[c] / norm.rescale, norm.std[c] / norm.rescale);
        out.extend(img.pixels().map(|p| (p[c] as f32 - mean) / std));
    }
    out
}

/// Rows of `(C, T, P, P)` values, patches in merge-block order: `m×m` blocks row-major, patches
/// row-major inside a block; the still image fills all `t` temporal slots.
fn patchify(planes: &[f32], h: usize, w: usize, p: usize, m: usize, t: usize) -> Vec<f32> {
    let (gh, gw) = (h / p, w / p);
    let mut rows = Vec::with_capacity(planes.len() * t);
    for bh in 0..gh / m {
        for bw in 0..gw / m {
            for i in 0..m {
                for j in 0..m {
                    let (y0, x0) = ((bh * m + i) * p, (bw * m + j) * p);
                    for c in 0..3 {
                        for _ in 0..t {
                            for y in y0..y0 + p {
                                let start = c * h * w + y * w + x0;
                                rows.extend_from_slice(&planes[start..start + p]);
                            }
                        }
                    }
                }
            }
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smart_resize_rounds_half_to_even_and_keeps_the_budget() {
        // 40/16 = 2.5 → 2 (half to even), 56/16 = 3.5 → 4.
        assert_eq!(smart_resize(40, 56, 16, 0, 1 << 20).unwrap(), (32, 64));
        // Too many pixels: scaled down with floor.
        assert_eq!(smart_resize(1000, 500, 28, 3136, 28 * 28 * 16).unwrap(), (140, 56));
        // Too few: scaled up with ceil.
        assert_eq!(smart_resize(10, 20, 16, 1024, 16384).unwrap(), (32, 48));
        assert!(smart_resize(1, 300, 16, 0, 1 << 20).is_err());
    }

    #[test]
    fn patchify_orders_rows_by_merge_block() {
        // 1 channel value per pixel index, 4×4 image, P = 1, m = 2, t = 1: the first block holds
        // pixels (0,0) (0,1) (1,0) (1,1).
        let planes: Vec<f32> = (0..3 * 16).map(|v| v as f32).collect();
        let rows = patchify(&planes, 4, 4, 1, 2, 1);
        let red: Vec<f32> = rows.chunks(3).map(|r| r[0]).collect();
        assert_eq!(red, [0., 1., 4., 5., 2., 3., 6., 7., 8., 9., 12., 13., 10., 11., 14., 15.]);
    }
}
