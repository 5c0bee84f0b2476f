//! Buffer and image URIs: `data:` URIs, and relative files confined to the scene's folder.
//!
//! A scene may name files beside it (`scene.bin`, `textures/wood.png`). It may not name an
//! absolute path, climb out with `..`, use another scheme (`file:`, `http:`), follow a link
//! out of the folder, or name anything but a regular file (no `/dev/zero`, no FIFOs); sizes
//! are checked before reading.

use base64::Engine as _;
use std::io::Read as _;
use std::path::{Component, Path, PathBuf};

/// Why a file was not read.
#[derive(Debug, thiserror::Error)]
pub(super) enum ReadError {
    #[error(transparent)]
    Io(std::io::Error),
    #[error("{0} is not a regular file (a device, FIFO or folder); scenes and their buffers must be plain files")]
    NotAFile(PathBuf),
    #[error("{path} has {size} bytes, more than the limit of {limit} bytes")]
    TooLarge {
        path: PathBuf,
        size: u64,
        limit: u64,
    },
}

/// Reads a regular file of at most `limit` bytes.
pub(super) fn read_regular_file(path: &Path, limit: u64) -> Result<Vec<u8>, ReadError> {
    let meta = std::fs::metadata(path).map_err(ReadError::Io)?;
    if !meta.is_file() {
        return Err(ReadError::NotAFile(path.to_path_buf()));
    }
    if meta.len() > limit {
        return Err(ReadError::TooLarge {
            path: path.to_path_buf(),
            size: meta.len(),
            limit,
        });
    }
    let file = std::fs::File::open(path).map_err(ReadError::Io)?;
    let mut out = Vec::with_capacity(meta.len() as usize);
    // `take`: a file that grows while being read still stops at the limit
    file.take(limit + 1)
        .read_to_end(&mut out)
        .map_err(ReadError::Io)?;
    if out.len() as u64 > limit {
        return Err(ReadError::TooLarge {
            path: path.to_path_buf(),
            size: out.len() as u64,
            limit,
        });
    }
    Ok(out)
}

/// The bytes a URI names: a base64 `data:` URI, or a file inside `base_dir`.
pub(super) fn load_uri(base_dir: &Path, uri: &str, limit: u64) -> Result<Vec<u8>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, data) = rest
            .split_once(";base64,")
            .ok_or("a data: URI that is not base64")?;
        if (data.len() as u64) / 4 * 3 > limit {
            return Err(format!(
                "a data: URI larger than the limit of {limit} bytes"
            ));
        }
        return base64::engine::general_purpose::STANDARD
            .decode(data)
            .map_err(|e| format!("bad base64 in a data: URI: {e}"));
    }
    let relative = confined_relative_path(uri)?;
    let file = base_dir.join(&relative);
    // a link inside the folder must not lead out of it
    let (Ok(real_base), Ok(real_file)) = (base_dir_canonical(base_dir), file.canonicalize()) else {
        return Err(format!(
            "cannot read the external file {} it refers to: it does not exist",
            file.display()
        ));
    };
    if !real_file.starts_with(&real_base) {
        return Err(format!(
            "the URI '{uri}' leads out of the scene's folder (through a link) to {}; external files must lie inside the folder",
            real_file.display()
        ));
    }
    read_regular_file(&real_file, limit).map_err(|e| match e {
        ReadError::Io(e) => format!(
            "cannot read the external file {} it refers to: {e}",
            file.display()
        ),
        other => format!("the external file it refers to: {other}"),
    })
}

fn base_dir_canonical(base_dir: &Path) -> std::io::Result<PathBuf> {
    if base_dir.as_os_str().is_empty() {
        Path::new(".").canonicalize()
    } else {
        base_dir.canonicalize()
    }
}

/// A URI reference as a path relative to the scene's folder, or why it is refused.
fn confined_relative_path(uri: &str) -> Result<PathBuf, String> {
    let decoded = percent_decode(uri);
    let refuse = |why: &str| {
        Err(format!(
            "the URI '{uri}' {why}; external buffers and images must be relative paths inside the scene's folder"
        ))
    };
    if decoded.is_empty() {
        return refuse("is empty");
    }
    if decoded.contains('\0') {
        return refuse("contains a NUL byte");
    }
    // a scheme (`file:`, `http:`, a Windows drive `C:`) before any slash
    if let Some(colon) = decoded.find(':') {
        if !decoded[..colon].contains('/') {
            return refuse("has a scheme or a drive letter");
        }
    }
    if decoded.starts_with('/') || decoded.starts_with('\\') {
        return refuse("is an absolute path");
    }
    let normalised = decoded.replace('\\', "/");
    let mut out = PathBuf::new();
    for part in Path::new(&normalised).components() {
        match part {
            Component::Normal(p) => out.push(p),
            Component::CurDir => {}
            Component::ParentDir => return refuse("climbs out with '..'"),
            Component::RootDir | Component::Prefix(_) => return refuse("is an absolute path"),
        }
    }
    if out.as_os_str().is_empty() {
        return refuse("names no file");
    }
    Ok(out)
}

/// Percent-decoding (RFC 3986: `%` followed by anything but two hex digits is kept as it is;
/// bytes that are not UTF-8 become U+FFFD).
fn percent_decode(s: &str) -> String {
    percent_encoding::percent_decode_str(s)
        .decode_utf8_lossy()
        .into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uris_outside_the_folder_are_refused() {
        for bad in [
            "/etc/passwd",
            "%2Fetc%2Fpasswd",
            "../secret.bin",
            "a/../../b.bin",
            "..%2F..%2Fetc%2Fpasswd",
            "file:///etc/passwd",
            "http://example.invalid/x.bin",
            "C:\\Windows\\x.bin",
            "\\\\server\\share\\x",
            "",
            ".",
        ] {
            assert!(confined_relative_path(bad).is_err(), "{bad} was accepted");
        }
        assert_eq!(
            confined_relative_path("textures/wood%20floor.png").unwrap(),
            PathBuf::from("textures/wood floor.png")
        );
        assert_eq!(
            confined_relative_path("./scene.bin").unwrap(),
            PathBuf::from("scene.bin")
        );
    }

    #[test]
    fn percent_decoding_never_panics_on_multibyte_text() {
        assert_eq!(percent_decode("a%é"), "a%é");
        assert_eq!(percent_decode("%é1"), "%é1");
        assert_eq!(percent_decode("100%"), "100%");
        assert_eq!(percent_decode("%4"), "%4");
        assert_eq!(percent_decode("caf%C3%A9%20x%2Fy"), "café x/y");
        assert_eq!(percent_decode("%E9"), "\u{FFFD}");
        assert_eq!(percent_decode("%41%42"), "AB");
    }

    #[test]
    fn devices_and_links_out_of_the_folder_are_not_read() {
        let dir = tempfile::tempdir().unwrap();
        assert!(matches!(
            read_regular_file(Path::new("/dev/zero"), 1 << 20),
            Err(ReadError::NotAFile(_))
        ));
        std::fs::write(dir.path().join("big.bin"), vec![0u8; 100]).unwrap();
        assert!(load_uri(dir.path(), "big.bin", 10)
            .unwrap_err()
            .contains("limit"));
        assert_eq!(load_uri(dir.path(), "big.bin", 100).unwrap().len(), 100);
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink("/etc/hostname", dir.path().join("link.bin")).unwrap();
            assert!(load_uri(dir.path(), "link.bin", 1 << 20)
                .unwrap_err()
                .contains("out of the scene's folder"));
            std::os::unix::fs::symlink("/dev/zero", dir.path().join("zero.bin")).unwrap();
            assert!(load_uri(dir.path(), "zero.bin", 1 << 20).is_err());
        }
    }
}
