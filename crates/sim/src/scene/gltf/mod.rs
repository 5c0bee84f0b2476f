//! A glTF 2.0 / GLB reader written for real-world files, and safe on hostile ones.
//!
//! Reads the JSON directly so that it can honour what common exporters emit and stricter
//! readers refuse: `KHR_mesh_quantization` (integer and normalised attributes),
//! `EXT_meshopt_compression` (decoded with meshoptimizer, including its filters),
//! `KHR_texture_transform`, `KHR_materials_unlit`, Basis Universal textures
//! (`KHR_texture_basisu` KTX2 and habitat-sim's `GOOGLE_texture_basis` `.basis` images, decoded
//! in [`crate::scene::basisu`]), sparse accessors, non-indexed geometry,
//! triangle strips and fans, nested nodes with matrices or TRS. Any other extension listed in
//! `extensionsRequired` is an error that names it.
//!
//! Scene files come from strangers, so every count, offset, stride and length read from a file
//! is checked with checked arithmetic against the bytes it indexes before anything is allocated
//! or handed to meshoptimizer ([`meshopt`] validates what its C++ asserts), declared sizes are
//! bounded by the input's real size ([`LoadLimits`]), external files are confined to the
//! scene's folder ([`uri`]), and non-finite vertices are dropped with a warning.
//!
//! The stages, one file each: [`container`] (GLB chunks), [`uri`] (data: and external
//! buffers/images), [`views`] (buffer views, meshopt), [`accessor`] (typed, bounds-checked
//! accessors), [`build`] (textures, materials, the node tree), [`mesh`] (primitives).

mod accessor;
mod build;
mod container;
mod mesh;
mod meshopt;
mod uri;
mod views;

use super::frame::UpAxis;
use super::Scene;
use crate::SceneError;
use serde_json::Value;
use std::path::Path;

/// Extensions this reader implements (a file may require any of these).
pub const SUPPORTED_EXTENSIONS: &[&str] = &[
    "KHR_mesh_quantization",
    "EXT_meshopt_compression",
    "KHR_meshopt_compression",
    "KHR_materials_unlit",
    "KHR_texture_transform",
    "KHR_texture_basisu",
    "GOOGLE_texture_basis",
];

/// Resource bounds of one load. The defaults admit any well-formed scene that fits in memory;
/// they exist so that a small crafted file cannot ask for gigabytes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadLimits {
    /// Largest scene file, external buffer or external image read (bytes).
    pub max_file_bytes: u64,
    /// Bytes that decoding may produce beyond the input (meshopt output, accessors without a
    /// buffer view), as a multiple of the input's real size. meshoptimizer's densest encoding
    /// is about 1 control byte per 1024 decoded bytes, so 1024 admits every valid file.
    pub max_expansion: u64,
    /// The expansion budget is at least this many bytes (small files with sparse accessors).
    pub min_decoded_bytes: u64,
    /// Largest texture side (pixels) decoded.
    pub max_texture_side: u32,
}

impl Default for LoadLimits {
    fn default() -> Self {
        Self {
            max_file_bytes: 8 << 30,
            max_expansion: 1024,
            min_decoded_bytes: 64 << 20,
            max_texture_side: 16384,
        }
    }
}

/// Options for [`load_scene`].
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    pub up_axis: UpAxis,
    /// Uniform scale applied to the whole scene (e.g. 0.01 for centimetre files); 0 means 1.
    pub scale: f32,
    /// Do not look for a `scene.objects.json` sidecar.
    pub ignore_sidecar: bool,
    /// Do not look for a Habitat scene dataset config above the file (its frame and semantic
    /// annotation).
    pub ignore_dataset_config: bool,
    pub limits: LoadLimits,
}

/// Loads a `.glb` or `.gltf` file with its objects: from the HM3D semantic annotation that a
/// Habitat scene dataset config above the file names (the config's frame applies too, unless
/// `options.up_axis` already says Z), else from the `NAME.objects.json` sidecar, else from node
/// names.
pub fn load_scene(path: &Path, options: &LoadOptions) -> Result<Scene, SceneError> {
    let config_err = |e: crate::scene::hm3d::ConfigError| SceneError::DatasetConfig {
        scene: path.to_path_buf(),
        source: e,
    };
    let stage = if options.ignore_dataset_config {
        None
    } else {
        crate::scene::hm3d::find_stage_config(path).map_err(config_err)?
    };
    let mut options = options.clone();
    if let Some(s) = &stage {
        if options.up_axis == UpAxis::Y {
            options.up_axis = s.up_axis;
        }
    }
    let mut scene = load_geometry(path, &options)?;
    let sidecar = super::objects::sidecar_path(path);
    let semantic = stage
        .as_ref()
        .and_then(|s| Some((s, s.semantic_descriptor.clone()?, s.semantic_asset.clone()?)));
    match semantic {
        Some((stage, descriptor, mesh)) if options.ignore_sidecar || !sidecar.exists() => {
            if descriptor.is_file() && mesh.is_file() {
                annotate_hm3d(&mut scene, stage, &descriptor, &mesh, &options)?;
                return Ok(scene);
            }
            scene.warnings.push(format!(
                "{} names the semantic annotation {} and {}, which are not both there: objects \
                 come from node names instead (put HM3D-Semantics' files beside the scene)",
                stage.config.display(),
                descriptor.display(),
                mesh.display()
            ));
        }
        _ => {}
    }
    if stage.is_none() && options.up_axis == UpAxis::Y && is_basis_glb(path) {
        scene.warnings.push(format!(
            "{} looks like an HM3D .basis.glb but no scene dataset config above it covers it: it \
             is read Y-up; HM3D's are Z-up (pass --z-up, or keep \
             hm3d_annotated_basis.scene_dataset_config.json at the dataset's root)",
            path.display()
        ));
    }
    super::objects::detect_objects(&mut scene, path, options.ignore_sidecar)?;
    Ok(scene)
}

fn is_basis_glb(path: &Path) -> bool {
    path.file_name()
        .is_some_and(|n| n.to_string_lossy().ends_with(".basis.glb"))
}

/// Reads and parses one file (no objects).
fn load_geometry(path: &Path, options: &LoadOptions) -> Result<Scene, SceneError> {
    let bytes =
        uri::read_regular_file(path, options.limits.max_file_bytes).map_err(|e| match e {
            uri::ReadError::Io(source) => SceneError::Io {
                path: path.to_path_buf(),
                source,
            },
            other => invalid(path, other.to_string()),
        })?;
    parse_scene_bytes(path, &bytes, options)
}

/// Objects and rooms from an HM3D semantic mesh and descriptor.
fn annotate_hm3d(
    scene: &mut Scene,
    stage: &crate::scene::hm3d::StageConfig,
    descriptor: &Path,
    mesh: &Path,
    options: &LoadOptions,
) -> Result<(), SceneError> {
    use crate::scene::hm3d;
    let desc = hm3d::read_descriptor(descriptor).map_err(|source| SceneError::Semantics {
        scene: scene.source.clone(),
        source,
    })?;
    let semantic = load_geometry(mesh, options)?;
    let stats = hm3d::annotate::annotate(scene, &semantic, &desc);
    if stats.labelled_render_triangles == 0 {
        scene.warnings.push(format!(
            "no triangle of {} lies on an annotated surface of {} (is it this scene's semantic \
             mesh, in the same frame?): the scene has no objects",
            scene.source.display(),
            mesh.display()
        ));
    }
    let mut raw: Vec<String> = desc
        .annotations
        .iter()
        .map(|a| a.raw_category.clone())
        .collect();
    raw.sort();
    raw.dedup();
    scene.semantics = Some(hm3d::SemanticsInfo {
        config: stage.config.clone(),
        descriptor: descriptor.to_path_buf(),
        semantic_mesh: mesh.to_path_buf(),
        annotated_instances: desc.annotations.len(),
        raw_categories: raw,
        stats,
    });
    Ok(())
}

/// Parses glTF/GLB bytes as if read from `path` (external files resolve against its folder);
/// no sidecar is read. The loader's whole pipeline without the file read: what the fuzz
/// harness drives.
pub fn parse_scene_bytes(
    path: &Path,
    bytes: &[u8],
    options: &LoadOptions,
) -> Result<Scene, SceneError> {
    // stage 1: container
    let (json_bytes, bin) = if bytes.starts_with(b"glTF") {
        container::split_glb(bytes).map_err(|d| fmt_err(path, d))?
    } else {
        (bytes, None)
    };
    // stage 2: the JSON document and what it requires
    let json: Value = serde_json::from_slice(json_bytes)
        .map_err(|e| fmt_err(path, format!("JSON error: {e}")))?;
    check_header(path, &json)?;
    // stage 3: buffers (GLB BIN chunk, data: URIs, files beside the scene)
    let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut budget = views::Budget::new(bytes.len() as u64, &options.limits);
    let buffers = views::load_buffers(path, &base_dir, &json, bin, &options.limits, &mut budget)?;
    let doc = views::Doc {
        path,
        json: &json,
        buffers,
        output: std::cell::RefCell::new(budget.clone()),
        budget: std::cell::RefCell::new(budget),
        decoded: Default::default(),
    };
    // stage 4: textures, materials, nodes and meshes
    build::build_scene(&doc, &base_dir, options)
}

/// `asset.version` 2.x and only supported required extensions.
fn check_header(path: &Path, json: &Value) -> Result<(), SceneError> {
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
    for ext in arr(json, "extensionsRequired")
        .iter()
        .filter_map(Value::as_str)
    {
        if !SUPPORTED_EXTENSIONS.contains(&ext) {
            let hint = match ext {
                "KHR_draco_mesh_compression" => {
                    ": decompress it first, e.g. `gltf-transform copy in.glb out.glb` (gltf-transform writes uncompressed by default) or `gltf-transform meshopt in.glb out.glb` (meshopt is supported)".to_string()
                }
                "EXT_texture_webp" | "EXT_texture_avif" => {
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
    Ok(())
}

pub(super) fn arr<'v>(v: &'v Value, key: &str) -> &'v [Value] {
    v.get(key)
        .and_then(Value::as_array)
        .map(Vec::as_slice)
        .unwrap_or(&[])
}

/// An index field (`"mesh": 3`): `None` when absent, an error when present but not a valid
/// non-negative integer that fits `usize`.
pub(super) fn index_field(
    path: &Path,
    v: &Value,
    key: &str,
    what: &str,
) -> Result<Option<usize>, SceneError> {
    match v.get(key) {
        None => Ok(None),
        Some(x) => x
            .as_u64()
            .and_then(|u| usize::try_from(u).ok())
            .map(Some)
            .ok_or_else(|| invalid(path, format!("{what}.{key} is {x}, not a valid index"))),
    }
}

/// A non-negative integer field with a default.
pub(super) fn uint_field(
    path: &Path,
    v: &Value,
    key: &str,
    default: u64,
    what: &str,
) -> Result<u64, SceneError> {
    match v.get(key) {
        None => Ok(default),
        Some(x) => x.as_u64().ok_or_else(|| {
            invalid(
                path,
                format!("{what}.{key} is {x}, not a non-negative integer"),
            )
        }),
    }
}

pub(super) fn fmt_err(path: &Path, detail: impl Into<String>) -> SceneError {
    SceneError::Format {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}

pub(super) fn invalid(path: &Path, detail: impl Into<String>) -> SceneError {
    SceneError::Invalid {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}
