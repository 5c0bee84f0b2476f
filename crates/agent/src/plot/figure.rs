//! A figure as a raster base (the floor) with vector shapes over it, drawn either into an RGB
//! image (PNG) or written as SVG (the floor embedded as a PNG, every shape and label a vector
//! element with real text). Coordinates are pixels, origin top left.

use super::font::{glyph, text_width, ADVANCE, GLYPH_H, GLYPH_W};
use base64::Engine as _;
use image::{Rgb, RgbImage};
use std::fmt::Write as _;

/// One thing drawn over the base.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A rectangle's outline, `width` pixels thick, inside the corners.
    Outline {
        x0: f32,
        y0: f32,
        x1: f32,
        y1: f32,
        width: f32,
        colour: Rgb<u8>,
    },
    /// A filled rectangle, optionally with a 1-pixel border.
    Fill {
        x0: f32,
        y0: f32,
        x1: f32,
        y1: f32,
        colour: Rgb<u8>,
        border: Option<Rgb<u8>>,
    },
    /// A filled disk, optionally with a 1-pixel border around it.
    Disk {
        c: (f32, f32),
        r: f32,
        colour: Rgb<u8>,
        border: Option<Rgb<u8>>,
    },
    /// Many small disks of one colour (a point set, e.g. view points).
    Dots {
        pts: Vec<(f32, f32)>,
        r: f32,
        colour: Rgb<u8>,
    },
    /// A polyline of half-width `hw`.
    Line {
        pts: Vec<(f32, f32)>,
        hw: f32,
        colour: Rgb<u8>,
    },
    /// An X of half-size `r`.
    Cross {
        c: (f32, f32),
        r: f32,
        hw: f32,
        colour: Rgb<u8>,
    },
    /// A label; (x, y) is its top-left corner; `scale` multiplies the 5x7 font (7 px high at
    /// scale 1). `halo` draws an outline of that colour around the glyphs for legibility.
    Text {
        x: f32,
        y: f32,
        text: String,
        scale: u32,
        colour: Rgb<u8>,
        halo: Option<Rgb<u8>>,
    },
}

/// A raster base and the shapes over it.
#[derive(Debug, Clone)]
pub struct Figure {
    pub base: RgbImage,
    pub shapes: Vec<Shape>,
}

impl Figure {
    pub fn width(&self) -> u32 {
        self.base.width()
    }
    pub fn height(&self) -> u32 {
        self.base.height()
    }

    /// The figure drawn into an image.
    pub fn to_image(&self) -> RgbImage {
        let mut img = self.base.clone();
        for s in &self.shapes {
            draw(&mut img, s);
        }
        img
    }

    /// The figure as an SVG document.
    pub fn to_svg(&self) -> String {
        let (w, h) = (self.width(), self.height());
        let mut png = Vec::new();
        // encoding an in-memory RGB image as PNG does not fail
        let _ = self
            .base
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png);
        let b64 = base64::engine::general_purpose::STANDARD.encode(&png);
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<?xml version="1.0" encoding="UTF-8"?>
<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" width="{w}" height="{h}" viewBox="0 0 {w} {h}">
<image x="0" y="0" width="{w}" height="{h}" style="image-rendering:pixelated" xlink:href="data:image/png;base64,{b64}"/>"#
        );
        for shape in &self.shapes {
            svg_shape(&mut s, shape);
        }
        s.push_str("</svg>\n");
        s
    }
}

fn hex(c: Rgb<u8>) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0[0], c.0[1], c.0[2])
}

fn esc(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn svg_shape(s: &mut String, shape: &Shape) {
    match shape {
        Shape::Outline {
            x0,
            y0,
            x1,
            y1,
            width,
            colour,
        } => {
            let _ = writeln!(
                s,
                r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="{}" stroke-width="{width:.1}"/>"#,
                x0 + width / 2.0,
                y0 + width / 2.0,
                (x1 - x0 + 1.0 - width).max(0.0),
                (y1 - y0 + 1.0 - width).max(0.0),
                hex(*colour)
            );
        }
        Shape::Fill {
            x0,
            y0,
            x1,
            y1,
            colour,
            border,
        } => {
            let stroke = border
                .map(|b| format!(r#" stroke="{}" stroke-width="1""#, hex(b)))
                .unwrap_or_default();
            let _ = writeln!(
                s,
                r#"<rect x="{x0:.1}" y="{y0:.1}" width="{:.1}" height="{:.1}" fill="{}"{stroke}/>"#,
                x1 - x0 + 1.0,
                y1 - y0 + 1.0,
                hex(*colour)
            );
        }
        Shape::Disk {
            c,
            r,
            colour,
            border,
        } => {
            let stroke = border
                .map(|b| format!(r#" stroke="{}" stroke-width="1""#, hex(b)))
                .unwrap_or_default();
            let _ = writeln!(
                s,
                r#"<circle cx="{:.1}" cy="{:.1}" r="{r:.1}" fill="{}"{stroke}/>"#,
                c.0 + 0.5,
                c.1 + 0.5,
                hex(*colour)
            );
        }
        Shape::Dots { pts, r, colour } => {
            let _ = writeln!(s, r#"<g fill="{}">"#, hex(*colour));
            for p in pts {
                let _ = writeln!(
                    s,
                    r#"<circle cx="{:.1}" cy="{:.1}" r="{r:.1}"/>"#,
                    p.0 + 0.5,
                    p.1 + 0.5
                );
            }
            s.push_str("</g>\n");
        }
        Shape::Line { pts, hw, colour } => {
            let d: Vec<String> = pts
                .iter()
                .map(|p| format!("{:.1},{:.1}", p.0 + 0.5, p.1 + 0.5))
                .collect();
            let _ = writeln!(
                s,
                r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="{:.1}" stroke-linejoin="round" stroke-linecap="round"/>"#,
                d.join(" "),
                hex(*colour),
                2.0 * hw
            );
        }
        Shape::Cross { c, r, hw, colour } => {
            let (x, y) = (c.0 + 0.5, c.1 + 0.5);
            let _ = writeln!(
                s,
                r#"<path d="M{:.1},{:.1}L{:.1},{:.1}M{:.1},{:.1}L{:.1},{:.1}" stroke="{}" stroke-width="{:.1}" stroke-linecap="round"/>"#,
                x - r,
                y - r,
                x + r,
                y + r,
                x - r,
                y + r,
                x + r,
                y - r,
                hex(*colour),
                2.0 * hw
            );
        }
        Shape::Text {
            x,
            y,
            text,
            scale,
            colour,
            halo,
        } => svg_text(s, (*x, *y), text, *scale, *colour, *halo),
    }
}

/// A label as SVG text (in the bitmap font's place and size), with its halo as a stroke.
fn svg_text(
    s: &mut String,
    (x, y): (f32, f32),
    text: &str,
    scale: u32,
    colour: Rgb<u8>,
    halo: Option<Rgb<u8>>,
) {
    let size = (GLYPH_H as u32 * scale) as f32 * 1.3;
    let halo = halo
        .map(|h| {
            format!(
                r#" stroke="{}" stroke-width="{:.1}" paint-order="stroke""#,
                hex(h),
                (scale as f32) * 1.5
            )
        })
        .unwrap_or_default();
    let _ = writeln!(
        s,
        r#"<text x="{x:.1}" y="{:.1}" font-family="DejaVu Sans, Helvetica, Arial, sans-serif" font-size="{size:.1}" fill="{}"{halo}>{}</text>"#,
        y + (GLYPH_H as u32 * scale) as f32,
        hex(colour),
        esc(text)
    );
}

pub(crate) fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

fn draw(img: &mut RgbImage, s: &Shape) {
    match s {
        Shape::Outline {
            x0,
            y0,
            x1,
            y1,
            width,
            colour,
        } => {
            let t = width.round().max(1.0) as i64;
            let (x0, y0, x1, y1) = (
                x0.round() as i64,
                y0.round() as i64,
                x1.round() as i64,
                y1.round() as i64,
            );
            for k in 0..t {
                let (a0, b0, a1, b1) = (x0 + k, y0 + k, (x1 - k).max(x0 + k), (y1 - k).max(y0 + k));
                for x in a0..=a1 {
                    put(img, x, b0, *colour);
                    put(img, x, b1, *colour);
                }
                for y in b0..=b1 {
                    put(img, a0, y, *colour);
                    put(img, a1, y, *colour);
                }
            }
        }
        Shape::Fill {
            x0,
            y0,
            x1,
            y1,
            colour,
            border,
        } => {
            let (x0, y0, x1, y1) = (
                x0.round() as i64,
                y0.round() as i64,
                x1.round() as i64,
                y1.round() as i64,
            );
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let edge = x == x0 || x == x1 || y == y0 || y == y1;
                    put(
                        img,
                        x,
                        y,
                        if edge {
                            border.unwrap_or(*colour)
                        } else {
                            *colour
                        },
                    );
                }
            }
        }
        Shape::Disk {
            c,
            r,
            colour,
            border,
        } => {
            if let Some(b) = border {
                disk(img, *c, r + 1.0, *b);
            }
            disk(img, *c, *r, *colour);
        }
        Shape::Dots { pts, r, colour } => {
            for p in pts {
                disk(img, *p, *r, *colour);
            }
        }
        Shape::Line { pts, hw, colour } => {
            if pts.len() == 1 {
                disk(img, pts[0], hw.max(1.5), *colour);
            }
            for w in pts.windows(2) {
                line(img, w[0], w[1], *hw, *colour);
            }
        }
        Shape::Cross { c, r, hw, colour } => {
            line(img, (c.0 - r, c.1 - r), (c.0 + r, c.1 + r), *hw, *colour);
            line(img, (c.0 - r, c.1 + r), (c.0 + r, c.1 - r), *hw, *colour);
        }
        Shape::Text {
            x,
            y,
            text,
            scale,
            colour,
            halo,
        } => {
            let (x, y) = (x.round() as i64, y.round() as i64);
            if let Some(h) = halo {
                for (dx, dy) in [
                    (-1, -1),
                    (0, -1),
                    (1, -1),
                    (-1, 0),
                    (1, 0),
                    (-1, 1),
                    (0, 1),
                    (1, 1),
                ] {
                    glyphs(img, x + dx, y + dy, text, *scale as i64, *h);
                }
            }
            glyphs(img, x, y, text, *scale as i64, *colour);
        }
    }
}

pub(crate) fn disk(img: &mut RgbImage, (cx, cy): (f32, f32), r: f32, c: Rgb<u8>) {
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

/// `s` in the 5x7 font with its top-left corner at (x, y).
pub(crate) fn glyphs(img: &mut RgbImage, x: i64, y: i64, s: &str, scale: i64, ink: Rgb<u8>) {
    for (i, ch) in s.chars().enumerate() {
        let g = glyph(ch);
        let gx = x + i as i64 * ADVANCE * scale;
        for (row, bits) in g.iter().enumerate() {
            for col in 0..GLYPH_W {
                if bits & (0x10 >> col) != 0 {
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

/// Width and height of a label at `scale`.
pub fn label_size(s: &str, scale: u32) -> (u32, u32) {
    (text_width(s, scale), GLYPH_H as u32 * scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_draw_their_colours_and_svg_is_one_element_each() {
        let red = Rgb([200, 0, 0]);
        let f = Figure {
            base: RgbImage::from_pixel(60, 40, Rgb([255, 255, 255])),
            shapes: vec![
                Shape::Outline {
                    x0: 2.0,
                    y0: 2.0,
                    x1: 20.0,
                    y1: 20.0,
                    width: 2.0,
                    colour: red,
                },
                Shape::Text {
                    x: 25.0,
                    y: 5.0,
                    text: "A<1".into(),
                    scale: 1,
                    colour: Rgb([0, 0, 0]),
                    halo: None,
                },
            ],
        };
        let img = f.to_image();
        assert_eq!(*img.get_pixel(2, 10), red);
        assert_eq!(*img.get_pixel(3, 10), red, "two pixels thick");
        assert_eq!(*img.get_pixel(4, 10), Rgb([255, 255, 255]));
        // the A's top bar: columns 1..=3 of row 0
        assert_eq!(*img.get_pixel(26, 5), Rgb([0, 0, 0]));
        let svg = f.to_svg();
        assert_eq!(svg.matches("<rect").count(), 1);
        assert!(svg.contains(">A&lt;1</text>"), "{svg}");
    }
}
