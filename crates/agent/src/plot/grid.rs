//! A grid of figures (the report's per-configuration figure): each figure scaled into a cell
//! of one size, with its caption above it.

use super::figure::{glyphs, label_size};
use image::{imageops, Rgb, RgbImage};

/// One cell of a figure grid.
#[derive(Debug, Clone)]
pub struct GridCell {
    pub image: RgbImage,
    pub caption: String,
    /// The caption's colour (e.g. green for a success, red for a failure).
    pub colour: Rgb<u8>,
}

/// Tiles `cells` row by row, `columns` per row, each scaled (aspect kept) to fit
/// `cell_w` x `cell_h` pixels under a caption line. Empty input gives a 1x1 white image.
pub fn figure_grid(cells: &[GridCell], columns: usize, cell_w: u32, cell_h: u32) -> RgbImage {
    let white = Rgb([255, 255, 255]);
    if cells.is_empty() {
        return RgbImage::from_pixel(1, 1, white);
    }
    let columns = columns.clamp(1, cells.len());
    let rows = cells.len().div_ceil(columns);
    let (pad, caption_h) = (8u32, 7 * 2 + 8);
    let (w, h) = (
        pad + columns as u32 * (cell_w + pad),
        pad + rows as u32 * (cell_h + caption_h + pad),
    );
    let mut out = RgbImage::from_pixel(w, h, white);
    for (i, c) in cells.iter().enumerate() {
        let (col, row) = ((i % columns) as u32, (i / columns) as u32);
        let x0 = pad + col * (cell_w + pad);
        let y0 = pad + row * (cell_h + caption_h + pad);
        // the caption, cut to the cell's width
        let mut caption = c.caption.clone();
        while !caption.is_empty() && label_size(&caption, 2).0 > cell_w {
            caption.pop();
        }
        glyphs(&mut out, x0 as i64, y0 as i64, &caption, 2, c.colour);
        let (iw, ih) = (c.image.width().max(1), c.image.height().max(1));
        let s = (cell_w as f32 / iw as f32).min(cell_h as f32 / ih as f32);
        let (tw, th) = (
            ((iw as f32 * s).round() as u32).max(1),
            ((ih as f32 * s).round() as u32).max(1),
        );
        let thumb = if (tw, th) == (iw, ih) {
            c.image.clone()
        } else {
            imageops::resize(&c.image, tw, th, imageops::FilterType::Triangle)
        };
        imageops::overlay(&mut out, &thumb, x0 as i64, (y0 + caption_h - 4) as i64);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_are_tiled_row_by_row_with_captions() {
        let red = Rgb([200, 0, 0]);
        let cell = |c: u8| GridCell {
            image: RgbImage::from_pixel(200, 100, Rgb([c, c, c])),
            caption: "EP 1".into(),
            colour: red,
        };
        let g = figure_grid(&[cell(10), cell(20), cell(30)], 2, 100, 100);
        // 2 columns, 2 rows
        assert_eq!(g.width(), 8 + 2 * 108);
        assert_eq!(g.height(), 8 + 2 * (100 + 22 + 8));
        // the first figure, scaled to 100x50, below its caption
        assert_eq!(*g.get_pixel(8 + 50, 8 + 18 + 25), Rgb([10, 10, 10]));
        // the third starts the second row
        assert_eq!(*g.get_pixel(8 + 50, 8 + 130 + 18 + 25), Rgb([30, 30, 30]));
        assert!(g.pixels().any(|p| *p == red), "captions drawn");
    }
}
