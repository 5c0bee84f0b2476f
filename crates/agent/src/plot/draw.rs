//! Laying out a top-down figure, in stages: [`Frame::fit`] (the world extent and the scale),
//! [`Legend::lay_out`] (the strip under the map: scale bar and legend rows), the floor raster,
//! the map's marks (objects, goal region, targets, path, decisions, start and end), the labels
//! over them, and the strip itself.

use super::figure::{label_size, Figure, Shape};
use super::{PlotInfo, PlotStyle};
use image::RgbImage;
use panonav_sim::{Aabb, NavGrid};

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
    let frame = Frame::fit(input, style);
    let legend = Legend::lay_out(input, style, &frame);
    let mut info = PlotInfo {
        width: frame.width,
        height: legend.height,
        map_height: frame.map_height,
        pixels_per_metre: frame.ppm,
        min_x: frame.min_x,
        min_z: frame.min_z,
        target_boxes_px: Vec::new(),
        object_boxes_px: Vec::new(),
        path_points: input.path.len(),
        decision_points: input.decisions.len(),
        decision_labels_px: Vec::new(),
        view_points: input.view_points.len(),
        end_px: (0, 0),
        legend: Vec::new(),
        legend_px: None,
        scene: input.scene.clone(),
        target: input.target.clone(),
        truncated: None,
    };
    let base = floor_raster(input.grid, style, &info);
    let mut shapes = Vec::new();
    draw_marks(input, style, &mut info, &mut shapes);
    draw_labels(input, style, frame.text_scale, &mut info, &mut shapes);
    legend.draw(style, &frame, &mut info, &mut shapes);
    (Figure { base, shapes }, info)
}

/// The map's window on the world and its scale.
struct Frame {
    min_x: f32,
    min_z: f32,
    /// Pixels per metre.
    ppm: f32,
    width: u32,
    /// Height of the map above the strip.
    map_height: u32,
    /// Scale of the labels' 5x7 glyphs: 2 on figures wide enough, else 1.
    text_scale: u32,
}

impl Frame {
    /// The extent of the grid, the path, the decisions, the goal region and the targets, with
    /// a margin, at the style's scale (lowered to keep within `max_side`).
    fn fit(input: &PlotInput, style: &PlotStyle) -> Self {
        let grid = input.grid;
        let mut lo = (grid.origin_x, grid.origin_z);
        let mut hi = (
            grid.origin_x + grid.nx as f32 * grid.cell_size,
            grid.origin_z + grid.nz as f32 * grid.cell_size,
        );
        let pts = input
            .path
            .iter()
            .chain(input.decisions)
            .chain(input.view_points)
            .copied()
            .chain(std::iter::once(input.start))
            .chain(
                input
                    .targets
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
        let (w_m, h_m) = (hi.0 - lo.0 + 2.0 * margin, hi.1 - lo.1 + 2.0 * margin);
        let ppm = style
            .pixels_per_metre
            .min(style.max_side as f32 / w_m.max(h_m))
            .max(1.0);
        let width = (w_m * ppm).ceil().max(160.0) as u32;
        Self {
            min_x: lo.0 - margin,
            min_z: lo.1 - margin,
            ppm,
            width,
            map_height: (h_m * ppm).ceil().max(16.0) as u32,
            text_scale: if width >= 480 { 2 } else { 1 },
        }
    }
}

/// One legend entry's mark.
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

/// The strip under the map: a scale bar, then the legend's entries in rows.
struct Legend {
    /// Only what the figure draws.
    entries: Vec<(Swatch, String)>,
    /// (x, row top, entry) of each entry laid out (none without a legend).
    placed: Vec<(f32, f32, usize)>,
    /// Top of the first row.
    top: f32,
    bar_len: f32,
    bar_label: String,
    /// The whole figure's height, strip included.
    height: u32,
}

impl Legend {
    const SWATCH_W: f32 = 18.0;

    fn lay_out(input: &PlotInput, style: &PlotStyle, frame: &Frame) -> Self {
        let ts = frame.text_scale;
        let width = frame.width as f32;
        let n_obj = if style.objects {
            input.objects.len()
        } else {
            0
        };
        let mut entries: Vec<(Swatch, String)> = vec![(Swatch::Path, "path".into())];
        entries.push((Swatch::Start, "start".into()));
        entries.push((Swatch::End, "end".into()));
        if !input.decisions.is_empty() {
            entries.push((Swatch::Decision, "decision points, in order".into()));
        }
        if !input.targets.is_empty() {
            entries.push((Swatch::Target, format!("target: {}", input.target)));
        }
        if !input.view_points.is_empty() {
            entries.push((
                Swatch::ViewPoints,
                format!("goal region ({} view points)", input.view_points.len()),
            ));
        }
        if n_obj > 0 {
            entries.push((Swatch::Object, "other objects".into()));
        }
        let row_h = (7 * ts + 8) as f32;
        let bar_metres = [0.5f32, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0]
            .into_iter()
            .rev()
            .find(|m| m * frame.ppm <= width / 5.0)
            .unwrap_or(0.5);
        let bar_label = if bar_metres < 1.0 {
            "0.5 m".to_string()
        } else {
            format!("{bar_metres:.0} m")
        };
        let bar_len = (bar_metres * frame.ppm).round();
        let mut placed = Vec::new();
        let top = frame.map_height as f32 + 6.0;
        // the scale bar takes the start of the first row
        let mut x = 10.0 + bar_len + 8.0 + label_size(&bar_label, ts).0 as f32 + 24.0;
        let mut row = 0usize;
        if style.legend {
            for (i, (_, text)) in entries.iter().enumerate() {
                let w = Self::SWATCH_W + 6.0 + label_size(text, ts).0 as f32 + 18.0;
                if x + w > width - 6.0 && x > 10.0 {
                    row += 1;
                    x = 10.0;
                }
                placed.push((x, top + row as f32 * row_h, i));
                x += w;
            }
        }
        let strip = 6.0 + (row as f32 + 1.0) * row_h + 4.0;
        Self {
            entries,
            placed,
            top,
            bar_len,
            bar_label,
            height: frame.map_height + strip.ceil() as u32,
        }
    }

    /// The scale bar with its length, then each entry's swatch and text.
    fn draw(self, style: &PlotStyle, frame: &Frame, info: &mut PlotInfo, shapes: &mut Vec<Shape>) {
        let ts = frame.text_scale;
        let bar_y = self.top + (7 * ts) as f32 / 2.0;
        shapes.push(Shape::Fill {
            x0: 10.0,
            y0: bar_y - 1.0,
            x1: 10.0 + self.bar_len,
            y1: bar_y + 1.0,
            colour: style.ink,
            border: None,
        });
        for x in [10.0, 10.0 + self.bar_len] {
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
            x: 10.0 + self.bar_len + 8.0,
            y: self.top,
            text: self.bar_label,
            scale: ts,
            colour: style.ink,
            halo: None,
        });
        if !style.legend {
            return;
        }
        let sw = Self::SWATCH_W;
        for &(x, top, i) in &self.placed {
            let (swatch, text) = &self.entries[i];
            let cy = top + (7 * ts) as f32 / 2.0;
            let cx = x + sw / 2.0;
            shapes.push(match swatch {
                Swatch::Path => Shape::Line {
                    pts: vec![(x, cy), (x + sw, cy)],
                    hw: 1.2,
                    colour: style.path,
                },
                Swatch::Start => Shape::Disk {
                    c: (cx, cy),
                    r: 5.5,
                    colour: style.start,
                    border: None,
                },
                Swatch::End => Shape::Cross {
                    c: (cx, cy),
                    r: 5.0,
                    hw: 1.3,
                    colour: style.end,
                },
                Swatch::Decision => Shape::Disk {
                    c: (cx, cy),
                    r: 3.5,
                    colour: style.decision,
                    border: None,
                },
                Swatch::Target => Shape::Outline {
                    x0: x + 2.0,
                    y0: cy - 6.0,
                    x1: x + sw - 2.0,
                    y1: cy + 6.0,
                    width: 2.0,
                    colour: style.target,
                },
                Swatch::ViewPoints => Shape::Dots {
                    pts: (0..4)
                        .flat_map(|i| {
                            (0..3)
                                .map(move |j| (x + 3.0 + 4.0 * i as f32, cy - 4.0 + 4.0 * j as f32))
                        })
                        .collect(),
                    r: 1.2,
                    colour: style.view_point,
                },
                Swatch::Object => Shape::Outline {
                    x0: x + 2.0,
                    y0: cy - 6.0,
                    x1: x + sw - 2.0,
                    y1: cy + 6.0,
                    width: 1.0,
                    colour: style.object,
                },
            });
            shapes.push(Shape::Text {
                x: x + sw + 6.0,
                y: top,
                text: text.clone(),
                scale: ts,
                colour: style.ink,
                halo: None,
            });
            info.legend.push(text.clone());
        }
        if !self.placed.is_empty() {
            info.legend_px = Some([0, info.map_height, info.width - 1, info.height - 1]);
        }
    }
}

/// The base raster: the background, and on the map each pixel the grid column under its centre
/// (free on some storey, or blocked).
fn floor_raster(grid: &NavGrid, style: &PlotStyle, info: &PlotInfo) -> RgbImage {
    let mut base = RgbImage::from_pixel(info.width, info.height, style.background);
    let ppm = info.pixels_per_metre;
    for py in 0..info.map_height {
        for px in 0..info.width {
            let x = info.min_x + (px as f32 + 0.5) / ppm;
            let z = info.min_z + (py as f32 + 0.5) / ppm;
            let fx = ((x - grid.origin_x) / grid.cell_size).floor();
            let fz = ((z - grid.origin_z) / grid.cell_size).floor();
            if fx < 0.0 || fz < 0.0 || fx as usize >= grid.nx || fz as usize >= grid.nz {
                continue;
            }
            // a column is free where any storey has free floor (storeys are drawn over each other)
            let k = fz as usize * grid.nx + fx as usize;
            base.put_pixel(
                px,
                py,
                if grid.spans(k).any(|s| grid.free[s]) {
                    style.free
                } else {
                    style.blocked
                },
            );
        }
    }
    base
}

/// A box's pixel corners `[x0, y0, x1, y1]`, kept on the map.
fn px_box(info: &PlotInfo, b: &Aabb) -> [u32; 4] {
    let (x0, y0) = info.pixel_of(b.min.x, b.min.z);
    let (x1, y1) = info.pixel_of(b.max.x, b.max.z);
    let bottom = info.map_height - 1;
    [x0, y0.min(bottom), x1, y1.min(bottom)]
}

/// The map's marks, bottom to top: the other objects' boxes, the goal region, the target
/// boxes, the path, the decision points, the end and the start.
fn draw_marks(input: &PlotInput, style: &PlotStyle, info: &mut PlotInfo, shapes: &mut Vec<Shape>) {
    let white = style.background;
    if style.objects {
        for o in input.objects {
            let b = px_box(info, &o.bounds);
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
    if !input.view_points.is_empty() {
        let r = (0.35 * input.grid.cell_size * info.pixels_per_metre).clamp(1.0, 3.0);
        shapes.push(Shape::Dots {
            pts: input
                .view_points
                .iter()
                .map(|&(x, z)| info.pixel_f(x, z))
                .collect(),
            r,
            colour: style.view_point,
        });
    }
    for b in input.targets {
        let b = px_box(info, b);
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
    shapes.push(Shape::Line {
        pts: input
            .path
            .iter()
            .map(|&(x, z)| info.pixel_f(x, z))
            .collect(),
        hw: 1.2,
        colour: style.path,
    });
    for &(x, z) in input.decisions {
        shapes.push(Shape::Disk {
            c: info.pixel_f(x, z),
            r: 3.5,
            colour: style.decision,
            border: Some(white),
        });
    }
    let end = *input.path.last().unwrap_or(&input.start);
    info.end_px = info.pixel_of(end.0, end.1);
    shapes.push(Shape::Cross {
        c: info.pixel_f(end.0, end.1),
        r: 5.0,
        hw: 1.3,
        colour: style.end,
    });
    shapes.push(Shape::Disk {
        c: info.pixel_f(input.start.0, input.start.1),
        r: 5.5,
        colour: style.start,
        border: Some(white),
    });
}

/// The labels, last so that nothing covers them: object categories, the target's name over
/// each target box, the decisions' numbers.
fn draw_labels(
    input: &PlotInput,
    style: &PlotStyle,
    ts: u32,
    info: &mut PlotInfo,
    shapes: &mut Vec<Shape>,
) {
    let white = style.background;
    if style.objects {
        for (b, label) in &info.object_boxes_px {
            shapes.push(Shape::Text {
                x: b[0] as f32 + 2.0,
                y: b[1] as f32 + 2.0,
                text: label.clone(),
                scale: 1,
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
    for (i, &(x, z)) in input.decisions.iter().enumerate() {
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
}
