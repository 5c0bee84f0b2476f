//! Lenient conversion of loosely-typed JSON values into the answer fields: numbers as strings,
//! percentages, words for booleans and distances, the many ways of writing a dot, objects as
//! plain strings, relations as sentences.

use super::types::{Distance, Dot, LocalObject, Relation};
use serde_json::{Map, Value};

/// A key in canonical form: lowercase, runs of non-alphanumerics as one `_`.
pub(crate) fn norm_key(k: &str) -> String {
    let mut out = String::with_capacity(k.len());
    let mut sep = false;
    for c in k.trim().chars() {
        if c.is_alphanumeric() {
            if sep && !out.is_empty() {
                out.push('_');
            }
            sep = false;
            out.extend(c.to_lowercase());
        } else {
            sep = true;
        }
    }
    out
}

/// The first value among `aliases` (canonical keys) present in `obj`, with its key.
pub(crate) fn field<'a>(obj: &'a Map<String, Value>, aliases: &[&str]) -> Option<&'a Value> {
    for a in aliases {
        for (k, v) in obj {
            if norm_key(k) == *a {
                return Some(v);
            }
        }
    }
    None
}

/// All integers in `s`, in order (digits only; signs ignored).
pub(crate) fn integers(s: &str) -> Vec<u64> {
    let mut out = Vec::new();
    let mut cur: Option<u64> = None;
    for c in s.chars() {
        if let Some(d) = c.to_digit(10) {
            cur = Some(cur.unwrap_or(0).saturating_mul(10).saturating_add(d as u64));
        } else if let Some(n) = cur.take() {
            out.push(n);
        }
    }
    out.extend(cur);
    out
}

/// The first decimal number in `s` ("0.7 (likely)" → 0.7).
fn first_number(s: &str) -> Option<f64> {
    let chars: Vec<char> = s.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        if chars[i].is_ascii_digit()
            || (chars[i] == '.' && chars.get(i + 1).is_some_and(|c| c.is_ascii_digit()))
        {
            let start = if i > 0 && chars[i - 1] == '-' {
                i - 1
            } else {
                i
            };
            let mut j = i;
            while j < chars.len() && (chars[j].is_ascii_digit() || chars[j] == '.') {
                j += 1;
            }
            let t: String = chars[start..j].iter().collect();
            return t.trim_end_matches('.').parse().ok();
        }
        i += 1;
    }
    None
}

fn words(s: &str) -> Vec<String> {
    s.split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(|w| w.to_lowercase())
        .collect()
}

/// Text of a scalar value; lists of scalars joined with ", ".
pub(crate) fn text(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(s.trim().to_string()),
        Value::Number(n) => Some(n.to_string()),
        Value::Bool(b) => Some(b.to_string()),
        Value::Array(a) => {
            let parts: Vec<String> = a
                .iter()
                .filter_map(text)
                .filter(|s| !s.is_empty())
                .collect();
            Some(parts.join(", "))
        }
        Value::Object(_) | Value::Null => None,
    }
}

/// A probability in [0, 1]: 0.7, "0.7", "70%", 70 (read as percent), "high".
pub(crate) fn probability(v: &Value) -> Result<f32, String> {
    let x = match v {
        Value::Number(n) => n.as_f64().ok_or("not a finite number")?,
        Value::Bool(b) => return Ok(if *b { 1.0 } else { 0.0 }),
        Value::String(s) => {
            let t = s.trim().to_lowercase();
            let named = match t.as_str() {
                "very high" | "very likely" => Some(0.9),
                "high" | "likely" => Some(0.8),
                "medium" | "moderate" | "mid" | "possible" => Some(0.5),
                "low" | "unlikely" => Some(0.2),
                "very low" | "very unlikely" => Some(0.1),
                "none" | "zero" => Some(0.0),
                "certain" | "yes" => Some(1.0),
                _ => None,
            };
            match named {
                Some(x) => x,
                None => {
                    let n = first_number(&t).ok_or_else(|| format!("{s:?} is not a number"))?;
                    if t.contains('%') {
                        n / 100.0
                    } else {
                        n
                    }
                }
            }
        }
        _ => return Err(format!("expected a number from 0 to 1, got {v}")),
    };
    if !x.is_finite() {
        return Err(format!("{x} is not a finite number"));
    }
    let x = if x > 1.0 && x <= 100.0 { x / 100.0 } else { x };
    Ok(x.clamp(0.0, 1.0) as f32)
}

/// A boolean: true/false, 1/0, "yes"/"no", "true", "open"/"blocked", ...
pub(crate) fn boolean(v: &Value) -> Result<bool, String> {
    match v {
        Value::Bool(b) => Ok(*b),
        Value::Number(n) => Ok(n.as_f64().is_some_and(|x| x != 0.0)),
        Value::String(s) => {
            let w = words(s);
            match w.first().map(String::as_str) {
                Some(
                    "yes" | "y" | "true" | "t" | "1" | "open" | "explorable" | "found"
                    | "navigable" | "passable",
                ) => Ok(true),
                Some(
                    "no" | "n" | "false" | "f" | "0" | "closed" | "blocked" | "not" | "none"
                    | "nope",
                ) => Ok(false),
                _ => Err(format!("{s:?} is not a yes/no value; use true or false")),
            }
        }
        _ => Err(format!("expected true or false, got {v}")),
    }
}

/// A direction number: 3, "3", "direction 3", "Direction 2 (60° right)", "left" (6),
/// "right" (2), "ahead" (1), "behind" (4).
pub(crate) fn direction(v: &Value) -> Result<u8, String> {
    match v {
        Value::Number(n) => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            if x.fract() == 0.0 && (0.0..=255.0).contains(&x) {
                Ok(x as u8)
            } else {
                Err(format!("direction {n} is not a whole direction number"))
            }
        }
        Value::String(s) => {
            let lower = s.to_lowercase();
            let after_word = lower
                .find("direction")
                .map(|i| &lower[i + "direction".len()..]);
            let n = after_word
                .and_then(|rest| {
                    let rest = rest.trim_start_matches(|c: char| {
                        c.is_whitespace() || c == '#' || c == ':' || c == '_'
                    });
                    integers(rest.split_whitespace().next().unwrap_or(""))
                        .first()
                        .copied()
                })
                .or_else(|| integers(&lower).first().copied());
            if let Some(n) = n {
                return u8::try_from(n)
                    .map_err(|_| format!("direction {n} is not a direction number"));
            }
            for w in words(&lower) {
                match w.as_str() {
                    "ahead" | "forward" | "front" | "straight" => return Ok(1),
                    "right" => return Ok(2),
                    "behind" | "back" | "backward" | "backwards" => return Ok(4),
                    "left" => return Ok(6),
                    _ => {}
                }
            }
            Err(format!("{s:?} names no direction number"))
        }
        Value::Array(a) if a.len() == 1 => direction(&a[0]),
        _ => Err(format!("expected a direction number, got {v}")),
    }
}

/// A dot: [r, c], "(r,c)", "r,c", "row 2, col 3", {"row": r, "col": c}.
pub(crate) fn dot(v: &Value) -> Option<Dot> {
    let pair = |r: u64, c: u64| -> Option<Dot> {
        Some(Dot {
            row: u8::try_from(r).ok()?,
            col: u8::try_from(c).ok()?,
        })
    };
    let int = |v: &Value| -> Option<u64> {
        match v {
            Value::Number(n) => n
                .as_f64()
                .filter(|x| *x >= 0.0 && x.fract() == 0.0)
                .map(|x| x as u64),
            Value::String(s) => integers(s).first().copied(),
            _ => None,
        }
    };
    match v {
        Value::Array(a) if a.len() == 2 => pair(int(&a[0])?, int(&a[1])?),
        Value::Array(a) if a.len() == 1 => dot(&a[0]),
        Value::String(s) => {
            let n = integers(s);
            if n.len() == 2 {
                pair(n[0], n[1])
            } else {
                None
            }
        }
        Value::Object(m) => {
            let r = field(m, &["row", "r", "y"])?;
            let c = field(m, &["col", "column", "c", "x"])?;
            pair(int(r)?, int(c)?)
        }
        _ => None,
    }
}

/// An image point `[x, y]` in pixels (finite, not negative): an array of two numbers or an
/// object with `x` and `y`.
pub(crate) fn image_point(v: &Value) -> Option<[f32; 2]> {
    let num = |v: &Value| {
        v.as_f64()
            .filter(|x| x.is_finite() && *x >= 0.0)
            .map(|x| x as f32)
    };
    match v {
        Value::Array(a) if a.len() == 2 => Some([num(&a[0])?, num(&a[1])?]),
        Value::Object(m) => Some([num(field(m, &["x"])?)?, num(field(m, &["y"])?)?]),
        _ => None,
    }
}

/// A distance: "near"/"mid"/"far" in any case and common synonyms, or metres ("2.5 m", 2.5).
pub(crate) fn distance(v: &Value) -> Option<Distance> {
    let from_metres = |m: f64| -> Option<Distance> {
        if !m.is_finite() || m < 0.0 {
            None
        } else if m < super::types::NEAR_MAX_M as f64 {
            Some(Distance::Near)
        } else if m < super::types::MID_MAX_M as f64 {
            Some(Distance::Mid)
        } else {
            Some(Distance::Far)
        }
    };
    match v {
        Value::Number(n) => from_metres(n.as_f64()?),
        Value::String(s) => {
            for w in words(s) {
                match w.as_str() {
                    "near" | "close" | "nearby" | "immediate" | "foreground" | "short" => {
                        return Some(Distance::Near)
                    }
                    "mid" | "medium" | "middle" | "moderate" | "intermediate" | "midground"
                    | "midrange" => return Some(Distance::Mid),
                    "far" | "distant" | "background" | "long" => return Some(Distance::Far),
                    _ => {}
                }
            }
            from_metres(first_number(s)?)
        }
        _ => None,
    }
}

const NAME_KEYS: &[&str] = &[
    "name",
    "object",
    "label",
    "category",
    "class",
    "type",
    "item",
    "object_name",
];
const DOT_KEYS: &[&str] = &[
    "dot",
    "dot_coordinate",
    "dot_coordinates",
    "nearest_dot",
    "dot_position",
    "coordinates",
    "coordinate",
    "coord",
    "coords",
    "position",
    "location",
    "grid",
];
const DISTANCE_KEYS: &[&str] = &[
    "distance",
    "depth",
    "range",
    "proximity",
    "dist",
    "distance_level",
];
const CONFIDENCE_KEYS: &[&str] = &["confidence", "score", "conf", "probability"];
const FLOOR_PX_KEYS: &[&str] = &["floor_px", "floor_pixel", "floor_point", "base_px"];

/// One object of a local description: a map or a plain string such as "chair (3,2) near".
fn object(v: &Value, default_name: Option<&str>) -> Option<LocalObject> {
    match v {
        Value::String(s) => object_from_text(s),
        Value::Object(m) => {
            let name = field(m, NAME_KEYS)
                .and_then(text)
                .filter(|s| !s.is_empty())
                .or(default_name.map(str::to_string))?;
            let dot = field(m, DOT_KEYS).and_then(dot).or_else(|| {
                let r = field(m, &["row"])?;
                let c = field(m, &["col", "column"])?;
                dot(&Value::Array(vec![r.clone(), c.clone()]))
            });
            let distance = field(m, DISTANCE_KEYS).and_then(distance);
            let confidence = field(m, CONFIDENCE_KEYS).and_then(|c| probability(c).ok());
            let floor_px = field(m, FLOOR_PX_KEYS).and_then(image_point);
            Some(LocalObject {
                name,
                dot,
                distance,
                confidence,
                floor_px,
            })
        }
        _ => None,
    }
}

/// "chair (3,2) near" → chair at (3,2), near; "sofa" → sofa.
fn object_from_text(s: &str) -> Option<LocalObject> {
    let mut rest = s.to_string();
    let mut found_dot = None;
    for (open, close) in [('(', ')'), ('[', ']')] {
        if let (Some(a), Some(b)) = (rest.find(open), rest.rfind(close)) {
            if a < b {
                if let Some(d) = dot(&Value::String(rest[a + 1..b].to_string())) {
                    found_dot = Some(d);
                    rest = format!("{} {}", &rest[..a], &rest[b + 1..]);
                    break;
                }
            }
        }
    }
    let mut dist = None;
    let mut name_words = Vec::new();
    for w in rest.split(|c: char| c.is_whitespace() || c == ',' || c == ';' || c == ':') {
        let lw = w.to_lowercase();
        match lw.as_str() {
            "" | "at" | "dot" | "-" => {}
            "near" | "mid" | "far" | "close" | "distant"
                if dist.is_none() && !name_words.is_empty() =>
            {
                dist = distance(&Value::String(lw.clone()));
            }
            _ => name_words.push(w),
        }
    }
    let name = name_words
        .join(" ")
        .trim_matches(|c: char| !c.is_alphanumeric())
        .to_string();
    if name.is_empty() {
        return None;
    }
    Some(LocalObject {
        name,
        dot: found_dot,
        distance: dist,
        confidence: None,
        floor_px: None,
    })
}

/// The objects of a local description: a list (of maps or strings), a map from name to dot or
/// details, or a comma-separated string.
pub(crate) fn objects(v: &Value) -> Result<Vec<LocalObject>, String> {
    match v {
        Value::Null => Ok(Vec::new()),
        Value::Array(a) => Ok(a.iter().filter_map(|o| object(o, None)).collect()),
        Value::Object(m) => Ok(m
            .iter()
            .filter_map(|(k, val)| match val {
                Value::Object(_) => object(val, Some(k)),
                other => Some(LocalObject {
                    name: k.trim().to_string(),
                    dot: dot(other),
                    distance: distance(other),
                    confidence: None,
                    floor_px: None,
                }),
            })
            .collect()),
        Value::String(s) => Ok(split_list(s)
            .iter()
            .filter_map(|t| object_from_text(t))
            .collect()),
        _ => Err(format!("objects must be a list, got {v}")),
    }
}

/// Object names only (global summary): strings, or maps with a name.
pub(crate) fn names(v: &Value) -> Result<Vec<String>, String> {
    let list = match v {
        Value::Null => Vec::new(),
        Value::Array(a) => a
            .iter()
            .filter_map(|o| match o {
                Value::Object(m) => field(m, NAME_KEYS).and_then(text),
                other => text(other),
            })
            .collect(),
        Value::Object(m) => m.keys().map(|k| k.trim().to_string()).collect(),
        Value::String(s) => split_list(s),
        _ => return Err(format!("objects must be a list of names, got {v}")),
    };
    let mut out: Vec<String> = Vec::new();
    for n in list {
        let n = n.trim().to_string();
        if !n.is_empty() && !out.contains(&n) {
            out.push(n);
        }
    }
    Ok(out)
}

fn split_list(s: &str) -> Vec<String> {
    s.split([',', ';', '\n'])
        .flat_map(|p| p.split(" and "))
        .map(|p| p.trim().trim_start_matches(['-', '*']).trim().to_string())
        .filter(|p| !p.is_empty())
        .collect()
}

/// Relation phrases recognised inside a sentence, longest first.
const RELATION_PHRASES: &[&str] = &[
    "to the left of",
    "to the right of",
    "in front of",
    "on top of",
    "left of",
    "right of",
    "next to",
    "beside",
    "behind",
    "above",
    "below",
    "under",
    "beneath",
    "near",
    "on",
    "in",
];

fn relation_from_text(s: &str) -> Option<Relation> {
    let t = s.trim();
    if t.is_empty() {
        return None;
    }
    // Search case-insensitively where lowercasing keeps byte offsets (ASCII), else as written.
    let lower = if t.is_ascii() {
        t.to_ascii_lowercase()
    } else {
        t.to_string()
    };
    for p in RELATION_PHRASES {
        let needle = format!(" {p} ");
        if let Some(i) = lower.find(&needle) {
            let subject = t[..i].trim().trim_end_matches(" is").trim().to_string();
            let object = t[i + needle.len()..]
                .trim()
                .trim_end_matches('.')
                .to_string();
            if !subject.is_empty() && !object.is_empty() {
                return Some(Relation {
                    subject,
                    relation: p.to_string(),
                    object,
                });
            }
        }
    }
    Some(Relation {
        subject: String::new(),
        relation: t.to_string(),
        object: String::new(),
    })
}

fn relation(v: &Value) -> Option<Relation> {
    match v {
        Value::String(s) => relation_from_text(s),
        Value::Array(a) if a.len() == 3 => Some(Relation {
            subject: text(&a[0])?,
            relation: text(&a[1])?,
            object: text(&a[2])?,
        }),
        Value::Object(m) => {
            let rel = field(
                m,
                &[
                    "relation",
                    "predicate",
                    "relationship",
                    "rel",
                    "spatial_relation",
                    "type",
                ],
            )
            .and_then(text);
            let subject = field(
                m,
                &[
                    "subject", "from", "source", "object1", "obj1", "first", "entity1", "a",
                ],
            )
            .and_then(text);
            let object = field(
                m,
                &[
                    "object", "to", "target", "object2", "obj2", "second", "entity2", "b",
                ],
            )
            .and_then(text);
            match (subject, rel, object) {
                (Some(s), Some(r), Some(o)) => Some(Relation {
                    subject: s,
                    relation: r,
                    object: o,
                }),
                (None, Some(r), None) => relation_from_text(&r),
                (s, r, o) => Some(Relation {
                    subject: s.unwrap_or_default(),
                    relation: r.unwrap_or_default(),
                    object: o.unwrap_or_default(),
                })
                .filter(|r| !r.relation.is_empty()),
            }
        }
        _ => None,
    }
}

/// The relations of a local description: a list of maps, triples or sentences.
pub(crate) fn relations(v: &Value) -> Result<Vec<Relation>, String> {
    match v {
        Value::Null => Ok(Vec::new()),
        Value::Array(a) => Ok(a.iter().filter_map(relation).collect()),
        Value::String(s) => Ok(s
            .split([';', '\n'])
            .filter_map(relation_from_text)
            .collect()),
        Value::Object(m) => Ok(m.values().filter_map(relation).collect()),
        _ => Err(format!("relations must be a list, got {v}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn keys_normalise() {
        assert_eq!(norm_key("Target Likelihood"), "target_likelihood");
        assert_eq!(norm_key(" room-type "), "room_type");
        assert_eq!(norm_key("**Direction**"), "direction");
    }

    #[test]
    fn scalars() {
        assert_eq!(probability(&json!("70%")).unwrap(), 0.7);
        assert_eq!(probability(&json!("0.25")).unwrap(), 0.25);
        assert_eq!(probability(&json!(85)).unwrap(), 0.85);
        assert_eq!(probability(&json!(1.5e3)).unwrap(), 1.0);
        assert_eq!(probability(&json!(-0.2)).unwrap(), 0.0);
        assert_eq!(probability(&json!("High")).unwrap(), 0.8);
        assert!(probability(&json!("banana")).is_err());
        assert!(boolean(&json!("Yes, it is open")).unwrap());
        assert!(!boolean(&json!("false")).unwrap());
        assert!(boolean(&json!("maybe")).is_err());
        assert_eq!(direction(&json!("direction 3")).unwrap(), 3);
        assert_eq!(direction(&json!("Direction 2 (60° right)")).unwrap(), 2);
        assert_eq!(direction(&json!("5")).unwrap(), 5);
        assert_eq!(direction(&json!(4.0)).unwrap(), 4);
        assert_eq!(direction(&json!("go left")).unwrap(), 6);
        assert!(direction(&json!(2.5)).is_err());
        assert!(direction(&json!("somewhere")).is_err());
    }

    #[test]
    fn dots_in_every_spelling() {
        let d = Some(Dot { row: 2, col: 3 });
        for v in [
            json!([2, 3]),
            json!("(2,3)"),
            json!("2,3"),
            json!("row 2, col 3"),
            json!({"row": 2, "col": 3}),
            json!(["2", "3"]),
        ] {
            assert_eq!(dot(&v), d, "{v}");
        }
        assert_eq!(dot(&json!("somewhere")), None);
        assert_eq!(dot(&json!([1, 2, 3])), None);
    }

    #[test]
    fn distances() {
        assert_eq!(distance(&json!("NEAR")), Some(Distance::Near));
        assert_eq!(distance(&json!("Medium")), Some(Distance::Mid));
        assert_eq!(distance(&json!("far away")), Some(Distance::Far));
        assert_eq!(distance(&json!("about 2.0 m")), Some(Distance::Mid));
        assert_eq!(distance(&json!(0.8)), Some(Distance::Near));
        assert_eq!(distance(&json!("unclear")), None);
    }

    #[test]
    fn objects_and_relations() {
        let o = objects(
            &json!(["chair (3,2) near", {"object": "table", "position": "(4,4)", "depth": "Far"}]),
        )
        .unwrap();
        assert_eq!(
            o[0],
            LocalObject {
                name: "chair".into(),
                dot: Some(Dot { row: 3, col: 2 }),
                distance: Some(Distance::Near),
                confidence: None,
                floor_px: None
            }
        );
        assert_eq!(
            o[1],
            LocalObject {
                name: "table".into(),
                dot: Some(Dot { row: 4, col: 4 }),
                distance: Some(Distance::Far),
                confidence: None,
                floor_px: None
            }
        );
        let o = objects(&json!("sofa, tv and plant")).unwrap();
        assert_eq!(
            o.iter().map(|o| o.name.as_str()).collect::<Vec<_>>(),
            vec!["sofa", "tv", "plant"]
        );
        let r = relations(&json!([
            "the chair is left of the table",
            ["lamp", "on", "desk"]
        ]))
        .unwrap();
        assert_eq!(
            r[0],
            Relation {
                subject: "the chair".into(),
                relation: "left of".into(),
                object: "the table".into()
            }
        );
        assert_eq!(
            r[1],
            Relation {
                subject: "lamp".into(),
                relation: "on".into(),
                object: "desk".into()
            }
        );
    }
}
