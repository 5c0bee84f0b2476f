//! Errors of the simulator crate. Each message says what went wrong and what to do about it.

use std::path::PathBuf;

/// An underlying error of any kind, kept as a cause (`#[source]`).
pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// An error's message followed by each of its causes, outermost first (`message: cause: cause`),
/// as rerun's `re_error::format` prints a chain: what the CLI prints after `error:`, the wheel
/// raises and a failed episode's record keeps. Each message says what went wrong at its own
/// level and does not repeat its source, so each cause appears once.
pub fn format_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut out = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        out.push_str(": ");
        out.push_str(&c.to_string());
        cause = c.source();
    }
    out
}

/// A text value (a flag's, a config field's, a record's) that does not read as what it
/// should: the sentence names what was given and what is accepted.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct InvalidValue(pub String);

impl From<String> for InvalidValue {
    fn from(s: String) -> Self {
        InvalidValue(s)
    }
}

/// Loading or interpreting a scene failed.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read scene file {path} (check that the path exists and is readable)")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is not a valid glTF/GLB file: {detail}. Re-export it from your modelling tool or check it with a glTF validator")]
    Format { path: PathBuf, detail: String },
    #[error(
        "{path} requires the glTF extension {extension}, which panonav does not support{hint}"
    )]
    UnsupportedExtension {
        path: PathBuf,
        extension: String,
        hint: String,
    },
    #[error("{path}: {detail}")]
    Invalid { path: PathBuf, detail: String },
    #[error("{path}: {image} does not decode")]
    Texture {
        path: PathBuf,
        /// Which image, and as what it was read (`images[2] (KTX2)`).
        image: String,
        #[source]
        source: BoxError,
    },
    #[error("the scene has no triangles to walk on or collide with ({path}); is it an empty or point/line-only file?")]
    Empty { path: PathBuf },
    #[error("unknown target '{target}'. This scene has: {available}. Pick one of these, or add the object with a scene.objects.json sidecar")]
    UnknownTarget { target: String, available: String },
    #[error("objects sidecar {path}: {detail}")]
    Sidecar { path: PathBuf, detail: String },
    #[error("cannot read the objects sidecar {path}")]
    SidecarRead {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("objects sidecar {path} is not valid (expected {{\"objects\": [{{\"category\": .., \"node\" or \"box\": .., \"room\"?: ..}}], \"rooms\": [..]}})")]
    SidecarJson {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error("cannot write {path}")]
    Write {
        path: PathBuf,
        #[source]
        source: BoxError,
    },
    #[error("cannot write {path}: encoding a texture as {format} failed")]
    EncodeTexture {
        path: PathBuf,
        format: &'static str,
        #[source]
        source: BoxError,
    },
    #[error("cannot write {path}")]
    WriteFile {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("the scene dataset config that covers {scene} cannot be used (fix the config or load the scene with it ignored)")]
    DatasetConfig {
        scene: PathBuf,
        #[source]
        source: ConfigError,
    },
    #[error("the semantic annotation of {scene} cannot be used (use the <hash>.semantic.txt of HM3D-Semantics v0.2)")]
    Semantics {
        scene: PathBuf,
        #[source]
        source: crate::scene::hm3d::DescriptorError,
    },
}

/// Reading an embodiment (robot description) failed.
#[derive(Debug, thiserror::Error)]
pub enum EmbodimentError {
    #[error(
        "cannot read URDF {path} (check that the file is a valid URDF (XML) robot description)"
    )]
    Urdf {
        path: PathBuf,
        #[source]
        source: BoxError,
    },
    #[error("URDF {path}: {detail}")]
    Invalid { path: PathBuf, detail: String },
}

/// Motion, navigability or episode setup failed.
#[derive(Debug, thiserror::Error)]
pub enum NavError {
    #[error("the start position ({x:.2}, {y:.2}, {z:.2}) is not on a navigable floor cell: it is inside geometry, off the floor, or too close to a wall for an agent of radius {radius:.2} m. Pick another start (see `panonav scene info` for the bounds)")]
    StartNotNavigable { x: f32, y: f32, z: f32, radius: f32 },
    #[error("no '{target}' has a view point (a navigable place within {radius:.1} m of it, on its storey, from which it is in line of sight): nothing to reach. Check that the object stands on this floor and is not walled in")]
    NoViewPoints { target: String, radius: f32 },
    #[error("none of the {view_points} view points of '{target}' can be reached from this start (they lie in another part of the navigable floor): the target is unreachable")]
    Unreachable { target: String, view_points: usize },
    #[error("no navigable start could be sampled: {0}")]
    Sampling(String),
    #[error("the scene spans {x:.1} m x {z:.1} m horizontally and {detail}: a navigable grid over it needs {cells:.0} cells, more than the limit ({max_extent} m a side, {max_cells} cells). If the scene really is this large, pass --max-extent {needed:.0} (or a coarser --cell); otherwise remove the stray geometry", needed = x.max(*z).ceil())]
    ExtentTooLarge {
        x: f32,
        z: f32,
        detail: String,
        max_extent: f32,
        cells: f64,
        max_cells: usize,
    },
    #[error("{0}")]
    NoFloor(String),
    #[error("the navigable-grid cell size {size} m is not usable: give a finite size from {min} to {max} m ({default} is the default)")]
    BadCellSize {
        size: f32,
        min: f32,
        max: f32,
        default: f32,
    },
}

/// Why a scene dataset config (HM3D's `*.scene_dataset_config.json`) could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read the scene dataset config {path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("scene dataset config {path} is not valid JSON")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error("scene dataset config {path}: {detail}")]
    Invalid { path: PathBuf, detail: String },
}
