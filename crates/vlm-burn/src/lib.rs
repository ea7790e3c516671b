//! SmolVLM2, Gemma-3 and Qwen2.5-VL on burn 0.22: Hugging Face and GGUF loading, image
//! preprocessing, chat templates and KV-cached generation. Model code is written once against
//! `burn::tensor::Tensor`; the backend is the tensor's device (`flex` on CPU by default, `wgpu`
//! behind the cargo feature of that name).
//!
//! Entry points: [`chat_model::ChatModel::open`] then [`chat_model::ChatModel::chat`]; the
//! generation loop is [`generate::generate`].

pub mod chat_model;
pub mod config;
pub mod error;
pub mod fused;
pub mod generate;
pub mod loading;
pub mod lora;
pub mod models;
pub mod nn;
mod polling;
pub mod processing;
pub mod quant;
pub mod train;

pub use error::{Result, VlmError};
