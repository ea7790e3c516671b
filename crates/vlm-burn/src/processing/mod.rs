//! Turning user input into model input: tokenizers, chat templates, images.

pub mod chat_template;
pub mod gemma3_image;
pub mod image;
pub mod qwen_image;
pub mod resample;
pub mod smolvlm_image;
pub mod tokenizer;

pub use chat_template::{ChatMessage, ChatTemplate, ContentPart, ContentStyle, TEMPLATE_FUEL};
pub use tokenizer::TextTokenizer;
