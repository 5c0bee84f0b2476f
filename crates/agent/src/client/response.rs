//! Reading a `/chat/completions` reply: the first choice's text (string or text parts) and the
//! token usage, with errors that say what the server sent instead.

use panonav_panorama::ModelError;
use serde_json::Value;

/// What a successful reply carried.
#[derive(Debug, Clone, PartialEq)]
pub struct ParsedReply {
    pub text: String,
    pub prompt_tokens: Option<u64>,
    pub completion_tokens: Option<u64>,
}

/// Parses an HTTP-200 reply body.
pub fn parse_reply(body: &str) -> Result<ParsedReply, ModelError> {
    let v: Value = serde_json::from_str(body).map_err(|e| {
        ModelError::BadReply(format!(
            "the body is not JSON ({e}); is base_url an OpenAI-compatible API root? It began: {}",
            truncate(body, 200)
        ))
    })?;
    if let Some(err) = v.get("error").filter(|e| !e.is_null()) {
        let msg = err
            .get("message")
            .and_then(Value::as_str)
            .map(str::to_string)
            .unwrap_or_else(|| err.to_string());
        return Err(ModelError::BadReply(format!(
            "the server reported an error: {}",
            truncate(&msg, 500)
        )));
    }
    let choice = v
        .get("choices")
        .and_then(Value::as_array)
        .and_then(|c| c.first())
        .ok_or_else(|| {
            ModelError::BadReply(format!(
                "no `choices` in the reply: {}",
                truncate(body, 300)
            ))
        })?;
    let message = choice.get("message").ok_or_else(|| {
        ModelError::BadReply(format!(
            "the first choice has no `message`: {}",
            truncate(&choice.to_string(), 300)
        ))
    })?;
    let finish = choice
        .get("finish_reason")
        .and_then(Value::as_str)
        .unwrap_or("unknown");
    let text = match message.get("content") {
        Some(Value::String(s)) => s.clone(),
        Some(Value::Array(parts)) => parts
            .iter()
            .filter_map(|p| p.get("text").and_then(Value::as_str))
            .collect::<Vec<_>>()
            .join(""),
        _ => String::new(),
    };
    if text.trim().is_empty() {
        if let Some(refusal) = message.get("refusal").and_then(Value::as_str) {
            return Err(ModelError::BadReply(format!(
                "the model refused: {}",
                truncate(refusal, 300)
            )));
        }
        let hint = if finish == "length" {
            "the answer was cut at max_tokens; raise max_tokens (a reasoning model may spend them \
             all on thinking)"
        } else {
            "the model returned no text; retry, or check the prompt and the server's chat template"
        };
        return Err(ModelError::BadReply(format!(
            "empty content (finish_reason {finish}): {hint}"
        )));
    }
    let usage = v.get("usage");
    let count = |k: &str| usage.and_then(|u| u.get(k)).and_then(Value::as_u64);
    Ok(ParsedReply {
        text,
        prompt_tokens: count("prompt_tokens"),
        completion_tokens: count("completion_tokens"),
    })
}

/// At most `max` characters of `s`, with a note of how much was left out.
pub fn truncate(s: &str, max: usize) -> String {
    let n = s.chars().count();
    if n <= max {
        s.to_string()
    } else {
        let head: String = s.chars().take(max).collect();
        format!("{head}... ({} more characters)", n - max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_text_and_usage() {
        let body = r#"{"choices":[{"index":0,"message":{"role":"assistant","content":"{\"a\":1}"},
            "finish_reason":"stop"}],"usage":{"prompt_tokens":12,"completion_tokens":3,"total_tokens":15}}"#;
        let r = parse_reply(body).unwrap();
        assert_eq!(r.text, "{\"a\":1}");
        assert_eq!(r.prompt_tokens, Some(12));
        assert_eq!(r.completion_tokens, Some(3));
    }

    #[test]
    fn usage_is_optional_and_parts_are_joined() {
        let body = r#"{"choices":[{"message":{"content":[{"type":"text","text":"ab"},{"type":"text","text":"c"}]}}]}"#;
        let r = parse_reply(body).unwrap();
        assert_eq!(r.text, "abc");
        assert_eq!(r.prompt_tokens, None);
    }

    #[test]
    fn garbage_is_bad_reply_quoting_the_start() {
        let err = parse_reply("<html>502 Bad Gateway</html>").unwrap_err();
        assert!(matches!(err, ModelError::BadReply(_)));
        assert!(err.to_string().contains("<html>"), "{err}");
    }

    #[test]
    fn missing_choices_and_empty_content_are_bad_replies() {
        assert!(matches!(
            parse_reply(r#"{"id":"x"}"#),
            Err(ModelError::BadReply(_))
        ));
        let cut =
            parse_reply(r#"{"choices":[{"message":{"content":""},"finish_reason":"length"}]}"#)
                .unwrap_err();
        assert!(cut.to_string().contains("max_tokens"), "{cut}");
        let blank =
            parse_reply(r#"{"choices":[{"message":{"content":"   "},"finish_reason":"stop"}]}"#)
                .unwrap_err();
        assert!(blank.to_string().contains("no text"), "{blank}");
        let refused = parse_reply(r#"{"choices":[{"message":{"content":null,"refusal":"no"}}]}"#)
            .unwrap_err();
        assert!(refused.to_string().contains("refused"));
    }

    #[test]
    fn error_object_in_a_200_is_reported() {
        let err = parse_reply(r#"{"error":{"message":"model not loaded"}}"#).unwrap_err();
        assert!(err.to_string().contains("model not loaded"));
    }

    #[test]
    fn truncate_counts_characters() {
        assert_eq!(truncate("abc", 5), "abc");
        assert_eq!(truncate("äbcdef", 2), "äb... (4 more characters)");
    }
}
