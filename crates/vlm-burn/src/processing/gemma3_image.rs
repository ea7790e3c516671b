//! Gemma-3's image processor and prompt expansion (transformers
//! `models/gemma3/image_processing_gemma3.py`, `processing_gemma3.py`): every image is resized
//! to exactly `size.height × size.width` (aspect ignored, bilinear with antialias), rescaled and
//! normalised; each `<start_of_image>` of the rendered prompt becomes
//! `\n\n<start_of_image>` + `<image_soft_token>`×`image_seq_length` + `<end_of_image>\n\n`.

use std::path::Path;

use burn::tensor::{Device, Tensor};
use image::RgbImage;

use super::image::{Normalisation, Resample, normalisation, normalise_into, pixel_tensor, processor_config, resize};
use crate::error::{Result, VlmError};

/// The marker the chat template emits per image.
pub const BOI_TOKEN: &str = "<start_of_image>";
/// The marker closing an image's soft tokens.
pub const EOI_TOKEN: &str = "<end_of_image>";
/// The placeholder that receives one row of image features.
pub const IMAGE_TOKEN: &str = "<image_soft_token>";

/// The processor settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Gemma3ImageProcessor {
    /// Output width in pixels.
    pub width: u32,
    /// Output height in pixels.
    pub height: u32,
    /// Resampling filter (`resample`, PIL code; bilinear by default).
    pub resample: Resample,
    /// Rescale and normalisation.
    pub norm: Normalisation,
    /// Soft tokens per image.
    pub image_seq_length: usize,
}

impl Gemma3ImageProcessor {
    /// Reads `processor_config.json` (transformers 5) or `preprocessor_config.json` (Hub);
    /// `mm_tokens_per_image` is the fallback for a missing `image_seq_length`. Pan-and-scan is
    /// refused (it is off in the released processors).
    pub fn from_dir(dir: &Path, mm_tokens_per_image: usize) -> Result<Self> {
        let file = processor_config(dir)?;
        let root = file.root();
        if root.bool_or("do_pan_and_scan", false)? {
            return Err(VlmError::Unsupported("Gemma-3 `do_pan_and_scan`".into()));
        }
        let (width, height) = match root.get("size") {
            Some(_) => {
                let size = root.nested("size")?;
                (size.usize("width")? as u32, size.usize("height")? as u32)
            }
            None => (896, 896),
        };
        Ok(Gemma3ImageProcessor {
            width,
            height,
            resample: Resample::from_pil(root.opt_usize("resample")?.unwrap_or(2) as u64)?,
            norm: normalisation(&file, [0.5; 3], [0.5; 3])?,
            image_seq_length: root.opt_usize("image_seq_length")?.unwrap_or(mm_tokens_per_image),
        })
    }

    /// Resizes and normalises one image: `[3, height, width]` values, channel planes in order.
    pub fn preprocess(&self, img: &RgbImage) -> Vec<f32> {
        let resized = resize(img, self.width, self.height, self.resample);
        let mut out = Vec::with_capacity(3 * (self.width * self.height) as usize);
        normalise_into(&resized, self.norm.rescale, self.norm.mean, self.norm.std, &mut out);
        out
    }

    /// The `[images, 3, height, width]` pixel tensor of a prompt's images, in prompt order.
    pub fn pixels(&self, images: &[RgbImage], device: &Device) -> Tensor<4> {
        let values: Vec<f32> = images.iter().flat_map(|img| self.preprocess(img)).collect();
        pixel_tensor(values, images.len(), self.height as usize, self.width as usize, device)
    }

    /// The text one image occupies in the expanded prompt.
    pub fn image_sequence(&self) -> String {
        format!("\n\n{BOI_TOKEN}{}{EOI_TOKEN}\n\n", IMAGE_TOKEN.repeat(self.image_seq_length))
    }

    /// Replaces every `<start_of_image>` of a rendered prompt by the image's full sequence; the
    /// number of markers must equal the number of images.
    pub fn expand_prompt(&self, rendered: &str, images: usize) -> Result<String> {
        let markers = rendered.matches(BOI_TOKEN).count();
        if markers != images {
            return Err(VlmError::Prompt(format!(
                "the prompt has {markers} `{BOI_TOKEN}` markers but {images} images were given"
            )));
        }
        Ok(rendered.replace(BOI_TOKEN, &self.image_sequence()))
    }
}
