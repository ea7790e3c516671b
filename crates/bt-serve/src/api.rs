//! The wire format: OpenAI's chat-completion request (text and `image_url` parts with `data:`
//! URLs), its response and stream chunks, and the `/v1/bt` request. Parsing never panics; every
//! problem is a 400 naming the field.

use base64::Engine;
use image::RgbImage;
use serde::Deserialize;
use serde_json::{Value, json};
use vlm_burn::generate::SampleParams;
use vlm_burn::processing::image::decode_image_within;
use vlm_burn::processing::{ChatMessage, ContentPart};

use crate::error::ApiError;

/// The most tokens one request may ask for.
pub const MAX_TOKENS_LIMIT: usize = 8192;

/// What one request may carry, checked before any model work.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputLimits {
    /// Bytes of prompt text: every message's text, or a plan's instruction and lists.
    pub max_prompt_bytes: usize,
    /// Pixels of the image (width × height, read from its header before decoding).
    pub max_image_pixels: u64,
}

impl Default for InputLimits {
    /// 64 KiB of text (the benchmark's prompts are under 4 KiB) and 4096 × 4096 pixels (the
    /// processors shrink images far below that before the model sees them).
    fn default() -> Self {
        InputLimits { max_prompt_bytes: 64 * 1024, max_image_pixels: 4096 * 4096 }
    }
}

/// Refuses `bytes` bytes of prompt text above the limit, naming `param`.
pub fn check_prompt_bytes(bytes: usize, limits: &InputLimits, param: &str) -> Result<(), ApiError> {
    if bytes > limits.max_prompt_bytes {
        return Err(ApiError::bad_param(
            param,
            format!(
                "the prompt has {bytes} bytes of text, more than the server's {}-byte limit",
                limits.max_prompt_bytes
            ),
        ));
    }
    Ok(())
}

/// `POST /v1/chat/completions`'s body (fields OpenAI defines that do not apply are ignored).
#[derive(Debug, Deserialize)]
pub struct ChatBody {
    /// The conversation.
    pub messages: Vec<MessageBody>,
    /// Server-sent events instead of one JSON response.
    #[serde(default)]
    pub stream: bool,
    /// Most tokens to generate (default 512).
    pub max_tokens: Option<usize>,
    /// The newer name of `max_tokens`.
    pub max_completion_tokens: Option<usize>,
    /// Sampling temperature (default 1; 0 is greedy).
    pub temperature: Option<f32>,
    /// Nucleus mass (default 1).
    pub top_p: Option<f32>,
    /// Keep only the k most likely tokens (vLLM's extension; default 0: all).
    pub top_k: Option<usize>,
    /// Drop tokens below this share of the most likely one (vLLM's extension; default 0).
    pub min_p: Option<f32>,
    /// Sampling seed (default 0).
    pub seed: Option<u64>,
    /// Stop tokens are masked until this many tokens exist (vLLM's extension; default 0).
    pub min_tokens: Option<usize>,
}

/// One message.
#[derive(Debug, Deserialize)]
pub struct MessageBody {
    /// `system`, `user` or `assistant`.
    pub role: String,
    /// A string or a list of parts.
    #[serde(default)]
    pub content: Option<ContentBody>,
}

/// A message's content.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum ContentBody {
    /// Plain text.
    Text(String),
    /// Typed parts.
    Parts(Vec<PartBody>),
}

/// One content part.
#[derive(Debug, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum PartBody {
    /// `{"type": "text", "text": …}`.
    Text {
        /// The text.
        text: String,
    },
    /// `{"type": "image_url", "image_url": {"url": "data:image/png;base64,…"}}`.
    ImageUrl {
        /// The URL object.
        image_url: ImageUrl,
    },
}

/// An `image_url` object.
#[derive(Debug, Deserialize)]
pub struct ImageUrl {
    /// A `data:` URL.
    pub url: String,
}

/// Decodes a `data:<mime>;base64,<data>` URL into an image. Other URLs are refused: the server
/// fetches nothing.
pub fn decode_data_url(url: &str, param: &str, max_pixels: u64) -> Result<RgbImage, ApiError> {
    let rest = url.strip_prefix("data:").ok_or_else(|| {
        ApiError::bad_param(
            param,
            "only data: URLs are supported (data:image/png;base64,…); the server fetches nothing",
        )
    })?;
    let (meta, data) =
        rest.split_once(',').ok_or_else(|| ApiError::bad_param(param, "the data: URL has no ',' before its data"))?;
    if !meta.ends_with(";base64") {
        return Err(ApiError::bad_param(param, "the data: URL must be base64-encoded (data:image/png;base64,…)"));
    }
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(data.trim())
        .map_err(|e| ApiError::bad_param(param, format!("the data: URL is not valid base64: {e}")))?;
    decode_image_within(&bytes, max_pixels)
        .map_err(|e| ApiError::bad_param(param, format!("the image cannot be used: {e}")))
}

/// The conversation as the model's messages, and the one image it carries, if any.
pub fn messages(
    body: &[MessageBody],
    takes_images: bool,
    limits: &InputLimits,
) -> Result<(Vec<ChatMessage>, Option<RgbImage>), ApiError> {
    if body.is_empty() {
        return Err(ApiError::bad_param("messages", "messages is empty"));
    }
    let text_part = |part: &PartBody| match part {
        PartBody::Text { text } => text.len(),
        PartBody::ImageUrl { .. } => 0,
    };
    let bytes: usize = body
        .iter()
        .map(|m| match &m.content {
            None => 0,
            Some(ContentBody::Text(text)) => text.len(),
            Some(ContentBody::Parts(parts)) => parts.iter().map(text_part).sum(),
        })
        .sum();
    check_prompt_bytes(bytes, limits, "messages")?;
    let mut image = None;
    let mut out = Vec::with_capacity(body.len());
    for (i, message) in body.iter().enumerate() {
        if !matches!(message.role.as_str(), "system" | "user" | "assistant") {
            return Err(ApiError::bad_param(
                &format!("messages[{i}].role"),
                format!("role `{}` is not supported (system, user, assistant)", message.role),
            ));
        }
        let mut content = Vec::new();
        match &message.content {
            None => {}
            Some(ContentBody::Text(text)) => content.push(ContentPart::Text(text.clone())),
            Some(ContentBody::Parts(parts)) => {
                for (j, part) in parts.iter().enumerate() {
                    match part {
                        PartBody::Text { text } => content.push(ContentPart::Text(text.clone())),
                        PartBody::ImageUrl { image_url } => {
                            let param = format!("messages[{i}].content[{j}].image_url");
                            if !takes_images {
                                return Err(ApiError::bad_param(&param, "this model is text-only: it takes no image"));
                            }
                            if image.is_some() {
                                return Err(ApiError::bad_param(&param, "one image per request is supported"));
                            }
                            image = Some(decode_data_url(&image_url.url, &param, limits.max_image_pixels)?);
                            content.push(ContentPart::Image);
                        }
                    }
                }
            }
        }
        out.push(ChatMessage { role: message.role.clone(), content });
    }
    if out.last().is_some_and(|m| m.role == "assistant") {
        return Err(ApiError::bad_param("messages", "the last message must not be the assistant's"));
    }
    Ok((out, image))
}

/// `max_tokens` checked against the server's limit.
pub fn max_tokens(value: Option<usize>, default: usize) -> Result<usize, ApiError> {
    match value {
        None => Ok(default),
        Some(0) => Err(ApiError::bad_param("max_tokens", "max_tokens must be at least 1")),
        Some(n) if n > MAX_TOKENS_LIMIT => {
            Err(ApiError::bad_param("max_tokens", format!("max_tokens must be at most {MAX_TOKENS_LIMIT}")))
        }
        Some(n) => Ok(n),
    }
}

/// The highest temperature a request may ask for, as in OpenAI's API.
pub const MAX_TEMPERATURE: f32 = 2.0;

/// The sampling fields checked against the ranges sampling has
/// ([`SampleParams::check_ranges`]) and temperature at most [`MAX_TEMPERATURE`]; an absent
/// `min_p` is 0.
pub fn sampling_params(
    temperature: Option<f32>,
    top_p: Option<f32>,
    min_p: Option<f32>,
) -> Result<(Option<f32>, Option<f32>, f32), ApiError> {
    let min_p = min_p.unwrap_or(0.0);
    SampleParams::check_ranges(temperature, top_p.unwrap_or(1.0), min_p)
        .map_err(|e| ApiError::bad_param(e.field, e.to_string()))?;
    if let Some(t) = temperature
        && t > MAX_TEMPERATURE
    {
        return Err(ApiError::bad_param(
            "temperature",
            format!("temperature must be at most {MAX_TEMPERATURE}, not {t}"),
        ));
    }
    Ok((temperature, top_p, min_p))
}

/// `POST /v1/bt`'s body.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BtBody {
    /// The task in words (not with `task`).
    pub instruction: Option<String>,
    /// Allowed actions (not with `task`).
    pub actions: Option<Vec<String>>,
    /// Allowed conditions.
    pub conditions: Option<Vec<String>>,
    /// Objects in the scene.
    pub objects: Option<Vec<String>>,
    /// The scene image as a `data:` URL.
    pub image: Option<String>,
    /// A benchmark task: its prompt, lists and symbolic scene.
    pub task: Option<String>,
    /// The benchmark prompt: `cot` (default) or `zs`.
    pub prompt: Option<String>,
    /// Candidates to draw (default 1).
    pub samples: Option<usize>,
    /// Repair once with the diagnostics (default false).
    pub repair: Option<bool>,
    /// Grammar-constrained decoding (default true).
    pub constrain: Option<bool>,
    /// Most tokens per candidate (default 768).
    pub max_tokens: Option<usize>,
    /// Sampling temperature.
    pub temperature: Option<f32>,
    /// Nucleus mass (default 0.9).
    pub top_p: Option<f32>,
    /// Keep only the k most likely tokens (default 0: all).
    pub top_k: Option<usize>,
    /// Drop tokens below this share of the most likely one (default 0).
    pub min_p: Option<f32>,
    /// Seed of candidate 0 (default 0).
    pub seed: Option<u64>,
    /// Answer with server-sent events as the candidates are generated.
    #[serde(default)]
    pub stream: bool,
}

/// Parses a JSON body, a 400 naming what is wrong.
pub fn parse_json<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    serde_json::from_slice(bytes).map_err(|e| ApiError::bad_request(format!("the request body is not valid: {e}")))
}

/// A `chat.completion` response.
pub fn completion(
    id: &str,
    created: u64,
    model: &str,
    text: &str,
    finish: &str,
    prompt_tokens: usize,
    completion_tokens: usize,
) -> Value {
    json!({
        "id": id,
        "object": "chat.completion",
        "created": created,
        "model": model,
        "choices": [{ "index": 0, "message": { "role": "assistant", "content": text }, "finish_reason": finish }],
        "usage": { "prompt_tokens": prompt_tokens, "completion_tokens": completion_tokens, "total_tokens": prompt_tokens + completion_tokens },
    })
}

/// A `chat.completion.chunk`.
pub fn chunk(id: &str, created: u64, model: &str, delta: Value, finish: Option<&str>) -> Value {
    json!({
        "id": id,
        "object": "chat.completion.chunk",
        "created": created,
        "model": model,
        "choices": [{ "index": 0, "delta": delta, "finish_reason": finish }],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_urls() {
        let png = {
            let mut bytes = Vec::new();
            image::RgbImage::new(2, 3)
                .write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
                .unwrap();
            base64::engine::general_purpose::STANDARD.encode(bytes)
        };
        let url = format!("data:image/png;base64,{png}");
        let image = decode_data_url(&url, "image", 6).unwrap();
        assert_eq!(image.dimensions(), (2, 3));
        let e = decode_data_url(&url, "image", 5).unwrap_err();
        assert!(e.message.contains("2×3 pixels is larger than the 5-pixel limit"), "{e:?}");
        for (url, needle) in [
            ("https://example.com/a.png", "only data: URLs"),
            ("data:image/png;base64", "no ','"),
            ("data:image/png,abc", "base64-encoded"),
            ("data:image/png;base64,@@@", "not valid base64"),
            ("data:image/png;base64,aGVsbG8=", "cannot be used"),
        ] {
            let e = decode_data_url(url, "image", 1 << 20).unwrap_err();
            assert!(e.message.contains(needle) && e.status == 400, "{url}: {e:?}");
        }
    }

    #[test]
    fn messages_are_checked() {
        let body: ChatBody = parse_json(br#"{"messages": [{"role": "user", "content": [{"type": "text", "text": "hi"}, {"type": "image_url", "image_url": {"url": "data:x;base64,AA=="}}]}]}"#).unwrap();
        let e = messages(&body.messages, false, &InputLimits::default()).unwrap_err();
        assert_eq!(e.param.as_deref(), Some("messages[0].content[1].image_url"));
        let body: ChatBody = parse_json(br#"{"messages": [{"role": "tool", "content": "x"}]}"#).unwrap();
        assert!(messages(&body.messages, true, &InputLimits::default()).unwrap_err().message.contains("role `tool`"));
        let body: ChatBody = parse_json(br#"{"messages": [{"role": "user", "content": "x"}]}"#).unwrap();
        let (m, image) = messages(&body.messages, true, &InputLimits::default()).unwrap();
        assert_eq!((m[0].content.clone(), image.is_none()), (vec![ContentPart::Text("x".into())], true));
        // The text of every message and part counts against the prompt limit.
        let tight = InputLimits { max_prompt_bytes: 3, ..InputLimits::default() };
        let body: ChatBody = parse_json(br#"{"messages": [{"role": "system", "content": "ab"}, {"role": "user", "content": [{"type": "text", "text": "cd"}]}]}"#).unwrap();
        let e = messages(&body.messages, true, &tight).unwrap_err();
        assert!(e.message.contains("4 bytes of text, more than the server's 3-byte limit"), "{e:?}");
        assert_eq!(e.param.as_deref(), Some("messages"));
        assert!(parse_json::<ChatBody>(b"{").is_err());
        assert!(max_tokens(Some(0), 5).is_err() && max_tokens(Some(MAX_TOKENS_LIMIT + 1), 5).is_err());
        for (t, p, m, field) in [
            (Some(3.0), None, None, "temperature"),
            (Some(-1.0), None, None, "temperature"),
            (None, Some(0.0), None, "top_p"),
            (None, None, Some(1.0), "min_p"),
        ] {
            assert_eq!(sampling_params(t, p, m).unwrap_err().param.as_deref(), Some(field));
        }
        assert_eq!(sampling_params(Some(0.0), None, None).unwrap(), (Some(0.0), None, 0.0));
    }
}
