//! Reading episode files, shared by both formats: JSON, gzip-compressed or not, and scene
//! paths made relative to a set's folder.

use super::EpisodeSetError;
use serde_json::Value;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Reads a JSON file, gzip-compressed or not (told by its first bytes).
pub(crate) fn read_json(path: &Path) -> Result<Value, EpisodeSetError> {
    let read_err = |source: crate::BoxError| EpisodeSetError::Read {
        path: path.to_path_buf(),
        source,
    };
    let bytes = std::fs::read(path).map_err(|e| read_err(e.into()))?;
    let text = if bytes.starts_with(&[0x1f, 0x8b]) {
        let mut s = String::new();
        flate2::read::GzDecoder::new(&bytes[..])
            .read_to_string(&mut s)
            .map_err(|e| read_err(format!("not a readable gzip file: {e}").into()))?;
        s
    } else {
        String::from_utf8(bytes).map_err(|_| read_err("not UTF-8 text".into()))?
    };
    serde_json::from_str(&text).map_err(|source| EpisodeSetError::Json {
        path: path.to_path_buf(),
        source,
    })
}

/// `p` relative to `base` when it lies below it.
pub(crate) fn relative_to(p: &Path, base: &Path) -> PathBuf {
    p.strip_prefix(base)
        .map(Path::to_path_buf)
        .unwrap_or_else(|_| p.to_path_buf())
}
