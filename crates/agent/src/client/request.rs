//! The JSON body of a `/chat/completions` request: messages with text and data-URL image parts,
//! sampling fields, the structured-output `response_format`, and the config's `extra` fields.

use super::config::{ModelConfig, StructuredOutput};
use super::image_cache::{image_data_url, ImageCache};
use panonav_panorama::{ChatRequest, Message, ModelError, Part, ResponseSchema, Role};
use serde_json::{json, Map, Value};

/// Builds the request body for `request` as `config` says.
pub fn build_body(config: &ModelConfig, request: &ChatRequest) -> Result<Value, ModelError> {
    build_body_cached(config, request, None)
}

/// [`build_body`], taking image data URLs from `cache` (shared by concurrent requests).
pub fn build_body_cached(
    config: &ModelConfig,
    request: &ChatRequest,
    cache: Option<&ImageCache>,
) -> Result<Value, ModelError> {
    let messages = request
        .messages
        .iter()
        .map(|m| message_json(config, m, cache))
        .collect::<Result<Vec<_>, _>>()?;
    let mut body = Map::new();
    body.insert("model".into(), Value::String(config.model.clone()));
    body.insert("messages".into(), Value::Array(messages));
    body.insert("stream".into(), Value::Bool(false));
    if let Some(t) = config.temperature {
        body.insert("temperature".into(), json!(t));
    }
    if let Some(n) = config.max_tokens {
        body.insert(config.flavor.max_tokens_field().into(), json!(n));
    }
    if let Some(schema) = &request.response_schema {
        if let Some(rf) = response_format(config, schema) {
            body.insert("response_format".into(), rf);
        }
    }
    for (k, v) in &config.extra {
        body.insert(k.clone(), v.clone());
    }
    Ok(Value::Object(body))
}

fn response_format(config: &ModelConfig, schema: &ResponseSchema) -> Option<Value> {
    match config.effective_structured_output() {
        StructuredOutput::JsonSchema => Some(json!({
            "type": "json_schema",
            "json_schema": {
                "name": schema_name(&schema.name),
                "schema": schema.schema,
                "strict": config.effective_strict_schema(),
            }
        })),
        StructuredOutput::JsonObject => Some(json!({ "type": "json_object" })),
        StructuredOutput::None => None,
    }
}

/// OpenAI requires `^[a-zA-Z0-9_-]{1,64}$` for the schema name; others accept that too.
fn schema_name(name: &str) -> String {
    let cleaned: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .take(64)
        .collect();
    if cleaned.is_empty() {
        "answer".into()
    } else {
        cleaned
    }
}

fn role_name(role: Role) -> &'static str {
    match role {
        Role::System => "system",
        Role::User => "user",
        Role::Assistant => "assistant",
    }
}

fn message_json(
    config: &ModelConfig,
    m: &Message,
    cache: Option<&ImageCache>,
) -> Result<Value, ModelError> {
    let has_image = m.parts.iter().any(|p| matches!(p, Part::Image(_)));
    let content = if !has_image && config.effective_text_as_string() {
        Value::String(m.text())
    } else {
        let parts = m
            .parts
            .iter()
            .map(|p| match p {
                Part::Text(t) => Ok(json!({ "type": "text", "text": t })),
                Part::Image(img) => {
                    let (f, q) = (config.image_format, config.jpeg_quality);
                    let url = match cache {
                        Some(c) => c.data_url(img, f, q)?,
                        None => image_data_url(img, f, q)?,
                    };
                    Ok(json!({ "type": "image_url", "image_url": { "url": url } }))
                }
            })
            .collect::<Result<Vec<_>, ModelError>>()?;
        Value::Array(parts)
    };
    Ok(json!({ "role": role_name(m.role), "content": content }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::client::config::ImageFormat;
    use crate::client::config::ServerFlavor;
    use crate::image_encoding::encode_image;
    use base64::Engine as _;
    use image::RgbImage;
    use std::sync::Arc;

    fn img() -> Arc<RgbImage> {
        Arc::new(RgbImage::from_fn(8, 6, |x, y| {
            image::Rgb([x as u8 * 30, y as u8 * 40, 7])
        }))
    }

    fn request(schema: bool) -> ChatRequest {
        ChatRequest {
            messages: vec![
                Message::system("You answer in JSON."),
                Message {
                    role: Role::User,
                    parts: vec![Part::Text("look".into()), Part::Image(img())],
                },
            ],
            response_schema: schema.then(|| ResponseSchema {
                name: "local parse:3".into(),
                schema: json!({"type": "object"}),
            }),
            purpose: "local:3".into(),
        }
    }

    #[test]
    fn generic_body_has_parts_and_schema() {
        let c = ModelConfig::new("http://h/v1", "m");
        let b = build_body(&c, &request(true)).unwrap();
        assert_eq!(b["model"], "m");
        assert_eq!(b["stream"], false);
        assert_eq!(b["temperature"], 0.0);
        assert_eq!(b["max_tokens"], 1024);
        let sys = &b["messages"][0];
        assert_eq!(sys["role"], "system");
        assert_eq!(sys["content"][0]["type"], "text");
        let user = &b["messages"][1]["content"];
        assert_eq!(user[1]["type"], "image_url");
        let url = user[1]["image_url"]["url"].as_str().unwrap();
        assert!(url.starts_with("data:image/png;base64,"));
        let rf = &b["response_format"];
        assert_eq!(rf["type"], "json_schema");
        assert_eq!(rf["json_schema"]["name"], "local_parse_3");
        assert_eq!(rf["json_schema"]["schema"], json!({"type": "object"}));
        assert_eq!(rf["json_schema"]["strict"], false);
    }

    #[test]
    fn png_data_url_decodes_to_the_same_pixels() {
        let url = image_data_url(&img(), ImageFormat::Png, 90).unwrap();
        let b64 = url.strip_prefix("data:image/png;base64,").unwrap();
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(b64)
            .unwrap();
        let back = image::load_from_memory(&bytes).unwrap().to_rgb8();
        assert_eq!(back, *img());
    }

    #[test]
    fn jpeg_quality_changes_size() {
        let big = RgbImage::from_fn(64, 64, |x, y| {
            image::Rgb([(x * y) as u8, x as u8 * 4, y as u8 * 4])
        });
        let (mime, lo) = encode_image(&big, ImageFormat::Jpeg, 10).unwrap();
        let (_, hi) = encode_image(&big, ImageFormat::Jpeg, 95).unwrap();
        assert_eq!(mime, "image/jpeg");
        assert!(lo.len() < hi.len(), "{} vs {}", lo.len(), hi.len());
        assert_eq!(&lo[..2], &[0xFF, 0xD8]);
    }

    #[test]
    fn empty_image_is_an_error() {
        let err = encode_image(&RgbImage::new(0, 0), ImageFormat::Png, 90).unwrap_err();
        assert!(err.to_string().contains("empty"));
    }

    #[test]
    fn deepseek_uses_json_object_and_string_content() {
        let c =
            ModelConfig::new("http://h/v1", "deepseek-chat").with_flavor(ServerFlavor::DeepSeek);
        let mut r = request(true);
        r.messages.truncate(1);
        let b = build_body(&c, &r).unwrap();
        assert_eq!(b["response_format"], json!({"type": "json_object"}));
        assert_eq!(b["messages"][0]["content"], "You answer in JSON.");
    }

    #[test]
    fn llamacpp_keeps_parts_for_images_only() {
        let c = ModelConfig::new("http://h/v1", "m").with_flavor(ServerFlavor::LlamaCpp);
        let b = build_body(&c, &request(true)).unwrap();
        assert!(b["messages"][0]["content"].is_string());
        assert!(b["messages"][1]["content"].is_array());
        assert_eq!(b["response_format"]["type"], "json_schema");
    }

    #[test]
    fn multi_text_message_as_string_joins_lines() {
        let c = ModelConfig::new("http://h/v1", "m").with_flavor(ServerFlavor::LlamaCpp);
        let r = ChatRequest {
            messages: vec![Message {
                role: Role::User,
                parts: vec![Part::Text("a".into()), Part::Text("b".into())],
            }],
            response_schema: None,
            purpose: "t".into(),
        };
        let b = build_body(&c, &r).unwrap();
        assert_eq!(b["messages"][0]["content"], "a\nb");
        assert!(b.get("response_format").is_none());
    }

    #[test]
    fn openai_flavor_is_strict_with_completion_tokens() {
        let c = ModelConfig::new("http://h/v1", "gpt").with_flavor(ServerFlavor::OpenAI);
        let b = build_body(&c, &request(true)).unwrap();
        assert_eq!(b["max_completion_tokens"], 1024);
        assert!(b.get("max_tokens").is_none());
        assert_eq!(b["response_format"]["json_schema"]["strict"], true);
    }

    #[test]
    fn structured_output_none_sends_no_response_format() {
        let mut c = ModelConfig::new("http://h/v1", "m");
        c.structured_output = Some(StructuredOutput::None);
        let b = build_body(&c, &request(true)).unwrap();
        assert!(b.get("response_format").is_none());
    }

    #[test]
    fn extra_fields_merge_last() {
        let mut c = ModelConfig::new("http://h/v1", "m");
        c.temperature = None;
        c.max_tokens = None;
        c.extra.insert("top_k".into(), json!(20));
        c.extra.insert("model".into(), json!("override"));
        let b = build_body(&c, &request(false)).unwrap();
        assert_eq!(b["top_k"], 20);
        assert_eq!(b["model"], "override");
        assert!(b.get("temperature").is_none());
        assert!(b.get("max_tokens").is_none());
    }

    #[test]
    fn schema_names_are_sanitised() {
        assert_eq!(schema_name("decision"), "decision");
        assert_eq!(schema_name("a b/c"), "a_b_c");
        assert_eq!(schema_name(""), "answer");
        assert_eq!(schema_name(&"x".repeat(100)).len(), 64);
    }
}
