//! Image loading and the resize/normalise steps shared by the families' processors.

use std::path::Path;

use burn::tensor::{Device, Tensor, TensorData};
use image::RgbImage;

use crate::config::JsonFile;
use crate::error::{Result, VlmError};

/// Images larger than this many pixels are refused before decoding (a 16k × 16k photo).
pub const MAX_IMAGE_PIXELS: u64 = 256 * 1024 * 1024;

/// Decodes an image file to RGB, refusing unreadable, undecodable or oversized files.
pub fn load_image(path: &Path) -> Result<RgbImage> {
    let bytes = std::fs::read(path).map_err(|e| VlmError::io(path, e))?;
    decode_image(&bytes).map_err(|e| VlmError::Image(format!("{}: {e}", path.display())))
}

/// Decodes encoded image bytes (PNG, JPEG) to RGB.
pub fn decode_image(bytes: &[u8]) -> std::result::Result<RgbImage, String> {
    decode_image_within(bytes, MAX_IMAGE_PIXELS)
}

/// Decodes encoded image bytes (PNG, JPEG) to RGB, refusing images of more than `max_pixels`
/// pixels from their header, before any pixel is decoded.
pub fn decode_image_within(bytes: &[u8], max_pixels: u64) -> std::result::Result<RgbImage, String> {
    let reader =
        image::ImageReader::new(std::io::Cursor::new(bytes)).with_guessed_format().map_err(|e| e.to_string())?;
    let (w, h) = reader.into_dimensions().map_err(|e| format!("cannot decode: {e}"))?;
    if w as u64 * h as u64 > max_pixels {
        return Err(format!("{w}×{h} pixels is larger than the {max_pixels}-pixel limit"));
    }
    let reader =
        image::ImageReader::new(std::io::Cursor::new(bytes)).with_guessed_format().map_err(|e| e.to_string())?;
    let image = reader.decode().map_err(|e| format!("cannot decode: {e}"))?;
    if image.width() == 0 || image.height() == 0 {
        return Err("the image is empty".into());
    }
    Ok(image.to_rgb8())
}

/// The resampling filters processors name (PIL's enum values: 0 nearest, 1 Lanczos,
/// 2 bilinear, 3 bicubic).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resample {
    /// Nearest neighbour.
    Nearest,
    /// Lanczos, a = 3.
    Lanczos,
    /// Triangle filter.
    Bilinear,
    /// Cubic filter.
    Bicubic,
}

impl Resample {
    /// From PIL's integer code.
    pub fn from_pil(code: u64) -> Result<Self> {
        Ok(match code {
            0 => Resample::Nearest,
            1 => Resample::Lanczos,
            2 => Resample::Bilinear,
            3 => Resample::Bicubic,
            other => return Err(VlmError::Unsupported(format!("resample filter {other}"))),
        })
    }
}

/// Resizes with an antialiased separable filter (the kernel widens when downscaling), exactly
/// as PIL does (see [`super::resample`]); torchvision's `antialias=True` differs by ≤ 1 level.
pub fn resize(img: &RgbImage, width: u32, height: u32, resample: Resample) -> RgbImage {
    if img.width() == width && img.height() == height {
        return img.clone();
    }
    super::resample::pil_resize(img, width, height, resample)
}

/// Per-channel `(u8·rescale − mean) / std`, as `[3, H, W]` values appended to `out`.
pub fn normalise_into(img: &RgbImage, rescale: f32, mean: [f32; 3], std: [f32; 3], out: &mut Vec<f32>) {
    for c in 0..3 {
        out.extend(img.pixels().map(|p| (p[c] as f32 * rescale - mean[c]) / std[c]));
    }
}

/// Settings every processor config carries.
#[derive(Debug, Clone, PartialEq)]
pub struct Normalisation {
    /// Multiplier from u8 (1/255).
    pub rescale: f32,
    /// Channel means.
    pub mean: [f32; 3],
    /// Channel standard deviations.
    pub std: [f32; 3],
}

/// The image-processor object of a model directory: `processor_config.json`'s
/// `image_processor` (transformers 5) or `preprocessor_config.json` (Hub).
pub fn processor_config(dir: &Path) -> Result<JsonFile> {
    let v5 = dir.join("processor_config.json");
    if v5.is_file() {
        let mut file = JsonFile::read(&v5)?;
        if let Some(inner) = file.value.get("image_processor").cloned() {
            let mut merged = inner;
            // Processor-level keys (image_seq_len) sit beside the image processor in v5.
            if let (Some(m), Some(outer)) = (merged.as_object_mut(), file.value.as_object()) {
                for (k, v) in outer {
                    if k != "image_processor" && k != "video_processor" {
                        m.entry(k.clone()).or_insert(v.clone());
                    }
                }
            }
            file.value = merged;
            return Ok(file);
        }
    }
    JsonFile::read(&dir.join("preprocessor_config.json"))
}

/// Reads rescale factor, mean and std, with the given defaults.
pub fn normalisation(file: &JsonFile, mean: [f32; 3], std: [f32; 3]) -> Result<Normalisation> {
    let root = file.root();
    let triple = |key: &str, default: [f32; 3]| -> Result<[f32; 3]> {
        match root.get(key) {
            None => Ok(default),
            Some(v) => v
                .as_array()
                .filter(|a| a.len() == 3)
                .and_then(|a| Some([a[0].as_f64()? as f32, a[1].as_f64()? as f32, a[2].as_f64()? as f32]))
                .ok_or_else(|| root.error(key, "is not a list of three numbers")),
        }
    };
    Ok(Normalisation {
        rescale: root.f64_or("rescale_factor", 1.0 / 255.0)? as f32,
        mean: triple("image_mean", mean)?,
        std: triple("image_std", std)?,
    })
}

/// A `[n, 3, h, w]` tensor from concatenated normalised planes.
pub fn pixel_tensor(values: Vec<f32>, n: usize, h: usize, w: usize, device: &Device) -> Tensor<4> {
    Tensor::from_data(TensorData::new(values, [n, 3, h, w]), device)
}
