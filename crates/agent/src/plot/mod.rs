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

mod draw;
mod figure;
mod font;
mod grid;
mod source;

pub use draw::{draw_figure, draw_plot, PlotInput, PlotObject};
pub use figure::{Figure, Shape};
pub use grid::{figure_grid, GridCell};
pub use source::{
    progress_map, rebuilt_simulator, render_figure, render_plot, scene_objects, scene_of,
    GoalMarks, PlotGoal,
};

use crate::mcap_log::{read_log, LogError};
use image::Rgb;
use panonav_sim::InvalidValue;
use std::path::{Path, PathBuf};

/// Why a plot could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error(transparent)]
    Log(#[from] LogError),
    #[error(
        "the log has no '{0}' in its episode metadata; was it written by `panonav run --log`?"
    )]
    MissingMetadata(&'static str),
    #[error("the episode metadata '{key}' is unreadable")]
    BadMetadata {
        key: &'static str,
        #[source]
        source: BadValue,
    },
    #[error("cannot rebuild the scene '{scene}'")]
    Scene {
        scene: String,
        #[source]
        source: RebuildError,
    },
    #[error("the log has no trajectory (/agent/trajectory or /agent/pose)")]
    NoPath,
    #[error("cannot write the plot {}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    #[error("cannot write the plot {}", path.display())]
    WriteSvg {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Why an episode metadata value could not be read.
#[derive(Debug, thiserror::Error)]
pub enum BadValue {
    #[error(transparent)]
    Number(#[from] std::num::ParseFloatError),
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

/// Why the scene a log names could not be rebuilt.
#[derive(Debug, thiserror::Error)]
pub enum RebuildError {
    #[error("expected generated:house-seed{{S}}-rooms{{K}}[-relocated-{{category}}]")]
    GeneratedName,
    #[error(transparent)]
    Scene(#[from] panonav_sim::SceneError),
    #[error(transparent)]
    Grid(#[from] panonav_sim::NavError),
    #[error(transparent)]
    Surface(#[from] panonav_sim::SurfaceError),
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
    type Err = InvalidValue;
    fn from_str(s: &str) -> Result<Self, InvalidValue> {
        match s.to_ascii_lowercase().as_str() {
            "png" => Ok(Self::Png),
            "svg" => Ok(Self::Svg),
            _ => Err(InvalidValue(format!(
                "'{s}' is not a figure format; use png or svg"
            ))),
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
    /// The log was cut short ([`crate::mcap_log::ReadLog::truncated`]): the plot shows what was read before.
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

#[cfg(test)]
mod tests {
    use super::*;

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
            .0
            .contains("png or svg"));
    }
}
