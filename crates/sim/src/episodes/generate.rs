//! Seeded episode sets on generated houses: the houses are written as GLB files (with their
//! objects sidecars) beside the set, starts are sampled on the navigable grid at a minimum
//! geodesic distance from the goal, and every goal is reachable from its start.
//!
//! Two kinds of set:
//! - [`generate_set`]: ordinary episodes over several houses (and optionally one furnished
//!   with real GLB furniture);
//! - [`generate_deadlock_set`]: the Deadlock Avoidance Test's deceptive episodes: the agent
//!   starts in the room where the target usually is but is not (houses built with
//!   [`HouseSpec::relocate`]), or at the boundary of the house far from the target.

use super::{yaw_to_quaternion, BoxSpec, EpisodeSet, EpisodeSetError, EpisodeSpec, GoalSpec};
use crate::house::{generate_house, write_house, HouseSpec};
use crate::scene::{load_scene, LoadOptions, ObjectInstance};
use crate::simulator::Simulator;
use crate::view_points::GoalObject;
use crate::{Embodiment, SuccessCriterion};
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The six HM3D ObjectNav categories, the targets of generated sets.
pub use crate::scene::categories::OBJECTNAV_CATEGORIES;

/// What [`generate_set`] makes.
#[derive(Debug, Clone)]
pub struct SetSpec {
    pub seed: u64,
    /// Procedural houses; house `h` has `4 + h % 3` rooms.
    pub houses: usize,
    pub episodes_per_house: usize,
    /// One more house furnished from this folder of GLB furniture (file names give the
    /// category), with as many episodes.
    pub furnished: Option<PathBuf>,
    /// Minimum geodesic start-to-goal distance (m).
    pub min_distance: f32,
    /// Navigable-grid cell size (m).
    pub cell: f32,
    /// Storeys of the procedural houses: 1, or 2 (a staircase; beds upstairs, the sofa and the
    /// tv downstairs, so that many goals are on the other floor).
    pub storeys: usize,
}

impl Default for SetSpec {
    fn default() -> Self {
        Self {
            seed: 0,
            houses: 5,
            episodes_per_house: 10,
            furnished: None,
            min_distance: 3.0,
            cell: crate::NavGridOptions::DEFAULT_CELL_SIZE,
            storeys: 1,
        }
    }
}

fn gen_err(detail: String) -> EpisodeSetError {
    EpisodeSetError::Episode {
        episode: "generation".into(),
        detail,
    }
}

/// Writes a house to `dir/scenes/NAME.glb` and loads it back as the evaluation will.
fn write_and_load(
    spec: &HouseSpec,
    dir: &Path,
    name: &str,
    cell: f32,
) -> Result<(PathBuf, Simulator), EpisodeSetError> {
    let scene = generate_house(spec)?;
    let scenes = dir.join("scenes");
    std::fs::create_dir_all(&scenes).map_err(|e| EpisodeSetError::Write {
        path: scenes.clone(),
        source: e.into(),
    })?;
    let path = scenes.join(format!("{name}.glb"));
    write_house(&scene, &path)?;
    let scene = load_scene(&path, &LoadOptions::default())?;
    let sim = Simulator::new(Arc::new(scene), Embodiment::default(), cell, None)?;
    Ok((path, sim))
}

/// Spacing (m) of the stored view points: a lattice this fine leaves every point of the goal
/// region within 0.071 m of a stored one, inside Habitat's 0.1 m success distance, so that the
/// stored region is the computed one under every protocol.
const VIEW_POINT_SPACING: f32 = 0.1;

/// View points of one object (see [`crate::view_points`]), thinned to a
/// [`VIEW_POINT_SPACING`] lattice for the file.
fn view_points(sim: &Simulator, o: &ObjectInstance) -> Vec<[f32; 3]> {
    let g = &sim.grid;
    let step = ((VIEW_POINT_SPACING / g.cell_size).round() as usize).max(1);
    let object = GoalObject {
        bounds: o.bounds,
        instance: Some(o.id),
    };
    sim.view_point_cells(&object)
        .into_iter()
        .filter(|&c| {
            let (ix, iz) = g.column_xz(c);
            ix.is_multiple_of(step) && iz.is_multiple_of(step)
        })
        .map(|c| g.cell_center(c).into())
        .collect()
}

/// The goals of `category` in the simulator's scene, with boxes and view points.
fn goals_of(sim: &Simulator, category: &str) -> Vec<GoalSpec> {
    sim.scene
        .objects
        .iter()
        .filter(|o| o.category == category)
        .map(|o| GoalSpec {
            object_id: Some(o.id.to_string()),
            position: Some(o.bounds.center().into()),
            bbox: Some(BoxSpec {
                min: o.bounds.min.into(),
                max: o.bounds.max.into(),
            }),
            view_points: view_points(sim, o),
        })
        .collect()
}

fn episode(
    id: String,
    scene: &Path,
    goals: Vec<GoalSpec>,
    category: &str,
    start: &crate::AgentState,
    geodesic: f32,
    tags: Vec<String>,
) -> EpisodeSpec {
    EpisodeSpec {
        episode_id: id,
        scene: scene.to_path_buf(),
        z_up: false,
        start_position: start.position.into(),
        start_rotation: yaw_to_quaternion(start.yaw),
        object_category: category.to_string(),
        goals,
        geodesic_distance: Some(geodesic),
        tags,
    }
}

/// In a house of several storeys, the start's storey (`storey-0` the ground floor) and
/// `cross-floor` when no view point of the goal is on it; nothing in a house of one storey.
fn storey_tags(sim: &Simulator, start: &crate::AgentState) -> Vec<String> {
    let storey_h = crate::house::storeys::STOREY_H;
    let top = sim
        .scene
        .rooms
        .iter()
        .map(|r| r.bounds.min.y)
        .fold(0.0f32, f32::max);
    if top < storey_h * 0.5 {
        return Vec::new();
    }
    let storey = |y: f32| (y / storey_h).round() as i32;
    let here = storey(start.position.y);
    let mut tags = vec![format!("storey-{here}")];
    if let Some(g) = sim.goal() {
        if g.view_points.iter().all(|v| storey(v.y) != here) {
            tags.push("cross-floor".into());
        }
    }
    tags
}

/// Episodes of one house: targets cycle through the ObjectNav categories the house has (in a
/// seeded order), starts are seeded samples at least `min_distance` from the goal.
fn house_episodes(
    name: &str,
    path: &Path,
    sim: &mut Simulator,
    n: usize,
    seed: u64,
    min_distance: f32,
) -> Result<Vec<EpisodeSpec>, EpisodeSetError> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut cats: Vec<&str> = OBJECTNAV_CATEGORIES
        .iter()
        .copied()
        .filter(|c| sim.scene.objects.iter().any(|o| o.category == *c))
        .collect();
    if cats.is_empty() {
        return Err(gen_err(format!("house {name} has no ObjectNav object")));
    }
    for i in (1..cats.len()).rev() {
        cats.swap(i, rng.random_range(0..=i));
    }
    let mut out = Vec::new();
    let mut attempt = 0u64;
    // a category's goal (view points, distance field) and its stored goals, made once per house
    let mut goals: std::collections::HashMap<&str, (crate::Goal, Vec<GoalSpec>)> =
        std::collections::HashMap::new();
    while out.len() < n && attempt < 20 * n as u64 {
        let cat = cats[(attempt as usize) % cats.len()];
        attempt += 1;
        let (goal, specs) = match goals.get(cat) {
            Some(g) => g.clone(),
            None => {
                let goal = sim.make_goal(cat, SuccessCriterion::default())?;
                let g = (goal, goals_of(sim, cat));
                goals.insert(cat, g.clone());
                g
            }
        };
        let Ok(start) = sim.sample_start(rng.random(), Some(&goal), min_distance) else {
            continue; // no start that far from this category: try the next one
        };
        if sim.reset(start, Some(goal)).is_err() {
            continue;
        }
        let d = sim.metrics().shortest_path;
        let id = format!("{name}:{}", out.len());
        let mut tags = vec![name.to_string()];
        tags.extend(storey_tags(sim, &start));
        out.push(episode(id, path, specs, cat, &start, d, tags));
    }
    if out.len() < n {
        return Err(gen_err(format!(
            "house {name}: only {} of {n} episodes found starts {min_distance:.1} m from a goal",
            out.len()
        )));
    }
    Ok(out)
}

/// Generates `spec.houses` houses (and the furnished one) into `dir/scenes/` and returns the
/// set's episodes (scene paths inside `dir`).
pub fn generate_set(spec: &SetSpec, dir: &Path) -> Result<EpisodeSet, EpisodeSetError> {
    let mut episodes = Vec::new();
    for h in 0..spec.houses {
        let name = format!("house_{h:02}");
        let house = HouseSpec {
            seed: spec.seed * 1000 + h as u64,
            rooms: 4 + h % 3,
            furniture_dir: None,
            relocate: None,
            storeys: spec.storeys,
        };
        let (path, mut sim) = write_and_load(&house, dir, &name, spec.cell)?;
        episodes.extend(house_episodes(
            &name,
            &path,
            &mut sim,
            spec.episodes_per_house,
            spec.seed * 1000 + h as u64,
            spec.min_distance,
        )?);
    }
    if let Some(furniture) = &spec.furnished {
        let name = "house_furnished".to_string();
        let house = HouseSpec {
            seed: spec.seed * 1000 + 999,
            rooms: 5,
            furniture_dir: Some(furniture.clone()),
            relocate: None,
            storeys: spec.storeys,
        };
        let (path, mut sim) = write_and_load(&house, dir, &name, spec.cell)?;
        let mut eps = house_episodes(
            &name,
            &path,
            &mut sim,
            spec.episodes_per_house,
            spec.seed * 1000 + 999,
            spec.min_distance,
        )?;
        for e in &mut eps {
            e.tags.push("furnished".into());
        }
        episodes.extend(eps);
    }
    Ok(EpisodeSet {
        format: super::SetFormat::Native,
        warnings: Vec::new(),
        name: format!(
            "houses-seed{}-{}x{}{}",
            spec.seed,
            spec.houses,
            spec.episodes_per_house,
            if spec.furnished.is_some() {
                "+furnished"
            } else {
                ""
            }
        ),
        episodes,
    })
}

/// The episode `NAME:0` starting at cell `c` with a seeded heading.
#[allow(clippy::too_many_arguments)]
fn start_at(
    sim: &mut Simulator,
    rng: &mut rand_chacha::ChaCha8Rng,
    c: usize,
    goal: crate::Goal,
    name: &str,
    path: &Path,
    category: &str,
    tags: Vec<String>,
) -> Result<EpisodeSpec, EpisodeSetError> {
    let start = crate::AgentState::new(sim.grid.cell_center(c), rng.random_range(-3.1..3.1));
    sim.reset(start, Some(goal))?;
    let d = sim.metrics().shortest_path;
    Ok(episode(
        format!("{name}:0"),
        path,
        goals_of(sim, category),
        category,
        &start,
        d,
        tags,
    ))
}

/// Generates a set (or the deadlock test's, with `deadlock`) into `dir`: the houses in
/// `dir/scenes/`, the episodes in `dir/episodes.json`, whose path is returned with the set.
pub fn generate_into(
    spec: &SetSpec,
    deadlock: bool,
    dir: &Path,
) -> Result<(EpisodeSet, PathBuf), EpisodeSetError> {
    std::fs::create_dir_all(dir).map_err(|e| EpisodeSetError::Write {
        path: dir.to_path_buf(),
        source: e.into(),
    })?;
    let set = if deadlock {
        generate_deadlock_set(spec.seed, dir, spec.cell)?
    } else {
        generate_set(spec, dir)?
    };
    let path = dir.join("episodes.json");
    super::native::save(&set, &path)?;
    Ok((set, path))
}

/// A house (written and loaded) that holds `category`: a large item may find no free wall in
/// its room, so up to 20 seeds from `seed` are tried.
#[allow(clippy::too_many_arguments)]
fn house_with(
    dir: &Path,
    name: &str,
    cell: f32,
    category: &str,
    relocate: Option<&str>,
    rooms: usize,
    seed: u64,
) -> Result<(PathBuf, Simulator, crate::Goal), EpisodeSetError> {
    for attempt in 0..20u64 {
        let house = HouseSpec {
            seed: seed + attempt,
            rooms,
            furniture_dir: None,
            relocate: relocate.map(str::to_string),
            storeys: 1,
        };
        let (path, sim) = write_and_load(&house, dir, name, cell)?;
        if let Ok(goal) = sim.make_goal(category, SuccessCriterion::default()) {
            return Ok((path, sim, goal));
        }
    }
    Err(gen_err(format!(
        "{name}: no house seed could place a {category}"
    )))
}

/// The deceptive episodes of the Deadlock Avoidance Test (the paper's: "starting in a living
/// room looking for a sofa", "starting in a hallway looking for a toilet"):
/// - `deceptive-room`: a sofa, a bed and a toilet each taken out of the room kind that usually
///   holds it (placed in another room); the agent starts inside that room kind;
/// - `boundary`: the agent starts on the house's outer edge (within 0.6 m of the outer wall),
///   among the 20% of such cells farthest from the target (a toilet, then a bed).
pub fn generate_deadlock_set(
    seed: u64,
    dir: &Path,
    cell: f32,
) -> Result<EpisodeSet, EpisodeSetError> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut episodes = Vec::new();
    let deceptive = [
        ("sofa", "living room"),
        ("bed", "bedroom"),
        ("toilet", "bathroom"),
    ];
    for (i, (cat, room_kind)) in deceptive.iter().enumerate() {
        let name = format!("deceptive_{cat}");
        let (path, mut sim, goal) = house_with(
            dir,
            &name,
            cell,
            cat,
            Some(cat),
            5,
            seed * 1000 + 500 + 20 * i as u64,
        )?;
        let rooms: Vec<crate::scene::Aabb> = sim
            .scene
            .rooms
            .iter()
            .filter(|r| r.name == *room_kind)
            .map(|r| r.bounds)
            .collect();
        // cells inside the deceptive room, 0.5 m in from its walls, that reach the goal
        let g = sim.grid.clone();
        let cells: Vec<usize> = (0..g.free.len())
            .filter(|&c| g.free[c] && goal.field.at(c).is_finite())
            .filter(|&c| {
                let p = g.cell_center(c);
                rooms.iter().any(|b| {
                    p.x > b.min.x + 0.5
                        && p.x < b.max.x - 0.5
                        && p.z > b.min.z + 0.5
                        && p.z < b.max.z - 0.5
                })
            })
            .collect();
        if cells.is_empty() {
            return Err(gen_err(format!(
                "{name}: no navigable cell in the {room_kind}"
            )));
        }
        let c = cells[rng.random_range(0..cells.len())];
        let tags = vec!["deceptive-room".into(), format!("start-in-{room_kind}")];
        episodes.push(start_at(
            &mut sim, &mut rng, c, goal, &name, &path, cat, tags,
        )?);
    }
    for (i, cat) in ["toilet", "bed"].iter().enumerate() {
        let name = format!("boundary_{cat}");
        let (path, mut sim, goal) = house_with(
            dir,
            &name,
            cell,
            cat,
            None,
            6,
            seed * 1000 + 600 + 20 * i as u64,
        )?;
        let b = sim.scene.bounds();
        let g = sim.grid.clone();
        let mut edge: Vec<(usize, f32)> = (0..g.free.len())
            .filter(|&c| g.free[c] && goal.field.at(c).is_finite())
            .filter_map(|c| {
                let p = g.cell_center(c);
                let m = (p.x - b.min.x)
                    .min(b.max.x - p.x)
                    .min(p.z - b.min.z)
                    .min(b.max.z - p.z);
                (m < 0.6).then(|| (c, goal.field.at(c)))
            })
            .collect();
        if edge.is_empty() {
            return Err(gen_err(format!(
                "{name}: no navigable cell at the boundary"
            )));
        }
        edge.sort_by(|a, b| b.1.total_cmp(&a.1));
        edge.truncate((edge.len() / 5).max(1));
        let (c, _) = edge[rng.random_range(0..edge.len())];
        let tags = vec!["boundary".into()];
        episodes.push(start_at(
            &mut sim, &mut rng, c, goal, &name, &path, cat, tags,
        )?);
    }
    Ok(EpisodeSet {
        name: format!("deadlock-seed{seed}"),
        format: super::SetFormat::Native,
        episodes,
        warnings: Vec::new(),
    })
}
