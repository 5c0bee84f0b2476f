//! Habitat's ObjectNav dataset format (`objectnav_hm3d_v1`, `_v2`, MP3D's likewise), read
//! directly and written for generated houses.
//!
//! A split is a `SPLIT.json.gz` (its `episodes` may be empty) and, beside it, a `content/`
//! folder with one `SCENE.json.gz` per scene. Each file may hold `episodes` and
//! `goals_by_category`, keyed `"{basename(scene_id)}_{object_category}"`; an episode's goals are
//! that key's entries (`object_id`, `position`, `view_points[].agent_state.position`).
//! Content files are read in sorted order, as Habitat does, then [`super::sample`] picks and
//! orders the episodes as Habitat's iterator would.

use super::io::{read_json, relative_to};
use super::sample::{habitat_order, HabitatSampling};
use super::{EpisodeSet, EpisodeSetError, EpisodeSpec, GoalSpec};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The files of a split: the split file itself (if given) and its `content/*.json.gz`.
fn split_files(path: &Path) -> Result<Vec<PathBuf>, EpisodeSetError> {
    let (root, mut files) = if path.is_dir() {
        (path.to_path_buf(), Vec::new())
    } else {
        (
            path.parent().unwrap_or(Path::new(".")).to_path_buf(),
            vec![path.to_path_buf()],
        )
    };
    let content = root.join("content");
    if content.is_dir() {
        let mut names: Vec<PathBuf> = std::fs::read_dir(&content)
            .map_err(|e| EpisodeSetError::Read {
                path: content.clone(),
                source: e.into(),
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                let n = p.to_string_lossy();
                n.ends_with(".json.gz") || n.ends_with(".json")
            })
            .collect();
        names.sort();
        files.extend(names);
    }
    if files.is_empty() {
        return Err(EpisodeSetError::Read {
            path: path.to_path_buf(),
            source: "no SPLIT.json.gz and no content/*.json.gz here".into(),
        });
    }
    Ok(files)
}

fn f3(v: &Value) -> Option<[f32; 3]> {
    let a = v.as_array()?;
    Some([
        a.first()?.as_f64()? as f32,
        a.get(1)?.as_f64()? as f32,
        a.get(2)?.as_f64()? as f32,
    ])
}

fn f4(v: &Value) -> Option<[f32; 4]> {
    let a = v.as_array()?;
    Some([
        a.first()?.as_f64()? as f32,
        a.get(1)?.as_f64()? as f32,
        a.get(2)?.as_f64()? as f32,
        a.get(3)?.as_f64()? as f32,
    ])
}

fn id_string(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        _ => None,
    }
}

fn goal_of(v: &Value) -> GoalSpec {
    GoalSpec {
        object_id: v.get("object_id").and_then(id_string),
        position: v.get("position").and_then(f3),
        bbox: None,
        view_points: v
            .get("view_points")
            .and_then(|a| a.as_array())
            .map(|a| {
                a.iter()
                    .filter_map(|vp| vp.get("agent_state")?.get("position").and_then(f3))
                    .collect()
            })
            .unwrap_or_default(),
    }
}

/// Where a scene id's file is: `scenes_dir/scene_id`, else with leading folders of the id
/// dropped one by one, each also with `.basis.glb` read as `.glb`.
fn resolve_scene(scene_id: &str, scenes_dir: &Path) -> Option<PathBuf> {
    let parts: Vec<&str> = scene_id.split('/').filter(|p| !p.is_empty()).collect();
    for skip in 0..parts.len() {
        let rel = parts[skip..].join("/");
        let mut candidates = vec![scenes_dir.join(&rel)];
        if let Some(stem) = rel.strip_suffix(".basis.glb") {
            candidates.push(scenes_dir.join(format!("{stem}.glb")));
        }
        if let Some(p) = candidates.into_iter().find(|p| p.is_file()) {
            return Some(p);
        }
    }
    let direct = Path::new(scene_id);
    direct.is_file().then(|| direct.to_path_buf())
}

fn basename(scene_id: &str) -> &str {
    scene_id.rsplit('/').next().unwrap_or(scene_id)
}

/// Reads a Habitat ObjectNav split (its file or its folder). Scene ids are resolved against
/// `scenes_dir` (default: the split's folder); a scene that cannot be found is an error naming
/// the id and the folder.
pub fn load(
    path: &Path,
    scenes_dir: Option<&Path>,
    sampling: &HabitatSampling,
) -> Result<EpisodeSet, EpisodeSetError> {
    let root = if path.is_dir() {
        path.to_path_buf()
    } else {
        path.parent().unwrap_or(Path::new(".")).to_path_buf()
    };
    let scenes_dir = scenes_dir.map(Path::to_path_buf).unwrap_or(root);
    let mut goals: BTreeMap<String, Vec<GoalSpec>> = BTreeMap::new();
    let mut raw: Vec<(PathBuf, Value)> = Vec::new();
    for f in split_files(path)? {
        let v = read_json(&f)?;
        if let Some(g) = v.get("goals_by_category").and_then(|g| g.as_object()) {
            for (k, list) in g {
                let list = list.as_array().map(|a| a.iter().map(goal_of).collect());
                goals.insert(k.clone(), list.unwrap_or_default());
            }
        }
        if let Some(eps) = v.get("episodes").and_then(|e| e.as_array()) {
            raw.extend(eps.iter().map(|e| (f.clone(), e.clone())));
        }
    }
    let scene_ids: Vec<String> = raw
        .iter()
        .map(|(_, e)| {
            e.get("scene_id")
                .and_then(|s| s.as_str())
                .unwrap_or("")
                .to_string()
        })
        .collect();
    let order = habitat_order(
        &scene_ids.iter().map(String::as_str).collect::<Vec<_>>(),
        sampling,
    );
    let mut ids: BTreeMap<String, usize> = BTreeMap::new();
    for (_, e) in &raw {
        if let Some(id) = e.get("episode_id").and_then(id_string) {
            *ids.entry(id).or_default() += 1;
        }
    }
    let mut scene_files: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut episodes = Vec::with_capacity(order.len());
    for i in order {
        let (file, e) = &raw[i];
        let invalid = |detail: String| EpisodeSetError::Invalid {
            path: file.clone(),
            detail,
        };
        let scene_id = &scene_ids[i];
        let id = e
            .get("episode_id")
            .and_then(id_string)
            .ok_or_else(|| invalid(format!("episode #{i} has no episode_id")))?;
        let category = e
            .get("object_category")
            .and_then(|c| c.as_str())
            .ok_or_else(|| invalid(format!("episode {id} has no object_category")))?
            .to_string();
        let start_position = e
            .get("start_position")
            .and_then(f3)
            .ok_or_else(|| invalid(format!("episode {id}: start_position is not [x, y, z]")))?;
        let start_rotation = e
            .get("start_rotation")
            .and_then(f4)
            .ok_or_else(|| invalid(format!("episode {id}: start_rotation is not [x, y, z, w]")))?;
        let scene = match scene_files.get(scene_id) {
            Some(p) => p.clone(),
            None => {
                let p = resolve_scene(scene_id, &scenes_dir).ok_or_else(|| {
                    invalid(format!(
                        "scene '{scene_id}' of episode {id} is not under {}; pass the folder \
                         that holds the scenes with --scenes-dir",
                        scenes_dir.display()
                    ))
                })?;
                scene_files.insert(scene_id.clone(), p.clone());
                p
            }
        };
        let key = format!("{}_{}", basename(scene_id), category);
        let episode_goals = goals.get(&key).cloned().unwrap_or_default();
        if episode_goals.is_empty() {
            return Err(invalid(format!(
                "episode {id}: goals_by_category has no '{key}' entry"
            )));
        }
        let episode_id = if ids.get(&id).copied().unwrap_or(0) > 1 {
            format!("{}:{id}", basename(scene_id))
        } else {
            id
        };
        episodes.push(EpisodeSpec {
            episode_id,
            scene,
            z_up: false,
            start_position,
            start_rotation,
            object_category: category,
            goals: episode_goals,
            geodesic_distance: e
                .get("info")
                .and_then(|i| i.get("geodesic_distance"))
                .and_then(|g| g.as_f64())
                .map(|g| g as f32),
            tags: Vec::new(),
        });
    }
    Ok(EpisodeSet {
        name: path
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default(),
        format: super::SetFormat::Habitat,
        episodes,
        warnings: Vec::new(),
    })
}

fn write_gz(path: &Path, value: &Value) -> Result<(), EpisodeSetError> {
    use std::io::Write;
    let err = |e: std::io::Error| EpisodeSetError::Write {
        path: path.to_path_buf(),
        source: e.into(),
    };
    let file = std::fs::File::create(path).map_err(err)?;
    let mut gz = flate2::write::GzEncoder::new(file, flate2::Compression::default());
    gz.write_all(value.to_string().as_bytes()).map_err(err)?;
    gz.finish().map_err(err)?;
    Ok(())
}

/// Writes `set` as a Habitat ObjectNav split in `dir`: `dir/SPLIT.json.gz` (no episodes, the
/// category maps) and `dir/content/SCENE.json.gz` per scene, scene ids relative to
/// `scenes_dir`. Goal boxes are not part of Habitat's schema: goals keep their object ids,
/// centres and view points.
pub fn save(
    set: &EpisodeSet,
    dir: &Path,
    split: &str,
    scenes_dir: &Path,
) -> Result<(), EpisodeSetError> {
    let werr = |path: &Path, e: std::io::Error| EpisodeSetError::Write {
        path: path.to_path_buf(),
        source: e.into(),
    };
    let content = dir.join("content");
    std::fs::create_dir_all(&content).map_err(|e| werr(&content, e))?;
    let mut categories: Vec<String> = set
        .episodes
        .iter()
        .map(|e| e.object_category.clone())
        .collect();
    categories.sort();
    categories.dedup();
    let cat_ids: serde_json::Map<String, Value> = categories
        .iter()
        .enumerate()
        .map(|(i, c)| (c.clone(), json!(i)))
        .collect();
    let mut by_scene: BTreeMap<String, Vec<&EpisodeSpec>> = BTreeMap::new();
    for e in &set.episodes {
        let id = relative_to(&e.scene, scenes_dir)
            .to_string_lossy()
            .replace('\\', "/");
        by_scene.entry(id).or_default().push(e);
    }
    for (scene_id, eps) in &by_scene {
        let mut goals = serde_json::Map::new();
        let episodes: Vec<Value> = eps
            .iter()
            .map(|e| {
                let key = format!("{}_{}", basename(scene_id), e.object_category);
                goals.entry(key).or_insert_with(|| {
                    Value::Array(
                        e.goals
                            .iter()
                            .map(|g| {
                                json!({
                                    "object_id": g.object_id.as_ref().map(|i| i.parse::<i64>().map(Value::from).unwrap_or_else(|_| Value::from(i.clone()))),
                                    "object_name": format!("{}_{}", e.object_category, g.object_id.clone().unwrap_or_default()),
                                    "object_category": e.object_category,
                                    "position": g.position.or_else(|| g.bbox.map(|b| [0, 1, 2].map(|k| (b.min[k] + b.max[k]) / 2.0))),
                                    "radius": null, "object_name_id": null, "room_id": null, "room_name": null,
                                    "view_points": g.view_points.iter().map(|p| json!({
                                        "agent_state": {"position": p, "rotation": [0.0, 0.0, 0.0, 1.0]},
                                        "iou": 1.0,
                                    })).collect::<Vec<_>>(),
                                })
                            })
                            .collect(),
                    )
                });
                json!({
                    "episode_id": e.episode_id,
                    "scene_id": scene_id,
                    "start_position": e.start_position,
                    "start_rotation": e.start_rotation,
                    "info": {"geodesic_distance": e.geodesic_distance},
                    "goals": [],
                    "start_room": null,
                    "shortest_paths": null,
                    "object_category": e.object_category,
                })
            })
            .collect();
        let stem = basename(scene_id)
            .trim_end_matches(".glb")
            .trim_end_matches(".basis")
            .to_string();
        let path = content.join(format!("{stem}.json.gz"));
        write_gz(
            &path,
            &json!({
                "episodes": episodes,
                "goals_by_category": goals,
                "category_to_task_category_id": cat_ids,
                "category_to_scene_annotation_category_id": cat_ids,
            }),
        )?;
    }
    write_gz(
        &dir.join(format!("{split}.json.gz")),
        &json!({
            "episodes": [],
            "category_to_task_category_id": cat_ids,
            "category_to_scene_annotation_category_id": cat_ids,
        }),
    )
}
