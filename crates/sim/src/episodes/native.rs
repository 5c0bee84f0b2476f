//! The project's episode-set JSON:
//!
//! ```json
//! {"format": "panonav-episodes", "version": 2, "name": "houses-5x10",
//!  "episodes": [{"episode_id": "house_00:0", "scene": "scenes/house_00.glb",
//!                "start_position": [1.2, 0.0, 3.4], "start_rotation": [0, 0.38, 0, 0.92],
//!                "object_category": "sofa",
//!                "goals": [{"object_id": "3", "bbox": {"min": [..], "max": [..]},
//!                           "view_points": [[..], ..]}],
//!                "geodesic_distance": 6.1, "tags": ["house_00"]}]}
//! ```
//!
//! Relative scene paths are relative to the file's folder.

use super::io::{read_json, relative_to};
use super::{EpisodeSet, EpisodeSetError, EpisodeSpec};
use std::path::Path;

/// The `format` value that marks a native set.
pub const FORMAT: &str = "panonav-episodes";
/// The version this code writes. Version 2's view points are Habitat's (line of sight, same
/// storey) and its `geodesic_distance` measures to them; version 1 (read too) stored every
/// navigable cell within 1.0 m of the box, walls or not.
pub const VERSION: u64 = 2;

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
    let file: File = serde_json::from_value(value).map_err(|source| EpisodeSetError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    if !(1..=VERSION).contains(&file.version) {
        return Err(invalid(format!(
            "version {} is not supported (this build reads versions 1 to {VERSION})",
            file.version
        )));
    }
    let mut episodes = file.episodes;
    let mut warnings = Vec::new();
    if file.version == 1 {
        // version 1's view points leak through walls: recompute them from the boxes
        let mut dropped = 0;
        for e in &mut episodes {
            let mut changed = false;
            for g in e.goals.iter_mut().filter(|g| g.bbox.is_some()) {
                changed |= !g.view_points.is_empty();
                g.view_points.clear();
            }
            if changed {
                e.geodesic_distance = None;
                dropped += 1;
            }
        }
        if dropped > 0 {
            warnings.push(format!(
                "{}: a version-1 set, whose view points were every navigable cell within 1.0 m \
                 of a goal's box (through walls too): the view points of {dropped} episodes are \
                 recomputed (line of sight, same storey) and their stored geodesic distances \
                 ignored (SPL uses the computed ones). Regenerate the set to store them",
                path.display()
            ));
        }
    }
    let base = path.parent().unwrap_or(Path::new("."));
    let mut seen = std::collections::HashSet::new();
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
        warnings,
    })
}

/// Reads a native set.
pub fn load(path: &Path) -> Result<EpisodeSet, EpisodeSetError> {
    from_value(path, read_json(path)?)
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
        source: e.into(),
    })?;
    std::fs::write(path, text).map_err(|e| EpisodeSetError::Write {
        path: path.to_path_buf(),
        source: e.into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_version_1_set_reads_with_its_view_points_recomputed_and_says_so() {
        let v1 = serde_json::json!({
            "format": FORMAT, "version": 1,
            "episodes": [{
                "episode_id": "e1", "scene": "s.glb", "start_position": [0.0, 0.0, 0.0],
                "start_rotation": [0.0, 0.0, 0.0, 1.0], "object_category": "tv",
                "goals": [{"bbox": {"min": [1.0, 0.0, 1.0], "max": [2.0, 1.0, 2.0]},
                           "view_points": [[3.5, 0.0, 1.5]]}],
                "geodesic_distance": 4.0}]});
        let set = from_value(Path::new("/sets/old.json"), v1).unwrap();
        let e = &set.episodes[0];
        assert!(e.goals[0].view_points.is_empty());
        assert_eq!(e.geodesic_distance, None);
        assert_eq!(set.warnings.len(), 1);
        assert!(
            set.warnings[0].contains("recomputed"),
            "{}",
            set.warnings[0]
        );
        // a version this build does not know is refused, naming the versions it reads
        let v9 = serde_json::json!({"format": FORMAT, "version": 9, "episodes": []});
        let e = from_value(Path::new("x.json"), v9).unwrap_err().to_string();
        assert!(e.contains("versions 1 to 2"), "{e}");
    }
}
