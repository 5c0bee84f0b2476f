//! Where a figure's content comes from: an episode log (its `episode` metadata, the path
//! topics, the decisions) with the scene it names rebuilt, or a simulator in the middle of an
//! episode ([`progress_map`]).

use super::draw::{draw_figure, draw_plot, PlotInput, PlotObject};
use super::{BadValue, Figure, PlotError, PlotInfo, PlotStyle, RebuildError};
use crate::mcap_log::foxglove::{PoseInFrame, PosesInFrame};
use crate::mcap_log::ReadLog;
use image::RgbImage;
use nalgebra::Point3;
use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::scene::UpAxis;
use panonav_sim::{
    load_scene, Aabb, AgentState, Embodiment, Goal, LoadOptions, NavGrid, NavMeshChoice,
    NavMeshOrigin, Scene, Simulator, SuccessCriterion,
};
use std::path::Path;
use std::sync::Arc;

/// The simulator of a scene a log or record names, on the kind of surface it was run on: a
/// run on a `.navmesh` is redrawn on the one beside the scene (records keep the file's name,
/// not its path, so a `--navmesh FILE` elsewhere is not found again and the surface is built),
/// a Recast build on a Recast build, else the built surface.
pub fn rebuilt_simulator(
    scene: Arc<Scene>,
    source: &str,
    surface: Option<&NavMeshOrigin>,
    embodiment: Embodiment,
    (cell, floor): (f32, Option<f32>),
) -> Result<Simulator, RebuildError> {
    let choice = match surface {
        Some(NavMeshOrigin::File { .. }) => NavMeshChoice::Auto,
        Some(NavMeshOrigin::Recast { .. }) => NavMeshChoice::Recast,
        _ => NavMeshChoice::Build,
    };
    let path = (!source.starts_with("generated:")).then(|| Path::new(source));
    let limits = panonav_sim::GridLimits::default();
    Ok(Simulator::on_choice(
        scene,
        path,
        embodiment,
        (cell, floor, &limits),
        &choice,
    )?)
}

/// Rebuilds the scene a log names (see the module doc).
pub fn scene_of(source: &str, z_up: bool) -> Result<Scene, PlotError> {
    let err = |e: RebuildError| PlotError::Scene {
        scene: source.to_string(),
        source: e,
    };
    if let Some(rest) = source.strip_prefix("generated:house-seed") {
        let (seed, rooms, storeys, relocate) = rest
            .split_once("-rooms")
            .and_then(|(s, r)| {
                let (r, relocate) = match r.split_once("-relocated-") {
                    Some((r, c)) => (r, Some(c.to_string())),
                    None => (r, None),
                };
                let (r, storeys) = match r.strip_suffix("-storeys2") {
                    Some(r) => (r, 2),
                    None => (r, 1),
                };
                Some((
                    s.parse::<u64>().ok()?,
                    r.parse::<usize>().ok()?,
                    storeys,
                    relocate,
                ))
            })
            .ok_or_else(|| err(RebuildError::GeneratedName))?;
        return generate_house(&HouseSpec {
            seed,
            rooms,
            furniture_dir: None,
            relocate,
            storeys,
        })
        .map_err(|e| err(e.into()));
    }
    load_scene(
        Path::new(source),
        &LoadOptions {
            up_axis: UpAxis::of(z_up),
            ..Default::default()
        },
    )
    .map_err(|e| err(e.into()))
}

/// What a figure needs of an episode's goal: the target's boxes and its view points (x, z).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlotGoal {
    pub category: String,
    /// `[min x, min y, min z, max x, max y, max z]` per goal object.
    pub boxes: Vec<[f32; 6]>,
    /// The view points on the floor, `[x, z]`, to the millimetre.
    pub view_points: Vec<[f32; 2]>,
    /// Where they came from ("episode", "computed"), or "recomputed" when a figure had to
    /// compute them again (a log or record without them).
    pub view_point_source: String,
}

impl PlotGoal {
    /// The goal of a simulator episode.
    pub fn of(goal: &Goal) -> Self {
        let mm = |v: f32| (v * 1000.0).round() / 1000.0;
        Self {
            category: goal.category.clone(),
            boxes: goal
                .boxes
                .iter()
                .map(|b| [b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z])
                .collect(),
            view_points: goal
                .view_points
                .iter()
                .map(|p| [mm(p.x), mm(p.z)])
                .collect(),
            view_point_source: serde_json::to_value(goal.view_point_source)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default(),
        }
    }

    /// The goal of `category` computed again from the scene (every instance, view points by
    /// line of sight), marked "recomputed".
    pub fn recompute(sim: &Simulator, category: &str) -> Option<Self> {
        let g = sim.make_goal(category, SuccessCriterion::default()).ok()?;
        Some(Self {
            view_point_source: "recomputed".into(),
            ..Self::of(&g)
        })
    }

    pub fn aabbs(&self) -> Vec<Aabb> {
        self.boxes
            .iter()
            .map(|b| Aabb {
                min: Point3::new(b[0], b[1], b[2]),
                max: Point3::new(b[3], b[4], b[5]),
            })
            .collect()
    }
}

/// The figure of a log read into memory, drawn into an image.
pub fn render_plot(log: &ReadLog, style: &PlotStyle) -> Result<(RgbImage, PlotInfo), PlotError> {
    let (fig, info) = render_figure(log, style)?;
    Ok((fig.to_image(), info))
}

/// The figure of a log read into memory.
pub fn render_figure(log: &ReadLog, style: &PlotStyle) -> Result<(Figure, PlotInfo), PlotError> {
    let md = log
        .metadata
        .get("episode")
        .ok_or(PlotError::MissingMetadata("scene"))?;
    let get = |k: &'static str| md.get(k).ok_or(PlotError::MissingMetadata(k));
    let source = get("scene")?.clone();
    let target = get("target")?.clone();
    let bad = |key: &'static str| move |e: BadValue| PlotError::BadMetadata { key, source: e };
    let num = |key: &'static str| -> Result<Option<f32>, PlotError> {
        md.get(key)
            .map(|v| v.parse::<f32>().map_err(|e| bad(key)(e.into())))
            .transpose()
    };
    let generated = source.starts_with("generated:");
    let cell = num("cell_size")?.unwrap_or(crate::defaults::CELL);
    let floor = num("floor_y")?.or(generated.then_some(0.0));
    let embodiment: Embodiment = match md.get("embodiment") {
        Some(j) => serde_json::from_str(j).map_err(|e| bad("embodiment")(e.into()))?,
        None => Embodiment::default(),
    };
    let z_up = md.get("z_up").is_some_and(|v| v == "true");
    let scene = Arc::new(scene_of(&source, z_up)?);
    let surface = md
        .get("surface")
        .and_then(|s| serde_json::from_str::<NavMeshOrigin>(s).ok());
    let sim = rebuilt_simulator(
        scene.clone(),
        &source,
        surface.as_ref(),
        embodiment,
        (cell, floor),
    )
    .map_err(|e| PlotError::Scene {
        scene: source.clone(),
        source: e,
    })?;

    // the path: the final trajectory message, else the poses one by one
    let mut path: Vec<(f32, f32)> = match log
        .on_topic(crate::episode::topics::AGENT_TRAJECTORY)
        .last()
    {
        Some(m) => m
            .decode::<PosesInFrame>()?
            .poses
            .iter()
            .filter_map(|p| p.position.map(|v| (v.x as f32, v.z as f32)))
            .collect(),
        None => Vec::new(),
    };
    if path.is_empty() {
        for m in log.on_topic(crate::episode::topics::AGENT_POSE) {
            if let Some(v) = m.decode::<PoseInFrame>()?.pose.and_then(|p| p.position) {
                path.push((v.x as f32, v.z as f32));
            }
        }
    }
    if path.is_empty() {
        return Err(PlotError::NoPath);
    }
    let start = match md.get("start") {
        Some(j) => {
            let s: AgentState = serde_json::from_str(j).map_err(|e| bad("start")(e.into()))?;
            (s.position.x, s.position.z)
        }
        None => path[0],
    };
    let decisions: Vec<(f32, f32)> = log
        .on_topic(crate::episode::topics::DECISION.topic)
        .filter_map(|m| {
            let v = m.json().ok()?;
            let p = v.get("position")?.as_array()?;
            Some((p.first()?.as_f64()? as f32, p.get(2)?.as_f64()? as f32))
        })
        .collect();
    let goal = match md.get("goal") {
        Some(j) => serde_json::from_str::<PlotGoal>(j).map_err(|e| bad("goal")(e.into()))?,
        None => PlotGoal::recompute(&sim, &target).unwrap_or_default(),
    };
    let marks = GoalMarks::new(&scene, &goal);
    let (fig, mut info) = draw_figure(
        &marks.input(&sim.grid, &path, start, &decisions, source, target),
        style,
    );
    info.truncated = log.truncated.clone();
    Ok((fig, info))
}

/// What a figure marks of a goal and its scene: the other objects, the goal's boxes and its
/// view points.
pub struct GoalMarks {
    pub objects: Vec<PlotObject>,
    pub targets: Vec<Aabb>,
    pub view_points: Vec<(f32, f32)>,
}

impl GoalMarks {
    pub fn new(scene: &Scene, goal: &PlotGoal) -> Self {
        Self {
            objects: scene_objects(scene, &goal.category),
            targets: goal.aabbs(),
            view_points: goal.view_points.iter().map(|p| (p[0], p[1])).collect(),
        }
    }

    /// A figure's input: these marks over `grid`, with the path, start and decisions (x, z).
    pub fn input<'a>(
        &'a self,
        grid: &'a NavGrid,
        path: &'a [(f32, f32)],
        start: (f32, f32),
        decisions: &'a [(f32, f32)],
        scene: String,
        target: String,
    ) -> PlotInput<'a> {
        PlotInput {
            grid,
            objects: &self.objects,
            targets: &self.targets,
            view_points: &self.view_points,
            path,
            start,
            decisions,
            scene,
            target,
        }
    }
}

/// The scene's objects other than the target's category, with their labels.
pub fn scene_objects(scene: &Scene, target_category: &str) -> Vec<PlotObject> {
    scene
        .objects
        .iter()
        .filter(|o| o.category != target_category)
        .map(|o| PlotObject {
            label: o.category.clone(),
            bounds: o.bounds,
        })
        .collect()
}

/// The top-down map of an episode in progress (`/map/topdown` in the log and the live view):
/// the figure of [`draw_figure`] with the path and decisions so far, at most 640 pixels a side.
pub fn progress_map(
    sim: &Simulator,
    target: &str,
    path: &[[f32; 3]],
    decisions: &[[f32; 3]],
) -> RgbImage {
    let goal = sim.goal().map(PlotGoal::of).unwrap_or_default();
    let marks = GoalMarks::new(&sim.scene, &goal);
    let path: Vec<(f32, f32)> = path.iter().map(|p| (p[0], p[2])).collect();
    let decisions: Vec<(f32, f32)> = decisions.iter().map(|p| (p[0], p[2])).collect();
    let s = sim.start_state().position;
    draw_plot(
        &marks.input(
            &sim.grid,
            &path,
            (s.x, s.z),
            &decisions,
            sim.scene.source.display().to_string(),
            target.to_string(),
        ),
        &PlotStyle {
            pixels_per_metre: 40.0,
            max_side: 640,
            ..Default::default()
        },
    )
    .0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcap_log::ReadLog;
    use crate::plot::PlotStyle;

    #[test]
    fn generated_scene_names_are_regenerated() {
        let s = scene_of("generated:house-seed3-rooms2", false).unwrap();
        assert_eq!(
            s.source.display().to_string(),
            "generated:house-seed3-rooms2"
        );
        assert!(matches!(
            scene_of("generated:house-seedX", false),
            Err(PlotError::Scene { .. })
        ));
        assert!(matches!(
            scene_of("/no/such/scene.glb", false),
            Err(PlotError::Scene { .. })
        ));
    }

    #[test]
    fn a_log_without_episode_metadata_is_refused() {
        let err = render_plot(&ReadLog::default(), &PlotStyle::default()).unwrap_err();
        assert!(err.to_string().contains("episode metadata"), "{err}");
    }
}
