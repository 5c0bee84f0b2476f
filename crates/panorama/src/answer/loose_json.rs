//! A forgiving JSON reader for what language models actually write.
//!
//! Accepts strict JSON and also: single or typographic quotes, unescaped quotes inside strings
//! (a quote only closes a string when a delimiter follows), unquoted keys and values, Python
//! literals (`True`, `False`, `None`), trailing or doubled commas, missing commas between
//! members, `=` for `:`, `//` and `/* */` comments, and `(a, b)` tuples (read as arrays).
//! A number followed by `%` is kept as the string `"70%"` for the typed layer to interpret.

use serde_json::{Map, Number, Value};

/// Deepest nesting accepted; deeper input is rejected instead of exhausting the stack.
const MAX_DEPTH: usize = 64;

/// Reads one value starting at the first non-blank character of `text`; returns it and the
/// number of characters consumed. Text after the value is ignored.
pub(crate) fn parse_loose(text: &str) -> Result<(Value, usize), String> {
    let chars: Vec<char> = text.chars().collect();
    let mut p = Reader { s: &chars, i: 0 };
    let v = p.value(0)?;
    Ok((v, p.i))
}

struct Reader<'a> {
    s: &'a [char],
    i: usize,
}

fn closing_quote(open: char) -> Option<char> {
    match open {
        '"' => Some('"'),
        '\'' => Some('\''),
        '\u{201C}' => Some('\u{201D}'),
        '\u{2018}' => Some('\u{2019}'),
        _ => None,
    }
}

impl Reader<'_> {
    fn peek(&self) -> Option<char> {
        self.s.get(self.i).copied()
    }

    fn skip_ws(&mut self) {
        while let Some(c) = self.peek() {
            if c.is_whitespace() {
                self.i += 1;
            } else if c == '/' && self.s.get(self.i + 1) == Some(&'/') {
                while let Some(c) = self.peek() {
                    if c == '\n' {
                        break;
                    }
                    self.i += 1;
                }
            } else if c == '/' && self.s.get(self.i + 1) == Some(&'*') {
                self.i += 2;
                while self.i < self.s.len()
                    && !(self.s[self.i] == '*' && self.s.get(self.i + 1) == Some(&'/'))
                {
                    self.i += 1;
                }
                self.i = (self.i + 2).min(self.s.len());
            } else {
                break;
            }
        }
    }

    fn value(&mut self, depth: usize) -> Result<Value, String> {
        if depth > MAX_DEPTH {
            return Err(format!("nesting deeper than {MAX_DEPTH} levels"));
        }
        self.skip_ws();
        match self.peek() {
            None => Err("the text ends where a value was expected".into()),
            Some('{') => {
                self.i += 1;
                self.object(depth)
            }
            Some('[') => {
                self.i += 1;
                self.array(']', depth)
            }
            Some('(') => {
                self.i += 1;
                self.array(')', depth)
            }
            Some(c) if closing_quote(c).is_some() => {
                self.i += 1;
                Ok(Value::String(self.string(c)?))
            }
            Some(_) => Ok(self.bare_value()),
        }
    }

    fn object(&mut self, depth: usize) -> Result<Value, String> {
        let mut map = Map::new();
        loop {
            self.skip_ws();
            match self.peek() {
                None => return Err("an object is not closed with '}'".into()),
                Some('}') => {
                    self.i += 1;
                    return Ok(Value::Object(map));
                }
                Some(',') | Some(';') => {
                    self.i += 1;
                    continue;
                }
                Some(c) if closing_quote(c).is_some() => {
                    self.i += 1;
                    let key = self.string(c)?;
                    self.member(&mut map, key, depth)?;
                }
                Some(c) if c == ']' || c == ')' => {
                    return Err(format!("unexpected '{c}' inside an object"));
                }
                Some(_) => {
                    let key = self.bare_key();
                    if key.is_empty() {
                        return Err(format!(
                            "unexpected '{}' where an object key was expected",
                            self.peek().unwrap_or(' ')
                        ));
                    }
                    self.member(&mut map, key, depth)?;
                }
            }
        }
    }

    fn member(
        &mut self,
        map: &mut Map<String, Value>,
        key: String,
        depth: usize,
    ) -> Result<(), String> {
        self.skip_ws();
        match self.peek() {
            Some(':') | Some('=') => self.i += 1,
            _ => return Err(format!("the key {key:?} is not followed by ':'")),
        }
        self.skip_ws();
        let v = match self.peek() {
            Some(',') | Some('}') => Value::Null,
            _ => self.value(depth + 1)?,
        };
        map.insert(key, v);
        Ok(())
    }

    fn array(&mut self, close: char, depth: usize) -> Result<Value, String> {
        let mut items = Vec::new();
        loop {
            self.skip_ws();
            match self.peek() {
                None => return Err(format!("a list is not closed with '{close}'")),
                Some(c) if c == close => {
                    self.i += 1;
                    return Ok(Value::Array(items));
                }
                Some(',') => self.i += 1,
                Some(c) if c == '}' || c == ']' || c == ')' => {
                    return Err(format!("unexpected '{c}' inside a list"));
                }
                Some(_) => items.push(self.value(depth + 1)?),
            }
        }
    }

    /// A string opened by `open`; the opening quote is consumed already.
    fn string(&mut self, open: char) -> Result<String, String> {
        let close = closing_quote(open).unwrap_or(open);
        let mut out = String::new();
        while let Some(c) = self.peek() {
            self.i += 1;
            if c == '\\' {
                let Some(e) = self.peek() else { break };
                self.i += 1;
                match e {
                    'n' => out.push('\n'),
                    't' => out.push('\t'),
                    'r' => out.push('\r'),
                    'b' => out.push('\u{8}'),
                    'f' => out.push('\u{c}'),
                    'u' => {
                        let hex: String = self.s[self.i..(self.i + 4).min(self.s.len())]
                            .iter()
                            .collect();
                        match u32::from_str_radix(&hex, 16)
                            .ok()
                            .filter(|_| hex.len() == 4)
                            .and_then(char::from_u32)
                        {
                            Some(ch) => {
                                out.push(ch);
                                self.i += 4;
                            }
                            None => out.push_str("\\u"),
                        }
                    }
                    other => out.push(other),
                }
            } else if c == close || (close == '\u{201D}' && c == '"') {
                if self.closes_here() {
                    return Ok(out);
                }
                out.push(c);
            } else {
                out.push(c);
            }
        }
        Err("a quoted string is not closed".into())
    }

    /// After a candidate closing quote: does a delimiter (or the end) follow?
    fn closes_here(&self) -> bool {
        let mut j = self.i;
        while j < self.s.len() && self.s[j] != '\n' && self.s[j].is_whitespace() {
            j += 1;
        }
        match self.s.get(j) {
            None => true,
            Some(c) => matches!(c, ',' | ':' | '}' | ']' | ')' | '\n' | ';' | '='),
        }
    }

    fn bare_key(&mut self) -> String {
        let start = self.i;
        while let Some(c) = self.peek() {
            if matches!(c, ':' | '=' | ',' | '{' | '}' | '[' | ']' | '\n') {
                break;
            }
            self.i += 1;
        }
        self.s[start..self.i]
            .iter()
            .collect::<String>()
            .trim()
            .to_string()
    }

    fn bare_value(&mut self) -> Value {
        let start = self.i;
        while let Some(c) = self.peek() {
            if matches!(c, ',' | '}' | ']' | ')' | '\n') {
                break;
            }
            // A comment after whitespace ends the value ("1 // note"); "a//b" stays text.
            let after_space = self.i == start || self.s[self.i - 1].is_whitespace();
            if c == '/' && after_space && matches!(self.s.get(self.i + 1), Some('/') | Some('*')) {
                break;
            }
            self.i += 1;
        }
        let token: String = self.s[start..self.i].iter().collect();
        classify(token.trim())
    }
}

/// Interprets an unquoted token: number, boolean, null, or else the text itself.
fn classify(token: &str) -> Value {
    match token {
        "" => return Value::Null,
        "true" | "True" | "TRUE" => return Value::Bool(true),
        "false" | "False" | "FALSE" => return Value::Bool(false),
        "null" | "None" | "none" | "nil" | "NULL" | "undefined" => return Value::Null,
        _ => {}
    }
    let numeric = token
        .chars()
        .all(|c| c.is_ascii_digit() || matches!(c, '-' | '+' | '.' | 'e' | 'E'))
        && token.chars().any(|c| c.is_ascii_digit());
    if numeric {
        if let Ok(i) = token.parse::<i64>() {
            return Value::Number(i.into());
        }
        if let Some(n) = token.parse::<f64>().ok().and_then(Number::from_f64) {
            return Value::Number(n);
        }
    }
    Value::String(token.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn p(s: &str) -> Value {
        parse_loose(s).unwrap_or_else(|e| panic!("{s}: {e}")).0
    }

    #[test]
    fn strict_json_is_read_as_is() {
        let s = r#"{"a": [1, 2.5, -3e2], "b": {"c": null, "d": true}, "e": "x\"y\u00e9\n"}"#;
        assert_eq!(p(s), serde_json::from_str::<Value>(s).unwrap());
    }

    #[test]
    fn python_and_sloppy_forms() {
        assert_eq!(
            p("{'a': True, 'b': None, 'c': [1, 2,], 'd': (3, 4),}"),
            json!({"a": true, "b": null, "c": [1, 2], "d": [3, 4]})
        );
        assert_eq!(
            p("{direction: 3, found: no, reason: the sofa is there}"),
            json!({"direction": 3, "found": "no", "reason": "the sofa is there"})
        );
        assert_eq!(
            p("{'reason': 'it's on the agent's left', 'x': 1}"),
            json!({"reason": "it's on the agent's left", "x": 1})
        );
        assert_eq!(
            p("{\"a\": 70%, \"b\": \"he said \"hi\" to me\"}"),
            json!({"a": "70%", "b": "he said \"hi\" to me"})
        );
        assert_eq!(
            p("{\u{201C}a\u{201D}: \u{201C}b\u{201D}}"),
            json!({"a": "b"})
        );
        assert_eq!(
            p("{\"a\": 1 // note\n \"b\": /* x */ 2}"),
            json!({"a": 1, "b": 2})
        );
        assert_eq!(
            p("{a = 1, 'b' = 2, c: 'x'; d: 3}"),
            json!({"a": 1, "b": 2, "c": "x", "d": 3})
        );
    }

    #[test]
    fn consumed_length_and_errors() {
        let (v, n) = parse_loose("{\"a\": 1} and then prose").unwrap();
        assert_eq!(v, json!({"a": 1}));
        assert_eq!(n, 8);
        assert!(parse_loose("{\"a\": 1").is_err());
        assert!(parse_loose("{\"a\" 1}").is_err());
        assert!(parse_loose("'open").is_err());
        assert!(parse_loose(&"[".repeat(500)).is_err());
    }
}
