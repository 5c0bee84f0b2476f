//! SCAFFOLD dot matrix (Lei et al. 2024, "Scaffolding Coordinates to Promote Vision-Language
//! Coordination in Large Multi-Modal Models").
//!
//! An `h x w` lattice (default 6 rows x 6 columns) of interior points of a `W x H` image:
//! dot (row j, col i), 1-based, row 1 at the top, sits at
//! `x = i * W / (w + 1)`, `y = j * H / (h + 1)`; no dot lies on the border. As in SCAFFOLD's
//! reference code the drawn centre is the integer part of that position, the dot is a filled
//! disc of radius `W / 240` (integer division) and the label `"(row,col)"` is drawn with its
//! top-left at `(x + 3, y)` at `W / 40` pixels per em. Dot and label are black where the pixel
//! under the dot centre in the original image has `R + G + B >= 382.5`, else white.

use crate::text::TextMask;
use image::{Rgb, RgbImage};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Largest number of rows or columns accepted (labels stay legible up to about this).
pub const MAX_GRID: u8 = 30;

/// The size of the dot lattice: `rows` x `cols` (written "6x6", rows first).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct DotGrid {
    pub rows: u8,
    pub cols: u8,
}

impl Default for DotGrid {
    /// 6 rows x 6 columns, SCAFFOLD's default.
    fn default() -> Self {
        Self { rows: 6, cols: 6 }
    }
}

/// A grid description that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DotGridError {
    #[error("cannot read dot grid {0:?}; write it as ROWSxCOLS, e.g. \"6x6\"")]
    Syntax(String),
    #[error(
        "dot grid {rows}x{cols} is out of range; rows and columns must each be 1 to {MAX_GRID}"
    )]
    OutOfRange { rows: u32, cols: u32 },
}

impl DotGrid {
    /// A `rows` x `cols` grid; both must be in 1..=[`MAX_GRID`].
    pub fn new(rows: u8, cols: u8) -> Result<Self, DotGridError> {
        if rows == 0 || cols == 0 || rows > MAX_GRID || cols > MAX_GRID {
            return Err(DotGridError::OutOfRange {
                rows: rows as u32,
                cols: cols as u32,
            });
        }
        Ok(Self { rows, cols })
    }

    /// Every dot as (row, col), row-major from the top-left.
    pub fn dots(self) -> impl Iterator<Item = (u8, u8)> {
        (1..=self.rows).flat_map(move |r| (1..=self.cols).map(move |c| (r, c)))
    }
}

impl FromStr for DotGrid {
    type Err = DotGridError;
    /// "ROWSxCOLS", e.g. "6x6" or "4x8" (4 rows, 8 columns).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim().to_ascii_lowercase();
        let (r, c) = t
            .split_once('x')
            .ok_or_else(|| DotGridError::Syntax(s.to_string()))?;
        let r: u32 = r
            .trim()
            .parse()
            .map_err(|_| DotGridError::Syntax(s.to_string()))?;
        let c: u32 = c
            .trim()
            .parse()
            .map_err(|_| DotGridError::Syntax(s.to_string()))?;
        if r == 0 || c == 0 || r > MAX_GRID as u32 || c > MAX_GRID as u32 {
            return Err(DotGridError::OutOfRange { rows: r, cols: c });
        }
        Ok(Self {
            rows: r as u8,
            cols: c as u8,
        })
    }
}

impl fmt::Display for DotGrid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.rows, self.cols)
    }
}

/// Exact position of dot `(row, col)` (1-based) in a `width x height` image:
/// `(col * W / (cols + 1), row * H / (rows + 1))`.
pub fn dot_center(grid: DotGrid, (row, col): (u8, u8), width: u32, height: u32) -> (f32, f32) {
    (
        col as f32 * width as f32 / (grid.cols as f32 + 1.0),
        row as f32 * height as f32 / (grid.rows as f32 + 1.0),
    )
}

/// The pixel the dot is drawn around: the integer part of [`dot_center`] (SCAFFOLD's `int()`).
pub fn dot_pixel(grid: DotGrid, (row, col): (u8, u8), width: u32, height: u32) -> (u32, u32) {
    (
        (col as u64 * width as u64 / (grid.cols as u64 + 1)) as u32,
        (row as u64 * height as u64 / (grid.rows as u64 + 1)) as u32,
    )
}

/// The dot nearest to pixel position `(x, y)`, as (row, col); positions outside the lattice map
/// to the closest border dot.
pub fn nearest_dot(grid: DotGrid, x: f32, y: f32, width: u32, height: u32) -> (u8, u8) {
    let pick = |v: f32, extent: u32, n: u8| -> u8 {
        if extent == 0 || !v.is_finite() {
            return 1;
        }
        let k = (v * (n as f32 + 1.0) / extent as f32).round();
        k.clamp(1.0, n as f32) as u8
    };
    (pick(y, height, grid.rows), pick(x, width, grid.cols))
}

/// Dot radius for an image `width` pixels wide: `width / 240` (0 means a single pixel).
pub fn dot_radius(width: u32) -> u32 {
    width / 240
}

/// Label font size for an image `width` pixels wide, pixels per em: `width / 40`, at least 1.
pub fn label_font_px(width: u32) -> u32 {
    (width / 40).max(1)
}

/// The label of dot `(row, col)`: `"(row,col)"`.
pub fn dot_label((row, col): (u8, u8)) -> String {
    format!("({row},{col})")
}

/// Whether the dot over a pixel of this colour is drawn black (else white):
/// `R + G + B >= 382.5`.
pub fn dot_is_black(pixel: Rgb<u8>) -> bool {
    let sum = pixel.0[0] as u32 + pixel.0[1] as u32 + pixel.0[2] as u32;
    2 * sum >= 765
}

/// The SCAFFOLD dot-matrix image of `img`: a new image, `img` is left unchanged.
pub fn draw_dot_matrix(img: &RgbImage, grid: DotGrid) -> RgbImage {
    let (w, h) = img.dimensions();
    let mut out = img.clone();
    if w == 0 || h == 0 {
        return out;
    }
    let r = dot_radius(w) as i32;
    let em = label_font_px(w);
    // The disc as pixel offsets, computed once: dx^2 + dy^2 <= r^2 + r (a circle of radius
    // r + 0.5 around the centre pixel, like PIL's ellipse over a (2r+1)-pixel box).
    let mut disc = Vec::with_capacity(((2 * r + 1) * (2 * r + 1)) as usize);
    for dy in -r..=r {
        for dx in -r..=r {
            if dx * dx + dy * dy <= r * r + r {
                disc.push((dx, dy));
            }
        }
    }
    for dot in grid.dots() {
        let (x, y) = dot_pixel(grid, dot, w, h);
        let colour = if dot_is_black(*img.get_pixel(x, y)) {
            Rgb([0, 0, 0])
        } else {
            Rgb([255, 255, 255])
        };
        for &(dx, dy) in &disc {
            let (px, py) = (x as i32 + dx, y as i32 + dy);
            if px >= 0 && py >= 0 && (px as u32) < w && (py as u32) < h {
                out.put_pixel(px as u32, py as u32, colour);
            }
        }
        TextMask::get(&dot_label(dot), em).blend(&mut out, x as i32 + 3, y as i32, colour);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn solid(w: u32, h: u32, v: u8) -> RgbImage {
        RgbImage::from_pixel(w, h, Rgb([v, v, v]))
    }

    #[test]
    fn grid_parsing() {
        assert_eq!("6x6".parse::<DotGrid>().unwrap(), DotGrid::default());
        assert_eq!(
            " 4X8 ".parse::<DotGrid>().unwrap(),
            DotGrid { rows: 4, cols: 8 }
        );
        assert!(matches!(
            "6by6".parse::<DotGrid>(),
            Err(DotGridError::Syntax(_))
        ));
        assert!(matches!(
            "0x6".parse::<DotGrid>(),
            Err(DotGridError::OutOfRange { .. })
        ));
        assert!(matches!(
            "6x99".parse::<DotGrid>(),
            Err(DotGridError::OutOfRange { .. })
        ));
        assert_eq!(DotGrid { rows: 4, cols: 8 }.to_string(), "4x8");
        assert_eq!(DotGrid::default().dots().count(), 36);
    }

    #[test]
    fn formula_sizes() {
        assert_eq!(dot_radius(640), 2);
        assert_eq!(dot_radius(333), 1);
        assert_eq!(label_font_px(640), 16);
        assert_eq!(label_font_px(333), 8);
        assert_eq!(dot_label((2, 5)), "(2,5)");
        let g = DotGrid::default();
        assert_eq!(dot_center(g, (1, 1), 640, 480), (640.0 / 7.0, 480.0 / 7.0));
        assert_eq!(dot_pixel(g, (1, 1), 640, 480), (91, 68));
        assert_eq!(dot_pixel(g, (6, 6), 640, 480), (548, 411));
        assert_eq!(dot_pixel(g, (3, 2), 333, 251), (95, 107));
    }

    #[test]
    fn nearest_dot_inverts_dot_center() {
        for (w, h) in [(640, 480), (333, 251)] {
            for g in [DotGrid::default(), DotGrid { rows: 4, cols: 9 }] {
                for d in g.dots() {
                    let (x, y) = dot_center(g, d, w, h);
                    assert_eq!(nearest_dot(g, x, y, w, h), d);
                    assert_eq!(
                        nearest_dot(g, x + 0.3 * w as f32 / (g.cols as f32 + 1.0), y, w, h),
                        d
                    );
                }
                assert_eq!(nearest_dot(g, 0.0, 0.0, w, h), (1, 1));
                assert_eq!(nearest_dot(g, w as f32, h as f32, w, h), (g.rows, g.cols));
            }
        }
    }

    #[test]
    fn colour_rule_threshold() {
        assert!(dot_is_black(Rgb([128, 128, 127])));
        assert!(!dot_is_black(Rgb([128, 127, 127])));
        assert!(dot_is_black(Rgb([255, 255, 255])));
        assert!(!dot_is_black(Rgb([0, 0, 0])));
    }

    fn check_dots(w: u32, h: u32) {
        let g = DotGrid::default();
        let r = dot_radius(w);
        for (bg, ink) in [(255u8, 0u8), (0, 255)] {
            let img = solid(w, h, bg);
            let out = draw_dot_matrix(&img, g);
            assert_eq!(img, solid(w, h, bg), "input changed");
            assert_eq!(out.dimensions(), (w, h));
            for d in g.dots() {
                let (x, y) = dot_pixel(g, d, w, h);
                assert_eq!(out.get_pixel(x, y).0, [ink; 3], "{w}x{h} dot {d:?} centre");
                for (dx, dy) in [
                    (r as i32, 0),
                    (-(r as i32), 0),
                    (0, r as i32),
                    (0, -(r as i32)),
                ] {
                    let p = out.get_pixel((x as i32 + dx) as u32, (y as i32 + dy) as u32);
                    assert_eq!(p.0, [ink; 3], "{w}x{h} dot {d:?} edge {dx},{dy}");
                }
                // Just outside the radius, to the left, above and below: untouched.
                let o = r + 1;
                for (px, py) in [(x - o, y), (x, y - o), (x, y + o), (x - o, y - o)] {
                    assert_eq!(
                        out.get_pixel(px, py).0,
                        [bg; 3],
                        "{w}x{h} dot {d:?} outside at {px},{py}"
                    );
                }
                // Label ink to the right of the dot, from x + 3 on.
                let em = label_font_px(w);
                let mut ink_px = 0;
                for py in y..(y + em).min(h) {
                    for px in (x + 3)..(x + 3 + 3 * em).min(w) {
                        let v = out.get_pixel(px, py).0[0];
                        if v != bg {
                            ink_px += 1;
                            // Blending only moves towards the ink colour.
                            assert!(if ink == 0 { v < bg } else { v > bg });
                        }
                    }
                }
                assert!(ink_px > 5, "{w}x{h} dot {d:?}: label ink {ink_px}");
            }
            // No dots on the border: the outermost rows and columns stay untouched.
            for x in 0..w {
                assert_eq!(out.get_pixel(x, 0).0, [bg; 3]);
                assert_eq!(out.get_pixel(x, h - 1).0, [bg; 3]);
            }
            for y in 0..h {
                assert_eq!(out.get_pixel(0, y).0, [bg; 3]);
                assert_eq!(out.get_pixel(w - 1, y).0, [bg; 3]);
            }
            // Nothing is drawn left of or above the first dot's disc.
            let (x1, y1) = dot_pixel(g, (1, 1), w, h);
            for y in 0..h {
                for x in 0..(x1 - r) {
                    assert_eq!(out.get_pixel(x, y).0, [bg; 3]);
                }
            }
            for y in 0..(y1 - r) {
                for x in 0..w {
                    assert_eq!(out.get_pixel(x, y).0, [bg; 3]);
                }
            }
        }
    }

    #[test]
    fn dots_on_640x480() {
        check_dots(640, 480);
    }

    #[test]
    fn dots_on_odd_size() {
        check_dots(333, 251);
    }

    #[test]
    fn colour_follows_the_original_pixel_under_each_dot() {
        // Left half white, right half black: dots on the left are black, on the right white.
        let (w, h) = (640, 480);
        let img = RgbImage::from_fn(w, h, |x, _| {
            if x < w / 2 {
                Rgb([255, 255, 255])
            } else {
                Rgb([0, 0, 0])
            }
        });
        let g = DotGrid::default();
        let out = draw_dot_matrix(&img, g);
        for d in g.dots() {
            let (x, y) = dot_pixel(g, d, w, h);
            let expect = if x < w / 2 { [0; 3] } else { [255; 3] };
            assert_eq!(out.get_pixel(x, y).0, expect, "{d:?}");
        }
    }

    #[test]
    fn distinct_labels_render_differently() {
        let (w, h) = (640, 480);
        let g = DotGrid::default();
        let out = draw_dot_matrix(&solid(w, h, 255), g);
        let crop = |d| {
            let (x, y) = dot_pixel(g, d, w, h);
            image::imageops::crop_imm(&out, x + 3, y, 40, 16).to_image()
        };
        assert_ne!(crop((1, 1)), crop((1, 2)));
        assert_ne!(crop((1, 2)), crop((2, 1)));
    }
}
