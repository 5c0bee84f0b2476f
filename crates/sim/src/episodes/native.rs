//! The project's episode-set JSON:
//!
//! ```json
//! {"format": "panonav-episodes", "version": 1, "name": "houses-5x10",
//!  "episodes": [{"episode_id": "house_00:0", "scene": "scenes/house_00.glb",
//!                "start_position": [1.2, 0.0, 3.4], "start_rotation": [0, 0.38, 0, 0.92],
//!                "object_category": "sofa",
//!                "goals": [{"object_id": "3", "bbox": {"min": [..], "max": [..]},
//!                           "view_points": [[..], ..]}],
//!                "geodesic_distance": 6.1, "tags": ["house_00"]}]}
//! ```
//!
//! Relative scene paths are relative to the file's folder.

use super::{EpisodeSet, EpisodeSetError, EpisodeSpec};
use std::path::{Path, PathBuf};

/// The `format` value that marks a native set.
pub const FORMAT: &str = "panonav-episodes";
/// The version this code writes and reads.
pub const VERSION: u64 = 1;

#[derive(serde::Serialize, serde::Deserialize)]
struct File {
    format: String,
    version: u64,
    #[serde(default)]
    name: String,
    episodes: Vec<EpisodeSpec>,
}

/// A native set from its parsed JSON; relative scene paths become relative to `path`'s folder.
pub fn from_value(path: &Path, value: serde_json::Value) -> Result<EpisodeSet, EpisodeSetError> {
    let invalid = |detail: String| EpisodeSetError::Invalid {
        path: path.to_path_buf(),
        detail,
    };
    let file: File = serde_json::from_value(value).map_err(|e| invalid(e.to_string()))?;
    if file.version != VERSION {
        return Err(invalid(format!(
            "version {} is not supported (this build reads version {VERSION})",
            file.version
        )));
    }
    let base = path.parent().unwrap_or(Path::new("."));
    let mut seen = std::collections::HashSet::new();
    let mut episodes = file.episodes;
    for e in &mut episodes {
        if !seen.insert(e.episode_id.clone()) {
            return Err(invalid(format!(
                "episode id '{}' appears twice; ids must be unique",
                e.episode_id
            )));
        }
        if e.scene.is_relative() {
            e.scene = base.join(&e.scene);
        }
    }
    Ok(EpisodeSet {
        name: file.name,
        format: super::SetFormat::Native,
        episodes,
    })
}

/// Reads a native set.
pub fn load(path: &Path) -> Result<EpisodeSet, EpisodeSetError> {
    from_value(path, super::habitat::read_json(path)?)
}

/// Writes `set` to `path`, with scene paths relative to its folder where they lie below it.
pub fn save(set: &EpisodeSet, path: &Path) -> Result<(), EpisodeSetError> {
    let base = path.parent().unwrap_or(Path::new("."));
    let episodes = set
        .episodes
        .iter()
        .map(|e| {
            let mut e = e.clone();
            e.scene = relative_to(&e.scene, base);
            e
        })
        .collect();
    let file = File {
        format: FORMAT.into(),
        version: VERSION,
        name: set.name.clone(),
        episodes,
    };
    let text = serde_json::to_string_pretty(&file).map_err(|e| EpisodeSetError::Write {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })?;
    std::fs::write(path, text).map_err(|e| EpisodeSetError::Write {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })
}

/// `p` relative to `base` when it lies below it.
pub(crate) fn relative_to(p: &Path, base: &Path) -> PathBuf {
    p.strip_prefix(base)
        .map(Path::to_path_buf)
        .unwrap_or_else(|_| p.to_path_buf())
}
