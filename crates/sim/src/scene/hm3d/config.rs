//! Habitat scene dataset configs (`*.scene_dataset_config.json`): which stage files a config
//! covers, their frame (`up`, `front`) and their semantic asset and descriptor.
//!
//! HM3D ships `hm3d_annotated_basis.scene_dataset_config.json` (and `hm3d_basis...`, without
//! semantics) at the dataset's root, above `<split>/<NNNNN-hash>/<hash>.basis.glb`. Its
//! `stages.paths[".glb"]` (any asset extension is read alike) lists the stage files, relative to the config's folder, with `*`
//! wildcards; `stages.default_attributes` gives `up: [0, 0, 1]`, `front: [0, 1, 0]` (the files
//! are Z-up: file (x, y, z) is Habitat's (x, z, -y)) and `semantic_asset` /
//! `semantic_descriptor_filename` templates in which `%%CONFIG_NAME_AS_ASSET_FILENAME%%` is the
//! stage file's name without folders and extensions, relative to the stage file's folder.
//!
//! A scene file is matched against the configs in its own folder and then in each folder
//! above (up to [`MAX_LEVELS`]); in the nearest folder with a match, a config that names
//! semantics wins, then the first by name.

use crate::scene::frame::UpAxis;
use serde_json::Value;
use std::path::{Component, Path, PathBuf};

/// How many folders above a scene file are searched for configs.
pub const MAX_LEVELS: usize = 4;

/// The template Habitat replaces with the stage's base name.
const NAME_TAG: &str = "%%CONFIG_NAME_AS_ASSET_FILENAME%%";

pub use crate::error::ConfigError;

/// What a config says about one stage file.
#[derive(Debug, Clone, PartialEq)]
pub struct StageConfig {
    /// The config file.
    pub config: PathBuf,
    /// The stage file's frame.
    pub up_axis: UpAxis,
    /// The semantic mesh (`<hash>.semantic.glb`), when the config names one.
    pub semantic_asset: Option<PathBuf>,
    /// The semantic descriptor (`<hash>.semantic.txt`), when the config names one.
    pub semantic_descriptor: Option<PathBuf>,
}

/// `a/b/TEEsavR23oF.basis.glb` → `TEEsavR23oF`.
fn base_name(p: &Path) -> String {
    let name = p
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    name.split('.').next().unwrap_or("").to_string()
}

/// Wildcard match of one path component (`*` any run, `?` one character).
fn component_matches(pattern: &str, name: &str) -> bool {
    let (p, n): (Vec<char>, Vec<char>) = (pattern.chars().collect(), name.chars().collect());
    let (mut pi, mut ni, mut star, mut mark) = (0, 0, None, 0);
    while ni < n.len() {
        if pi < p.len() && (p[pi] == '?' || p[pi] == n[ni]) {
            pi += 1;
            ni += 1;
        } else if pi < p.len() && p[pi] == '*' {
            star = Some(pi);
            pi += 1;
            mark = ni;
        } else if let Some(s) = star {
            pi = s + 1;
            mark += 1;
            ni = mark;
        } else {
            return false;
        }
    }
    p[pi..].iter().all(|&c| c == '*')
}

/// Matches path components with `*`/`?` per component and `**` for any number of them.
fn path_matches(pattern: &[&str], path: &[String]) -> bool {
    match pattern.split_first() {
        None => path.is_empty(),
        Some((&"**", rest)) => (0..=path.len()).any(|k| path_matches(rest, &path[k..])),
        Some((p, rest)) => path
            .split_first()
            .is_some_and(|(n, tail)| component_matches(p, n) && path_matches(rest, tail)),
    }
}

fn components(p: &Path) -> Vec<String> {
    p.components()
        .filter_map(|c| match c {
            Component::Normal(s) => Some(s.to_string_lossy().to_string()),
            _ => None,
        })
        .collect()
}

fn vec3(v: Option<&Value>) -> Option<[f64; 3]> {
    let a = v?.as_array()?;
    if a.len() != 3 {
        return None;
    }
    Some([a[0].as_f64()?, a[1].as_f64()?, a[2].as_f64()?])
}

/// Whether the config's `stages.paths` (`".glb"`, or any other asset extension; `".json"`
/// lists stage configs, not assets) cover `scene` (both canonical).
fn covers(config_dir: &Path, stages: &Value, scene: &Path) -> bool {
    let Some(by_ext) = stages.get("paths").and_then(Value::as_object) else {
        return false;
    };
    let Ok(rel) = scene.strip_prefix(config_dir) else {
        return false;
    };
    let rel = components(rel);
    let entries = by_ext
        .iter()
        .filter(|(ext, _)| ext.as_str() != ".json")
        .filter_map(|(_, v)| v.as_array())
        .flatten()
        .filter_map(Value::as_str);
    entries.into_iter().any(|entry| {
        let entry_path = Path::new(entry);
        let pattern: Vec<String> = if entry_path.is_absolute() {
            match entry_path.strip_prefix(config_dir) {
                Ok(r) => components(r),
                Err(_) => return false,
            }
        } else {
            components(entry_path)
        };
        let pattern: Vec<&str> = pattern.iter().map(String::as_str).collect();
        if path_matches(&pattern, &rel) {
            return true;
        }
        // a folder entry covers the files in it
        let dir = config_dir.join(entry);
        dir.is_dir() && scene.parent() == dir.canonicalize().ok().as_deref()
    })
}

/// Reads the stage attributes `config` gives `scene`, or `None` when it does not cover it.
pub fn stage_config(config: &Path, scene: &Path) -> Result<Option<StageConfig>, ConfigError> {
    let text = std::fs::read_to_string(config).map_err(|source| ConfigError::Io {
        path: config.to_path_buf(),
        source,
    })?;
    let json: Value = serde_json::from_str(&text).map_err(|source| ConfigError::Json {
        path: config.to_path_buf(),
        source,
    })?;
    let invalid = |detail: String| ConfigError::Invalid {
        path: config.to_path_buf(),
        detail,
    };
    let Some(stages) = json.get("stages") else {
        return Ok(None);
    };
    let config_dir = config
        .parent()
        .and_then(|d| d.canonicalize().ok())
        .unwrap_or_default();
    let scene = scene.canonicalize().unwrap_or_else(|_| scene.to_path_buf());
    if !covers(&config_dir, stages, &scene) {
        return Ok(None);
    }
    let attrs = stages.get("default_attributes");
    let get = |k: &str| attrs.and_then(|a| a.get(k));
    let up = vec3(get("up")).unwrap_or([0.0, 1.0, 0.0]);
    let front = vec3(get("front")).unwrap_or([0.0, 0.0, -1.0]);
    let up_axis = match (up, front) {
        ([0.0, 1.0, 0.0], [0.0, 0.0, -1.0]) => UpAxis::Y,
        ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]) => UpAxis::Z,
        _ => {
            return Err(invalid(format!(
                "stages.default_attributes give up {up:?} and front {front:?}; only glTF's frame \
                 (up [0, 1, 0], front [0, 0, -1]) and HM3D's Z-up frame (up [0, 0, 1], front \
                 [0, 1, 0]) are supported"
            )))
        }
    };
    let stage_dir = scene.parent().map(Path::to_path_buf).unwrap_or_default();
    let name = base_name(&scene);
    let asset = |k: &str| -> Result<Option<PathBuf>, ConfigError> {
        match get(k) {
            None | Some(Value::Null) => Ok(None),
            Some(Value::String(s)) if s.is_empty() => Ok(None),
            Some(Value::String(s)) => {
                let p = PathBuf::from(s.replace(NAME_TAG, &name));
                Ok(Some(if p.is_absolute() {
                    p
                } else {
                    stage_dir.join(p)
                }))
            }
            Some(v) => Err(invalid(format!(
                "stages.default_attributes.{k} is {v}, not a file name"
            ))),
        }
    };
    Ok(Some(StageConfig {
        config: config.to_path_buf(),
        up_axis,
        semantic_asset: asset("semantic_asset")?,
        semantic_descriptor: asset("semantic_descriptor_filename")?,
    }))
}

/// The config that covers `scene`, searched in its folder and up to [`MAX_LEVELS`] above.
pub fn find_stage_config(scene: &Path) -> Result<Option<StageConfig>, ConfigError> {
    let Ok(scene) = scene.canonicalize() else {
        return Ok(None);
    };
    let mut dir = scene.parent();
    for _ in 0..=MAX_LEVELS {
        let Some(d) = dir else { break };
        let mut configs: Vec<PathBuf> = std::fs::read_dir(d)
            .map(|rd| {
                rd.filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| {
                        p.is_file()
                            && p.file_name().is_some_and(|n| {
                                n.to_string_lossy().ends_with(".scene_dataset_config.json")
                            })
                    })
                    .collect()
            })
            .unwrap_or_default();
        configs.sort();
        let mut found = Vec::new();
        for c in configs {
            if let Some(s) = stage_config(&c, &scene)? {
                found.push(s);
            }
        }
        if let Some(best) = found
            .iter()
            .position(|s| s.semantic_descriptor.is_some())
            .or(if found.is_empty() { None } else { Some(0) })
        {
            return Ok(Some(found.swap_remove(best)));
        }
        dir = d.parent();
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wildcards_match_per_component_and_double_star_any_depth() {
        let p = |s: &str| s.split('/').map(String::from).collect::<Vec<_>>();
        assert!(path_matches(
            &["val", "*", "*.basis.glb"],
            &p("val/00800-TEE/TEE.basis.glb")
        ));
        assert!(!path_matches(
            &["val", "*", "*.basis.glb"],
            &p("val/00800-TEE/TEE.glb")
        ));
        assert!(!path_matches(
            &["val", "*.basis.glb"],
            &p("val/00800-TEE/TEE.basis.glb")
        ));
        assert!(path_matches(
            &["**", "*.basis.glb"],
            &p("a/b/c/TEE.basis.glb")
        ));
        assert!(path_matches(
            &["val", "0080?-*", "TEE.basis.glb"],
            &p("val/00800-x/TEE.basis.glb")
        ));
        assert_eq!(base_name(Path::new("v/00800-TEE/TEE.basis.glb")), "TEE");
    }

    #[test]
    fn the_nearest_covering_config_gives_frame_and_semantic_files() {
        let d = tempfile::tempdir().unwrap();
        let scene_dir = d.path().join("val").join("00001-abc");
        std::fs::create_dir_all(&scene_dir).unwrap();
        let scene = scene_dir.join("abc.basis.glb");
        std::fs::write(&scene, b"x").unwrap();
        std::fs::write(
            d.path().join("plain.scene_dataset_config.json"),
            r#"{"stages": {"paths": {".glb": ["val/*/*.basis.glb"]}, "default_attributes": {"up": [0,0,1], "front": [0,1,0]}}}"#,
        )
        .unwrap();
        std::fs::write(
            d.path().join("annotated.scene_dataset_config.json"),
            r#"{"stages": {"paths": {".glb": ["val/*/*.basis.glb"]}, "default_attributes": {"up": [0,0,1], "front": [0,1,0],
              "semantic_asset": "%%CONFIG_NAME_AS_ASSET_FILENAME%%.semantic.glb",
              "semantic_descriptor_filename": "%%CONFIG_NAME_AS_ASSET_FILENAME%%.semantic.txt"}}}"#,
        )
        .unwrap();
        std::fs::write(
            d.path().join("other.scene_dataset_config.json"),
            r#"{"stages": {"paths": {".glb": ["train/*/*.glb"]}}}"#,
        )
        .unwrap();
        let s = find_stage_config(&scene).unwrap().unwrap();
        assert!(s.config.ends_with("annotated.scene_dataset_config.json"));
        // other asset-extension keys and folder entries cover files too; ".json" lists configs
        for paths in [
            r#"{".basis.glb": ["val/*/abc.basis.glb"]}"#,
            r#"{".glb": ["val/00001-abc"]}"#,
        ] {
            let c = d.path().join("val").join("x.scene_dataset_config.json");
            std::fs::write(
                &c,
                format!(r#"{{"stages": {{"paths": {paths}}}}}"#).replace("val/", ""),
            )
            .unwrap();
            assert!(stage_config(&c, &scene).unwrap().is_some(), "{paths}");
            std::fs::remove_file(&c).unwrap();
        }
        let c = d.path().join("j.scene_dataset_config.json");
        std::fs::write(
            &c,
            r#"{"stages": {"paths": {".json": ["val/*/*.basis.glb"]}}}"#,
        )
        .unwrap();
        assert!(stage_config(&c, &scene).unwrap().is_none());
        std::fs::remove_file(&c).unwrap();
        assert_eq!(s.up_axis, UpAxis::Z);
        assert_eq!(
            s.semantic_descriptor.unwrap(),
            scene_dir.canonicalize().unwrap().join("abc.semantic.txt")
        );
        std::fs::write(
            d.path().join("annotated.scene_dataset_config.json"),
            r#"{"stages": {"paths": {".glb": ["val/*/*.basis.glb"]}, "default_attributes": {"up": [1,0,0], "front": [0,1,0]}}}"#,
        )
        .unwrap();
        let e = find_stage_config(&scene).unwrap_err().to_string();
        assert!(e.contains("only glTF's frame"), "{e}");
        std::fs::write(d.path().join("annotated.scene_dataset_config.json"), "{").unwrap();
        assert!(matches!(
            find_stage_config(&scene),
            Err(ConfigError::Json { .. })
        ));
    }
}
