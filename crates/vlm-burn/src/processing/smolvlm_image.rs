//! SmolVLM2's image processor (transformers `SmolVLMImageProcessor`): resize so the longest edge
//! is `size.longest_edge`, round both sides up to multiples of `max_image_size.longest_edge`
//! (`M`), cut into `M×M` tiles plus a global `M×M` view, normalise. Also the prompt expansion
//! of `<image>` into tile markers and placeholders.

use std::path::Path;

use image::RgbImage;

use super::image::{Normalisation, Resample, normalisation, processor_config, resize};
use crate::error::Result;

/// The processor settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SmolVlmImageProcessor {
    /// Target of the first resize (longest edge).
    pub longest_edge: u32,
    /// Tile side `M`.
    pub tile_size: u32,
    /// Whether large images are split into tiles.
    pub split: bool,
    /// Resampling filter.
    pub resample: Resample,
    /// Rescale and normalisation.
    pub norm: Normalisation,
    /// Placeholder tokens per tile.
    pub image_seq_len: usize,
}

/// A preprocessed image.
#[derive(Debug, Clone, PartialEq)]
pub struct SmolVlmImage {
    /// `[tiles, 3, M, M]` values, split tiles row-major then the global view.
    pub pixels: Vec<f32>,
    /// Number of tiles (split + global).
    pub tiles: usize,
    /// Tile side.
    pub size: usize,
    /// Tile rows (0 when not split).
    pub rows: usize,
    /// Tile columns (0 when not split).
    pub cols: usize,
}

impl SmolVlmImageProcessor {
    /// Reads the processor config of a model directory.
    pub fn from_dir(dir: &Path, image_seq_len: usize) -> Result<Self> {
        let file = processor_config(dir)?;
        let root = file.root();
        let edge = |key: &str, default: usize| -> Result<u32> {
            Ok(match root.get(key) {
                Some(_) => root.nested(key)?.opt_usize("longest_edge")?.unwrap_or(default) as u32,
                None => default as u32,
            })
        };
        Ok(SmolVlmImageProcessor {
            longest_edge: edge("size", 4 * 364)?,
            tile_size: edge("max_image_size", 364)?,
            split: root.bool_or("do_image_splitting", true)?,
            resample: Resample::from_pil(root.opt_usize("resample")?.unwrap_or(1) as u64)?,
            norm: normalisation(&file, [0.5; 3], [0.5; 3])?,
            image_seq_len: root.opt_usize("image_seq_len")?.unwrap_or(image_seq_len),
        })
    }

    /// Resizes, tiles and normalises one image.
    pub fn preprocess(&self, img: &RgbImage) -> SmolVlmImage {
        let (w, h) = longest_edge_size(img.width(), img.height(), self.longest_edge);
        let img = resize(img, w, h, self.resample);
        let m = self.tile_size;
        let mut views = Vec::new();
        let (mut rows, mut cols) = (0, 0);
        if self.split {
            let (w, h) = tile_multiple_size(img.width(), img.height(), m);
            let img = resize(&img, w, h, self.resample);
            if w > m || h > m {
                rows = h.div_ceil(m) as usize;
                cols = w.div_ceil(m) as usize;
                let (th, tw) = (h.div_ceil(rows as u32), w.div_ceil(cols as u32));
                for r in 0..rows as u32 {
                    for c in 0..cols as u32 {
                        let (x, y) = (c * tw, r * th);
                        views.push(image::imageops::crop_imm(&img, x, y, tw.min(w - x), th.min(h - y)).to_image());
                    }
                }
                views.push(resize(&img, m, m, self.resample));
            } else {
                views.push(img);
            }
        } else {
            views.push(resize(&img, m, m, self.resample));
        }
        let size = m as usize;
        let mut pixels = Vec::with_capacity(views.len() * 3 * size * size);
        for view in &views {
            // Tiles smaller than M are zero-padded at the bottom/right, as `do_pad` does.
            let mut padded = vec![0f32; 3 * size * size];
            let mut plane = Vec::new();
            super::image::normalise_into(view, self.norm.rescale, self.norm.mean, self.norm.std, &mut plane);
            let (vw, vh) = (view.width() as usize, view.height() as usize);
            for c in 0..3 {
                for y in 0..vh {
                    let src = &plane[c * vw * vh + y * vw..c * vw * vh + (y + 1) * vw];
                    padded[c * size * size + y * size..c * size * size + y * size + vw].copy_from_slice(src);
                }
            }
            pixels.extend(padded);
        }
        SmolVlmImage { pixels, tiles: views.len(), size, rows, cols }
    }

    /// The text that replaces one `<image>` in the rendered prompt.
    pub fn expand_placeholder(&self, image: &SmolVlmImage) -> String {
        let tokens = "<image>".repeat(self.image_seq_len);
        let global = format!("<fake_token_around_image><global-img>{tokens}<fake_token_around_image>");
        if image.rows == 0 {
            return global;
        }
        let mut text = String::new();
        for r in 1..=image.rows {
            for c in 1..=image.cols {
                text.push_str(&format!("<fake_token_around_image><row_{r}_col_{c}>{tokens}"));
            }
            text.push('\n');
        }
        text.push('\n');
        text.push_str(&global);
        text
    }
}

/// Step 1: the longest edge becomes `target` (small images are upscaled), the other side keeps
/// the aspect ratio, truncated and then made even; capped at 4096.
pub fn longest_edge_size(w: u32, h: u32, target: u32) -> (u32, u32) {
    let aspect = w as f64 / h as f64;
    let (mut w2, mut h2) = if w >= h {
        let mut h2 = (target as f64 / aspect) as u32;
        if !h2.is_multiple_of(2) {
            h2 += 1;
        }
        (target, h2)
    } else {
        let mut w2 = (target as f64 * aspect) as u32;
        if !w2.is_multiple_of(2) {
            w2 += 1;
        }
        (w2, target)
    };
    w2 = w2.max(1);
    h2 = h2.max(1);
    if w2.max(h2) > 4096 {
        let scale = 4096.0 / w2.max(h2) as f64;
        w2 = ((w2 as f64 * scale) as u32).max(1);
        h2 = ((h2 as f64 * scale) as u32).max(1);
    }
    (w2, h2)
}

/// Step 2: both sides rounded up to multiples of `m`, the short side through the aspect ratio.
pub fn tile_multiple_size(w: u32, h: u32, m: u32) -> (u32, u32) {
    let aspect = w as f64 / h as f64;
    if w >= h {
        let w2 = w.div_ceil(m) * m;
        let h2 = ((w2 as f64 / aspect) as u32).div_ceil(m) * m;
        (w2, h2.max(m))
    } else {
        let h2 = h.div_ceil(m) * m;
        let w2 = ((h2 as f64 * aspect) as u32).div_ceil(m) * m;
        (w2.max(m), h2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_follow_the_reference_rounding() {
        // 80×48 → longest edge 64: 64 / (80/48) = 38.4 → 38 (even). Then multiples of 32.
        assert_eq!(longest_edge_size(80, 48, 64), (64, 38));
        assert_eq!(tile_multiple_size(64, 38, 32), (64, 64));
        // Odd short side is bumped: 100×33 → 64 / 3.03 = 21.1 → 21 → 22.
        assert_eq!(longest_edge_size(100, 33, 64), (64, 22));
        assert_eq!(longest_edge_size(48, 80, 64), (38, 64));
    }
}
