//! Chat templates: the Jinja text shipped with a checkpoint, rendered with minijinja (plus its
//! Python-compatibility methods such as `.strip()`), as transformers' `apply_chat_template` does.

use std::path::Path;

use minijinja::{Environment, Error, ErrorKind, Value, context};
use serde::Serialize;

use crate::error::{Result, VlmError};

/// One part of a message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ContentPart {
    /// Text.
    Text(String),
    /// An image placeholder (the pixels travel separately).
    Image,
}

/// One chat turn.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChatMessage {
    /// `system`, `user` or `assistant`.
    pub role: String,
    /// The parts, in order.
    pub content: Vec<ContentPart>,
}

impl ChatMessage {
    /// A text-only message.
    pub fn text(role: &str, text: &str) -> Self {
        ChatMessage { role: role.into(), content: vec![ContentPart::Text(text.into())] }
    }
}

/// How message content is handed to the template.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContentStyle {
    /// A list of `{type: text|image}` parts, as multimodal processors pass it.
    Parts,
    /// A plain string (text-only LLM templates index `message['content']` as a string).
    String,
}

#[derive(Serialize)]
struct PartView {
    #[serde(rename = "type")]
    kind: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    text: Option<String>,
}

/// A loaded chat template.
#[derive(Debug, Clone)]
pub struct ChatTemplate {
    source: String,
    /// Special-token strings the template may reference (`bos_token`, `eos_token`).
    pub bos_token: Option<String>,
    /// See `bos_token`.
    pub eos_token: Option<String>,
}

impl ChatTemplate {
    /// A template from its Jinja text.
    pub fn new(source: impl Into<String>) -> Self {
        ChatTemplate { source: source.into(), bos_token: None, eos_token: None }
    }

    /// Finds the template of a model directory: `chat_template.jinja`, `chat_template.json`, or
    /// the `chat_template` field of `tokenizer_config.json` (a string or a list of named ones,
    /// of which `default` is taken). Special tokens come from `tokenizer_config.json`.
    pub fn from_model_dir(dir: &Path) -> Result<Self> {
        let config = read_json(&dir.join("tokenizer_config.json"))?;
        let token = |key: &str| {
            config.as_ref().and_then(|c| c.get(key)).and_then(|v| {
                v.as_str().map(str::to_string).or_else(|| v.get("content").and_then(|c| c.as_str()).map(str::to_string))
            })
        };
        let mut source = std::fs::read_to_string(dir.join("chat_template.jinja")).ok();
        if source.is_none() {
            source = read_json(&dir.join("chat_template.json"))?
                .and_then(|v| v.get("chat_template").and_then(|t| t.as_str()).map(str::to_string));
        }
        if source.is_none() {
            source = config.as_ref().and_then(|c| c.get("chat_template")).and_then(|t| match t {
                serde_json::Value::String(s) => Some(s.clone()),
                serde_json::Value::Array(list) => list
                    .iter()
                    .find(|e| e.get("name").and_then(|n| n.as_str()) == Some("default"))
                    .and_then(|e| e.get("template")?.as_str().map(str::to_string)),
                _ => None,
            });
        }
        let source = source.ok_or_else(|| {
            VlmError::Template(format!(
                "{}: no chat template (chat_template.jinja, chat_template.json or tokenizer_config.json)",
                dir.display()
            ))
        })?;
        Ok(ChatTemplate { source, bos_token: token("bos_token"), eos_token: token("eos_token") })
    }

    /// The Jinja source.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Renders `messages`, appending the assistant generation prompt when asked.
    pub fn render(&self, messages: &[ChatMessage], add_generation_prompt: bool, style: ContentStyle) -> Result<String> {
        let mut env = Environment::new();
        minijinja_contrib::add_to_environment(&mut env);
        env.set_unknown_method_callback(minijinja_contrib::pycompat::unknown_method_callback);
        env.add_function("raise_exception", |msg: String| -> Result<Value, Error> {
            Err(Error::new(ErrorKind::InvalidOperation, msg))
        });
        env.set_trim_blocks(true);
        env.set_lstrip_blocks(true);
        env.add_template("chat", &self.source).map_err(|e| VlmError::Template(e.to_string()))?;
        let messages: Vec<Value> = messages.iter().map(|m| message_value(m, style)).collect();
        env.get_template("chat")
            .and_then(|t| {
                t.render(context! {
                    messages => messages,
                    add_generation_prompt => add_generation_prompt,
                    bos_token => self.bos_token.clone().unwrap_or_default(),
                    eos_token => self.eos_token.clone().unwrap_or_default(),
                })
            })
            .map_err(|e| VlmError::Template(e.to_string()))
    }
}

fn message_value(m: &ChatMessage, style: ContentStyle) -> Value {
    let text_only = m.content.iter().all(|p| matches!(p, ContentPart::Text(_)));
    if style == ContentStyle::String && text_only {
        let text: String =
            m.content.iter().map(|p| if let ContentPart::Text(t) = p { t.as_str() } else { "" }).collect();
        return context! { role => m.role.clone(), content => text };
    }
    let parts: Vec<PartView> = m
        .content
        .iter()
        .map(|p| match p {
            ContentPart::Text(t) => PartView { kind: "text", text: Some(t.clone()) },
            ContentPart::Image => PartView { kind: "image", text: None },
        })
        .collect();
    context! { role => m.role.clone(), content => Value::from_serialize(&parts) }
}

fn read_json(path: &Path) -> Result<Option<serde_json::Value>> {
    match std::fs::read_to_string(path) {
        Ok(text) => {
            serde_json::from_str(&text).map(Some).map_err(|e| VlmError::bad_config(path, format!("invalid JSON: {e}")))
        }
        Err(_) => Ok(None),
    }
}
