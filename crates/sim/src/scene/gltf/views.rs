//! Buffers and buffer views: the bytes accessors read, with meshopt views decoded once.
//!
//! [`Budget`] bounds what decoding may allocate beyond the input (meshopt output, zero-filled
//! accessors) by a multiple of the input's real size, so a declared count cannot turn a 10 KB
//! file into a 24 GB allocation.

use super::{arr, fmt_err, index_field, invalid, meshopt, uint_field, uri, LoadLimits};
use crate::SceneError;
use serde_json::Value;
use std::borrow::Cow;
use std::cell::RefCell;
use std::collections::HashMap;
use std::path::Path;
use std::rc::Rc;

/// Bytes decoding may still produce.
#[derive(Debug, Clone)]
pub(super) struct Budget {
    limit: u64,
    used: u64,
}

impl Budget {
    pub(super) fn new(input_bytes: u64, limits: &LoadLimits) -> Self {
        Self {
            limit: input_bytes
                .saturating_mul(limits.max_expansion)
                .max(limits.min_decoded_bytes),
            used: 0,
        }
    }
    pub(super) fn add_input(&mut self, bytes: u64, limits: &LoadLimits) {
        self.limit = self
            .limit
            .saturating_add(bytes.saturating_mul(limits.max_expansion));
    }
    /// Draws `bytes` from the budget, or says what was asked for.
    pub(super) fn take(&mut self, bytes: u64, what: &str) -> Result<(), String> {
        match self.used.checked_add(bytes) {
            Some(u) if u <= self.limit => {
                self.used = u;
                Ok(())
            }
            _ => Err(format!(
                "{what} declares {bytes} bytes of decoded data, more than this file's size allows ({} bytes in all, {} already used): a corrupt or crafted count",
                self.limit, self.used
            )),
        }
    }
}

/// The parsed document with its buffers.
pub(super) struct Doc<'a> {
    pub path: &'a Path,
    pub json: &'a Value,
    pub buffers: Vec<Option<Cow<'a, [u8]>>>,
    pub budget: RefCell<Budget>,
    /// Bounds the scene's output geometry (instancing can multiply a small file's meshes).
    pub output: RefCell<Budget>,
    pub decoded: RefCell<HashMap<usize, Rc<Vec<u8>>>>,
}

/// The bytes of one buffer view.
pub(super) enum ViewBytes<'d> {
    Borrowed(&'d [u8]),
    Decoded(Rc<Vec<u8>>),
}

impl std::ops::Deref for ViewBytes<'_> {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        match self {
            ViewBytes::Borrowed(b) => b,
            ViewBytes::Decoded(v) => v,
        }
    }
}

/// Loads every buffer: the GLB's BIN chunk for a first buffer without a URI, `data:` URIs,
/// files beside the scene. A buffer shorter than its `byteLength` is an error.
pub(super) fn load_buffers<'a>(
    path: &Path,
    base_dir: &Path,
    json: &Value,
    bin: Option<&'a [u8]>,
    limits: &LoadLimits,
    budget: &mut Budget,
) -> Result<Vec<Option<Cow<'a, [u8]>>>, SceneError> {
    let mut buffers = Vec::new();
    for (i, b) in arr(json, "buffers").iter().enumerate() {
        let data: Option<Cow<[u8]>> = match b.get("uri").and_then(Value::as_str) {
            None if i == 0 => bin.map(Cow::Borrowed),
            None => None, // e.g. an EXT_meshopt_compression fallback buffer
            Some(u) => {
                let bytes = uri::load_uri(base_dir, u, limits.max_file_bytes).map_err(|d| {
                    let d = format!("buffers[{i}]: {d}");
                    // a broken data: URI is a corrupt file; a missing or refused file is not
                    if u.starts_with("data:") {
                        fmt_err(path, d)
                    } else {
                        invalid(path, d)
                    }
                })?;
                budget.add_input(bytes.len() as u64, limits);
                Some(Cow::Owned(bytes))
            }
        };
        let len = uint_field(path, b, "byteLength", 0, &format!("buffers[{i}]"))?;
        if let Some(d) = &data {
            if (d.len() as u64) < len {
                return Err(fmt_err(
                    path,
                    format!(
                        "buffers[{i}] has {} bytes, fewer than its byteLength {len} (truncated file?)",
                        d.len()
                    ),
                ));
            }
        }
        buffers.push(data);
    }
    Ok(buffers)
}

impl<'a> Doc<'a> {
    pub(super) fn get(&self, key: &str, index: usize) -> Result<&'a Value, SceneError> {
        arr(self.json, key)
            .get(index)
            .ok_or_else(|| invalid(self.path, format!("{key}[{index}] does not exist")))
    }

    pub(super) fn buffer(&self, index: usize) -> Result<&[u8], SceneError> {
        match self.buffers.get(index) {
            Some(Some(d)) => Ok(d),
            Some(None) => Err(invalid(
                self.path,
                format!("buffer {index} has no data (an external or fallback buffer that is not present)"),
            )),
            None => Err(invalid(self.path, format!("buffer {index} does not exist"))),
        }
    }

    /// Draws from the decoding budget.
    pub(super) fn take_budget(&self, bytes: u64, what: &str) -> Result<(), SceneError> {
        self.budget
            .borrow_mut()
            .take(bytes, what)
            .map_err(|d| invalid(self.path, d))
    }

    /// Draws from the output budget.
    pub(super) fn take_output(&self, bytes: u64, what: &str) -> Result<(), SceneError> {
        self.output
            .borrow_mut()
            .take(bytes, what)
            .map_err(|d| invalid(self.path, d))
    }

    /// `data[offset .. offset + len]`, or an error naming `what` when it does not fit.
    fn slice<'d>(
        &self,
        data: &'d [u8],
        offset: usize,
        len: usize,
        what: &str,
    ) -> Result<&'d [u8], SceneError> {
        offset
            .checked_add(len)
            .and_then(|end| data.get(offset..end))
            .ok_or_else(|| {
                invalid(
                    self.path,
                    format!(
                        "{what} (offset {offset}, {len} bytes) runs past the end of its buffer ({} bytes)",
                        data.len()
                    ),
                )
            })
    }

    /// The bytes of a buffer view and its stride, decoding `EXT_meshopt_compression` (once per
    /// view) when present.
    pub(super) fn buffer_view(
        &self,
        index: usize,
    ) -> Result<(ViewBytes<'_>, Option<usize>), SceneError> {
        let what = format!("bufferViews[{index}]");
        let view = self.get("bufferViews", index)?;
        // 0 (invalid, but seen) reads as tightly packed; any other stride is bounds-checked
        // where an accessor uses it
        let stride = index_field(self.path, view, "byteStride", &what)?.filter(|&s| s > 0);
        let meshopt_ext = view
            .pointer("/extensions/EXT_meshopt_compression")
            .or_else(|| view.pointer("/extensions/KHR_meshopt_compression"));
        if let Some(ext) = meshopt_ext {
            if let Some(hit) = self.decoded.borrow().get(&index) {
                return Ok((ViewBytes::Decoded(hit.clone()), stride));
            }
            let p = meshopt::parse_params(ext)
                .map_err(|d| invalid(self.path, format!("{what}: meshopt extension {d}")))?;
            let src = self.slice(
                self.buffer(p.buffer)?,
                p.byte_offset,
                p.byte_length,
                &format!("{what}: meshopt data"),
            )?;
            self.take_budget(p.decoded_len as u64, &what)?;
            let out = Rc::new(
                meshopt::decode(&p, src).map_err(|d| fmt_err(self.path, format!("{what}: {d}")))?,
            );
            self.decoded.borrow_mut().insert(index, out.clone());
            return Ok((ViewBytes::Decoded(out), stride));
        }
        let buffer = index_field(self.path, view, "buffer", &what)?
            .ok_or_else(|| invalid(self.path, format!("{what} has no buffer")))?;
        let offset = index_field(self.path, view, "byteOffset", &what)?.unwrap_or(0);
        let len = index_field(self.path, view, "byteLength", &what)?
            .ok_or_else(|| invalid(self.path, format!("{what} has no byteLength")))?;
        let data = self.buffer(buffer)?;
        Ok((
            ViewBytes::Borrowed(self.slice(data, offset, len, &what)?),
            stride,
        ))
    }
}
