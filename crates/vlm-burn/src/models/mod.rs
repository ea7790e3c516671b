//! The model families, one file each, and what they share: the prompt type and the splicing of
//! image features into placeholder positions.

pub mod gemma3;
pub mod llama;
pub mod qwen2_5_vl;
pub mod siglip;
pub mod smolvlm;

use burn::tensor::Tensor;

use crate::error::{Result, VlmError};

/// A tokenised prompt and, for image prompts, the family's preprocessed pixel tensor.
#[derive(Debug, Clone)]
pub struct VlmInput {
    /// Token ids with image placeholders already expanded.
    pub ids: Vec<u32>,
    /// Pixel values as the family's vision tower takes them (`None` for text-only prompts).
    pub pixels: Option<Tensor<4>>,
}

/// Replaces the embeddings at positions where `ids == image_token` by the rows of `features`,
/// in order; the counts must match (a text-only prompt has no placeholders and no features).
pub fn splice_features(
    embeds: Tensor<3>,
    ids: &[u32],
    image_token: u32,
    features: Option<Tensor<2>>,
) -> Result<Tensor<3>> {
    let slots = ids.iter().filter(|&&t| t == image_token).count();
    let rows = features.as_ref().map_or(0, |f| f.dims()[0]);
    if slots != rows {
        return Err(VlmError::Prompt(format!(
            "the prompt has {slots} image placeholder tokens but the images give {rows} feature rows"
        )));
    }
    let Some(features) = features.filter(|_| slots > 0) else {
        return Ok(embeds);
    };
    let features = features.unsqueeze::<3>();
    let mut pieces = Vec::new();
    let (mut i, mut used) = (0, 0);
    while i < ids.len() {
        let image = ids[i] == image_token;
        let run = ids[i..].iter().take_while(|&&t| (t == image_token) == image).count();
        pieces.push(if image { features.clone().narrow(1, used, run) } else { embeds.clone().narrow(1, i, run) });
        if image {
            used += run;
        }
        i += run;
    }
    Ok(Tensor::cat(pieces, 1))
}
