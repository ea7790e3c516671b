//! From a record to what the loss needs: the whole conversation tokenised as the model's chat
//! template renders it, and the span of answer tokens that are labelled.
//!
//! The rule is the one the torch+PEFT golden uses: `P` = the conversation without the answer,
//! rendered with the generation prompt; the full conversation's first `|P|` ids must equal `P`;
//! the labels run from `|P|` up to and including the first stop token (`<end_of_utterance>`,
//! `<|im_end|>`, …). Whatever the template writes after it, every prompt and image token, and
//! padding are not labelled.

use std::ops::Range;

use burn::tensor::activation::log_softmax;
use burn::tensor::{Int, Tensor, TensorData};

use super::record::TrainRecord;
use crate::chat_model::{ChatModel, PreparedInput};
use crate::error::{Result, VlmError};
use crate::fused::{cross_entropy_sum, fused_available};
use crate::processing::image::load_image;
use crate::processing::{ChatMessage, ContentPart, ContentStyle};

/// One tokenised training conversation.
#[derive(Debug, Clone)]
pub struct TrainExample {
    /// The whole conversation, ready for [`ChatModel::sequence_logits`].
    pub input: PreparedInput,
    /// First labelled position.
    pub start: usize,
    /// One past the last labelled position.
    pub end: usize,
}

impl TrainExample {
    /// Tokenises `record` for `model` (reading its image).
    pub fn build(model: &ChatModel, record: &TrainRecord) -> Result<Self> {
        let image = record.image.as_deref().map(load_image).transpose()?;
        let text = ContentPart::Text(record.user_text.clone());
        let content = match (&image, record.image_first) {
            (None, _) => vec![text],
            (Some(_), true) => vec![ContentPart::Image, text],
            (Some(_), false) => vec![text, ContentPart::Image],
        };
        let user = ChatMessage { role: "user".into(), content };
        Self::from_turns(model, user, image.as_ref(), &record.answer)
    }

    /// Tokenises a user turn (with its image) and the answer to learn.
    pub fn from_turns(
        model: &ChatModel,
        user: ChatMessage,
        image: Option<&image::RgbImage>,
        answer: &str,
    ) -> Result<Self> {
        let style = if model.takes_images() { ContentStyle::Parts } else { ContentStyle::String };
        let assistant = ChatMessage { role: "assistant".into(), content: vec![ContentPart::Text(answer.into())] };
        let prompt = model.template.render(std::slice::from_ref(&user), true, style)?;
        let full = model.template.render(&[user, assistant], false, style)?;
        let prefix = model.prepare(&prompt, image)?;
        let prompt_ids = prefix.ids().len();
        let input = model.prepare(&full, image)?;
        let ids = input.ids();
        if ids.len() <= prompt_ids || ids[..prompt_ids] != *prefix.ids() {
            return Err(VlmError::Template(
                "the prompt with the generation prompt is not a token prefix of the conversation with the answer"
                    .into(),
            ));
        }
        let stop = ids[prompt_ids..].iter().position(|t| model.stop_tokens.contains(t)).ok_or_else(|| {
            VlmError::Template("the chat template does not end the answer with one of the model's stop tokens".into())
        })?;
        if ids.len() > model.context_len() {
            return Err(VlmError::Prompt(format!(
                "the conversation has {} tokens, more than the model's context of {}",
                ids.len(),
                model.context_len()
            )));
        }
        Ok(TrainExample { start: prompt_ids, end: prompt_ids + stop + 1, input })
    }

    /// Labelled tokens.
    pub fn n_labels(&self) -> usize {
        self.end - self.start
    }
}

impl TrainExample {
    /// The positions whose logits predict the labelled tokens: `start - 1 .. end - 1`.
    pub fn predicting_rows(&self) -> Range<usize> {
        self.start - 1..self.end - 1
    }

    /// The summed cross-entropy of the labelled tokens, `-Σ_t log p(ids[t] | logits[t-1])` for
    /// `t` in `start..end`, as a one-element tensor (differentiable); `logits` are those of
    /// [`TrainExample::predicting_rows`] only.
    ///
    /// On flex in f32 this is [`cross_entropy_sum`], one operation forward and back.
    pub fn answer_loss_sum(&self, logits: Tensor<2>) -> Tensor<1> {
        let labels = &self.input.ids()[self.start..self.end];
        if fused_available(&logits) {
            return cross_entropy_sum(logits, labels);
        }
        let device = logits.device();
        let n = self.n_labels();
        let targets: Vec<i64> = labels.iter().map(|&t| t as i64).collect();
        let targets = Tensor::<2, Int>::from_data(TensorData::new(targets, [n, 1]), &device);
        log_softmax(logits, 1).gather(1, targets).sum().neg()
    }
}
