//! Prompt templates: versioned text files under `crates/panorama/prompts/`, compiled in, and
//! overridable from a directory holding files of the same names.
//!
//! Format of a template file: a line `[system]`, the system text, a line `[user]`, the user
//! text. `{name}` (lowercase letters, digits, `_`) is a placeholder; any other brace is literal
//! text. Placeholders are checked when a template is loaded: an unknown placeholder, or a
//! missing required one, is an error naming the file.
//!
//! Placeholders per template (required ones marked *):
//! - `local.v1.txt`: `{target}`*, `{schema}`*, `{direction}`, `{direction_label}`, `{angle}`,
//!   `{grid}`, `{grid_rows}`, `{grid_cols}`
//! - `global.v1.txt`: `{schema}`*, `{target}`, `{n_views}`, `{view_list}`
//! - `decision.v1.txt`: `{target}`*, `{local_descriptions}`*, `{global_summary}`*, `{memory}`*,
//!   `{schema}`*, `{directions}`, `{n_views}`
//! - `memory.v1.txt` (the block put in `{memory}` when the memory policy lets memory in; empty
//!   otherwise): `{entries}`*, `{n}`, `{capacity}`
//! - `onestep.v1.txt`: `{target}`*, `{schema}`*, `{directions}`, `{n_views}`, `{grid}`, `{memory}`
//! - `repair.v1.txt`: `{raw_answer}`*, `{error}`*, `{schema}`*, `{expected}`

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// Version of the built-in prompts; part of every file name.
pub const PROMPT_VERSION: &str = "v1";

/// Which template.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PromptKind {
    Local,
    Global,
    Decision,
    Memory,
    OneStep,
    Repair,
}

impl PromptKind {
    pub const ALL: [PromptKind; 6] = [
        PromptKind::Local,
        PromptKind::Global,
        PromptKind::Decision,
        PromptKind::Memory,
        PromptKind::OneStep,
        PromptKind::Repair,
    ];

    /// File name, e.g. "local.v1.txt".
    pub fn file_name(self) -> &'static str {
        match self {
            PromptKind::Local => "local.v1.txt",
            PromptKind::Global => "global.v1.txt",
            PromptKind::Decision => "decision.v1.txt",
            PromptKind::Memory => "memory.v1.txt",
            PromptKind::OneStep => "onestep.v1.txt",
            PromptKind::Repair => "repair.v1.txt",
        }
    }

    fn builtin(self) -> &'static str {
        match self {
            PromptKind::Local => include_str!("../prompts/local.v1.txt"),
            PromptKind::Global => include_str!("../prompts/global.v1.txt"),
            PromptKind::Decision => include_str!("../prompts/decision.v1.txt"),
            PromptKind::Memory => include_str!("../prompts/memory.v1.txt"),
            PromptKind::OneStep => include_str!("../prompts/onestep.v1.txt"),
            PromptKind::Repair => include_str!("../prompts/repair.v1.txt"),
        }
    }

    /// Whether the file has `[system]` / `[user]` sections (the memory block is a fragment).
    fn has_sections(self) -> bool {
        self != PromptKind::Memory
    }

    /// (allowed placeholders, required placeholders).
    pub fn placeholders(self) -> (&'static [&'static str], &'static [&'static str]) {
        match self {
            PromptKind::Local => (
                &[
                    "target",
                    "schema",
                    "direction",
                    "direction_label",
                    "angle",
                    "grid",
                    "grid_rows",
                    "grid_cols",
                ],
                &["target", "schema"],
            ),
            PromptKind::Global => (&["schema", "target", "n_views", "view_list"], &["schema"]),
            PromptKind::Decision => (
                &[
                    "target",
                    "local_descriptions",
                    "global_summary",
                    "memory",
                    "schema",
                    "directions",
                    "n_views",
                ],
                &[
                    "target",
                    "local_descriptions",
                    "global_summary",
                    "memory",
                    "schema",
                ],
            ),
            PromptKind::Memory => (&["entries", "n", "capacity"], &["entries"]),
            PromptKind::OneStep => (
                &[
                    "target",
                    "schema",
                    "directions",
                    "n_views",
                    "grid",
                    "memory",
                ],
                &["target", "schema"],
            ),
            PromptKind::Repair => (
                &["raw_answer", "error", "schema", "expected"],
                &["raw_answer", "error", "schema"],
            ),
        }
    }
}

impl fmt::Display for PromptKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.file_name())
    }
}

/// Why prompts could not be loaded or rendered.
#[derive(Debug, thiserror::Error)]
pub enum PromptError {
    #[error(
        "cannot read prompt directory or file {path} (check the path given for prompt overrides)"
    )]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: unknown prompt file; prompt override files must be named one of {known}")]
    UnknownFile { path: PathBuf, known: String },
    #[error("{file}: unknown placeholder {{{name}}}; this template accepts {allowed}")]
    UnknownPlaceholder {
        file: String,
        name: String,
        allowed: String,
    },
    #[error("{file}: the required placeholder {{{name}}} is missing; add it to the template")]
    MissingPlaceholder { file: String, name: String },
    #[error("{file}: {problem}; a template is a line [system], the system text, a line [user], the user text")]
    Format { file: String, problem: String },
    #[error(
        "no value was given for {{{name}}} in {file}; this is a bug in the caller that renders it"
    )]
    MissingValue { file: String, name: String },
}

#[derive(Debug, Clone, PartialEq)]
enum Segment {
    Text(String),
    Var(String),
}

/// A parsed template text.
#[derive(Debug, Clone, PartialEq)]
struct Text(Vec<Segment>);

impl Text {
    fn parse(s: &str) -> Text {
        let mut segs = Vec::new();
        let mut lit = String::new();
        let mut rest = s;
        while let Some(i) = rest.find('{') {
            lit.push_str(&rest[..i]);
            let after = &rest[i + 1..];
            let name_len = after
                .find(|c: char| !(c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_'))
                .unwrap_or(after.len());
            let name = &after[..name_len];
            if !name.is_empty()
                && name.starts_with(|c: char| c.is_ascii_lowercase())
                && after[name_len..].starts_with('}')
            {
                if !lit.is_empty() {
                    segs.push(Segment::Text(std::mem::take(&mut lit)));
                }
                segs.push(Segment::Var(name.to_string()));
                rest = &after[name_len + 1..];
            } else {
                lit.push('{');
                rest = after;
            }
        }
        lit.push_str(rest);
        if !lit.is_empty() {
            segs.push(Segment::Text(lit));
        }
        Text(segs)
    }

    fn vars(&self) -> impl Iterator<Item = &str> {
        self.0.iter().filter_map(|s| match s {
            Segment::Var(v) => Some(v.as_str()),
            Segment::Text(_) => None,
        })
    }

    fn render(&self, file: &str, vars: &[(&str, &str)]) -> Result<String, PromptError> {
        let mut out = String::new();
        for s in &self.0 {
            match s {
                Segment::Text(t) => out.push_str(t),
                Segment::Var(v) => {
                    let val = vars.iter().find(|(k, _)| k == v).ok_or_else(|| {
                        PromptError::MissingValue {
                            file: file.to_string(),
                            name: v.clone(),
                        }
                    })?;
                    out.push_str(val.1);
                }
            }
        }
        Ok(out)
    }
}

/// One loaded template.
#[derive(Debug, Clone, PartialEq)]
struct Template {
    system: Text,
    user: Text,
    /// `None` for the built-in text.
    origin: Option<PathBuf>,
}

impl Template {
    fn load(kind: PromptKind, src: &str, origin: Option<PathBuf>) -> Result<Template, PromptError> {
        let file = origin
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| format!("built-in {}", kind.file_name()));
        let src = src.replace("\r\n", "\n");
        let (system, user) = if kind.has_sections() {
            let body = src.trim_start();
            let body = body
                .strip_prefix("[system]")
                .ok_or_else(|| PromptError::Format {
                    file: file.clone(),
                    problem: "the file does not start with a line [system]".into(),
                })?;
            let (sys, user) = body
                .split_once("\n[user]")
                .ok_or_else(|| PromptError::Format {
                    file: file.clone(),
                    problem: "there is no line [user]".into(),
                })?;
            (
                sys.trim().to_string(),
                user.trim_start_matches([' ', '\t'])
                    .trim_start_matches('\n')
                    .trim_end()
                    .to_string(),
            )
        } else {
            (String::new(), src.trim_end().to_string())
        };
        let t = Template {
            system: Text::parse(&system),
            user: Text::parse(&user),
            origin,
        };
        let (allowed, required) = kind.placeholders();
        let used: Vec<&str> = t.system.vars().chain(t.user.vars()).collect();
        for v in &used {
            if !allowed.contains(v) {
                return Err(PromptError::UnknownPlaceholder {
                    file,
                    name: v.to_string(),
                    allowed: allowed
                        .iter()
                        .map(|a| format!("{{{a}}}"))
                        .collect::<Vec<_>>()
                        .join(", "),
                });
            }
        }
        for r in required {
            if !used.contains(r) {
                return Err(PromptError::MissingPlaceholder {
                    file,
                    name: r.to_string(),
                });
            }
        }
        Ok(t)
    }
}

/// A rendered prompt: system and user text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RenderedPrompt {
    pub system: String,
    pub user: String,
}

/// The full set of templates: built-ins, optionally overridden from a directory.
#[derive(Debug, Clone, PartialEq)]
pub struct PromptSet {
    templates: BTreeMap<PromptKind, Template>,
}

impl Default for PromptSet {
    fn default() -> Self {
        Self::builtin()
    }
}

impl PromptSet {
    /// The compiled-in templates.
    pub fn builtin() -> Self {
        let templates = PromptKind::ALL
            .iter()
            .map(|&k| {
                (
                    k,
                    Template::load(k, k.builtin(), None)
                        .expect("built-in prompt templates are valid"),
                )
            })
            .collect();
        Self { templates }
    }

    /// The built-ins, with each file of `dir` replacing the template of the same name.
    /// Files not named like a template are an error (hidden files and `README*` are skipped).
    pub fn load_dir(dir: impl AsRef<Path>) -> Result<Self, PromptError> {
        let dir = dir.as_ref();
        let io = |source| PromptError::Io {
            path: dir.to_path_buf(),
            source,
        };
        let mut set = Self::builtin();
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .map_err(io)?
            .collect::<Result<_, _>>()
            .map_err(io)?;
        entries.sort_by_key(|e| e.file_name());
        for e in entries {
            let path = e.path();
            let name = e.file_name().to_string_lossy().to_string();
            if name.starts_with('.') || name.starts_with("README") || path.is_dir() {
                continue;
            }
            let Some(kind) = PromptKind::ALL
                .iter()
                .copied()
                .find(|k| k.file_name() == name)
            else {
                return Err(PromptError::UnknownFile {
                    path,
                    known: PromptKind::ALL
                        .iter()
                        .map(|k| k.file_name())
                        .collect::<Vec<_>>()
                        .join(", "),
                });
            };
            let src = std::fs::read_to_string(&path).map_err(|source| PromptError::Io {
                path: path.clone(),
                source,
            })?;
            set.templates
                .insert(kind, Template::load(kind, &src, Some(path))?);
        }
        Ok(set)
    }

    /// Replaces one template with `text` (same format as the files).
    pub fn with_template(mut self, kind: PromptKind, text: &str) -> Result<Self, PromptError> {
        let t = Template::load(
            kind,
            text,
            Some(PathBuf::from(format!("<override {}>", kind.file_name()))),
        )?;
        self.templates.insert(kind, t);
        Ok(self)
    }

    /// Where a template came from: `None` for the built-in, else the override file.
    pub fn origin(&self, kind: PromptKind) -> Option<&Path> {
        self.templates[&kind].origin.as_deref()
    }

    /// Fills in the placeholders of `kind` with `vars` (name, value); values are inserted
    /// verbatim, never re-scanned for placeholders.
    pub fn render(
        &self,
        kind: PromptKind,
        vars: &[(&str, &str)],
    ) -> Result<RenderedPrompt, PromptError> {
        let t = &self.templates[&kind];
        let file = kind.file_name();
        Ok(RenderedPrompt {
            system: t.system.render(file, vars)?,
            user: t.user.render(file, vars)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_load_and_render() {
        let p = PromptSet::builtin();
        let r = p
            .render(
                PromptKind::Repair,
                &[
                    ("raw_answer", "{target} oops"),
                    ("error", "bad"),
                    ("schema", "{\"type\": \"object\"}"),
                    ("expected", "Decision"),
                ],
            )
            .unwrap();
        assert!(
            r.user.contains("{target} oops"),
            "values are not re-substituted"
        );
        assert!(r.user.contains("{\"type\": \"object\"}"));
        assert!(r.system.contains("JSON"));
        assert!(p.origin(PromptKind::Local).is_none());
        let err = p
            .render(PromptKind::Repair, &[("raw_answer", "x")])
            .unwrap_err();
        assert!(matches!(err, PromptError::MissingValue { .. }), "{err}");
    }

    #[test]
    fn literal_braces_stay() {
        let t = Text::parse("a {\"x\": 1} {name} {Not} {} {x_1}");
        assert_eq!(t.vars().collect::<Vec<_>>(), vec!["name", "x_1"]);
        assert_eq!(
            t.render("f", &[("name", "N"), ("x_1", "Y")]).unwrap(),
            "a {\"x\": 1} N {Not} {} Y"
        );
    }

    #[test]
    fn overrides_from_a_directory() {
        let dir = std::env::temp_dir().join(format!("panonav-prompts-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("repair.v1.txt"),
            "[system]\nS\n[user]\nFix {raw_answer}: {error}\n{schema}\n",
        )
        .unwrap();
        std::fs::write(dir.join("README.md"), "notes").unwrap();
        let p = PromptSet::load_dir(&dir).unwrap();
        assert_eq!(
            p.origin(PromptKind::Repair),
            Some(dir.join("repair.v1.txt").as_path())
        );
        let r = p
            .render(
                PromptKind::Repair,
                &[("raw_answer", "R"), ("error", "E"), ("schema", "{}")],
            )
            .unwrap();
        assert_eq!(
            r,
            RenderedPrompt {
                system: "S".into(),
                user: "Fix R: E\n{}".into()
            }
        );

        std::fs::write(
            dir.join("local.v1.txt"),
            "[system]\nS\n[user]\nFind {target} {colour}\n{schema}",
        )
        .unwrap();
        let err = PromptSet::load_dir(&dir).unwrap_err();
        assert!(
            matches!(&err, PromptError::UnknownPlaceholder { name, .. } if name == "colour"),
            "{err}"
        );
        assert!(err.to_string().contains("local.v1.txt"));

        std::fs::write(
            dir.join("local.v1.txt"),
            "[system]\nS\n[user]\nFind it\n{schema}",
        )
        .unwrap();
        let err = PromptSet::load_dir(&dir).unwrap_err();
        assert!(
            matches!(&err, PromptError::MissingPlaceholder { name, .. } if name == "target"),
            "{err}"
        );

        std::fs::remove_file(dir.join("local.v1.txt")).unwrap();
        std::fs::write(dir.join("locl.v1.txt"), "x").unwrap();
        let err = PromptSet::load_dir(&dir).unwrap_err();
        assert!(matches!(err, PromptError::UnknownFile { .. }), "{err}");
        assert!(err.to_string().contains("local.v1.txt"));
        std::fs::remove_dir_all(&dir).unwrap();

        assert!(matches!(
            PromptSet::load_dir(dir.join("nope")),
            Err(PromptError::Io { .. })
        ));
    }

    #[test]
    fn format_errors() {
        let err = PromptSet::builtin()
            .with_template(PromptKind::Global, "no sections {schema}")
            .unwrap_err();
        assert!(matches!(err, PromptError::Format { .. }), "{err}");
        let err = PromptSet::builtin()
            .with_template(PromptKind::Global, "[system]\nx {schema}")
            .unwrap_err();
        assert!(err.to_string().contains("[user]"), "{err}");
        let ok = PromptSet::builtin()
            .with_template(PromptKind::Memory, "Seen: {entries}")
            .unwrap();
        assert_eq!(
            ok.render(PromptKind::Memory, &[("entries", "a")])
                .unwrap()
                .user,
            "Seen: a"
        );
    }
}
