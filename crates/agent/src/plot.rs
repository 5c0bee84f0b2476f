//! Top-down trajectory plots of an episode log: the navigable floor (rebuilt from the scene the
//! log names), the walked path, the start, the target objects' boxes, the decision points and a
//! scale bar, drawn into a PNG with no plotting library.
//!
//! The log must carry the `episode` metadata record of [`crate::episode::episode_metadata`]
//! (`scene`, `target`, `start`, and optionally `cell_size`, `floor_y`, `embodiment`, `z_up`).
//! A scene named `generated:house-seed{S}-rooms{K}` is generated again; any other name is
//! loaded as a scene file.

use crate::mcap_log::foxglove::{PoseInFrame, PosesInFrame};
use crate::mcap_log::{read_log, LogError, ReadLog};
use image::{Rgb, RgbImage};
use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::scene::UpAxis;
use panonav_sim::{
    load_scene, Aabb, AgentState, Embodiment, LoadOptions, NavGrid, Scene, Simulator,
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
}

/// Colours and scale of a plot.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotStyle {
    pub free: Rgb<u8>,
    pub blocked: Rgb<u8>,
    pub background: Rgb<u8>,
    pub path: Rgb<u8>,
    pub start: Rgb<u8>,
    pub target: Rgb<u8>,
    pub decision: Rgb<u8>,
    pub ink: Rgb<u8>,
    /// Pixels per metre, lowered when the map would exceed `max_side` pixels.
    pub pixels_per_metre: f32,
    pub max_side: u32,
}

impl Default for PlotStyle {
    fn default() -> Self {
        Self {
            free: Rgb([225, 225, 225]),
            blocked: Rgb([70, 70, 70]),
            background: Rgb([255, 255, 255]),
            path: Rgb([235, 130, 0]),
            start: Rgb([0, 170, 0]),
            target: Rgb([220, 0, 0]),
            decision: Rgb([0, 80, 230]),
            ink: Rgb([0, 0, 0]),
            pixels_per_metre: 50.0,
            max_side: 1600,
        }
    }
}

/// Where things landed in a plot: the mapping from the world's (x, z) to pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotInfo {
    pub width: u32,
    pub height: u32,
    pub pixels_per_metre: f32,
    /// World x and z at the image's top-left corner (x grows right, z grows down).
    pub min_x: f32,
    pub min_z: f32,
    /// Pixel boxes `[x0, y0, x1, y1]` of the target objects.
    pub target_boxes_px: Vec<[u32; 4]>,
    pub path_points: usize,
    pub decision_points: usize,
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

/// Plots the episode log at `mcap_path` into the PNG `out_png` with the default style.
pub fn plot_episode(
    mcap_path: impl AsRef<Path>,
    out_png: impl AsRef<Path>,
) -> Result<PlotInfo, PlotError> {
    plot_episode_with(mcap_path, out_png, &PlotStyle::default())
}

/// [`plot_episode`] with a chosen style.
pub fn plot_episode_with(
    mcap_path: impl AsRef<Path>,
    out_png: impl AsRef<Path>,
    style: &PlotStyle,
) -> Result<PlotInfo, PlotError> {
    let log = read_log(mcap_path)?;
    let (img, info) = render_plot(&log, style)?;
    let out = out_png.as_ref();
    img.save_with_format(out, image::ImageFormat::Png)
        .map_err(|source| PlotError::Write {
            path: out.to_path_buf(),
            source,
        })?;
    Ok(info)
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

/// Draws the plot of a log read into memory.
pub fn render_plot(log: &ReadLog, style: &PlotStyle) -> Result<(RgbImage, PlotInfo), PlotError> {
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
    let targets: Vec<_> = scene
        .find_target(&target)
        .map(|v| v.into_iter().map(|o| o.bounds).collect())
        .unwrap_or_default();
    let (img, mut info) = draw_plot(
        &PlotInput {
            grid: &sim.grid,
            targets: &targets,
            path: &path,
            start,
            decisions: &decisions,
            scene: source,
            target,
        },
        style,
    );
    info.truncated = log.truncated.clone();
    Ok((img, info))
}

/// What a plot shows, in world (x, z) metres.
#[derive(Debug, Clone)]
pub struct PlotInput<'a> {
    pub grid: &'a NavGrid,
    pub targets: &'a [Aabb],
    pub path: &'a [(f32, f32)],
    pub start: (f32, f32),
    pub decisions: &'a [(f32, f32)],
    pub scene: String,
    pub target: String,
}

/// Draws a top-down plot: the navigable floor, the target boxes, the path, the decision
/// points, the start and a scale bar.
pub fn draw_plot(input: &PlotInput, style: &PlotStyle) -> (RgbImage, PlotInfo) {
    let PlotInput {
        grid,
        targets,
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
        .copied()
        .chain(std::iter::once(start))
        .chain(
            targets
                .iter()
                .flat_map(|b| [(b.min.x, b.min.z), (b.max.x, b.max.z)]),
        );
    for (x, z) in pts {
        lo = (lo.0.min(x), lo.1.min(z));
        hi = (hi.0.max(x), hi.1.max(z));
    }
    let margin = 0.5;
    let (min_x, min_z) = (lo.0 - margin, lo.1 - margin);
    let (w_m, h_m) = (hi.0 - lo.0 + 2.0 * margin, hi.1 - lo.1 + 2.0 * margin + 0.6);
    let ppm = style
        .pixels_per_metre
        .min(style.max_side as f32 / w_m.max(h_m))
        .max(1.0);
    let (width, height) = (
        (w_m * ppm).ceil().max(16.0) as u32,
        (h_m * ppm).ceil().max(16.0) as u32,
    );
    let mut info = PlotInfo {
        width,
        height,
        pixels_per_metre: ppm,
        min_x,
        min_z,
        target_boxes_px: Vec::new(),
        path_points: path.len(),
        decision_points: decisions.len(),
        scene: input.scene.clone(),
        target: input.target.clone(),
        truncated: None,
    };
    let mut img = RgbImage::from_pixel(width, height, style.background);

    // floor: each pixel shows the cell under its centre
    for py in 0..height {
        for px in 0..width {
            let x = min_x + (px as f32 + 0.5) / ppm;
            let z = min_z + (py as f32 + 0.5) / ppm;
            let fx = ((x - grid.origin_x) / grid.cell_size).floor();
            let fz = ((z - grid.origin_z) / grid.cell_size).floor();
            if fx < 0.0 || fz < 0.0 || fx as usize >= grid.nx || fz as usize >= grid.nz {
                continue;
            }
            let c = fz as usize * grid.nx + fx as usize;
            img.put_pixel(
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
    // target boxes, red outlines
    for b in targets {
        let (x0, y0) = info.pixel_of(b.min.x, b.min.z);
        let (x1, y1) = info.pixel_of(b.max.x, b.max.z);
        for t in 0..2 {
            rect(
                &mut img,
                x0 + t,
                y0 + t,
                x1.saturating_sub(t),
                y1.saturating_sub(t),
                style.target,
            );
        }
        info.target_boxes_px.push([x0, y0, x1, y1]);
    }
    // the path
    for w in path.windows(2) {
        let a = info.pixel_f(w[0].0, w[0].1);
        let b = info.pixel_f(w[1].0, w[1].1);
        line(&mut img, a, b, 1.2, style.path);
    }
    if path.len() == 1 {
        disk(
            &mut img,
            info.pixel_f(path[0].0, path[0].1),
            1.5,
            style.path,
        );
    }
    for &(x, z) in decisions {
        disk(&mut img, info.pixel_f(x, z), 3.5, style.decision);
    }
    disk(&mut img, info.pixel_f(start.0, start.1), 5.5, style.start);
    scale_bar(&mut img, ppm, style.ink);
    (img, info)
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

fn rect(img: &mut RgbImage, x0: u32, y0: u32, x1: u32, y1: u32, c: Rgb<u8>) {
    for x in x0..=x1.max(x0) {
        put(img, x as i64, y0 as i64, c);
        put(img, x as i64, y1 as i64, c);
    }
    for y in y0..=y1.max(y0) {
        put(img, x0 as i64, y as i64, c);
        put(img, x1 as i64, y as i64, c);
    }
}

fn disk(img: &mut RgbImage, (cx, cy): (f32, f32), r: f32, c: Rgb<u8>) {
    let ri = r.ceil() as i64;
    for dy in -ri..=ri {
        for dx in -ri..=ri {
            if ((dx * dx + dy * dy) as f32) <= r * r {
                put(img, cx.round() as i64 + dx, cy.round() as i64 + dy, c);
            }
        }
    }
}

/// A line of half-width `hw` pixels, by stamping small disks along it.
fn line(img: &mut RgbImage, a: (f32, f32), b: (f32, f32), hw: f32, c: Rgb<u8>) {
    let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
    let n = (len * 2.0).ceil().max(1.0) as usize;
    for i in 0..=n {
        let t = i as f32 / n as f32;
        disk(img, (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)), hw, c);
    }
}

/// A bar of a round length (1, 2 or 5 m, ...) at the bottom left, with its label.
fn scale_bar(img: &mut RgbImage, ppm: f32, ink: Rgb<u8>) {
    let target_px = img.width() as f32 / 5.0;
    let metres = [0.5f32, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0]
        .into_iter()
        .rev()
        .find(|m| m * ppm <= target_px)
        .unwrap_or(0.5);
    let len = (metres * ppm).round() as i64;
    let (x0, y) = (10i64, img.height() as i64 - 12);
    for x in x0..=x0 + len {
        for t in 0..3 {
            put(img, x, y + t, ink);
        }
    }
    for t in -5..3 {
        put(img, x0, y + t, ink);
        put(img, x0 + len, y + t, ink);
    }
    let label = if metres < 1.0 {
        "0.5 m".to_string()
    } else {
        format!("{metres:.0} m")
    };
    text(img, x0 + len + 8, y - 7, &label, 2, ink);
}

/// 3x5 glyphs of the scale bar's label, one row per u8 (bits 2..0 = left..right).
fn glyph(c: char) -> [u8; 5] {
    match c {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '.' => [0, 0, 0, 0, 2],
        'm' => [0, 0, 7, 7, 5],
        _ => [0; 5],
    }
}

fn text(img: &mut RgbImage, x: i64, y: i64, s: &str, scale: i64, ink: Rgb<u8>) {
    for (i, ch) in s.chars().enumerate() {
        let g = glyph(ch);
        let gx = x + i as i64 * 4 * scale;
        for (row, bits) in g.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    for sy in 0..scale {
                        for sx in 0..scale {
                            put(img, gx + col * scale + sx, y + row as i64 * scale + sy, ink);
                        }
                    }
                }
            }
        }
    }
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
            pixels_per_metre: 10.0,
            min_x: -2.0,
            min_z: 1.0,
            target_boxes_px: vec![],
            path_points: 0,
            decision_points: 0,
            scene: String::new(),
            target: String::new(),
            truncated: None,
        };
        assert_eq!(info.pixel_of(-2.0, 1.0), (0, 0));
        assert_eq!(info.pixel_of(0.0, 2.0), (20, 10));
        assert_eq!(info.pixel_of(100.0, -5.0), (99, 0), "clamped");
    }

    #[test]
    fn the_scale_bar_label_is_drawn() {
        let mut img = RgbImage::from_pixel(400, 100, Rgb([255, 255, 255]));
        scale_bar(&mut img, 50.0, Rgb([0, 0, 0]));
        let black = img.pixels().filter(|p| p.0 == [0, 0, 0]).count();
        // a 1 m bar (50 px long, 3 px thick), its ticks and "1 m"
        assert!(black > 150 && black < 400, "{black}");
        assert_eq!(*img.get_pixel(35, 89), Rgb([0, 0, 0]), "on the bar");
    }

    #[test]
    fn a_log_without_episode_metadata_is_refused() {
        let err = render_plot(&ReadLog::default(), &PlotStyle::default()).unwrap_err();
        assert!(err.to_string().contains("episode metadata"), "{err}");
    }
}
