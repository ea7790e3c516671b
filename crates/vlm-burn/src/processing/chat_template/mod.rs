//! Chat templates: the Jinja text shipped with a checkpoint, rendered with minijinja (plus its
//! Python-compatibility methods such as `.strip()`), as transformers' `apply_chat_template` does.
//!
//! The template may come from anywhere, so a render is bounded in time (minijinja's fuel) and in
//! memory: its compiled instructions are rewritten so that every value they make and every byte
//! they write is charged against a budget ([`RENDER_BUDGET_BYTES`]), and only callables whose
//! output can be bounded beforehand exist. docs/limits.md says why this holds.

mod budget;
mod callables;
mod folding;
mod metered;

use std::collections::BTreeMap;
use std::path::Path;

use minijinja::machinery::{self, Vm};
use minijinja::{AutoEscape, Environment, Error, ErrorKind, Value, context};
use serde::Serialize;

pub use budget::{MEASURE_STEPS, RENDER_BUDGET_BYTES};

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
/// The render's budget ([`RENDER_BUDGET_BYTES`]) already bounds what it allocates, text included;
/// this refuses a prompt that large.
pub const MAX_RENDERED_BYTES: usize = 16 << 20;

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
        match folding::multiplies_constants(&template.source) {
            Err(e) => return Err(template.error(&e.to_string())),
            Ok(true) => {
                return Err(template.error(
                    "multiplies two constants, which minijinja would evaluate while compiling, before the render's \
                     budget applies",
                ));
            }
            Ok(false) => {}
        }
        let env = template.environment(&budget::Budget::default());
        env.template_from_named_str("chat", &template.source).map_err(|e| template.error(&e.to_string()))?;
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
        let budget = budget::Budget::default();
        let env = self.environment(&budget);
        let template = env.template_from_named_str("chat", &self.source).map_err(|e| self.error(&e.to_string()))?;
        let compiled = machinery::get_compiled_template(&template);
        let instructions = metered::meter(&compiled.instructions);
        let blocks: BTreeMap<_, _> =
            compiled.blocks.iter().map(|(name, block)| (*name, metered::meter(block))).collect();
        let messages: Vec<Value> = messages.iter().map(|m| message_value(m, style)).collect();
        let context = context! {
            messages => messages,
            add_generation_prompt => add_generation_prompt,
            bos_token => self.bos_token.clone().unwrap_or_default(),
            eos_token => self.eos_token.clone().unwrap_or_default(),
        };
        let mut text = String::new();
        let evaluated = Vm::new(&env).eval(
            &instructions,
            context,
            &blocks,
            &mut machinery::make_string_output(&mut text),
            AutoEscape::None,
        );
        let used = match evaluated {
            Ok((_, state)) => state.fuel_levels().map_or(0, |(used, _)| used),
            Err(_) if budget.out_of_steps() => {
                return Err(self.error(&format!(
                    "took more than {MEASURE_STEPS} steps measuring its values while rendering (a template that \
                     measures a large value again and again?)"
                )));
            }
            Err(_) if budget.exceeded() => {
                return Err(self.error(&format!(
                    "needed more than {RENDER_BUDGET_BYTES} bytes for its values and text while rendering (a \
                     template that grows a value without end?)"
                )));
            }
            Err(e) => return Err(self.render_error(&e)),
        };
        if text.len() > MAX_RENDERED_BYTES {
            return Err(self.error(&format!("rendered more than {MAX_RENDERED_BYTES} bytes")));
        }
        Ok((text, used))
    }

    /// The environment a render runs in, charging `budget`: the metered callables of
    /// [`callables`], Jinja's block whitespace rules and the fuel limit.
    fn environment(&self, budget: &budget::Budget) -> Environment<'_> {
        let mut env = callables::environment(budget);
        env.set_trim_blocks(true);
        env.set_lstrip_blocks(true);
        env.set_fuel(Some(TEMPLATE_FUEL));
        env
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
        // Two writes of a 9 MB string fit the budget (27 MB with the string) but not the cap.
        let template = ChatTemplate::new(
            "{% set n = 9000000 %}{% set s = 'a' * n %}{% for i in range(2) %}{{ s }}{% endfor %}",
            "big",
        )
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

    /// minijinja's own rendering, as this module rendered before it metered values.
    fn unmetered_render(source: &str, messages: &[ChatMessage], style: ContentStyle) -> String {
        let mut env = Environment::new();
        minijinja_contrib::add_to_environment(&mut env);
        env.set_unknown_method_callback(minijinja_contrib::pycompat::unknown_method_callback);
        env.add_function("raise_exception", |msg: String| -> Result<Value, Error> {
            Err(Error::new(ErrorKind::InvalidOperation, msg))
        });
        env.set_trim_blocks(true);
        env.set_lstrip_blocks(true);
        let messages: Vec<Value> = messages.iter().map(|m| message_value(m, style)).collect();
        let context = context! { messages, add_generation_prompt => true, bos_token => "<s>", eos_token => "</s>" };
        env.render_str(source, context).unwrap()
    }

    /// A template using the operators, statements, filters and methods the metered render
    /// rewrites or wraps, as released chat templates combine them.
    const EVERYTHING: &str = "{% set counter = namespace(images=0, text='') %}\
        {% macro turn(role, body) %}<{{ role }}>{{ caller() if caller else body }}</{{ role }}>{% endmacro %}\
        {%- for message in messages -%}\
        {% if message['content'] is string %}{% set parts = [{'type': 'text', 'text': message['content']}] %}\
        {% else %}{% set parts = message['content'] %}{% endif %}\
        {% for part in parts %}{% if part['type'] == 'image' %}{% set counter.images = counter.images + 1 %}\
        Picture {{ counter.images }}: <image>{% else %}{% set counter.text = counter.text ~ part['text'][:4] %}\
        {{ turn(message['role'] | capitalize, part['text'] | trim | replace('?', '!')) }}{% endif %}{% endfor %}\
        {% call turn('note') %}{{ messages | length }} messages{% endcall %}{{ loop.index }}\
        {{ loop.cycle(' odd', ' even') }}{% endfor %}\
        {% set summary %}{{ counter.text.strip().split(' ') | join('|') }}{% endset %}{{ summary | upper }}\
        {{ '%s/%d' | format('images', counter.images) }}{{ ['a', 'b'] * (messages | length) }}{{ 'ab' * counter.images }}{{ (messages | list)[-1]['role'] }}{{ messages[1:] | length }}{{ 'abcdef'[::-2] }}\
        {{ {'k': messages[0]['role']} | items | list }}{{ 'x\ny' | indent(2) }}{{ ', '.join(['p', 'q']) }}\
        {% autoescape true %}<b>{{ '<i>' }}</b>{% endautoescape %}{{ '{}-{}'.format(1, 'two') }}\
        {% if messages | selectattr('role', 'equalto', 'user') | list | length > 1 %} many users{% endif %}";

    #[test]
    fn metered_rendering_writes_what_minijinja_writes() {
        let mut cases: Vec<(String, String, ContentStyle)> = real_templates()
            .into_iter()
            .map(|(name, template, style)| (name, template.source().to_string(), style))
            .collect();
        cases.push(("everything".into(), EVERYTHING.into(), ContentStyle::Parts));
        cases.push(("everything (strings)".into(), EVERYTHING.into(), ContentStyle::String));
        for (name, source, style) in cases {
            let template = ChatTemplate {
                source: source.clone(),
                origin: name.clone(),
                bos_token: Some("<s>".into()),
                eos_token: Some("</s>".into()),
            };
            for turns in [0, 1, 3, 40] {
                let messages = conversation(turns, style);
                let metered = template.render(&messages, true, style).unwrap();
                assert_eq!(metered, unmetered_render(&source, &messages, style), "{name}, {turns} turns");
            }
        }
    }

    /// Renders `source` and checks that it stops at the budget, quickly.
    fn assert_stops_at_the_budget(source: &str) {
        let template = ChatTemplate::new(source, "grow").unwrap();
        let start = std::time::Instant::now();
        let err = template.render(&[], false, ContentStyle::String).unwrap_err().to_string();
        let elapsed = start.elapsed();
        eprintln!("{source}\n  -> {err} after {elapsed:?}");
        assert_eq!(
            err,
            format!(
                "chat template: grow: needed more than {RENDER_BUDGET_BYTES} bytes for its values and text while \
                 rendering (a template that grows a value without end?)"
            )
        );
        assert!(elapsed < std::time::Duration::from_secs(5), "{source}: {elapsed:?}");
    }

    /// `{% set ns.v = <step> %}` `times` times, `ns.v` starting as `start`.
    fn doubling(start: &str, step: &str, times: usize) -> String {
        format!(
            "{{% set ns = namespace(v={start}) %}}{{% for i in range({times}) %}}{{% set ns.v = {step} %}}\
             {{% endfor %}}{{{{ ns.v | length }}}}"
        )
    }

    #[test]
    fn doubling_a_string_or_list_stops_at_the_budget() {
        assert_stops_at_the_budget(&doubling("'x'", "ns.v ~ ns.v", 40));
        assert_stops_at_the_budget(&doubling("'x'", "ns.v + ns.v", 40));
        assert_stops_at_the_budget(&doubling("['x']", "ns.v + ns.v", 60));
        assert_stops_at_the_budget(&doubling("['x']", "[ns.v, ns.v]", 60));
        assert_stops_at_the_budget(&doubling("['x']", "ns.v * 2", 60));
        assert_stops_at_the_budget(&doubling("'x'", "ns.v * 2", 60));
    }

    #[test]
    fn growth_through_two_variables_or_recursion_stops_at_the_budget() {
        assert_stops_at_the_budget(
            "{% set ns = namespace(a='x', b='y') %}{% for i in range(80) %}{% set ns.c = ns.a ~ ns.b %}\
             {% set ns.a = ns.b %}{% set ns.b = ns.c %}{% endfor %}{{ ns.b | length }}",
        );
        assert_stops_at_the_budget(
            "{% macro grow(s, n) %}{% if n %}{{ grow(s ~ s, n - 1) }}{% else %}{{ s | length }}{% endif %}\
             {% endmacro %}{{ grow('x', 60) }}",
        );
        assert_stops_at_the_budget(
            "{% set ns = namespace(v='x') %}{% for i in range(40) %}{% set s %}{{ ns.v }}{{ ns.v }}{% endset %}\
             {% set ns.v = s %}{% endfor %}",
        );
        assert_stops_at_the_budget(&format!(
            "{{% set s %}}{{% for i in range(100000) %}}{}{{% endfor %}}{{% endset %}}",
            "raw text ".repeat(100)
        ));
    }

    #[test]
    fn filters_and_methods_that_grow_values_stop_at_the_budget() {
        assert_stops_at_the_budget(&doubling("'x'", "[ns.v, ns.v] | join", 40));
        assert_stops_at_the_budget(&doubling("'x'", "ns.v | replace('x', 'xx')", 40));
        assert_stops_at_the_budget(&doubling("'x'", "ns.v.replace('x', 'xx')", 40));
        assert_stops_at_the_budget(&doubling("'x'", "''.join([ns.v, ns.v])", 40));
        assert_stops_at_the_budget(&doubling("'x'", "'%s%s' | format(ns.v, ns.v)", 40));
        assert_stops_at_the_budget("{% set n = 100000 %}{{ ('x' * n) | replace('', 'y' * n) }}");
        assert_stops_at_the_budget("{% set n = 100000 %}{{ (['a'] * n) | join('x' * (10 * n)) }}");
        assert_stops_at_the_budget("{% set n = 1000000000000 %}{{ (['a'] * n) | join }}");
        assert_stops_at_the_budget("{{ '%999999999s' | format('x') }}");
        assert_stops_at_the_budget("{{ '{:>999999999}'.format('x') }}");
        assert_stops_at_the_budget("{% set n = 100000 %}{{ ('a\n' * n) | indent(n) }}");
    }

    #[test]
    fn repeated_strings_under_minijinja_s_cap_stop_at_the_budget() {
        assert_stops_at_the_budget("{% set n = 99999999 %}{{ 'x' * n }}");
        assert_stops_at_the_budget(
            "{% set ns = namespace(l=[]) %}{% for i in range(100) %}{% set ns.l = ns.l + ['x' * (10000000 + i)] %}\
             {% endfor %}",
        );
        assert_stops_at_the_budget(
            "{% set ns = namespace(l=[]) %}{% for i in range(100000) %}{% set ns.l = [ns.l, 'x' ~ i] %}{% endfor %}",
        );
    }

    #[test]
    fn a_namespace_that_holds_itself_stops_at_the_budget_when_measured() {
        assert_stops_at_the_budget("{% set ns = namespace() %}{% set ns.me = ns %}{{ [ns] | length }}");
    }

    #[test]
    fn filters_without_a_bound_are_not_there() {
        for filter in ["center(1000000000)", "pprint", "batch(1000000000)", "wordwrap(1)"] {
            let template = ChatTemplate::new(format!("{{{{ 'x' | {filter} }}}}"), "t").unwrap();
            let err = template.render(&[], false, ContentStyle::String).unwrap_err().to_string();
            let name = filter.split('(').next().unwrap();
            assert!(err.contains(&format!("filter {name} is unknown")), "{err}");
        }
    }

    #[test]
    fn a_product_of_constants_is_refused_when_loaded() {
        // minijinja would fold `'x' * 99999999 ~ ...` into gigabytes while compiling.
        let err = ChatTemplate::new("{{ 'x' * 99999999 ~ 'x' * 99999999 }}", "fold").unwrap_err().to_string();
        assert_eq!(
            err,
            "chat template: fold: multiplies two constants, which minijinja would evaluate while compiling, before \
             the render's budget applies"
        );
    }

    #[test]
    fn measuring_a_large_value_again_and_again_stops_at_the_steps() {
        // `select` measures its list each time before it runs, and makes nothing to charge; a
        // list's text is counted a character at a time.
        let again = "{% set big = range(20000) | list %}{% for i in range(100000) %}{{ big | select('none') | length }}\
                     {% endfor %}";
        for source in [again, &doubling("'x'", "[ns.v, ns.v] | string", 40)] {
            let template = ChatTemplate::new(source, "steps").unwrap();
            let start = std::time::Instant::now();
            let err = template.render(&[], false, ContentStyle::String).unwrap_err().to_string();
            eprintln!("{source}\n  -> {err} after {:?}", start.elapsed());
            assert!(err.starts_with(&format!("chat template: steps: took more than {MEASURE_STEPS} steps")), "{err}");
            assert!(start.elapsed() < std::time::Duration::from_secs(5));
        }
    }

    #[test]
    fn other_templates_cannot_be_included() {
        let template = ChatTemplate::new("{% include 'chat' %}", "inc").unwrap();
        let err = template.render(&[], false, ContentStyle::String).unwrap_err().to_string();
        assert!(err.contains("template not found"), "{err}");
    }
}
