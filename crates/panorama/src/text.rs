//! Label text rendering with the embedded DejaVu Sans Mono font.
//!
//! Labels are rasterised once per (font size, text) into a coverage mask and cached, so drawing
//! the 36 labels of a dot matrix is a few alpha blends. Coverage-based alpha blending: each pixel
//! becomes `pixel * (1 - a) + colour * a`, `a` the glyph coverage in [0, 1].

use ab_glyph::{point, Font, FontRef, ScaleFont};
use image::{Rgb, RgbImage};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// DejaVu Sans Mono 2.37 (Bitstream Vera licence, see assets/LICENSE-DejaVu.txt).
static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSansMono.ttf");

/// Most cached masks kept before the cache is emptied (keeps memory bounded when many image
/// sizes are used).
const CACHE_LIMIT: usize = 4096;

fn font() -> &'static FontRef<'static> {
    static FONT: OnceLock<FontRef<'static>> = OnceLock::new();
    FONT.get_or_init(|| {
        FontRef::try_from_slice(FONT_BYTES)
            .expect("the embedded DejaVu font is a valid TrueType file")
    })
}

/// Rasterised labels by (pixels per em, text).
type MaskCache = HashMap<(u32, String), Arc<TextMask>>;

/// A rasterised text: coverage per pixel, placed relative to the text's top-left corner.
#[derive(Debug, Clone)]
pub(crate) struct TextMask {
    /// Offset of the mask's first column/row from the text origin (top-left of the ascender).
    pub dx: i32,
    pub dy: i32,
    pub width: u32,
    pub height: u32,
    /// Row-major coverage, 0..=255.
    pub coverage: Vec<u8>,
}

impl TextMask {
    fn rasterise(text: &str, em_px: f32) -> TextMask {
        let font = font();
        let units_per_em = font.units_per_em().unwrap_or(2048.0);
        // PIL (and so SCAFFOLD) gives the size as pixels per em; ab_glyph's scale is the pixel
        // height ascent - descent.
        let scale = em_px * font.height_unscaled() / units_per_em;
        let scaled = font.as_scaled(scale);
        let ascent = scaled.ascent();
        let mut glyphs = Vec::new();
        let mut caret = 0.0f32;
        let mut prev = None;
        for ch in text.chars() {
            let id = font.glyph_id(ch);
            if let Some(p) = prev {
                caret += scaled.kern(p, id);
            }
            glyphs.push(id.with_scale_and_position(scale, point(caret, ascent)));
            caret += scaled.h_advance(id);
            prev = Some(id);
        }
        let outlined: Vec<_> = glyphs
            .into_iter()
            .filter_map(|g| font.outline_glyph(g))
            .collect();
        if outlined.is_empty() {
            return TextMask {
                dx: 0,
                dy: 0,
                width: 0,
                height: 0,
                coverage: Vec::new(),
            };
        }
        let (mut x0, mut y0, mut x1, mut y1) = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
        for g in &outlined {
            let b = g.px_bounds();
            x0 = x0.min(b.min.x.floor() as i32);
            y0 = y0.min(b.min.y.floor() as i32);
            x1 = x1.max(b.max.x.ceil() as i32);
            y1 = y1.max(b.max.y.ceil() as i32);
        }
        let width = (x1 - x0).max(0) as u32;
        let height = (y1 - y0).max(0) as u32;
        let mut coverage = vec![0u8; (width * height) as usize];
        for g in &outlined {
            let b = g.px_bounds();
            let ox = b.min.x.floor() as i32 - x0;
            let oy = b.min.y.floor() as i32 - y0;
            g.draw(|gx, gy, c| {
                let x = ox + gx as i32;
                let y = oy + gy as i32;
                if x >= 0 && y >= 0 && (x as u32) < width && (y as u32) < height {
                    let i = (y as u32 * width + x as u32) as usize;
                    let v = (c.clamp(0.0, 1.0) * 255.0).round() as u8;
                    coverage[i] = coverage[i].max(v);
                }
            });
        }
        TextMask {
            dx: x0,
            dy: y0,
            width,
            height,
            coverage,
        }
    }

    /// The cached mask of `text` at `em_px` pixels per em.
    pub(crate) fn get(text: &str, em_px: u32) -> Arc<TextMask> {
        static CACHE: OnceLock<Mutex<MaskCache>> = OnceLock::new();
        let cache = CACHE.get_or_init(Default::default);
        let key = (em_px, text.to_string());
        if let Some(m) = cache.lock().unwrap_or_else(|e| e.into_inner()).get(&key) {
            return m.clone();
        }
        let mask = Arc::new(TextMask::rasterise(text, em_px as f32));
        let mut guard = cache.lock().unwrap_or_else(|e| e.into_inner());
        if guard.len() >= CACHE_LIMIT {
            guard.clear();
        }
        guard.insert(key, mask.clone());
        mask
    }

    /// Blends the mask into `img` with its text origin at (x, y); clipped to the image.
    pub(crate) fn blend(&self, img: &mut RgbImage, x: i32, y: i32, colour: Rgb<u8>) {
        let (w, h) = (img.width() as i32, img.height() as i32);
        for my in 0..self.height as i32 {
            let py = y + self.dy + my;
            if py < 0 || py >= h {
                continue;
            }
            for mx in 0..self.width as i32 {
                let px = x + self.dx + mx;
                if px < 0 || px >= w {
                    continue;
                }
                let a = self.coverage[(my as u32 * self.width + mx as u32) as usize] as u32;
                if a == 0 {
                    continue;
                }
                let p = img.get_pixel_mut(px as u32, py as u32);
                for k in 0..3 {
                    let v = p.0[k] as u32 * (255 - a) + colour.0[k] as u32 * a;
                    p.0[k] = ((v + 127) / 255) as u8;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn label_mask_has_ink_and_is_cached() {
        let m = TextMask::get("(1,2)", 16);
        assert!(m.width > 10 && m.height > 5, "{}x{}", m.width, m.height);
        assert!(m.coverage.contains(&255));
        assert!(m.dy >= 0, "glyphs start below the ascender line");
        let again = TextMask::get("(1,2)", 16);
        assert!(Arc::ptr_eq(&m, &again));
        assert_ne!(TextMask::get("(1,3)", 16).coverage, m.coverage);
    }
}
