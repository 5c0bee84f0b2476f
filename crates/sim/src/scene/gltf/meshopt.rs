//! `EXT_meshopt_compression` / `KHR_meshopt_compression` buffer views, decoded by
//! meshoptimizer (C++) only with parameters it accepts.
//!
//! meshoptimizer's decoders are memory-safe on corrupt *data* as long as the destination holds
//! `count * stride` bytes and the parameters meet its preconditions, which it checks with C++
//! `assert` (an abort in debug builds, undefined behaviour with `NDEBUG`). So everything those
//! asserts and the extension's specification demand is validated here first: the mode's
//! strides, the triangle count, the filters' strides, `count * stride` without overflow and
//! within the load's byte budget. The destination is allocated as `u32` words, so the filters'
//! casts to `short*`/`int*` are aligned.

use serde_json::Value;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Mode {
    Attributes,
    Triangles,
    Indices,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Filter {
    None,
    Octahedral,
    Quaternion,
    Exponential,
    Color,
}

/// The validated parameters of one compressed buffer view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Params {
    pub buffer: usize,
    pub byte_offset: usize,
    pub byte_length: usize,
    pub mode: Mode,
    pub filter: Filter,
    pub count: usize,
    pub stride: usize,
    /// `count * stride`, the decoded size.
    pub decoded_len: usize,
}

fn field(ext: &Value, key: &str, required: bool) -> Result<usize, String> {
    match ext.get(key) {
        None if required => Err(format!("has no {key}")),
        None => Ok(0),
        Some(v) => v
            .as_u64()
            .and_then(|u| usize::try_from(u).ok())
            .ok_or_else(|| format!("has {key} = {v}, not a non-negative integer")),
    }
}

/// Parses and validates the extension object of a buffer view.
pub(super) fn parse_params(ext: &Value) -> Result<Params, String> {
    let buffer = field(ext, "buffer", true)?;
    let byte_offset = field(ext, "byteOffset", false)?;
    let byte_length = field(ext, "byteLength", true)?;
    let stride = field(ext, "byteStride", true)?;
    let count = field(ext, "count", true)?;
    let mode = match ext.get("mode").and_then(Value::as_str) {
        Some("ATTRIBUTES") => Mode::Attributes,
        Some("TRIANGLES") => Mode::Triangles,
        Some("INDICES") => Mode::Indices,
        other => {
            return Err(format!(
                "has an unknown mode {other:?} (ATTRIBUTES, TRIANGLES or INDICES)"
            ))
        }
    };
    let filter = match ext.get("filter").map(|f| f.as_str()) {
        None | Some(Some("NONE")) => Filter::None,
        Some(Some("OCTAHEDRAL")) => Filter::Octahedral,
        Some(Some("QUATERNION")) => Filter::Quaternion,
        Some(Some("EXPONENTIAL")) => Filter::Exponential,
        Some(Some("COLOR")) => Filter::Color,
        Some(other) => return Err(format!("has an unknown filter {other:?}")),
    };
    match mode {
        Mode::Attributes => {
            if stride == 0 || stride > 256 || stride % 4 != 0 {
                return Err(format!(
                    "has byteStride {stride}; ATTRIBUTES needs a multiple of 4 from 4 to 256"
                ));
            }
        }
        Mode::Triangles | Mode::Indices => {
            if stride != 2 && stride != 4 {
                return Err(format!("has byteStride {stride}; {mode:?} needs 2 or 4"));
            }
            if mode == Mode::Triangles && count % 3 != 0 {
                return Err(format!(
                    "has count {count}; TRIANGLES needs a multiple of 3"
                ));
            }
            if filter != Filter::None {
                return Err(format!(
                    "has filter {filter:?}; only ATTRIBUTES may be filtered"
                ));
            }
        }
    }
    let filter_ok = match filter {
        Filter::None | Filter::Exponential => true, // stride % 4 == 0 checked above
        Filter::Octahedral | Filter::Color => stride == 4 || stride == 8,
        Filter::Quaternion => stride == 8,
    };
    if !filter_ok {
        return Err(format!(
            "has filter {filter:?} with byteStride {stride}, which it does not allow"
        ));
    }
    let decoded_len = count
        .checked_mul(stride)
        .ok_or_else(|| format!("has count {count} × byteStride {stride}, which overflows"))?;
    Ok(Params {
        buffer,
        byte_offset,
        byte_length,
        mode,
        filter,
        count,
        stride,
        decoded_len,
    })
}

/// Decodes `src` with validated parameters. The caller has checked `p.decoded_len` against
/// the load's budget.
pub(super) fn decode(p: &Params, src: &[u8]) -> Result<Vec<u8>, String> {
    if p.count == 0 {
        return Ok(Vec::new());
    }
    let mut words = vec![0u32; p.decoded_len.div_ceil(4)];
    let out: &mut [u8] = bytemuck::cast_slice_mut(&mut words);
    debug_assert!(out.len() >= p.decoded_len);
    // SAFETY: `out` holds at least count * stride bytes (checked multiplication above) and is
    // 4-byte aligned; `src` is a valid slice of `src.len()` bytes. The parameters satisfy every
    // precondition meshoptimizer asserts (parse_params), and its decoders bound their reads by
    // the given source size and return an error code on corrupt data.
    let rc = unsafe {
        match p.mode {
            Mode::Attributes => ::meshopt::ffi::meshopt_decodeVertexBuffer(
                out.as_mut_ptr().cast(),
                p.count,
                p.stride,
                src.as_ptr(),
                src.len(),
            ),
            Mode::Triangles => ::meshopt::ffi::meshopt_decodeIndexBuffer(
                out.as_mut_ptr().cast(),
                p.count,
                p.stride,
                src.as_ptr(),
                src.len(),
            ),
            Mode::Indices => ::meshopt::ffi::meshopt_decodeIndexSequence(
                out.as_mut_ptr().cast(),
                p.count,
                p.stride,
                src.as_ptr(),
                src.len(),
            ),
        }
    };
    if rc != 0 {
        return Err(format!(
            "meshopt data does not decode (code {rc}); the file is corrupt"
        ));
    }
    // SAFETY: the filters work in place on count elements of `stride` bytes of `out`, with the
    // strides validated for each filter and the buffer aligned for their 2- and 4-byte casts.
    unsafe {
        let ptr = out.as_mut_ptr().cast();
        match p.filter {
            Filter::None => {}
            Filter::Octahedral => ::meshopt::ffi::meshopt_decodeFilterOct(ptr, p.count, p.stride),
            Filter::Quaternion => ::meshopt::ffi::meshopt_decodeFilterQuat(ptr, p.count, p.stride),
            Filter::Exponential => ::meshopt::ffi::meshopt_decodeFilterExp(ptr, p.count, p.stride),
            Filter::Color => ::meshopt::ffi::meshopt_decodeFilterColor(ptr, p.count, p.stride),
        }
    }
    let bytes: &[u8] = bytemuck::cast_slice(&words);
    Ok(bytes[..p.decoded_len].to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn parameters_meshoptimizer_asserts_are_refused() {
        let base = |patch: Value| {
            let mut e = json!({"buffer": 0, "byteLength": 10, "byteStride": 12, "count": 4, "mode": "ATTRIBUTES"});
            for (k, v) in patch.as_object().unwrap() {
                e[k] = v.clone();
            }
            parse_params(&e)
        };
        assert!(base(json!({})).is_ok());
        for bad in [
            json!({"byteStride": 3}),
            json!({"byteStride": 0}),
            json!({"byteStride": 260}),
            json!({"count": 4611686018427387904u64}),
            json!({"count": -1}),
            json!({"mode": "TRIANGLES", "count": 4, "byteStride": 2}),
            json!({"mode": "TRIANGLES", "count": 3, "byteStride": 12}),
            json!({"mode": "INDICES", "byteStride": 8}),
            json!({"mode": "POINTS"}),
            json!({"filter": "OCTAHEDRAL", "byteStride": 12}),
            json!({"filter": "QUATERNION", "byteStride": 4}),
            json!({"filter": "COLOR", "byteStride": 16}),
            json!({"filter": "WAVELET"}),
            json!({"mode": "INDICES", "byteStride": 4, "filter": "EXPONENTIAL"}),
        ] {
            assert!(base(bad.clone()).is_err(), "{bad} was accepted");
        }
    }

    #[test]
    fn corrupt_data_is_an_error_not_a_crash() {
        let p = parse_params(&json!({"buffer": 0, "byteLength": 8, "byteStride": 16, "count": 1000, "mode": "ATTRIBUTES", "filter": "EXPONENTIAL"})).unwrap();
        for data in [&b""[..], b"\xa0", &[0xa0; 40], &[0xff; 64]] {
            assert!(decode(&p, data).is_err());
        }
    }
}
