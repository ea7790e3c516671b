//! Chat templates: the Jinja text shipped with a checkpoint, rendered with minijinja (plus its
//! Python-compatibility methods such as `.strip()`), as transformers' `apply_chat_template` does.

use std::path::Path;

use minijinja::{Environment, Error, ErrorKind, Value, context};
use serde::Serialize;

use crate::config::JsonFile;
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

/// Instructions one render may run (minijinja's fuel). The chat templates in this repository use
/// about fifty per message (docs/limits.md has the measurements), so this allows
/// conversations of thousands of turns while a template that loops without end stops within a
/// fraction of a second.
pub const TEMPLATE_FUEL: u64 = 2_000_000;

/// The most bytes one render may write: far more than the context of any supported model holds.
/// The fuel alone does not bound the output, since one instruction can write a string of 100 MB
/// (minijinja's limit for `string * n`), so a template that writes such a string in a loop would
/// otherwise exhaust memory.
pub const MAX_RENDERED_BYTES: usize = 16 << 20;

/// A render's output, refused once it would pass [`MAX_RENDERED_BYTES`].
#[derive(Default)]
struct CappedOutput {
    bytes: Vec<u8>,
    /// Whether a write was refused for the cap.
    overflowed: bool,
}

impl std::io::Write for CappedOutput {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.bytes.len() + buf.len() > MAX_RENDERED_BYTES {
            self.overflowed = true;
            return Err(std::io::Error::other(format!("the rendered text passes {MAX_RENDERED_BYTES} bytes")));
        }
        self.bytes.extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// The files of a model directory that may hold its chat template, already read: each `None`
/// when the directory does not have it.
#[derive(Debug, Clone, Default)]
pub struct TemplateFiles {
    /// The text of `chat_template.jinja`.
    pub jinja: Option<String>,
    /// `chat_template.json`, parsed.
    pub template_json: Option<serde_json::Value>,
    /// `tokenizer_config.json`, parsed.
    pub tokenizer_config: Option<serde_json::Value>,
}

impl TemplateFiles {
    /// The files of `dir` from their bytes, each `None` when the directory does not have it: a
    /// `chat_template.jinja` that is not UTF-8 counts as absent, `chat_template.json` is only
    /// parsed when there is no `chat_template.jinja` (which wins), and a JSON file that does not
    /// parse is an error naming it.
    pub fn parse(
        dir: &Path,
        jinja: Option<&[u8]>,
        template_json: Option<&[u8]>,
        tokenizer_config: Option<&[u8]>,
    ) -> Result<Self> {
        let json = |bytes: Option<&[u8]>, name: &str| {
            bytes.map(|b| JsonFile::parse(&dir.join(name), b).map(|file| file.value)).transpose()
        };
        let jinja = jinja.and_then(|b| std::str::from_utf8(b).ok()).map(str::to_string);
        let template_json = if jinja.is_none() { json(template_json, "chat_template.json")? } else { None };
        let tokenizer_config = json(tokenizer_config, "tokenizer_config.json")?;
        Ok(TemplateFiles { jinja, template_json, tokenizer_config })
    }
}

/// A loaded chat template.
#[derive(Debug, Clone)]
pub struct ChatTemplate {
    source: String,
    /// Where the template came from, for messages (a file, or a GGUF metadata key).
    origin: String,
    /// Special-token strings the template may reference (`bos_token`, `eos_token`).
    pub bos_token: Option<String>,
    /// See `bos_token`.
    pub eos_token: Option<String>,
}

impl ChatTemplate {
    /// A template from its Jinja text; `origin` says where it came from in errors. An empty
    /// template or one that does not compile is refused here rather than at the first render.
    pub fn new(source: impl Into<String>, origin: impl Into<String>) -> Result<Self> {
        let template = ChatTemplate { source: source.into(), origin: origin.into(), bos_token: None, eos_token: None };
        if template.source.trim().is_empty() {
            return Err(template.error("is empty"));
        }
        template.environment()?;
        Ok(template)
    }

    /// Finds the template of a model directory: `chat_template.jinja`, `chat_template.json`, or
    /// the `chat_template` field of `tokenizer_config.json` (a string or a list of named ones,
    /// of which `default` is taken). Special tokens come from `tokenizer_config.json`.
    pub fn from_model_dir(dir: &Path) -> Result<Self> {
        // A file that cannot be read is one the directory does not have.
        let read = |name: &str| std::fs::read(dir.join(name)).ok();
        let (jinja, template_json) = (read("chat_template.jinja"), read("chat_template.json"));
        let tokenizer_config = read("tokenizer_config.json");
        let files = TemplateFiles::parse(dir, jinja.as_deref(), template_json.as_deref(), tokenizer_config.as_deref())?;
        Self::from_files(dir, &files)
    }

    /// [`ChatTemplate::from_model_dir`] on the files of `dir` already read: the template of the
    /// first of `files` that has one, special tokens from `tokenizer_config.json`.
    pub fn from_files(dir: &Path, files: &TemplateFiles) -> Result<Self> {
        let config = files.tokenizer_config.as_ref();
        let token = |key: &str| {
            config.and_then(|c| c.get(key)).and_then(|v| {
                v.as_str().map(str::to_string).or_else(|| v.get("content").and_then(|c| c.as_str()).map(str::to_string))
            })
        };
        let mut found = files.jinja.clone().map(|s| (s, dir.join("chat_template.jinja")));
        if found.is_none() {
            found = files
                .template_json
                .as_ref()
                .and_then(|v| v.get("chat_template").and_then(|t| t.as_str()).map(str::to_string))
                .map(|s| (s, dir.join("chat_template.json")));
        }
        if found.is_none() {
            found = config
                .and_then(|c| c.get("chat_template"))
                .and_then(|t| match t {
                    serde_json::Value::String(s) => Some(s.clone()),
                    serde_json::Value::Array(list) => list
                        .iter()
                        .find(|e| e.get("name").and_then(|n| n.as_str()) == Some("default"))
                        .and_then(|e| e.get("template")?.as_str().map(str::to_string)),
                    _ => None,
                })
                .map(|s| (s, dir.join("tokenizer_config.json")));
        }
        let (source, path) = found.ok_or_else(|| {
            VlmError::Template(format!(
                "{}: no chat template (chat_template.jinja, chat_template.json or tokenizer_config.json)",
                dir.display()
            ))
        })?;
        let mut template = ChatTemplate::new(source, path.display().to_string())?;
        template.bos_token = token("bos_token");
        template.eos_token = token("eos_token");
        Ok(template)
    }

    /// The Jinja source.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Renders `messages`, appending the assistant generation prompt when asked.
    pub fn render(&self, messages: &[ChatMessage], add_generation_prompt: bool, style: ContentStyle) -> Result<String> {
        self.render_counting_fuel(messages, add_generation_prompt, style).map(|(text, _)| text)
    }

    /// [`ChatTemplate::render`] and the fuel (instructions) the render took.
    pub fn render_counting_fuel(
        &self,
        messages: &[ChatMessage],
        add_generation_prompt: bool,
        style: ContentStyle,
    ) -> Result<(String, u64)> {
        let env = self.environment()?;
        let messages: Vec<Value> = messages.iter().map(|m| message_value(m, style)).collect();
        let mut output = CappedOutput::default();
        let rendered = env.get_template("chat").and_then(|t| {
            let context = context! {
                messages => messages,
                add_generation_prompt => add_generation_prompt,
                bos_token => self.bos_token.clone().unwrap_or_default(),
                eos_token => self.eos_token.clone().unwrap_or_default(),
            };
            t.render_captured_to(context, &mut output)
        });
        let rendered = match rendered {
            Ok(rendered) => rendered,
            Err(_) if output.overflowed => {
                return Err(self.error(&format!("rendered more than {MAX_RENDERED_BYTES} bytes")));
            }
            Err(e) => return Err(self.render_error(&e)),
        };
        let used = rendered.state().fuel_levels().map_or(0, |(used, _)| used);
        let text = String::from_utf8(output.bytes).map_err(|_| self.error("rendered text that is not UTF-8"))?;
        Ok((text, used))
    }

    /// The environment with this template compiled as `chat`, Python-compatible methods,
    /// `raise_exception` and the fuel limit.
    fn environment(&self) -> Result<Environment<'_>> {
        let mut env = Environment::new();
        minijinja_contrib::add_to_environment(&mut env);
        env.set_unknown_method_callback(minijinja_contrib::pycompat::unknown_method_callback);
        env.add_function("raise_exception", |msg: String| -> Result<Value, Error> {
            Err(Error::new(ErrorKind::InvalidOperation, msg))
        });
        env.set_trim_blocks(true);
        env.set_lstrip_blocks(true);
        env.set_fuel(Some(TEMPLATE_FUEL));
        env.add_template("chat", &self.source).map_err(|e| self.error(&e.to_string()))?;
        Ok(env)
    }

    fn render_error(&self, e: &Error) -> VlmError {
        if e.kind() == ErrorKind::OutOfFuel {
            return self.error(&format!(
                "ran past {TEMPLATE_FUEL} instructions while rendering (a template that loops without end?)"
            ));
        }
        self.error(&e.to_string())
    }

    fn error(&self, what: &str) -> VlmError {
        VlmError::Template(format!("{}: {what}", self.origin))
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

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture(parts: &[&str]) -> std::path::PathBuf {
        let mut path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/fixtures");
        path.extend(parts);
        path
    }

    /// A conversation of `turns` user/assistant pairs, the first user turn with an image for
    /// templates that take content parts.
    fn conversation(turns: usize, style: ContentStyle) -> Vec<ChatMessage> {
        let mut messages = vec![ChatMessage::text("system", "You plan robot tasks.")];
        for i in 0..turns {
            let mut user = ChatMessage::text("user", &format!("step {i}: what next?"));
            if i == 0 && style == ContentStyle::Parts {
                user.content.insert(0, ContentPart::Image);
            }
            messages.push(user);
            messages.push(ChatMessage::text("assistant", "<root><Sequence/></root>"));
        }
        messages
    }

    /// The repository's templates (the tiny models' and SmolLM2's), with their content style.
    fn real_templates() -> Vec<(String, ChatTemplate, ContentStyle)> {
        let mut out = Vec::new();
        for model in ["smolvlm2_tiny", "gemma3_tiny", "qwen2_5_vl_tiny"] {
            let template = ChatTemplate::from_model_dir(&fixture(&["tiny_vlms", model])).unwrap();
            out.push((model.to_string(), template, ContentStyle::Parts));
        }
        let reference: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(fixture(&["smollm2", "reference.json"])).unwrap()).unwrap();
        let source = reference["gguf_metadata"]["chat_template"].as_str().unwrap();
        out.push(("smollm2".into(), ChatTemplate::new(source, "smollm2").unwrap(), ContentStyle::String));
        out
    }

    #[test]
    fn real_templates_use_a_small_fraction_of_the_fuel() {
        for (name, template, style) in real_templates() {
            let mut used = Vec::new();
            for turns in [1, 32, 512] {
                let messages = conversation(turns, style);
                let (text, fuel) = template.render_counting_fuel(&messages, true, style).unwrap();
                assert!(text.contains("step 0"), "{name}: {text}");
                used.push((messages.len(), fuel));
            }
            eprintln!("{name}: (messages, fuel) {used:?}");
            let (messages, fuel) = used[2];
            // A thousand-message conversation still leaves the limit 10× away.
            assert!(fuel * 10 <= TEMPLATE_FUEL, "{name}: {fuel} fuel for {messages} messages");
        }
    }

    #[test]
    fn empty_and_broken_templates_are_refused_with_their_origin() {
        let err = ChatTemplate::new("", "x/chat_template.jinja").unwrap_err().to_string();
        assert_eq!(err, "chat template: x/chat_template.jinja: is empty");
        let err = ChatTemplate::new("{% for %}", "y.gguf").unwrap_err().to_string();
        assert!(err.starts_with("chat template: y.gguf: syntax error"), "{err}");
    }

    #[test]
    fn a_template_writing_a_long_string_in_a_loop_stops_at_the_output_cap() {
        // A hundred writes of a 10 MB string take a few hundred instructions of fuel, and the
        // render used to build all 1 GB of output (with 100 MB strings it ran out of memory).
        let template =
            ChatTemplate::new("{% set s = 'a' * 10000000 %}{% for i in range(100) %}{{ s }}{% endfor %}", "big")
                .unwrap();
        let err = template.render(&[], false, ContentStyle::String).unwrap_err().to_string();
        assert_eq!(err, format!("chat template: big: rendered more than {MAX_RENDERED_BYTES} bytes"));
    }

    #[test]
    fn nested_loops_stop_at_the_fuel_limit() {
        let template = ChatTemplate::new(
            "{% for a in range(100000) %}{% for b in range(100000) %}{{ a }}{% endfor %}{% endfor %}",
            "loop",
        )
        .unwrap();
        let start = std::time::Instant::now();
        let err = template.render(&[], false, ContentStyle::String).unwrap_err().to_string();
        eprintln!("out of fuel after {:?}", start.elapsed());
        assert_eq!(
            err,
            format!(
                "chat template: loop: ran past {TEMPLATE_FUEL} instructions while rendering (a template that loops \
                 without end?)"
            )
        );
    }
}
