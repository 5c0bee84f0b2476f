//! HM3D-Semantics' descriptor `<hash>.semantic.txt`: one annotated instance per line.
//!
//! The first line contains `HM3D Semantic Annotations`; each further non-empty line is
//! `<instance id>,<RGB colour as 6 hex digits>,"<raw category>",<region id>` (habitat-sim's
//! `HM3DSemanticScene.cpp` reads the same). The colour is what the semantic GLB paints the
//! instance's surface with; the region is the room it belongs to. The category is quoted and
//! may contain commas (`"Kitchen  Cabinet, Lower"`).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Why a descriptor could not be read.
#[derive(Debug, thiserror::Error)]
pub enum DescriptorError {
    #[error("cannot read the HM3D semantic descriptor {path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("HM3D semantic descriptor {path}, line {line}: {detail}")]
    Line {
        path: PathBuf,
        line: usize,
        detail: String,
    },
    #[error("{path} is not an HM3D semantic descriptor: {detail}")]
    Format { path: PathBuf, detail: String },
}

/// One annotated instance.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Annotation {
    /// The instance id (ObjectNav goals' `object_id`).
    pub id: u32,
    pub color: [u8; 3],
    /// The category as annotated (`couch`, `dining chair`).
    pub raw_category: String,
    /// The region (room) id; negative: none.
    pub region: i32,
}

/// A read descriptor: its instances in file order, and the colour index.
#[derive(Debug, Clone)]
pub struct Descriptor {
    pub path: PathBuf,
    pub annotations: Vec<Annotation>,
    pub by_color: HashMap<[u8; 3], usize>,
}

/// Largest descriptor read (HM3D's have a few thousand lines).
const MAX_BYTES: u64 = 64 << 20;

/// Splits a line at commas outside double quotes.
fn fields(line: &str) -> Vec<String> {
    let mut out = vec![String::new()];
    let mut quoted = false;
    for c in line.chars() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(String::new()),
            _ => out.last_mut().expect("non-empty").push(c),
        }
    }
    out
}

/// Parses the colour field: `5F517D`, `0x5F517D` or `#5F517D`.
fn color(s: &str) -> Option<[u8; 3]> {
    let h = s.trim();
    let h = h
        .strip_prefix("0x")
        .or_else(|| h.strip_prefix("0X"))
        .or_else(|| h.strip_prefix('#'))
        .unwrap_or(h);
    if h.len() != 6 || !h.chars().all(|c| c.is_ascii_hexdigit()) {
        return None;
    }
    let v = u32::from_str_radix(h, 16).ok()?;
    Some([(v >> 16) as u8, (v >> 8) as u8, v as u8])
}

/// Reads and checks a descriptor: the header, four fields per line, unique ids and colours.
pub fn read_descriptor(path: &Path) -> Result<Descriptor, DescriptorError> {
    let io = |source| DescriptorError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() || meta.len() > MAX_BYTES {
        return Err(DescriptorError::Format {
            path: path.to_path_buf(),
            detail: format!("not a regular file of at most {MAX_BYTES} bytes"),
        });
    }
    let bytes = std::fs::read(path).map_err(io)?;
    let text = String::from_utf8(bytes).map_err(|_| DescriptorError::Format {
        path: path.to_path_buf(),
        detail: "not UTF-8 text".into(),
    })?;
    parse_descriptor(path, &text)
}

/// Parses descriptor text read from `path`.
pub fn parse_descriptor(path: &Path, text: &str) -> Result<Descriptor, DescriptorError> {
    let mut lines = text.trim_start_matches('\u{feff}').lines();
    let header = lines.next().unwrap_or("");
    if !header.contains("HM3D Semantic Annotations") {
        return Err(DescriptorError::Format {
            path: path.to_path_buf(),
            detail: format!(
                "its first line is '{}', not 'HM3D Semantic Annotations' (use the <hash>.semantic.txt of HM3D-Semantics)",
                header.chars().take(60).collect::<String>()
            ),
        });
    }
    let mut annotations = Vec::new();
    let mut by_color: HashMap<[u8; 3], usize> = HashMap::new();
    let mut ids: HashMap<u32, usize> = HashMap::new();
    for (i, line) in lines.enumerate() {
        let line_no = i + 2;
        let err = |detail: String| DescriptorError::Line {
            path: path.to_path_buf(),
            line: line_no,
            detail,
        };
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let f = fields(line);
        if f.len() != 4 {
            return Err(err(format!(
                "{} fields; expected 4: <id>,<hex colour>,\"<category>\",<region>",
                f.len()
            )));
        }
        let id: u32 = f[0].trim().parse().map_err(|_| {
            err(format!(
                "the instance id '{}' is not a non-negative integer",
                f[0].trim()
            ))
        })?;
        let c = color(&f[1]).ok_or_else(|| {
            err(format!(
                "the colour '{}' is not 6 hex digits (RRGGBB)",
                f[1].trim()
            ))
        })?;
        let region: i32 = f[3]
            .trim()
            .parse()
            .map_err(|_| err(format!("the region id '{}' is not an integer", f[3].trim())))?;
        if let Some(prev) = ids.insert(id, line_no) {
            return Err(err(format!(
                "instance id {id} appears again (first on line {prev})"
            )));
        }
        if let Some(&other) = by_color.get(&c) {
            let o: &Annotation = &annotations[other];
            return Err(err(format!(
                "colour {:02X}{:02X}{:02X} is also instance {}'s: the semantic mesh could not tell them apart",
                c[0], c[1], c[2], o.id
            )));
        }
        by_color.insert(c, annotations.len());
        annotations.push(Annotation {
            id,
            color: c,
            raw_category: f[2].trim().to_string(),
            region,
        });
    }
    Ok(Descriptor {
        path: path.to_path_buf(),
        annotations,
        by_color,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_with_quoted_commas_hex_prefixes_and_errors_that_name_the_line() {
        let p = Path::new("x.semantic.txt");
        let d = parse_descriptor(
            p,
            "HM3D Semantic Annotations\n1,5f517d,\"wall\",0\n2,0xA500B5,\"Kitchen  Cabinet, Lower\",3\n\n3,000001,\"plant\",-1\n",
        )
        .unwrap();
        assert_eq!(d.annotations.len(), 3);
        assert_eq!(d.annotations[1].raw_category, "Kitchen  Cabinet, Lower");
        assert_eq!(d.annotations[1].color, [0xA5, 0x00, 0xB5]);
        assert_eq!(d.annotations[2].region, -1);
        assert_eq!(d.by_color[&[0x5f, 0x51, 0x7d]], 0);
        let e = parse_descriptor(p, "something else\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("HM3D Semantic Annotations"), "{e}");
        let e = parse_descriptor(p, "HM3D Semantic Annotations\n1,zz0000,\"a\",0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("hex"), "{e}");
        let e = parse_descriptor(
            p,
            "HM3D Semantic Annotations\n1,000000,\"a\",0\n1,000001,\"b\",0\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("line 3") && e.contains("appears again"), "{e}");
        let e = parse_descriptor(
            p,
            "HM3D Semantic Annotations\n1,000000,\"a\",0\n2,000000,\"b\",0\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("also instance 1"), "{e}");
        let e = parse_descriptor(p, "HM3D Semantic Annotations\n1,000000,\"a\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("3 fields"), "{e}");
    }
}
