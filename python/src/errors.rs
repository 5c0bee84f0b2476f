//! Rust errors as Python exceptions: bad input (unknown target, bad start, bad option) is a
//! `ValueError`, an unreadable file an `OSError`, a broken scene a `panonav.SceneError` (a
//! `RuntimeError`), rendering and log failures `RuntimeError`/`OSError`. Messages are the
//! Rust ones, which say what went wrong and what to do.

use panonav_agent::job::JobError;
use panonav_agent::mcap_log::LogError;
use panonav_agent::AgentError;
use panonav_sim::{
    NavError, NavMeshError, RenderError as SimRenderError, SceneError as SimSceneError,
};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

pyo3::create_exception!(
    panonav,
    SceneError,
    PyRuntimeError,
    "A scene file could not be used: not glTF, unsupported extension, no triangles, bad sidecar."
);
pyo3::create_exception!(
    panonav,
    RenderError,
    PyRuntimeError,
    "The headless renderer failed (no GPU or software rasteriser, or a device error)."
);

/// A scene error as the matching Python exception.
pub fn scene_err(e: SimSceneError) -> PyErr {
    match &e {
        SimSceneError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(format_chain(&e))
        }
        SimSceneError::Io { .. }
        | SimSceneError::Write { .. }
        | SimSceneError::WriteFile { .. }
        | SimSceneError::EncodeTexture { .. } => PyOSError::new_err(format_chain(&e)),
        SimSceneError::UnknownTarget { .. } => PyValueError::new_err(format_chain(&e)),
        _ => SceneError::new_err(format_chain(&e)),
    }
}

/// Start, sampling and reachability errors are the caller's input: `ValueError`.
pub fn nav_err(e: NavError) -> PyErr {
    PyValueError::new_err(format_chain(&e))
}

pub fn render_err(e: SimRenderError) -> PyErr {
    RenderError::new_err(format_chain(&e))
}

pub fn log_err(e: LogError) -> PyErr {
    match e {
        LogError::Create { .. } | LogError::Read { .. } => PyOSError::new_err(format_chain(&e)),
        _ => PyRuntimeError::new_err(format_chain(&e)),
    }
}

pub fn agent_err(e: AgentError) -> PyErr {
    match e {
        AgentError::Log(l) => log_err(l),
        AgentError::Render(_) => RenderError::new_err(format_chain(&e)),
        AgentError::Config(_)
        | AgentError::Option(_)
        | AgentError::Prompts(_)
        | AgentError::Client(_)
        | AgentError::Memory(_) => PyValueError::new_err(format_chain(&e)),
    }
}

/// An episode job's error as the exception of its cause.
pub fn job_err(e: JobError) -> PyErr {
    match e {
        JobError::Scene(s) => scene_err(s),
        JobError::Nav(n) => nav_err(n),
        JobError::Agent(a) => agent_err(a),
        JobError::Log(l) => log_err(l),
        JobError::NavMesh(m) => navmesh_err(m),
    }
}

/// An unreadable navmesh is an `OSError` (`FileNotFoundError` when missing), a malformed one a
/// `panonav.SceneError`.
pub fn navmesh_err(e: NavMeshError) -> PyErr {
    match &e {
        NavMeshError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(format_chain(&e))
        }
        NavMeshError::Io { .. } => PyOSError::new_err(format_chain(&e)),
        _ => SceneError::new_err(format_chain(&e)),
    }
}

pub use panonav_sim::format_chain;

/// A `ValueError` with `m`'s message: a sentence, or a leaf error (a refused value).
pub fn value_err(m: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(m.to_string())
}
