//! Top-down trajectory figures of an episode: the navigable floor (rebuilt from the scene the
//! log names), the scene's objects with their category labels, the target's boxes and its goal
//! region (the view points every metric measures to), the walked path with start and end
//! markers, the decision points numbered in order, a legend and a scale bar. Drawn with no
//! plotting library into a PNG, or written as SVG (`figure::Figure`: the floor raster
//! embedded, every mark and label a vector element).
//!
//! The log must carry the `episode` metadata record of [`crate::episode::episode_metadata`]
//! (`scene`, `target`, `start`, and optionally `cell_size`, `floor_y`, `embodiment`, `z_up`,
//! `goal`). A scene named `generated:house-seed{S}-rooms{K}` is generated again; any other name
//! is loaded as a scene file. Without `goal` (logs written before it was recorded) the goal
//! region is computed again from the scene.

mod figure;
mod font;
mod grid;

pub use figure::{Figure, Shape};
pub use grid::{figure_grid, GridCell};

use crate::mcap_log::foxglove::{PoseInFrame, PosesInFrame};
use crate::mcap_log::{read_log, LogError, ReadLog};
use figure::label_size;
use image::{Rgb, RgbImage};
use nalgebra::Point3;
use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::scene::UpAxis;
use panonav_sim::{
    load_scene, Aabb, AgentState, Embodiment, Goal, LoadOptions, NavGrid, Scene, Simulator,
    SuccessCriterion,
};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Why a plot could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error(transparent)]
    Log(#[from] LogError),
    #[error(
        "the log has no '{0}' in its episode metadata; was it written by `panonav run --log`?"
    )]
    MissingMetadata(&'static str),
    #[error("the episode metadata '{key}' is unreadable: {detail}")]
    BadMetadata { key: &'static str, detail: String },
    #[error("cannot rebuild the scene '{scene}': {detail}")]
    Scene { scene: String, detail: String },
    #[error("the log has no trajectory (/agent/trajectory or /agent/pose)")]
    NoPath,
    #[error("cannot write the plot {}: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    #[error("cannot write the plot {}: {source}", path.display())]
    WriteSvg {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// The file format of a figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlotFormat {
    Png,
    Svg,
}

impl PlotFormat {
    /// The format a file name asks for: `.svg` is SVG, anything else PNG.
    pub fn from_path(path: &Path) -> Self {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("svg") => Self::Svg,
            _ => Self::Png,
        }
    }
}

impl std::str::FromStr for PlotFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "png" => Ok(Self::Png),
            "svg" => Ok(Self::Svg),
            _ => Err(format!("'{s}' is not a figure format; use png or svg")),
        }
    }
}

/// Colours and scale of a plot.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotStyle {
    pub free: Rgb<u8>,
    pub blocked: Rgb<u8>,
    pub background: Rgb<u8>,
    pub path: Rgb<u8>,
    pub start: Rgb<u8>,
    /// The end marker (an X where the episode ended).
    pub end: Rgb<u8>,
    pub target: Rgb<u8>,
    /// The goal region's view points.
    pub view_point: Rgb<u8>,
    /// The boxes and labels of the scene's other objects.
    pub object: Rgb<u8>,
    pub decision: Rgb<u8>,
    pub ink: Rgb<u8>,
    /// Pixels per metre, lowered when the map would exceed `max_side` pixels.
    pub pixels_per_metre: f32,
    pub max_side: u32,
    /// Draw the other objects' boxes and category labels.
    pub objects: bool,
    /// Draw the legend under the map.
    pub legend: bool,
}

impl Default for PlotStyle {
    fn default() -> Self {
        Self {
            free: Rgb([225, 225, 225]),
            blocked: Rgb([70, 70, 70]),
            background: Rgb([255, 255, 255]),
            path: Rgb([235, 130, 0]),
            start: Rgb([0, 170, 0]),
            end: Rgb([170, 0, 190]),
            target: Rgb([220, 0, 0]),
            view_point: Rgb([0, 190, 190]),
            object: Rgb([120, 95, 60]),
            decision: Rgb([0, 80, 230]),
            ink: Rgb([0, 0, 0]),
            pixels_per_metre: 50.0,
            max_side: 1600,
            objects: true,
            legend: true,
        }
    }
}

/// Where things landed in a plot: the mapping from the world's (x, z) to pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotInfo {
    pub width: u32,
    pub height: u32,
    /// Height of the map above the legend strip.
    pub map_height: u32,
    pub pixels_per_metre: f32,
    /// World x and z at the image's top-left corner (x grows right, z grows down).
    pub min_x: f32,
    pub min_z: f32,
    /// Pixel boxes `[x0, y0, x1, y1]` of the target objects.
    pub target_boxes_px: Vec<[u32; 4]>,
    /// Pixel boxes of the other objects drawn, with their labels.
    pub object_boxes_px: Vec<([u32; 4], String)>,
    pub path_points: usize,
    pub decision_points: usize,
    /// Where each decision's number was written (its top-left pixel), in order.
    pub decision_labels_px: Vec<(String, (u32, u32))>,
    pub view_points: usize,
    /// The end of the path (the X marker).
    pub end_px: (u32, u32),
    /// The legend's entries and its box `[x0, y0, x1, y1]` (empty without a legend).
    pub legend: Vec<String>,
    pub legend_px: Option<[u32; 4]>,
    pub scene: String,
    pub target: String,
    /// The log was cut short ([`ReadLog::truncated`]): the plot shows what was read before.
    pub truncated: Option<String>,
}

impl PlotInfo {
    /// The pixel of world point (x, z), clamped into the image.
    pub fn pixel_of(&self, x: f32, z: f32) -> (u32, u32) {
        let (px, py) = self.pixel_f(x, z);
        (
            px.round().clamp(0.0, self.width as f32 - 1.0) as u32,
            py.round().clamp(0.0, self.height as f32 - 1.0) as u32,
        )
    }

    fn pixel_f(&self, x: f32, z: f32) -> (f32, f32) {
        (
            (x - self.min_x) * self.pixels_per_metre,
            (z - self.min_z) * self.pixels_per_metre,
        )
    }
}

/// Plots the episode log at `mcap_path` into `out` (PNG, or SVG for a `.svg` name) with the
/// default style.
pub fn plot_episode(
    mcap_path: impl AsRef<Path>,
    out: impl AsRef<Path>,
) -> Result<PlotInfo, PlotError> {
    let out = out.as_ref();
    plot_episode_with(
        mcap_path,
        out,
        &PlotStyle::default(),
        PlotFormat::from_path(out),
    )
}

/// [`plot_episode`] with a chosen style and format.
pub fn plot_episode_with(
    mcap_path: impl AsRef<Path>,
    out: impl AsRef<Path>,
    style: &PlotStyle,
    format: PlotFormat,
) -> Result<PlotInfo, PlotError> {
    let log = read_log(mcap_path)?;
    let (fig, info) = render_figure(&log, style)?;
    write_figure(&fig, out.as_ref(), format)?;
    Ok(info)
}

/// Writes a figure as PNG or SVG.
pub fn write_figure(fig: &Figure, out: &Path, format: PlotFormat) -> Result<(), PlotError> {
    match format {
        PlotFormat::Png => fig
            .to_image()
            .save_with_format(out, image::ImageFormat::Png)
            .map_err(|source| PlotError::Write {
                path: out.to_path_buf(),
                source,
            }),
        PlotFormat::Svg => {
            std::fs::write(out, fig.to_svg()).map_err(|source| PlotError::WriteSvg {
                path: out.to_path_buf(),
                source,
            })
        }
    }
}

/// Rebuilds the scene a log names (see the module doc).
pub fn scene_of(source: &str, z_up: bool) -> Result<Scene, PlotError> {
    let err = |detail: String| PlotError::Scene {
        scene: source.to_string(),
        detail,
    };
    if let Some(rest) = source.strip_prefix("generated:house-seed") {
        let (seed, rooms, relocate) = rest
            .split_once("-rooms")
            .and_then(|(s, r)| {
                let (r, relocate) = match r.split_once("-relocated-") {
                    Some((r, c)) => (r, Some(c.to_string())),
                    None => (r, None),
                };
                Some((s.parse::<u64>().ok()?, r.parse::<usize>().ok()?, relocate))
            })
            .ok_or_else(|| {
                err("expected generated:house-seed{S}-rooms{K}[-relocated-{category}]".into())
            })?;
        return generate_house(&HouseSpec {
            seed,
            rooms,
            furniture_dir: None,
            relocate,
        })
        .map_err(|e| err(e.to_string()));
    }
    load_scene(
        Path::new(source),
        &LoadOptions {
            up_axis: if z_up { UpAxis::Z } else { UpAxis::Y },
            ..Default::default()
        },
    )
    .map_err(|e| err(e.to_string()))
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
    let bad = |key: &'static str| {
        move |e: &dyn std::fmt::Display| PlotError::BadMetadata {
            key,
            detail: e.to_string(),
        }
    };
    let num = |key: &'static str| -> Result<Option<f32>, PlotError> {
        md.get(key)
            .map(|v| v.parse::<f32>().map_err(|e| bad(key)(&e)))
            .transpose()
    };
    let generated = source.starts_with("generated:");
    let cell = num("cell_size")?.unwrap_or(0.05);
    let floor = num("floor_y")?.or(generated.then_some(0.0));
    let embodiment: Embodiment = match md.get("embodiment") {
        Some(j) => serde_json::from_str(j).map_err(|e| bad("embodiment")(&e))?,
        None => Embodiment::default(),
    };
    let z_up = md.get("z_up").is_some_and(|v| v == "true");
    let scene = Arc::new(scene_of(&source, z_up)?);
    let sim =
        Simulator::new(scene.clone(), embodiment, cell, floor).map_err(|e| PlotError::Scene {
            scene: source.clone(),
            detail: e.to_string(),
        })?;

    // the path: the final trajectory message, else the poses one by one
    let mut path: Vec<(f32, f32)> = match log.on_topic("/agent/trajectory").last() {
        Some(m) => m
            .decode::<PosesInFrame>()?
            .poses
            .iter()
            .filter_map(|p| p.position.map(|v| (v.x as f32, v.z as f32)))
            .collect(),
        None => Vec::new(),
    };
    if path.is_empty() {
        for m in log.on_topic("/agent/pose") {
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
            let s: AgentState = serde_json::from_str(j).map_err(|e| bad("start")(&e))?;
            (s.position.x, s.position.z)
        }
        None => path[0],
    };
    let decisions: Vec<(f32, f32)> = log
        .on_topic("/panonav/decision")
        .filter_map(|m| {
            let v = m.json().ok()?;
            let p = v.get("position")?.as_array()?;
            Some((p.first()?.as_f64()? as f32, p.get(2)?.as_f64()? as f32))
        })
        .collect();
    let goal = match md.get("goal") {
        Some(j) => serde_json::from_str::<PlotGoal>(j).map_err(|e| bad("goal")(&e))?,
        None => PlotGoal::recompute(&sim, &target).unwrap_or_default(),
    };
    let objects = scene_objects(&scene, &goal.category);
    let targets = goal.aabbs();
    let view_points: Vec<(f32, f32)> = goal.view_points.iter().map(|p| (p[0], p[1])).collect();
    let (fig, mut info) = draw_figure(
        &PlotInput {
            grid: &sim.grid,
            objects: &objects,
            targets: &targets,
            view_points: &view_points,
            path: &path,
            start,
            decisions: &decisions,
            scene: source,
            target,
        },
        style,
    );
    info.truncated = log.truncated.clone();
    Ok((fig, info))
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

/// An object drawn as a labelled box.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotObject {
    pub label: String,
    pub bounds: Aabb,
}

/// What a plot shows, in world (x, z) metres.
#[derive(Debug, Clone)]
pub struct PlotInput<'a> {
    pub grid: &'a NavGrid,
    /// The scene's other objects (labelled boxes).
    pub objects: &'a [PlotObject],
    /// The goal objects' boxes.
    pub targets: &'a [Aabb],
    /// The goal region: view points (x, z).
    pub view_points: &'a [(f32, f32)],
    pub path: &'a [(f32, f32)],
    pub start: (f32, f32),
    pub decisions: &'a [(f32, f32)],
    pub scene: String,
    pub target: String,
}

/// [`draw_figure`] drawn into an image.
pub fn draw_plot(input: &PlotInput, style: &PlotStyle) -> (RgbImage, PlotInfo) {
    let (fig, info) = draw_figure(input, style);
    (fig.to_image(), info)
}

/// Lays out a top-down figure: the navigable floor (the raster base), the other objects'
/// labelled boxes, the goal region's view points, the target boxes, the path, the numbered
/// decision points, the start and end markers, and under the map a scale bar and a legend.
pub fn draw_figure(input: &PlotInput, style: &PlotStyle) -> (Figure, PlotInfo) {
    let PlotInput {
        grid,
        objects,
        targets,
        view_points,
        path,
        start,
        decisions,
        ..
    } = input.clone();
    // extent: the grid, the path and the targets, with a margin
    let mut lo = (grid.origin_x, grid.origin_z);
    let mut hi = (
        grid.origin_x + grid.nx as f32 * grid.cell_size,
        grid.origin_z + grid.nz as f32 * grid.cell_size,
    );
    let pts = path
        .iter()
        .chain(decisions)
        .chain(view_points)
        .copied()
        .chain(std::iter::once(start))
        .chain(
            targets
                .iter()
                .flat_map(|b| [(b.min.x, b.min.z), (b.max.x, b.max.z)]),
        );
    for (x, z) in pts {
        if x.is_finite() && z.is_finite() {
            lo = (lo.0.min(x), lo.1.min(z));
            hi = (hi.0.max(x), hi.1.max(z));
        }
    }
    let margin = 0.5;
    let (min_x, min_z) = (lo.0 - margin, lo.1 - margin);
    let (w_m, h_m) = (hi.0 - lo.0 + 2.0 * margin, hi.1 - lo.1 + 2.0 * margin);
    let ppm = style
        .pixels_per_metre
        .min(style.max_side as f32 / w_m.max(h_m))
        .max(1.0);
    let width = (w_m * ppm).ceil().max(160.0) as u32;
    let map_height = (h_m * ppm).ceil().max(16.0) as u32;
    // labels: 5x7 glyphs at scale 2 on figures wide enough, else 1
    let ts: u32 = if width >= 480 { 2 } else { 1 };
    let small: u32 = 1;

    // the legend's entries (only what is drawn), laid out in rows under the map
    let n_obj = if style.objects { objects.len() } else { 0 };
    let mut entries: Vec<(Swatch, String)> = vec![(Swatch::Path, "path".into())];
    entries.push((Swatch::Start, "start".into()));
    entries.push((Swatch::End, "end".into()));
    if !decisions.is_empty() {
        entries.push((Swatch::Decision, "decision points, in order".into()));
    }
    if !targets.is_empty() {
        entries.push((Swatch::Target, format!("target: {}", input.target)));
    }
    if !view_points.is_empty() {
        entries.push((
            Swatch::ViewPoints,
            format!("goal region ({} view points)", view_points.len()),
        ));
    }
    if n_obj > 0 {
        entries.push((Swatch::Object, "other objects".into()));
    }
    let row_h = (7 * ts + 8) as f32;
    let swatch_w = 18.0;
    let bar_metres = [0.5f32, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0]
        .into_iter()
        .rev()
        .find(|m| m * ppm <= width as f32 / 5.0)
        .unwrap_or(0.5);
    let bar_label = if bar_metres < 1.0 {
        "0.5 m".to_string()
    } else {
        format!("{bar_metres:.0} m")
    };
    let bar_len = (bar_metres * ppm).round();
    let mut layout: Vec<(f32, f32, usize)> = Vec::new(); // (x, row top, entry)
    let top0 = map_height as f32 + 6.0;
    // the scale bar takes the start of the first row
    let mut x = 10.0 + bar_len + 8.0 + label_size(&bar_label, ts).0 as f32 + 24.0;
    let mut row = 0usize;
    if style.legend {
        for (i, (_, text)) in entries.iter().enumerate() {
            let w = swatch_w + 6.0 + label_size(text, ts).0 as f32 + 18.0;
            if x + w > width as f32 - 6.0 && x > 10.0 {
                row += 1;
                x = 10.0;
            }
            layout.push((x, top0 + row as f32 * row_h, i));
            x += w;
        }
    }
    let strip = 6.0 + (row as f32 + 1.0) * row_h + 4.0;
    let height = map_height + strip.ceil() as u32;

    let mut info = PlotInfo {
        width,
        height,
        map_height,
        pixels_per_metre: ppm,
        min_x,
        min_z,
        target_boxes_px: Vec::new(),
        object_boxes_px: Vec::new(),
        path_points: path.len(),
        decision_points: decisions.len(),
        decision_labels_px: Vec::new(),
        view_points: view_points.len(),
        end_px: (0, 0),
        legend: Vec::new(),
        legend_px: None,
        scene: input.scene.clone(),
        target: input.target.clone(),
        truncated: None,
    };
    let mut base = RgbImage::from_pixel(width, height, style.background);
    // floor: each pixel shows the cell under its centre
    for py in 0..map_height {
        for px in 0..width {
            let x = min_x + (px as f32 + 0.5) / ppm;
            let z = min_z + (py as f32 + 0.5) / ppm;
            let fx = ((x - grid.origin_x) / grid.cell_size).floor();
            let fz = ((z - grid.origin_z) / grid.cell_size).floor();
            if fx < 0.0 || fz < 0.0 || fx as usize >= grid.nx || fz as usize >= grid.nz {
                continue;
            }
            let c = fz as usize * grid.nx + fx as usize;
            base.put_pixel(
                px,
                py,
                if grid.free[c] {
                    style.free
                } else {
                    style.blocked
                },
            );
        }
    }
    let mut shapes = Vec::new();
    let white = style.background;
    let px_box = |info: &PlotInfo, b: &Aabb| {
        let (x0, y0) = info.pixel_of(b.min.x, b.min.z);
        let (x1, y1) = info.pixel_of(b.max.x, b.max.z);
        [x0, y0.min(map_height - 1), x1, y1.min(map_height - 1)]
    };
    // the other objects: thin boxes with their category
    if style.objects {
        for o in objects {
            let b = px_box(&info, &o.bounds);
            shapes.push(Shape::Outline {
                x0: b[0] as f32,
                y0: b[1] as f32,
                x1: b[2] as f32,
                y1: b[3] as f32,
                width: 1.0,
                colour: style.object,
            });
            info.object_boxes_px.push((b, o.label.clone()));
        }
    }
    // the goal region under the target boxes
    if !view_points.is_empty() {
        let r = (0.35 * grid.cell_size * ppm).clamp(1.0, 3.0);
        shapes.push(Shape::Dots {
            pts: view_points
                .iter()
                .map(|&(x, z)| info.pixel_f(x, z))
                .collect(),
            r,
            colour: style.view_point,
        });
    }
    for b in targets {
        let b = px_box(&info, b);
        shapes.push(Shape::Outline {
            x0: b[0] as f32,
            y0: b[1] as f32,
            x1: b[2] as f32,
            y1: b[3] as f32,
            width: 2.0,
            colour: style.target,
        });
        info.target_boxes_px.push(b);
    }
    // the path, then the decision points with their numbers, then start and end
    shapes.push(Shape::Line {
        pts: path.iter().map(|&(x, z)| info.pixel_f(x, z)).collect(),
        hw: 1.2,
        colour: style.path,
    });
    for &(x, z) in decisions {
        let c = info.pixel_f(x, z);
        shapes.push(Shape::Disk {
            c,
            r: 3.5,
            colour: style.decision,
            border: Some(white),
        });
    }
    let end = *path.last().unwrap_or(&start);
    let end_c = info.pixel_f(end.0, end.1);
    info.end_px = info.pixel_of(end.0, end.1);
    shapes.push(Shape::Cross {
        c: end_c,
        r: 5.0,
        hw: 1.3,
        colour: style.end,
    });
    shapes.push(Shape::Disk {
        c: info.pixel_f(start.0, start.1),
        r: 5.5,
        colour: style.start,
        border: Some(white),
    });
    // labels last, so that nothing covers them: object categories, target, decision numbers
    if style.objects {
        for (b, label) in &info.object_boxes_px {
            shapes.push(Shape::Text {
                x: b[0] as f32 + 2.0,
                y: b[1] as f32 + 2.0,
                text: label.clone(),
                scale: small,
                colour: style.object,
                halo: Some(white),
            });
        }
    }
    for b in &info.target_boxes_px {
        let (_, h) = label_size(&input.target, ts);
        shapes.push(Shape::Text {
            x: b[0] as f32,
            y: (b[1] as f32 - h as f32 - 3.0).max(0.0),
            text: input.target.clone(),
            scale: ts,
            colour: style.target,
            halo: Some(white),
        });
    }
    for (i, &(x, z)) in decisions.iter().enumerate() {
        let (cx, cy) = info.pixel_f(x, z);
        let text = (i + 1).to_string();
        let at = ((cx + 5.0).max(0.0), (cy - 5.0 - 7.0 * ts as f32).max(0.0));
        shapes.push(Shape::Text {
            x: at.0,
            y: at.1,
            text: text.clone(),
            scale: ts,
            colour: style.decision,
            halo: Some(white),
        });
        info.decision_labels_px
            .push((text, (at.0.round() as u32, at.1.round() as u32)));
    }
    // the strip: scale bar, legend
    let bar_y = top0 + (7 * ts) as f32 / 2.0;
    shapes.push(Shape::Fill {
        x0: 10.0,
        y0: bar_y - 1.0,
        x1: 10.0 + bar_len,
        y1: bar_y + 1.0,
        colour: style.ink,
        border: None,
    });
    for x in [10.0, 10.0 + bar_len] {
        shapes.push(Shape::Fill {
            x0: x,
            y0: bar_y - 5.0,
            x1: x,
            y1: bar_y + 2.0,
            colour: style.ink,
            border: None,
        });
    }
    shapes.push(Shape::Text {
        x: 10.0 + bar_len + 8.0,
        y: top0,
        text: bar_label,
        scale: ts,
        colour: style.ink,
        halo: None,
    });
    if style.legend {
        for &(x, top, i) in &layout {
            let (swatch, text) = &entries[i];
            let cy = top + (7 * ts) as f32 / 2.0;
            let cx = x + swatch_w / 2.0;
            match swatch {
                Swatch::Path => shapes.push(Shape::Line {
                    pts: vec![(x, cy), (x + swatch_w, cy)],
                    hw: 1.2,
                    colour: style.path,
                }),
                Swatch::Start => shapes.push(Shape::Disk {
                    c: (cx, cy),
                    r: 5.5,
                    colour: style.start,
                    border: None,
                }),
                Swatch::End => shapes.push(Shape::Cross {
                    c: (cx, cy),
                    r: 5.0,
                    hw: 1.3,
                    colour: style.end,
                }),
                Swatch::Decision => shapes.push(Shape::Disk {
                    c: (cx, cy),
                    r: 3.5,
                    colour: style.decision,
                    border: None,
                }),
                Swatch::Target => shapes.push(Shape::Outline {
                    x0: x + 2.0,
                    y0: cy - 6.0,
                    x1: x + swatch_w - 2.0,
                    y1: cy + 6.0,
                    width: 2.0,
                    colour: style.target,
                }),
                Swatch::ViewPoints => shapes.push(Shape::Dots {
                    pts: (0..4)
                        .flat_map(|i| {
                            (0..3)
                                .map(move |j| (x + 3.0 + 4.0 * i as f32, cy - 4.0 + 4.0 * j as f32))
                        })
                        .collect(),
                    r: 1.2,
                    colour: style.view_point,
                }),
                Swatch::Object => shapes.push(Shape::Outline {
                    x0: x + 2.0,
                    y0: cy - 6.0,
                    x1: x + swatch_w - 2.0,
                    y1: cy + 6.0,
                    width: 1.0,
                    colour: style.object,
                }),
            }
            shapes.push(Shape::Text {
                x: x + swatch_w + 6.0,
                y: top,
                text: text.clone(),
                scale: ts,
                colour: style.ink,
                halo: None,
            });
            info.legend.push(text.clone());
        }
        if !layout.is_empty() {
            info.legend_px = Some([0, map_height, width - 1, height - 1]);
        }
    }
    (Figure { base, shapes }, info)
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
    let objects = scene_objects(&sim.scene, &goal.category);
    let targets = goal.aabbs();
    let view_points: Vec<(f32, f32)> = goal.view_points.iter().map(|p| (p[0], p[1])).collect();
    let path: Vec<(f32, f32)> = path.iter().map(|p| (p[0], p[2])).collect();
    let decisions: Vec<(f32, f32)> = decisions.iter().map(|p| (p[0], p[2])).collect();
    let s = sim.start_state().position;
    draw_plot(
        &PlotInput {
            grid: &sim.grid,
            objects: &objects,
            targets: &targets,
            view_points: &view_points,
            path: &path,
            start: (s.x, s.z),
            decisions: &decisions,
            scene: sim.scene.source.display().to_string(),
            target: target.to_string(),
        },
        &PlotStyle {
            pixels_per_metre: 40.0,
            max_side: 640,
            ..Default::default()
        },
    )
    .0
}

#[derive(Debug, Clone, Copy)]
enum Swatch {
    Path,
    Start,
    End,
    Decision,
    Target,
    ViewPoints,
    Object,
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn pixels_map_world_x_right_and_z_down() {
        let info = PlotInfo {
            width: 100,
            height: 50,
            map_height: 50,
            pixels_per_metre: 10.0,
            min_x: -2.0,
            min_z: 1.0,
            target_boxes_px: vec![],
            object_boxes_px: vec![],
            path_points: 0,
            decision_points: 0,
            decision_labels_px: vec![],
            view_points: 0,
            end_px: (0, 0),
            legend: vec![],
            legend_px: None,
            scene: String::new(),
            target: String::new(),
            truncated: None,
        };
        assert_eq!(info.pixel_of(-2.0, 1.0), (0, 0));
        assert_eq!(info.pixel_of(0.0, 2.0), (20, 10));
        assert_eq!(info.pixel_of(100.0, -5.0), (99, 0), "clamped");
    }

    #[test]
    fn formats_follow_the_file_name_or_the_flag() {
        assert_eq!(PlotFormat::from_path(Path::new("a/b.SVG")), PlotFormat::Svg);
        assert_eq!(PlotFormat::from_path(Path::new("a/b.png")), PlotFormat::Png);
        assert_eq!(PlotFormat::from_path(Path::new("b")), PlotFormat::Png);
        assert_eq!("svg".parse::<PlotFormat>(), Ok(PlotFormat::Svg));
        assert!("pdf"
            .parse::<PlotFormat>()
            .unwrap_err()
            .contains("png or svg"));
    }

    #[test]
    fn a_log_without_episode_metadata_is_refused() {
        let err = render_plot(&ReadLog::default(), &PlotStyle::default()).unwrap_err();
        assert!(err.to_string().contains("episode metadata"), "{err}");
    }
}
