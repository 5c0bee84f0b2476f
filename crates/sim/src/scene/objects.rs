//! Object instances of a scene: detected from node names, or declared in a sidecar file.
//!
//! The sidecar `NAME.objects.json` beside `NAME.glb` lists objects by node name or by world
//! box, with optional rooms; when present it replaces name detection.

use super::{canonical_category, categories_in_name, Aabb, Room, Scene};
use crate::SceneError;
use nalgebra::Point3;
use std::path::{Path, PathBuf};

/// An object of the scene that can be a navigation target.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ObjectInstance {
    /// Instance id, 1-based (0 is "no object" in instance images).
    pub id: u32,
    /// Canonical category ("sofa", "tv", ...).
    pub category: String,
    /// Node name (or the sidecar's name for box-only objects).
    pub name: String,
    /// Index into [`Scene::nodes`], when the object is a node.
    pub node: Option<usize>,
    /// World-frame bounding box.
    pub bounds: Aabb,
    pub room: Option<String>,
    /// The category as the dataset annotated it (HM3D's `couch`, `dining chair`), when it
    /// differs in kind from `category` (a mapped one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub raw_category: Option<String>,
    /// The dataset's own instance id (HM3D's semantic id, which ObjectNav goals' `object_id`
    /// name), when it is not `id`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source_id: Option<u32>,
}

/// One entry of the objects sidecar.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SidecarObject {
    pub category: String,
    /// Node name whose subtree is the object.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub node: Option<String>,
    /// World box `{ "min": [x,y,z], "max": [x,y,z] }` when the object is not a node.
    #[serde(default, skip_serializing_if = "Option::is_none", rename = "box")]
    pub bounds: Option<Aabb>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub room: Option<String>,
}

/// A room of the sidecar.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SidecarRoom {
    pub name: String,
    #[serde(rename = "box")]
    pub bounds: Aabb,
}

/// The `NAME.objects.json` sidecar.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectsSidecar {
    #[serde(default)]
    pub objects: Vec<SidecarObject>,
    #[serde(default)]
    pub rooms: Vec<SidecarRoom>,
}

/// `dir/house.glb` → `dir/house.objects.json`.
pub fn sidecar_path(scene_path: &Path) -> PathBuf {
    let stem = scene_path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("scene");
    scene_path.with_file_name(format!("{stem}.objects.json"))
}

/// Fills `scene.objects`, `scene.primitive_object` and `scene.rooms`.
pub(crate) fn detect_objects(
    scene: &mut Scene,
    path: &Path,
    ignore_sidecar: bool,
) -> Result<(), SceneError> {
    let sidecar = sidecar_path(path);
    if !ignore_sidecar && sidecar.exists() {
        let text = std::fs::read_to_string(&sidecar).map_err(|source| SceneError::SidecarRead {
            path: sidecar.clone(),
            source,
        })?;
        let parsed: ObjectsSidecar =
            serde_json::from_str(&text).map_err(|source| SceneError::SidecarJson {
                path: sidecar.clone(),
                source,
            })?;
        return apply_sidecar(scene, &sidecar, &parsed);
    }
    // name detection: the highest node whose name names a category owns its subtree
    let mut owner: Vec<Option<usize>> = vec![None; scene.nodes.len()];
    let mut found: Vec<(usize, String)> = Vec::new();
    for i in 0..scene.nodes.len() {
        let inherited = scene.nodes[i].parent.and_then(|p| owner[p]);
        owner[i] = match inherited {
            Some(o) => Some(o),
            None => categories_in_name(&scene.nodes[i].name).map(|c| {
                found.push((i, c));
                found.len() - 1
            }),
        };
    }
    let mut boxes = vec![Aabb::empty(); found.len()];
    scene.primitive_object = vec![0; scene.primitives.len()];
    for (pi, prim) in scene.primitives.iter().enumerate() {
        if let Some(o) = owner[prim.node] {
            boxes[o] = boxes[o].union(&prim.bounds());
            scene.primitive_object[pi] = o as u32 + 1;
        }
    }
    scene.objects = found
        .into_iter()
        .zip(boxes)
        .enumerate()
        .filter(|(_, (_, b))| !b.is_empty())
        .map(|(k, ((node, category), bounds))| ObjectInstance {
            id: k as u32 + 1,
            category,
            name: scene.nodes[node].name.clone(),
            node: Some(node),
            bounds,
            room: None,
            raw_category: None,
            source_id: None,
        })
        .collect();
    renumber(scene);
    Ok(())
}

/// Makes ids dense (1..=n) after empty objects were dropped.
fn renumber(scene: &mut Scene) {
    let mut map = std::collections::HashMap::new();
    for (i, o) in scene.objects.iter_mut().enumerate() {
        map.insert(o.id, i as u32 + 1);
        o.id = i as u32 + 1;
    }
    for id in scene.primitive_object.iter_mut() {
        *id = map.get(id).copied().unwrap_or(0);
    }
}

fn apply_sidecar(
    scene: &mut Scene,
    path: &Path,
    sidecar: &ObjectsSidecar,
) -> Result<(), SceneError> {
    scene.primitive_object = vec![0; scene.primitives.len()];
    scene.objects.clear();
    for (k, o) in sidecar.objects.iter().enumerate() {
        let id = k as u32 + 1;
        let (node, bounds) = match (&o.node, &o.bounds) {
            (Some(name), _) => {
                let node = scene
                    .nodes
                    .iter()
                    .position(|n| &n.name == name)
                    .ok_or_else(|| SceneError::Sidecar {
                        path: path.to_path_buf(),
                        detail: format!(
                            "objects[{k}] names node '{name}', which the scene does not have"
                        ),
                    })?;
                let mut b = Aabb::empty();
                for (pi, prim) in scene.primitives.iter().enumerate() {
                    if is_descendant(scene, prim.node, node) {
                        b = b.union(&prim.bounds());
                        scene.primitive_object[pi] = id;
                    }
                }
                if b.is_empty() {
                    return Err(SceneError::Sidecar {
                        path: path.to_path_buf(),
                        detail: format!("objects[{k}]: node '{name}' has no geometry"),
                    });
                }
                (Some(node), b)
            }
            (None, Some(b)) => {
                if b.is_empty() {
                    return Err(SceneError::Sidecar {
                        path: path.to_path_buf(),
                        detail: format!("objects[{k}]: box min is above max"),
                    });
                }
                // primitives wholly inside the box belong to it
                for (pi, prim) in scene.primitives.iter().enumerate() {
                    let pb = prim.bounds();
                    if scene.primitive_object[pi] == 0
                        && contains(b, &pb.min)
                        && contains(b, &pb.max)
                    {
                        scene.primitive_object[pi] = id;
                    }
                }
                (None, *b)
            }
            (None, None) => {
                return Err(SceneError::Sidecar {
                    path: path.to_path_buf(),
                    detail: format!("objects[{k}] needs a \"node\" or a \"box\""),
                })
            }
        };
        scene.objects.push(ObjectInstance {
            id,
            category: canonical_category(&o.category),
            name: o
                .node
                .clone()
                .unwrap_or_else(|| format!("{}_{k}", o.category)),
            node,
            bounds,
            room: o.room.clone(),
            raw_category: None,
            source_id: None,
        });
    }
    scene.rooms = sidecar
        .rooms
        .iter()
        .map(|r| Room {
            name: r.name.clone(),
            bounds: r.bounds,
        })
        .collect();
    Ok(())
}

fn contains(b: &Aabb, p: &Point3<f32>) -> bool {
    let e = 1e-4;
    p.x >= b.min.x - e
        && p.y >= b.min.y - e
        && p.z >= b.min.z - e
        && p.x <= b.max.x + e
        && p.y <= b.max.y + e
        && p.z <= b.max.z + e
}

fn is_descendant(scene: &Scene, mut node: usize, ancestor: usize) -> bool {
    loop {
        if node == ancestor {
            return true;
        }
        match scene.nodes[node].parent {
            Some(p) => node = p,
            None => return false,
        }
    }
}
