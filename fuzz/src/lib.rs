//! What the fuzz targets share: a fixed conversation to render chat templates with, and the
//! properties of a config that reads.

use vlm_burn::VlmError;
use vlm_burn::config::Bound;
use vlm_burn::models::llama::LlamaConfig;
use vlm_burn::processing::{ChatMessage, ChatTemplate, ContentPart, ContentStyle, TEMPLATE_FUEL};

/// A system prompt, a user turn and an assistant answer; the user turn starts with an image
/// where the content is passed as parts (text-only models get string content).
pub fn conversation(style: ContentStyle) -> Vec<ChatMessage> {
    let mut user = ChatMessage::text("user", "Put the cup on the table.");
    if style == ContentStyle::Parts {
        user.content.insert(0, ContentPart::Image);
    }
    vec![
        ChatMessage::text("system", "You plan robot tasks."),
        user,
        ChatMessage::text("assistant", "<root><Sequence/></root>"),
    ]
}

/// Renders [`conversation`] with `template` in both content styles, with and without the
/// generation prompt. A render may fail, but only with a chat-template error, and never past
/// the fuel limit.
pub fn render_conversation(template: &ChatTemplate) {
    for style in [ContentStyle::Parts, ContentStyle::String] {
        let messages = conversation(style);
        for add_generation_prompt in [false, true] {
            match template.render_counting_fuel(&messages, add_generation_prompt, style) {
                Ok((_, fuel)) => assert!(fuel <= TEMPLATE_FUEL, "a render took {fuel} fuel"),
                Err(VlmError::Template(_)) => {}
                Err(other) => panic!("a render failed with a non-template error: {other}"),
            }
        }
    }
}

/// What every Llama config that reads (from `config.json` or GGUF metadata) guarantees: sizes
/// inside their limits, key/value heads that divide the query heads, an even head width.
pub fn assert_llama_config(config: &LlamaConfig) {
    let sizes = [
        (config.vocab_size, Bound::Vocab),
        (config.hidden_size, Bound::Width),
        (config.intermediate_size, Bound::Width),
        (config.num_layers, Bound::Layers),
        (config.num_heads, Bound::Heads),
        (config.num_kv_heads, Bound::Heads),
        (config.head_dim, Bound::Width),
        (config.max_position_embeddings, Bound::Positions),
    ];
    assert!(sizes.iter().all(|&(n, bound)| (1..=bound.max()).contains(&n)), "{config:?}");
    assert!(config.num_heads.is_multiple_of(config.num_kv_heads), "{config:?}");
    assert!(config.head_dim.is_multiple_of(2), "{config:?}");
}
