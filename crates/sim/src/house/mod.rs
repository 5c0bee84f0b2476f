//! Procedural multi-room houses: walls with doorways, floors, ceilings and named furniture of
//! the six HM3D ObjectNav categories and others, from the project's own box meshes or from
//! real GLB assets (`--furniture DIR`). Seeded: the same seed gives the same house.
//!
//! `layout.rs` lays out the rooms, walls and doorways, `placement.rs` places the furniture,
//! `furniture.rs` reads `furniture.json`, the data of what each room holds and each category's
//! box mesh, `builder.rs` builds the meshes (and places GLB assets).

mod builder;
mod furniture;
mod layout;
mod parts;
mod placement;
pub mod storeys;

use crate::scene::{canonical_category, Aabb, ObjectInstance, Room, Scene};
use crate::SceneError;
use builder::{add_asset, asset_catalog, Assets, Builder};
use furniture::furniture_boxes;
use layout::{lay_out, Layout, RoomRect};
use nalgebra::Point3;
use placement::furnish;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// What to generate.
#[derive(Debug, Clone)]
pub struct HouseSpec {
    pub seed: u64,
    pub rooms: usize,
    /// A folder of GLB furniture to use instead of the procedural meshes where a file's name
    /// gives the category (e.g. `../shared/assets/furniture/catalog`).
    pub furniture_dir: Option<PathBuf>,
    /// A deceptive house for the Deadlock Avoidance Test: this category is taken out of the
    /// rooms where it usually stands (a sofa out of the living room) and placed in the last
    /// room of the house that would not usually hold it. `None` for ordinary houses.
    pub relocate: Option<String>,
    /// 1, or 2: the rooms again upstairs, a staircase between (beds only upstairs, the sofa
    /// and the tv only downstairs), see [`storeys`].
    pub storeys: usize,
}

impl Default for HouseSpec {
    fn default() -> Self {
        Self {
            seed: 0,
            rooms: 4,
            furniture_dir: None,
            relocate: None,
            storeys: 1,
        }
    }
}

pub(super) const WALL_H: f32 = 2.6;
pub(super) const WALL_T: f32 = 0.1;
pub(super) const DOOR_W: f32 = 1.0;
pub(super) const DOOR_H: f32 = 2.1;

/// The most rooms a generated house has (more are clamped to it; the CLI refuses them).
pub const MAX_ROOMS: usize = 12;

/// Generates a house. Returns the scene (objects and rooms annotated).
pub fn generate_house(spec: &HouseSpec) -> Result<Scene, SceneError> {
    let k = spec.rooms.clamp(1, MAX_ROOMS);
    let (mut rng, mut b, Layout { rooms, doors }, flight) = laid_out(spec, k)?;
    let structure_end = b.scene.primitives.len();
    let reserved: Vec<Aabb> = flight.iter().map(storeys::Flight::keep_free).collect();
    // furniture
    let catalog = match &spec.furniture_dir {
        Some(d) => asset_catalog(d)?,
        None => HashMap::new(),
    };
    let mut placed = furnish(
        &mut rng,
        &rooms,
        &doors,
        spec.relocate.as_deref(),
        &reserved,
    )?;
    if let Some(f) = &flight {
        storeys::add_upper_structure(&mut b, structure_end, f);
        let upper = storeys::upper_items(&placed, &["sofa", "tv"]);
        placed.retain(|p| p.category != "bed");
        placed.extend(upper);
    }
    let mut assets = Assets::default();
    for item in &placed {
        let node = b.node(&item.name);
        if let Some(asset) = catalog.get(&item.category) {
            add_asset(&mut b, &mut assets, node, asset, item)?;
        } else {
            for (min, max, part, color) in furniture_boxes(&item.category, item.w, item.d, item.h) {
                let mat = b.material(&format!("{}_{part}", item.category), color);
                b.add_box(node, min, max, mat, &item.m);
            }
        }
    }
    let stairs = flight.as_ref().map(|f| storeys::add_flight(&mut b, f));
    // objects: one per furniture node
    let mut scene = b.scene;
    scene.primitive_object = vec![0; scene.primitives.len()];
    for item in &placed {
        let node = scene
            .nodes
            .iter()
            .position(|n| n.name == item.name)
            .unwrap();
        let category = canonical_category(&item.category);
        add_node_object(&mut scene, node, category, &item.name, &item.room);
    }
    if let (Some(node), Some(f)) = (stairs, &flight) {
        // HM3D annotates `stairs` too
        add_node_object(
            &mut scene,
            node,
            "stairs".into(),
            "stairs",
            &rooms[f.room].kind,
        );
    }
    let levels = if flight.is_some() { 2 } else { 1 };
    scene.rooms = (0..levels)
        .flat_map(|level| rooms.iter().map(move |r| (level, r)))
        .map(|(level, RoomRect { kind, rect })| {
            let y = level as f32 * storeys::STOREY_H;
            Room {
                name: kind.clone(),
                bounds: Aabb::new(
                    Point3::new(rect.x0, y, rect.z0),
                    Point3::new(rect.x1, y + WALL_H, rect.z1),
                ),
            }
        })
        .collect();
    let storeys = if flight.is_some() { "-storeys2" } else { "" };
    scene.source = PathBuf::from(match &spec.relocate {
        None => format!("generated:house-seed{}-rooms{}{storeys}", spec.seed, k),
        Some(c) => format!(
            "generated:house-seed{}-rooms{}{storeys}-relocated-{c}",
            spec.seed, k
        ),
    });
    Ok(scene)
}

/// The layout of `spec`'s house and, with two storeys, where its flight of stairs stands: a
/// layout without room for one is laid out again from the seed's next stream (up to
/// [`storeys::LAYOUT_ATTEMPTS`] times), so the same seed still gives the same house.
#[allow(clippy::type_complexity)]
fn laid_out(
    spec: &HouseSpec,
    k: usize,
) -> Result<(ChaCha8Rng, Builder, Layout, Option<storeys::Flight>), SceneError> {
    let attempts = if spec.storeys > 1 {
        storeys::LAYOUT_ATTEMPTS
    } else {
        1
    };
    let mut last = None;
    for attempt in 0..attempts {
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        if attempt > 0 {
            rng.set_stream(attempt);
        }
        let mut b = Builder {
            scene: Scene::default(),
            materials: HashMap::new(),
        };
        let layout = lay_out(&mut rng, &mut b, k);
        if spec.storeys <= 1 {
            return Ok((rng, b, layout, None));
        }
        match storeys::site(&layout.rooms, &layout.doors) {
            Ok(f) => return Ok((rng, b, layout, Some(f))),
            Err(e) => last = Some(e),
        }
    }
    Err(last.expect("at least one attempt"))
}

/// An object of `category` made of `node`'s primitives, in `room`.
fn add_node_object(scene: &mut Scene, node: usize, category: String, name: &str, room: &str) {
    let id = scene.objects.len() as u32 + 1;
    let mut bounds = Aabb::empty();
    for (pi, p) in scene.primitives.iter().enumerate() {
        if p.node == node {
            bounds = bounds.union(&p.bounds());
            scene.primitive_object[pi] = id;
        }
    }
    scene.objects.push(ObjectInstance {
        id,
        category,
        name: name.to_string(),
        node: Some(node),
        bounds,
        room: Some(room.to_string()),
        raw_category: None,
        source_id: None,
    });
}

/// Writes the house as GLB plus its `NAME.objects.json` sidecar (objects by node, rooms).
pub fn write_house(scene: &Scene, path: &Path) -> Result<(), SceneError> {
    crate::scene::write_glb(scene, path)?;
    let sidecar = crate::scene::ObjectsSidecar {
        objects: scene
            .objects
            .iter()
            .map(|o| crate::scene::SidecarObject {
                category: o.category.clone(),
                node: Some(o.name.clone()),
                bounds: None,
                room: o.room.clone(),
            })
            .collect(),
        rooms: scene
            .rooms
            .iter()
            .map(|r| crate::scene::SidecarRoom {
                name: r.name.clone(),
                bounds: r.bounds,
            })
            .collect(),
    };
    let sp = crate::scene::sidecar_path(path);
    let text = serde_json::to_string_pretty(&sidecar).map_err(|e| SceneError::Write {
        path: sp.clone(),
        source: e.into(),
    })?;
    std::fs::write(&sp, text).map_err(|source| SceneError::WriteFile { path: sp, source })
}
