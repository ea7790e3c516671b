//! SmolVLM2, Gemma-3 and Qwen2.5-VL on burn: loading, preprocessing, generation.
