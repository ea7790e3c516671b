//! vlm-burn's integration tests, one binary: parity with the references on the tiny fixtures,
//! the real SmolLM2 GGUF, NF4, LoRA, training and hostile input (a test binary per file would link
//! burn once each).

mod common;

mod bad_input;
mod constrained_random_model;
mod gemma3;
mod ggml_op;
mod lora;
mod nf4;
mod nf4_model;
#[cfg(feature = "wgpu")]
mod nf4_wgpu;
mod qwen2_5_vl;
mod smollm2_gguf;
mod smolvlm;
mod train;
