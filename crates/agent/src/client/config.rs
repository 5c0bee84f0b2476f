//! Configuration of an OpenAI-compatible chat model (server, model, sampling, limits, server
//! flavor) and of the agent's two models, the MLLM and the LLM, loaded from TOML.
//!
//! ```toml
//! [mllm]
//! base_url = "http://127.0.0.1:8000/v1"
//! model = "Qwen/Qwen2.5-VL-7B-Instruct"
//! flavor = "vllm"
//! image_format = "jpeg"
//! jpeg_quality = 85
//!
//! [llm]
//! base_url = "http://127.0.0.1:8080/v1"
//! model = "deepseek-chat"
//! flavor = "deepseek"
//! api_key_env = "DEEPSEEK_API_KEY"
//! [llm.extra]
//! top_p = 0.9
//! ```

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The kind of server behind an OpenAI-compatible endpoint. It only picks defaults (structured
/// output, text content shape, the max-tokens field); every default can be overridden.
///
/// Documented behaviour the defaults rely on:
/// - vLLM and SGLang accept `response_format: {type: "json_schema", ...}` and enforce it with
///   guided (grammar-constrained) decoding.
/// - llama.cpp's server accepts `json_schema` in `response_format` (converted to a grammar) and
///   takes text-only content as a plain string; multimodal models (with an mmproj) take
///   `image_url` parts with base64 data URLs.
/// - Ollama's `/v1/chat/completions` accepts `response_format` with `json_schema` (v0.5+, through
///   llama.cpp's grammar) and base64 image content.
/// - DeepSeek supports only `response_format: {type: "json_object"}` (the prompt must contain the
///   word "json" and should show the format) and text-only, string content.
/// - OpenAI supports `json_schema` with `strict: true` (the schema must then list every property
///   as required and set `additionalProperties: false`) and prefers `max_completion_tokens`.
/// - Generic: an unknown server; `json_schema` (the most common form) and part arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ServerFlavor {
    #[default]
    Generic,
    Vllm,
    Sglang,
    #[serde(alias = "llama.cpp", alias = "llama_cpp", alias = "llama-cpp")]
    LlamaCpp,
    Ollama,
    DeepSeek,
    #[serde(alias = "open_ai")]
    OpenAI,
}

impl ServerFlavor {
    /// How structured output is requested from this server by default.
    pub fn default_structured_output(self) -> StructuredOutput {
        match self {
            ServerFlavor::DeepSeek => StructuredOutput::JsonObject,
            _ => StructuredOutput::JsonSchema,
        }
    }

    /// Whether a message without images is sent as a plain string rather than a part array.
    pub fn default_text_as_string(self) -> bool {
        matches!(self, ServerFlavor::LlamaCpp | ServerFlavor::DeepSeek)
    }

    /// Whether `json_schema.strict` is set by default.
    pub fn default_strict_schema(self) -> bool {
        matches!(self, ServerFlavor::OpenAI)
    }

    /// The request field that bounds the answer length.
    pub fn max_tokens_field(self) -> &'static str {
        match self {
            ServerFlavor::OpenAI => "max_completion_tokens",
            _ => "max_tokens",
        }
    }
}

/// How the answer's JSON Schema is passed to the server.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StructuredOutput {
    /// `response_format: {type: "json_schema", json_schema: {name, schema, strict}}`.
    JsonSchema,
    /// `response_format: {type: "json_object"}`: valid JSON, shape from the prompt only.
    JsonObject,
    /// No `response_format`: the prompt alone states the schema.
    None,
}

pub use crate::image_encoding::ImageFormat;

/// One OpenAI-compatible chat model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// The API root, without `/chat/completions`: `http://127.0.0.1:8080/v1`.
    pub base_url: String,
    /// The model name the server expects.
    pub model: String,
    /// The NAME of the environment variable holding the API key (sent as a Bearer token).
    #[serde(default)]
    pub api_key_env: Option<String>,
    #[serde(default = "defaults::temperature")]
    pub temperature: Option<f32>,
    #[serde(default = "defaults::max_tokens")]
    pub max_tokens: Option<u32>,
    /// Limit for one attempt (connect, send, wait, read), seconds.
    #[serde(default = "defaults::timeout_s")]
    pub timeout_s: f64,
    /// Limit for opening the connection, seconds.
    #[serde(default = "defaults::connect_timeout_s")]
    pub connect_timeout_s: f64,
    /// Extra attempts after a 408/429/5xx answer or a connection failure.
    #[serde(default = "defaults::retries")]
    pub retries: u32,
    /// Whether an attempt that timed out is tried again (off: a slow server stays slow).
    #[serde(default)]
    pub retry_on_timeout: bool,
    /// First backoff, seconds; doubled each retry, with jitter.
    #[serde(default = "defaults::retry_base_delay_s")]
    pub retry_base_delay_s: f64,
    /// Longest wait between attempts, seconds; also caps a server's Retry-After.
    #[serde(default = "defaults::retry_max_delay_s")]
    pub retry_max_delay_s: f64,
    /// Requests in flight at once, over all clones of one client.
    #[serde(default = "defaults::max_in_flight")]
    pub max_in_flight: usize,
    #[serde(default)]
    pub flavor: ServerFlavor,
    /// Overrides the flavor's default.
    #[serde(default)]
    pub structured_output: Option<StructuredOutput>,
    /// Overrides the flavor's default for `json_schema.strict`.
    #[serde(default)]
    pub strict_schema: Option<bool>,
    /// Overrides the flavor's default: send text-only messages as a plain string.
    #[serde(default)]
    pub text_as_string: Option<bool>,
    #[serde(default)]
    pub image_format: ImageFormat,
    /// JPEG quality, 1..=100, when `image_format = "jpeg"`.
    #[serde(default = "defaults::jpeg_quality")]
    pub jpeg_quality: u8,
    /// Merged into the request body last (overrides fields the client sets).
    #[serde(default)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

mod defaults {
    pub fn temperature() -> Option<f32> {
        Some(0.0)
    }
    pub fn max_tokens() -> Option<u32> {
        Some(1024)
    }
    pub fn timeout_s() -> f64 {
        120.0
    }
    pub fn connect_timeout_s() -> f64 {
        5.0
    }
    pub fn retries() -> u32 {
        3
    }
    pub fn retry_base_delay_s() -> f64 {
        0.5
    }
    pub fn retry_max_delay_s() -> f64 {
        30.0
    }
    pub fn max_in_flight() -> usize {
        8
    }
    pub fn jpeg_quality() -> u8 {
        90
    }
}

impl ModelConfig {
    /// A configuration with every default: a generic server, PNG images, 8 requests in flight.
    pub fn new(base_url: impl Into<String>, model: impl Into<String>) -> Self {
        Self {
            base_url: base_url.into(),
            model: model.into(),
            api_key_env: None,
            temperature: defaults::temperature(),
            max_tokens: defaults::max_tokens(),
            timeout_s: defaults::timeout_s(),
            connect_timeout_s: defaults::connect_timeout_s(),
            retries: defaults::retries(),
            retry_on_timeout: false,
            retry_base_delay_s: defaults::retry_base_delay_s(),
            retry_max_delay_s: defaults::retry_max_delay_s(),
            max_in_flight: defaults::max_in_flight(),
            flavor: ServerFlavor::Generic,
            structured_output: None,
            strict_schema: None,
            text_as_string: None,
            image_format: ImageFormat::Png,
            jpeg_quality: defaults::jpeg_quality(),
            extra: serde_json::Map::new(),
        }
    }

    /// The same configuration for another server flavor.
    pub fn with_flavor(mut self, flavor: ServerFlavor) -> Self {
        self.flavor = flavor;
        self
    }

    pub fn effective_structured_output(&self) -> StructuredOutput {
        self.structured_output
            .unwrap_or_else(|| self.flavor.default_structured_output())
    }

    pub fn effective_text_as_string(&self) -> bool {
        self.text_as_string
            .unwrap_or_else(|| self.flavor.default_text_as_string())
    }

    pub fn effective_strict_schema(&self) -> bool {
        self.strict_schema
            .unwrap_or_else(|| self.flavor.default_strict_schema())
    }

    /// `{base_url}/chat/completions`, with one slash between.
    pub fn endpoint(&self) -> String {
        format!("{}/chat/completions", self.base_url.trim_end_matches('/'))
    }

    /// Checks the values a server or the client would reject later, with what to change.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let invalid = |what: String| Err(ConfigError::Invalid(what));
        let url = self.base_url.trim();
        if !(url.starts_with("http://") || url.starts_with("https://")) {
            return invalid(format!(
                "base_url {:?} must start with http:// or https:// (e.g. http://127.0.0.1:8080/v1)",
                self.base_url
            ));
        }
        if url.trim_end_matches('/').ends_with("/chat/completions") {
            return invalid(format!(
                "base_url {:?} must be the API root; drop the trailing /chat/completions",
                self.base_url
            ));
        }
        if self.model.trim().is_empty() {
            return invalid("model is empty; set the model name the server serves".into());
        }
        for (name, v) in [
            ("timeout_s", self.timeout_s),
            ("connect_timeout_s", self.connect_timeout_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return invalid(format!(
                    "{name} = {v}; it must be a positive number of seconds"
                ));
            }
        }
        for (name, v) in [
            ("retry_base_delay_s", self.retry_base_delay_s),
            ("retry_max_delay_s", self.retry_max_delay_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return invalid(format!("{name} = {v}; it must be zero or more seconds"));
            }
        }
        if self.max_in_flight == 0 {
            return invalid("max_in_flight = 0 would block every request; use 1 or more".into());
        }
        if !(1..=100).contains(&self.jpeg_quality) {
            return invalid(format!("jpeg_quality = {}; use 1..=100", self.jpeg_quality));
        }
        if let Some(t) = self.temperature {
            if !(t.is_finite() && t >= 0.0) {
                return invalid(format!("temperature = {t}; use 0 or more, or leave it out"));
            }
        }
        if let Some(var) = &self.api_key_env {
            if var.is_empty() || var.contains('=') || var.contains('\0') {
                return invalid(format!(
                    "api_key_env = {var:?} is not an environment variable name; give the NAME of \
                     the variable that holds the key, not the key"
                ));
            }
        }
        Ok(())
    }
}

/// The agent's models: the multimodal one that parses the panorama and the text-only one that
/// decides. Either may be absent (a run with ground-truth parsing needs no MLLM).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentModelsConfig {
    #[serde(default)]
    pub mllm: Option<ModelConfig>,
    #[serde(default)]
    pub llm: Option<ModelConfig>,
}

impl AgentModelsConfig {
    /// Reads and validates a TOML file with `[mllm]` and/or `[llm]` tables.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses and validates TOML text; `origin` names it in errors (a path, `"<inline>"`).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let config: Self = toml::from_str(text).map_err(|e| {
            let (line, column) = e
                .span()
                .map(|span| line_column(text, span.start))
                .unwrap_or((0, 0));
            ConfigError::Parse {
                origin: origin.to_string(),
                line,
                column,
                message: e.message().to_string(),
            }
        })?;
        for (section, model) in [("mllm", &config.mllm), ("llm", &config.llm)] {
            if let Some(m) = model {
                m.validate().map_err(|e| match e {
                    ConfigError::Invalid(what) => {
                        ConfigError::Invalid(format!("[{section}] in {origin}: {what}"))
                    }
                    other => other,
                })?;
            }
        }
        Ok(config)
    }
}

/// 1-based line and column of a byte offset.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// Why a model configuration could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read the model config {} (check the path)", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("bad TOML in {origin} at line {line}, column {column}: {message}")]
    Parse {
        origin: String,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("invalid model config: {0}")]
    Invalid(String),
    #[error(
        "the environment variable {var} named by api_key_env is not set (or not UTF-8); export \
         it with the API key, or remove api_key_env for a server without keys"
    )]
    MissingApiKey { var: String },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_follow_the_flavor() {
        let c = ModelConfig::new("http://h/v1", "m");
        assert_eq!(
            c.effective_structured_output(),
            StructuredOutput::JsonSchema
        );
        assert!(!c.effective_text_as_string());
        let d = c.clone().with_flavor(ServerFlavor::DeepSeek);
        assert_eq!(
            d.effective_structured_output(),
            StructuredOutput::JsonObject
        );
        assert!(d.effective_text_as_string());
        let l = c.clone().with_flavor(ServerFlavor::LlamaCpp);
        assert!(l.effective_text_as_string());
        assert_eq!(
            l.effective_structured_output(),
            StructuredOutput::JsonSchema
        );
        let o = c.clone().with_flavor(ServerFlavor::OpenAI);
        assert!(o.effective_strict_schema());
        assert_eq!(o.flavor.max_tokens_field(), "max_completion_tokens");
        let mut overridden = d;
        overridden.structured_output = Some(StructuredOutput::None);
        overridden.text_as_string = Some(false);
        assert_eq!(
            overridden.effective_structured_output(),
            StructuredOutput::None
        );
        assert!(!overridden.effective_text_as_string());
    }

    #[test]
    fn endpoint_joins_with_one_slash() {
        assert_eq!(
            ModelConfig::new("http://h:1/v1/", "m").endpoint(),
            "http://h:1/v1/chat/completions"
        );
        assert_eq!(
            ModelConfig::new("http://h:1/v1", "m").endpoint(),
            "http://h:1/v1/chat/completions"
        );
    }

    #[test]
    fn toml_with_both_models_loads() {
        let text = r#"
[mllm]
base_url = "http://127.0.0.1:8000/v1"
model = "qwen-vl"
flavor = "vllm"
image_format = "jpeg"
jpeg_quality = 80
max_in_flight = 7

[llm]
base_url = "https://api.example.invalid/v1"
model = "deepseek-chat"
flavor = "deepseek"
api_key_env = "MY_KEY"
temperature = 0.2
[llm.extra]
top_p = 0.9
seed = 7
"#;
        let c = AgentModelsConfig::from_toml_str(text, "<test>").unwrap();
        let mllm = c.mllm.unwrap();
        assert_eq!(mllm.flavor, ServerFlavor::Vllm);
        assert_eq!(mllm.image_format, ImageFormat::Jpeg);
        assert_eq!(mllm.jpeg_quality, 80);
        assert_eq!(mllm.max_in_flight, 7);
        assert_eq!(mllm.retries, 3, "defaults fill the rest");
        let llm = c.llm.unwrap();
        assert_eq!(llm.flavor, ServerFlavor::DeepSeek);
        assert_eq!(llm.api_key_env.as_deref(), Some("MY_KEY"));
        assert_eq!(llm.temperature, Some(0.2));
        assert_eq!(llm.extra["seed"], serde_json::json!(7));
        assert_eq!(llm.extra["top_p"], serde_json::json!(0.9));
    }

    #[test]
    fn flavor_aliases_parse() {
        for (text, want) in [
            ("llamacpp", ServerFlavor::LlamaCpp),
            ("llama.cpp", ServerFlavor::LlamaCpp),
            ("openai", ServerFlavor::OpenAI),
            ("sglang", ServerFlavor::Sglang),
            ("ollama", ServerFlavor::Ollama),
        ] {
            let t =
                format!("[llm]\nbase_url = \"http://h/v1\"\nmodel = \"m\"\nflavor = \"{text}\"\n");
            let c = AgentModelsConfig::from_toml_str(&t, "<t>").unwrap();
            assert_eq!(c.llm.unwrap().flavor, want, "{text}");
        }
    }

    #[test]
    fn bad_toml_names_the_line() {
        let text = "[llm]\nbase_url = \"http://h/v1\"\nmodel = = \"m\"\n";
        let err = AgentModelsConfig::from_toml_str(text, "models.toml").unwrap_err();
        match &err {
            ConfigError::Parse { line, origin, .. } => {
                assert_eq!(*line, 3);
                assert_eq!(origin, "models.toml");
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
        assert!(err.to_string().contains("line 3"), "{err}");
    }

    #[test]
    fn unknown_field_is_an_error_with_its_line() {
        let text = "[llm]\nbase_url = \"http://h/v1\"\nmodel = \"m\"\ntimeout = 3\n";
        let err = AgentModelsConfig::from_toml_str(text, "m.toml").unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("timeout") && msg.contains("line 4"), "{msg}");
    }

    #[test]
    fn missing_file_names_the_path() {
        let err = AgentModelsConfig::load("/nonexistent/dir/models.toml").unwrap_err();
        assert!(matches!(err, ConfigError::Read { .. }));
        assert!(err.to_string().contains("/nonexistent/dir/models.toml"));
    }

    #[test]
    fn invalid_values_say_what_to_change() {
        let mut c = ModelConfig::new("127.0.0.1:8080/v1", "m");
        assert!(c.validate().unwrap_err().to_string().contains("http://"));
        c.base_url = "http://h/v1/chat/completions".into();
        assert!(c.validate().unwrap_err().to_string().contains("API root"));
        c.base_url = "http://h/v1".into();
        c.max_in_flight = 0;
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("max_in_flight"));
        c.max_in_flight = 1;
        c.timeout_s = 0.0;
        assert!(c.validate().unwrap_err().to_string().contains("timeout_s"));
        c.timeout_s = 1.0;
        c.api_key_env = Some("sk-abc=".into());
        assert!(c.validate().unwrap_err().to_string().contains("NAME"));
        c.api_key_env = None;
        c.validate().unwrap();
        let text = "[mllm]\nbase_url = \"http://h/v1\"\nmodel = \"\"\n";
        let err = AgentModelsConfig::from_toml_str(text, "x.toml").unwrap_err();
        assert!(err.to_string().contains("[mllm] in x.toml"), "{err}");
    }

    #[test]
    fn the_shipped_example_loads() {
        let text = include_str!("../../models.example.toml");
        let c = AgentModelsConfig::from_toml_str(text, "models.example.toml").unwrap();
        assert_eq!(c.mllm.unwrap().flavor, ServerFlavor::Vllm);
        let llm = c.llm.unwrap();
        assert_eq!(llm.flavor, ServerFlavor::LlamaCpp);
        assert_eq!(llm.extra["seed"], serde_json::json!(7));
    }

    #[test]
    fn config_round_trips_through_toml() {
        let mut c = ModelConfig::new("http://h/v1", "m").with_flavor(ServerFlavor::Ollama);
        c.extra.insert("top_k".into(), serde_json::json!(20));
        let all = AgentModelsConfig {
            mllm: Some(c),
            llm: None,
        };
        let text = toml::to_string(&all).unwrap();
        let back = AgentModelsConfig::from_toml_str(&text, "<rt>").unwrap();
        assert_eq!(back, all);
    }
}
