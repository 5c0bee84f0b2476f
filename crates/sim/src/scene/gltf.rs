//! A glTF 2.0 / GLB reader written for real-world files.
//!
//! Reads the JSON directly so that it can honour what common exporters emit and stricter
//! readers refuse: `KHR_mesh_quantization` (integer and normalised attributes),
//! `EXT_meshopt_compression` (decoded with meshoptimizer, including its filters),
//! `KHR_texture_transform`, `KHR_materials_unlit`, sparse accessors, non-indexed geometry,
//! triangle strips and fans, nested nodes with matrices or TRS. Any other extension listed in
//! `extensionsRequired` is an error that names it.

use super::{AlphaMode, Material, Primitive, Scene, SceneNode, Texture, WrapMode};
use crate::SceneError;
use base64::Engine as _;
use nalgebra::{Matrix3, Matrix4, Point3, Quaternion, UnitQuaternion, Vector3};
use serde_json::Value;
use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Extensions this reader implements (a file may require any of these).
pub const SUPPORTED_EXTENSIONS: &[&str] = &[
    "KHR_mesh_quantization",
    "EXT_meshopt_compression",
    "KHR_meshopt_compression",
    "KHR_materials_unlit",
    "KHR_texture_transform",
];

/// Which axis of the file points up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum UpAxis {
    /// glTF's convention.
    #[default]
    Y,
    /// Z-up files (many CAD and robotics exports): rotated so that +Z becomes +Y.
    Z,
}

/// Options for [`load_scene`].
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    pub up_axis: UpAxis,
    /// Uniform scale applied to the whole scene (e.g. 0.01 for centimetre files); 0 means 1.
    pub scale: f32,
    /// Do not look for a `scene.objects.json` sidecar.
    pub ignore_sidecar: bool,
}

/// Loads a `.glb` or `.gltf` file (and, unless disabled, its `NAME.objects.json` sidecar).
pub fn load_scene(path: &Path, options: &LoadOptions) -> Result<Scene, SceneError> {
    let bytes = std::fs::read(path).map_err(|source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut scene = parse_gltf(path, &bytes, options)?;
    super::objects::detect_objects(&mut scene, path, options.ignore_sidecar)?;
    Ok(scene)
}

struct Doc<'a> {
    path: &'a Path,
    json: Value,
    buffers: Vec<Option<Cow<'a, [u8]>>>,
}

fn fmt_err(path: &Path, detail: impl Into<String>) -> SceneError {
    SceneError::Format {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}

fn invalid(path: &Path, detail: impl Into<String>) -> SceneError {
    SceneError::Invalid {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}

/// Splits a GLB container into its JSON and BIN chunks.
fn split_glb<'a>(path: &Path, bytes: &'a [u8]) -> Result<(&'a [u8], Option<&'a [u8]>), SceneError> {
    let u32_at = |o: usize| -> Option<u32> {
        bytes
            .get(o..o + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let version = u32_at(4).ok_or_else(|| fmt_err(path, "truncated GLB header"))?;
    if version != 2 {
        return Err(fmt_err(
            path,
            format!("GLB version {version}; only glTF 2.0 is supported"),
        ));
    }
    let total = u32_at(8).ok_or_else(|| fmt_err(path, "truncated GLB header"))? as usize;
    if total > bytes.len() {
        return Err(fmt_err(
            path,
            format!(
                "GLB header says {total} bytes but the file has {} (truncated download?)",
                bytes.len()
            ),
        ));
    }
    let mut offset = 12;
    let mut json = None;
    let mut bin = None;
    while offset + 8 <= total {
        let len = u32_at(offset).unwrap() as usize;
        let kind = u32_at(offset + 4).unwrap();
        let start = offset + 8;
        let end = start
            .checked_add(len)
            .filter(|&e| e <= total)
            .ok_or_else(|| {
                fmt_err(
                    path,
                    "a GLB chunk runs past the end of the file (truncated?)",
                )
            })?;
        match kind {
            0x4E4F_534A => json = Some(&bytes[start..end]),
            0x004E_4942 => {
                if bin.is_none() {
                    bin = Some(&bytes[start..end])
                }
            }
            _ => {}
        }
        offset = end + ((4 - len % 4) % 4);
    }
    let json = json.ok_or_else(|| fmt_err(path, "GLB without a JSON chunk"))?;
    Ok((json, bin))
}

fn parse_gltf(path: &Path, bytes: &[u8], options: &LoadOptions) -> Result<Scene, SceneError> {
    let (json_bytes, bin) = if bytes.starts_with(b"glTF") {
        split_glb(path, bytes)?
    } else {
        (bytes, None)
    };
    let json: Value = serde_json::from_slice(json_bytes)
        .map_err(|e| fmt_err(path, format!("JSON error: {e}")))?;
    if !json.is_object() {
        return Err(fmt_err(path, "the top level is not a JSON object"));
    }
    let version = json
        .pointer("/asset/version")
        .and_then(Value::as_str)
        .ok_or_else(|| fmt_err(path, "missing asset.version"))?;
    if !version.starts_with('2') {
        return Err(fmt_err(
            path,
            format!("asset.version is {version}; only glTF 2.x is supported"),
        ));
    }
    for ext in json
        .get("extensionsRequired")
        .and_then(Value::as_array)
        .into_iter()
        .flatten()
        .filter_map(Value::as_str)
    {
        if !SUPPORTED_EXTENSIONS.contains(&ext) {
            let hint = match ext {
                "KHR_draco_mesh_compression" => {
                    ": decompress it first, e.g. `gltf-transform copy in.glb out.glb` (gltf-transform writes uncompressed by default) or `gltf-transform meshopt in.glb out.glb` (meshopt is supported)".to_string()
                }
                "KHR_texture_basisu" | "EXT_texture_webp" | "EXT_texture_avif" => {
                    ": re-encode its textures as PNG or JPEG (e.g. `gltf-transform png in.glb out.glb`)".to_string()
                }
                _ => format!(". Supported: {}", SUPPORTED_EXTENSIONS.join(", ")),
            };
            return Err(SceneError::UnsupportedExtension {
                path: path.to_path_buf(),
                extension: ext.to_string(),
                hint,
            });
        }
    }
    let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut buffers = Vec::new();
    for (i, b) in arr(&json, "buffers").iter().enumerate() {
        let data: Option<Cow<[u8]>> = match b.get("uri").and_then(Value::as_str) {
            None => {
                if i == 0 {
                    bin.map(Cow::Borrowed)
                } else {
                    None // e.g. an EXT_meshopt_compression fallback buffer
                }
            }
            Some(uri) => Some(Cow::Owned(load_uri(path, &base_dir, uri)?)),
        };
        if let (Some(d), Some(len)) = (&data, b.get("byteLength").and_then(Value::as_u64)) {
            if (d.len() as u64) < len {
                return Err(fmt_err(
                    path,
                    format!("buffer {i} has {} bytes, fewer than its byteLength {len} (truncated file?)", d.len()),
                ));
            }
        }
        buffers.push(data);
    }
    let doc = Doc {
        path,
        json,
        buffers,
    };
    build_scene(&doc, &base_dir, options)
}

fn arr<'v>(v: &'v Value, key: &str) -> &'v [Value] {
    v.get(key)
        .and_then(Value::as_array)
        .map(Vec::as_slice)
        .unwrap_or(&[])
}

fn load_uri(path: &Path, base_dir: &Path, uri: &str) -> Result<Vec<u8>, SceneError> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, data) = rest
            .split_once(";base64,")
            .ok_or_else(|| fmt_err(path, "a data: URI that is not base64"))?;
        return base64::engine::general_purpose::STANDARD
            .decode(data)
            .map_err(|e| fmt_err(path, format!("bad base64 in a data: URI: {e}")));
    }
    let decoded = percent_decode(uri);
    let file = base_dir.join(decoded);
    std::fs::read(&file).map_err(|e| {
        invalid(
            path,
            format!(
                "cannot read the external file {} it refers to: {e}",
                file.display()
            ),
        )
    })
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            if let Ok(v) = u8::from_str_radix(&s[i + 1..i + 3], 16) {
                out.push(v);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

impl<'a> Doc<'a> {
    fn get(&self, key: &str, index: usize) -> Result<&Value, SceneError> {
        arr(&self.json, key)
            .get(index)
            .ok_or_else(|| invalid(self.path, format!("{key}[{index}] does not exist")))
    }

    /// The bytes of a buffer view, decoding `EXT_meshopt_compression` when present.
    fn buffer_view(&self, index: usize) -> Result<(Cow<'_, [u8]>, Option<usize>), SceneError> {
        let view = self.get("bufferViews", index)?;
        let stride = view
            .get("byteStride")
            .and_then(Value::as_u64)
            .map(|s| s as usize);
        let meshopt = view
            .pointer("/extensions/EXT_meshopt_compression")
            .or_else(|| view.pointer("/extensions/KHR_meshopt_compression"));
        if let Some(ext) = meshopt {
            return Ok((Cow::Owned(self.decode_meshopt(index, ext)?), stride));
        }
        let buffer = view.get("buffer").and_then(Value::as_u64).unwrap_or(0) as usize;
        let offset = view.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
        let len = view
            .get("byteLength")
            .and_then(Value::as_u64)
            .ok_or_else(|| invalid(self.path, format!("bufferViews[{index}] has no byteLength")))?
            as usize;
        let data = self.buffer(buffer)?;
        let slice = data.get(offset..offset + len).ok_or_else(|| {
            invalid(
                self.path,
                format!("bufferViews[{index}] runs past the end of buffer {buffer}"),
            )
        })?;
        Ok((Cow::Borrowed(slice), stride))
    }

    fn buffer(&self, index: usize) -> Result<&[u8], SceneError> {
        match self.buffers.get(index) {
            Some(Some(d)) => Ok(d),
            Some(None) => Err(invalid(
                self.path,
                format!("buffer {index} has no data (an external or fallback buffer that is not present)"),
            )),
            None => Err(invalid(self.path, format!("buffer {index} does not exist"))),
        }
    }

    fn decode_meshopt(&self, index: usize, ext: &Value) -> Result<Vec<u8>, SceneError> {
        let g = |k: &str| ext.get(k).and_then(Value::as_u64).map(|v| v as usize);
        let buffer = g("buffer").unwrap_or(0);
        let offset = g("byteOffset").unwrap_or(0);
        let len = g("byteLength").unwrap_or(0);
        let stride = g("byteStride").unwrap_or(0);
        let count = g("count").unwrap_or(0);
        let mode = ext
            .get("mode")
            .and_then(Value::as_str)
            .unwrap_or("ATTRIBUTES");
        let filter = ext.get("filter").and_then(Value::as_str).unwrap_or("NONE");
        let data = self.buffer(buffer)?;
        let src = data.get(offset..offset + len).ok_or_else(|| {
            invalid(
                self.path,
                format!("bufferViews[{index}]: meshopt data runs past buffer {buffer}"),
            )
        })?;
        if stride == 0 || count == 0 || stride > 256 {
            return Err(invalid(
                self.path,
                format!("bufferViews[{index}]: bad meshopt stride/count"),
            ));
        }
        let mut out = vec![0u8; stride * count];
        // SAFETY: `out` holds count * stride bytes, `src` is a valid slice; meshoptimizer's
        // decoders are documented as safe on untrusted input and write only within bounds.
        let rc = unsafe {
            match mode {
                "ATTRIBUTES" => meshopt::ffi::meshopt_decodeVertexBuffer(
                    out.as_mut_ptr().cast(),
                    count,
                    stride,
                    src.as_ptr(),
                    src.len(),
                ),
                "TRIANGLES" => meshopt::ffi::meshopt_decodeIndexBuffer(
                    out.as_mut_ptr().cast(),
                    count,
                    stride,
                    src.as_ptr(),
                    src.len(),
                ),
                "INDICES" => meshopt::ffi::meshopt_decodeIndexSequence(
                    out.as_mut_ptr().cast(),
                    count,
                    stride,
                    src.as_ptr(),
                    src.len(),
                ),
                other => {
                    return Err(invalid(
                        self.path,
                        format!("bufferViews[{index}]: unknown meshopt mode {other}"),
                    ))
                }
            }
        };
        if rc != 0 {
            return Err(fmt_err(
                self.path,
                format!("bufferViews[{index}]: meshopt data does not decode (code {rc}); the file is corrupt"),
            ));
        }
        // SAFETY: as above; filters work in place on count elements of `stride` bytes.
        unsafe {
            let p = out.as_mut_ptr().cast();
            match filter {
                "NONE" => {}
                "OCTAHEDRAL" => meshopt::ffi::meshopt_decodeFilterOct(p, count, stride),
                "QUATERNION" => meshopt::ffi::meshopt_decodeFilterQuat(p, count, stride),
                "EXPONENTIAL" => meshopt::ffi::meshopt_decodeFilterExp(p, count, stride),
                "COLOR" => meshopt::ffi::meshopt_decodeFilterColor(p, count, stride),
                other => {
                    return Err(invalid(
                        self.path,
                        format!("bufferViews[{index}]: unknown meshopt filter {other}"),
                    ))
                }
            }
        }
        Ok(out)
    }

    /// Reads an accessor as `f32` rows of its component count, applying `normalized`.
    fn read_accessor(&self, index: usize) -> Result<(Vec<f32>, usize), SceneError> {
        let acc = self.get("accessors", index)?;
        let count = acc.get("count").and_then(Value::as_u64).unwrap_or(0) as usize;
        let ctype = acc
            .get("componentType")
            .and_then(Value::as_u64)
            .unwrap_or(0);
        let normalized = acc
            .get("normalized")
            .and_then(Value::as_bool)
            .unwrap_or(false);
        let ncomp = match acc.get("type").and_then(Value::as_str).unwrap_or("") {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            "VEC4" => 4,
            "MAT2" => 4,
            "MAT3" => 9,
            "MAT4" => 16,
            t => {
                return Err(invalid(
                    self.path,
                    format!("accessors[{index}] has unknown type '{t}'"),
                ))
            }
        };
        let csize = component_size(ctype).ok_or_else(|| {
            invalid(
                self.path,
                format!("accessors[{index}] has componentType {ctype}"),
            )
        })?;
        let mut out = vec![0f32; count * ncomp];
        if let Some(view) = acc.get("bufferView").and_then(Value::as_u64) {
            let (bytes, stride) = self.buffer_view(view as usize)?;
            let offset = acc.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
            let elem = csize * ncomp;
            let stride = stride.unwrap_or(elem);
            if count > 0 && offset + stride * (count - 1) + elem > bytes.len() {
                return Err(invalid(
                    self.path,
                    format!("accessors[{index}] reads past the end of its buffer view"),
                ));
            }
            for i in 0..count {
                let base = offset + i * stride;
                for c in 0..ncomp {
                    out[i * ncomp + c] =
                        read_component(&bytes[base + c * csize..], ctype, normalized);
                }
            }
        }
        if let Some(sparse) = acc.get("sparse") {
            let n = sparse.get("count").and_then(Value::as_u64).unwrap_or(0) as usize;
            let idx = sparse
                .get("indices")
                .ok_or_else(|| invalid(self.path, "sparse without indices"))?;
            let val = sparse
                .get("values")
                .ok_or_else(|| invalid(self.path, "sparse without values"))?;
            let ityp = idx
                .get("componentType")
                .and_then(Value::as_u64)
                .unwrap_or(5125);
            let isz = component_size(ityp).unwrap_or(4);
            let (ib, _) = self
                .buffer_view(idx.get("bufferView").and_then(Value::as_u64).unwrap_or(0) as usize)?;
            let ioff = idx.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
            let (vb, _) = self
                .buffer_view(val.get("bufferView").and_then(Value::as_u64).unwrap_or(0) as usize)?;
            let voff = val.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
            for k in 0..n {
                let ip = ioff + k * isz;
                if ip + isz > ib.len() {
                    return Err(invalid(self.path, "sparse indices out of range"));
                }
                let target = read_component(&ib[ip..], ityp, false) as usize;
                if target >= count {
                    return Err(invalid(self.path, "sparse index beyond the accessor count"));
                }
                for c in 0..ncomp {
                    let vp = voff + (k * ncomp + c) * csize;
                    if vp + csize > vb.len() {
                        return Err(invalid(self.path, "sparse values out of range"));
                    }
                    out[target * ncomp + c] = read_component(&vb[vp..], ctype, normalized);
                }
            }
        }
        Ok((out, ncomp))
    }

    fn read_indices(&self, index: usize) -> Result<Vec<u32>, SceneError> {
        let (v, _) = self.read_accessor(index)?;
        Ok(v.into_iter().map(|x| x as u32).collect())
    }
}

fn component_size(ctype: u64) -> Option<usize> {
    match ctype {
        5120 | 5121 => Some(1),
        5122 | 5123 => Some(2),
        5125 | 5126 => Some(4),
        _ => None,
    }
}

fn read_component(b: &[u8], ctype: u64, normalized: bool) -> f32 {
    match ctype {
        5120 => {
            let v = b[0] as i8 as f32;
            if normalized {
                (v / 127.0).max(-1.0)
            } else {
                v
            }
        }
        5121 => {
            let v = b[0] as f32;
            if normalized {
                v / 255.0
            } else {
                v
            }
        }
        5122 => {
            let v = i16::from_le_bytes([b[0], b[1]]) as f32;
            if normalized {
                (v / 32767.0).max(-1.0)
            } else {
                v
            }
        }
        5123 => {
            let v = u16::from_le_bytes([b[0], b[1]]) as f32;
            if normalized {
                v / 65535.0
            } else {
                v
            }
        }
        5125 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
        _ => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
    }
}

fn local_transform(node: &Value) -> Matrix4<f32> {
    if let Some(m) = node.get("matrix").and_then(Value::as_array) {
        if m.len() == 16 {
            let v: Vec<f32> = m.iter().map(|x| x.as_f64().unwrap_or(0.0) as f32).collect();
            return Matrix4::from_column_slice(&v);
        }
    }
    let f = |k: &str, d: &[f32]| -> Vec<f32> {
        node.get(k)
            .and_then(Value::as_array)
            .map(|a| a.iter().map(|x| x.as_f64().unwrap_or(0.0) as f32).collect())
            .filter(|v: &Vec<f32>| v.len() == d.len())
            .unwrap_or_else(|| d.to_vec())
    };
    let t = f("translation", &[0.0, 0.0, 0.0]);
    let r = f("rotation", &[0.0, 0.0, 0.0, 1.0]);
    let s = f("scale", &[1.0, 1.0, 1.0]);
    let q = UnitQuaternion::from_quaternion(Quaternion::new(r[3], r[0], r[1], r[2]));
    Matrix4::new_translation(&Vector3::new(t[0], t[1], t[2]))
        * q.to_homogeneous()
        * Matrix4::new_nonuniform_scaling(&Vector3::new(s[0], s[1], s[2]))
}

fn wrap(v: Option<u64>) -> WrapMode {
    match v {
        Some(33071) => WrapMode::ClampToEdge,
        Some(33648) => WrapMode::MirroredRepeat,
        _ => WrapMode::Repeat,
    }
}

/// The texture transform of a texture-info object as a 3x3 UV matrix, and its texCoord.
fn texture_transform(info: &Value) -> (Matrix3<f32>, usize) {
    let mut tex_coord = info.get("texCoord").and_then(Value::as_u64).unwrap_or(0) as usize;
    let Some(t) = info.pointer("/extensions/KHR_texture_transform") else {
        return (Matrix3::identity(), tex_coord);
    };
    let v2 = |k: &str, d: [f32; 2]| -> [f32; 2] {
        t.get(k)
            .and_then(Value::as_array)
            .filter(|a| a.len() == 2)
            .map(|a| {
                [
                    a[0].as_f64().unwrap_or(d[0] as f64) as f32,
                    a[1].as_f64().unwrap_or(d[1] as f64) as f32,
                ]
            })
            .unwrap_or(d)
    };
    let offset = v2("offset", [0.0, 0.0]);
    let scale = v2("scale", [1.0, 1.0]);
    let rot = t.get("rotation").and_then(Value::as_f64).unwrap_or(0.0) as f32;
    if let Some(tc) = t.get("texCoord").and_then(Value::as_u64) {
        tex_coord = tc as usize;
    }
    let translation = Matrix3::new(1.0, 0.0, offset[0], 0.0, 1.0, offset[1], 0.0, 0.0, 1.0);
    let (s, c) = rot.sin_cos();
    let rotation = Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0);
    let scaling = Matrix3::new(scale[0], 0.0, 0.0, 0.0, scale[1], 0.0, 0.0, 0.0, 1.0);
    (translation * rotation * scaling, tex_coord)
}

struct MaterialInfo {
    uv_transform: Matrix3<f32>,
    tex_coord: usize,
}

fn build_scene(doc: &Doc, base_dir: &Path, options: &LoadOptions) -> Result<Scene, SceneError> {
    let path = doc.path;
    let mut scene = Scene {
        source: PathBuf::from(path),
        ..Default::default()
    };
    // textures: one decoded image per (texture index)
    let mut image_cache: Vec<Option<Arc<image::RgbaImage>>> =
        vec![None; arr(&doc.json, "images").len()];
    let mut texture_slot: Vec<Option<usize>> = Vec::new();
    for (ti, tex) in arr(&doc.json, "textures").iter().enumerate() {
        let source = tex
            .get("source")
            .and_then(Value::as_u64)
            .map(|s| s as usize);
        let Some(src) = source else {
            texture_slot.push(None);
            continue;
        };
        if image_cache.get(src).is_none() {
            return Err(invalid(
                path,
                format!("textures[{ti}] uses images[{src}], which does not exist"),
            ));
        }
        if image_cache[src].is_none() {
            let img = doc.get("images", src)?;
            let bytes: Vec<u8> = if let Some(bv) = img.get("bufferView").and_then(Value::as_u64) {
                doc.buffer_view(bv as usize)?.0.into_owned()
            } else if let Some(uri) = img.get("uri").and_then(Value::as_str) {
                load_uri(path, base_dir, uri)?
            } else {
                return Err(invalid(
                    path,
                    format!("images[{src}] has neither bufferView nor uri"),
                ));
            };
            let decoded = image::load_from_memory(&bytes).map_err(|e| {
                fmt_err(
                    path,
                    format!("images[{src}] does not decode as PNG or JPEG: {e}"),
                )
            })?;
            image_cache[src] = Some(Arc::new(decoded.to_rgba8()));
        }
        let sampler = tex
            .get("sampler")
            .and_then(Value::as_u64)
            .and_then(|s| arr(&doc.json, "samplers").get(s as usize));
        scene.textures.push(Texture {
            image: image_cache[src].clone().unwrap(),
            wrap_u: wrap(sampler.and_then(|s| s.get("wrapS")).and_then(Value::as_u64)),
            wrap_v: wrap(sampler.and_then(|s| s.get("wrapT")).and_then(Value::as_u64)),
        });
        texture_slot.push(Some(scene.textures.len() - 1));
    }
    let mut infos = Vec::new();
    for (mi, m) in arr(&doc.json, "materials").iter().enumerate() {
        let pbr = m.get("pbrMetallicRoughness");
        let base_color = pbr
            .and_then(|p| p.get("baseColorFactor"))
            .and_then(Value::as_array)
            .filter(|a| a.len() == 4)
            .map(|a| {
                let v: Vec<f32> = a.iter().map(|x| x.as_f64().unwrap_or(1.0) as f32).collect();
                [v[0], v[1], v[2], v[3]]
            })
            .unwrap_or([1.0; 4]);
        let tex_info = pbr.and_then(|p| p.get("baseColorTexture"));
        let base_color_texture = match tex_info
            .and_then(|t| t.get("index"))
            .and_then(Value::as_u64)
        {
            Some(i) => match texture_slot.get(i as usize) {
                Some(slot) => *slot,
                None => {
                    return Err(invalid(
                        path,
                        format!("materials[{mi}] uses textures[{i}], which does not exist"),
                    ))
                }
            },
            None => None,
        };
        let (uv_transform, tex_coord) = tex_info
            .map(texture_transform)
            .unwrap_or((Matrix3::identity(), 0));
        let cutoff = m.get("alphaCutoff").and_then(Value::as_f64).unwrap_or(0.5) as f32;
        let alpha_mode = match m.get("alphaMode").and_then(Value::as_str) {
            Some("MASK") => AlphaMode::Mask(cutoff),
            Some("BLEND") => AlphaMode::Blend,
            _ => AlphaMode::Opaque,
        };
        scene.materials.push(Material {
            name: m
                .get("name")
                .and_then(Value::as_str)
                .unwrap_or("")
                .to_string(),
            base_color,
            base_color_texture,
            alpha_mode,
            double_sided: m
                .get("doubleSided")
                .and_then(Value::as_bool)
                .unwrap_or(false),
            unlit: m.pointer("/extensions/KHR_materials_unlit").is_some(),
        });
        infos.push(MaterialInfo {
            uv_transform,
            tex_coord,
        });
    }

    // node tree: roots of the default scene (or every parentless node)
    let nodes = arr(&doc.json, "nodes");
    let mut parent: Vec<Option<usize>> = vec![None; nodes.len()];
    for (i, n) in nodes.iter().enumerate() {
        for c in arr(n, "children").iter().filter_map(Value::as_u64) {
            let c = c as usize;
            if c >= nodes.len() || parent[c].is_some() || c == i {
                return Err(invalid(
                    path,
                    format!("nodes[{i}] has a bad or shared child {c}"),
                ));
            }
            parent[c] = Some(i);
        }
    }
    let scene_index = doc.json.get("scene").and_then(Value::as_u64).unwrap_or(0) as usize;
    let roots: Vec<usize> = match arr(&doc.json, "scenes").get(scene_index) {
        Some(s) => arr(s, "nodes")
            .iter()
            .filter_map(Value::as_u64)
            .map(|v| v as usize)
            .collect(),
        None => (0..nodes.len()).filter(|&i| parent[i].is_none()).collect(),
    };
    let scale = if options.scale > 0.0 {
        options.scale
    } else {
        1.0
    };
    let mut world_from_file = Matrix4::new_scaling(scale);
    if options.up_axis == UpAxis::Z {
        // +Z up → +Y up: (x, y, z) ↦ (x, z, -y)
        world_from_file = Matrix4::new(
            1.0, 0.0, 0.0, 0.0, //
            0.0, 0.0, 1.0, 0.0, //
            0.0, -1.0, 0.0, 0.0, //
            0.0, 0.0, 0.0, 1.0,
        ) * world_from_file;
    }
    let mut node_slot: Vec<Option<usize>> = vec![None; nodes.len()];
    let mut stack: Vec<(usize, Option<usize>, Matrix4<f32>)> = roots
        .iter()
        .rev()
        .map(|&r| (r, None, world_from_file))
        .collect();
    let mut visited = vec![false; nodes.len()];
    while let Some((ni, parent_slot, parent_m)) = stack.pop() {
        let node = nodes.get(ni).ok_or_else(|| {
            invalid(
                path,
                format!("scene refers to nodes[{ni}], which does not exist"),
            )
        })?;
        if visited[ni] {
            return Err(invalid(
                path,
                format!("nodes[{ni}] is reachable twice (a cycle in the node tree)"),
            ));
        }
        visited[ni] = true;
        let world = parent_m * local_transform(node);
        scene.nodes.push(SceneNode {
            name: node
                .get("name")
                .and_then(Value::as_str)
                .unwrap_or("")
                .to_string(),
            parent: parent_slot,
            world_from_node: world,
        });
        let slot = scene.nodes.len() - 1;
        node_slot[ni] = Some(slot);
        if let Some(mesh) = node.get("mesh").and_then(Value::as_u64) {
            load_mesh(doc, mesh as usize, slot, &world, &infos, &mut scene)?;
        }
        for c in arr(node, "children").iter().rev().filter_map(Value::as_u64) {
            stack.push((c as usize, Some(slot), world));
        }
    }
    if scene.primitives.iter().all(|p| p.indices.is_empty()) {
        return Err(SceneError::Empty {
            path: path.to_path_buf(),
        });
    }
    Ok(scene)
}

fn load_mesh(
    doc: &Doc,
    mesh_index: usize,
    node_slot: usize,
    world: &Matrix4<f32>,
    infos: &[MaterialInfo],
    scene: &mut Scene,
) -> Result<(), SceneError> {
    let path = doc.path;
    let mesh = doc.get("meshes", mesh_index)?;
    let normal_m = world.fixed_view::<3, 3>(0, 0).into_owned();
    let normal_m = normal_m
        .try_inverse()
        .map(|m| m.transpose())
        .unwrap_or(normal_m);
    let flips = world.fixed_view::<3, 3>(0, 0).determinant() < 0.0;
    for (pi, prim) in arr(mesh, "primitives").iter().enumerate() {
        if prim
            .pointer("/extensions/KHR_draco_mesh_compression")
            .is_some()
        {
            return Err(SceneError::UnsupportedExtension {
                path: path.to_path_buf(),
                extension: "KHR_draco_mesh_compression".into(),
                hint: ": decompress it first (e.g. with gltf-transform)".into(),
            });
        }
        let mode = prim.get("mode").and_then(Value::as_u64).unwrap_or(4);
        if !(4..=6).contains(&mode) {
            continue; // points and lines have no surface to see or collide with
        }
        let attrs = prim.get("attributes").ok_or_else(|| {
            invalid(
                path,
                format!("meshes[{mesh_index}].primitives[{pi}] has no attributes"),
            )
        })?;
        let attr = |k: &str| attrs.get(k).and_then(Value::as_u64).map(|v| v as usize);
        let pos_acc = attr("POSITION").ok_or_else(|| {
            invalid(
                path,
                format!("meshes[{mesh_index}].primitives[{pi}] has no POSITION"),
            )
        })?;
        let (pos, nc) = doc.read_accessor(pos_acc)?;
        if nc != 3 {
            return Err(invalid(path, "POSITION is not VEC3"));
        }
        let n_verts = pos.len() / 3;
        let positions: Vec<Point3<f32>> = pos
            .chunks_exact(3)
            .map(|p| world.transform_point(&Point3::new(p[0], p[1], p[2])))
            .collect();
        let mut indices = match prim.get("indices").and_then(Value::as_u64) {
            Some(i) => doc.read_indices(i as usize)?,
            None => (0..n_verts as u32).collect(),
        };
        if let Some(bad) = indices.iter().find(|&&i| i as usize >= n_verts) {
            return Err(invalid(
                path,
                format!("meshes[{mesh_index}].primitives[{pi}] has index {bad} but only {n_verts} vertices"),
            ));
        }
        indices = match mode {
            5 => strip_to_list(&indices),
            6 => fan_to_list(&indices),
            _ => {
                indices.truncate(indices.len() / 3 * 3);
                indices
            }
        };
        if flips {
            for t in indices.chunks_exact_mut(3) {
                t.swap(1, 2);
            }
        }
        let material = prim
            .get("material")
            .and_then(Value::as_u64)
            .map(|m| m as usize);
        if let Some(m) = material {
            if m >= scene.materials.len() {
                return Err(invalid(
                    path,
                    format!("a primitive uses materials[{m}], which does not exist"),
                ));
            }
        }
        let normals = match attr("NORMAL") {
            Some(a) => {
                let (n, _) = doc.read_accessor(a)?;
                n.chunks_exact(3)
                    .map(|v| {
                        let w = normal_m * Vector3::new(v[0], v[1], v[2]);
                        w.try_normalize(1e-12).unwrap_or(Vector3::y())
                    })
                    .collect::<Vec<_>>()
            }
            None => Vec::new(),
        };
        let normals = if normals.len() == n_verts {
            normals
        } else {
            compute_normals(&positions, &indices)
        };
        let info = material.and_then(|m| infos.get(m));
        let tex_coord = info.map(|i| i.tex_coord).unwrap_or(0);
        let uvs = match attr(&format!("TEXCOORD_{tex_coord}")) {
            Some(a) => {
                let (t, _) = doc.read_accessor(a)?;
                let m = info
                    .map(|i| i.uv_transform)
                    .unwrap_or_else(Matrix3::identity);
                Some(
                    t.chunks_exact(2)
                        .map(|uv| {
                            let v = m * Vector3::new(uv[0], uv[1], 1.0);
                            [v.x, v.y]
                        })
                        .collect::<Vec<_>>(),
                )
            }
            None => None,
        }
        .filter(|u| u.len() == n_verts);
        let colors = match attr("COLOR_0") {
            Some(a) => {
                let (c, nc) = doc.read_accessor(a)?;
                Some(
                    c.chunks_exact(nc)
                        .map(|c| [c[0], c[1], c[2], if nc == 4 { c[3] } else { 1.0 }])
                        .collect::<Vec<_>>(),
                )
            }
            None => None,
        }
        .filter(|c| c.len() == n_verts);
        scene.primitives.push(Primitive {
            positions,
            normals,
            uvs,
            colors,
            indices,
            material,
            node: node_slot,
        });
    }
    Ok(())
}

fn strip_to_list(s: &[u32]) -> Vec<u32> {
    let mut out = Vec::new();
    for i in 2..s.len() {
        if i % 2 == 0 {
            out.extend_from_slice(&[s[i - 2], s[i - 1], s[i]]);
        } else {
            out.extend_from_slice(&[s[i - 1], s[i - 2], s[i]]);
        }
    }
    out
}

fn fan_to_list(s: &[u32]) -> Vec<u32> {
    let mut out = Vec::new();
    for i in 2..s.len() {
        out.extend_from_slice(&[s[0], s[i - 1], s[i]]);
    }
    out
}

/// Area-weighted vertex normals for geometry that has none.
pub(crate) fn compute_normals(positions: &[Point3<f32>], indices: &[u32]) -> Vec<Vector3<f32>> {
    let mut n = vec![Vector3::zeros(); positions.len()];
    for t in indices.chunks_exact(3) {
        let (a, b, c) = (
            positions[t[0] as usize],
            positions[t[1] as usize],
            positions[t[2] as usize],
        );
        let f = (b - a).cross(&(c - a));
        for &i in t {
            n[i as usize] += f;
        }
    }
    n.into_iter()
        .map(|v| v.try_normalize(1e-20).unwrap_or(Vector3::y()))
        .collect()
}
