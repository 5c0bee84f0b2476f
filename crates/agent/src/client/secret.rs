//! An API key that never shows itself: Debug and Display print `<redacted>`, and
//! [`ApiKey::scrub`] removes it from any text (a server may echo request headers in an error).

use super::config::ConfigError;

/// A bearer token for the model server.
#[derive(Clone, PartialEq, Eq)]
pub struct ApiKey(String);

impl ApiKey {
    pub fn new(key: impl Into<String>) -> Self {
        Self(key.into())
    }

    /// Reads the key from the environment variable `var` (its name, from `api_key_env`).
    pub fn from_env(var: &str) -> Result<Self, ConfigError> {
        match std::env::var(var) {
            Ok(v) if !v.trim().is_empty() => Ok(Self(v.trim().to_string())),
            _ => Err(ConfigError::MissingApiKey {
                var: var.to_string(),
            }),
        }
    }

    /// The `Authorization` header value.
    pub(crate) fn bearer(&self) -> String {
        format!("Bearer {}", self.0)
    }

    /// `text` with every occurrence of the key replaced by `<redacted>`.
    pub fn scrub(&self, text: &str) -> String {
        if self.0.is_empty() {
            text.to_string()
        } else {
            text.replace(&self.0, "<redacted>")
        }
    }
}

impl std::fmt::Debug for ApiKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ApiKey(<redacted>)")
    }
}

impl std::fmt::Display for ApiKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("<redacted>")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn debug_and_display_hide_the_key() {
        let k = ApiKey::new("sk-very-secret-123");
        assert!(!format!("{k:?}").contains("sk-very"));
        assert!(!format!("{k}").contains("sk-very"));
        assert_eq!(k.bearer(), "Bearer sk-very-secret-123");
    }

    #[test]
    fn scrub_removes_every_occurrence() {
        let k = ApiKey::new("sk-1");
        assert_eq!(k.scrub("a sk-1 b sk-1"), "a <redacted> b <redacted>");
    }

    #[test]
    fn missing_variable_names_the_variable() {
        let err = ApiKey::from_env("PANONAV_TEST_SURELY_UNSET_VAR_4711").unwrap_err();
        assert!(err
            .to_string()
            .contains("PANONAV_TEST_SURELY_UNSET_VAR_4711"));
    }
}
