//! Image output: PNG and JPEG encoding, false-colour instance and depth images, and a contact
//! sheet of a panorama's views.

use image::{Rgb, RgbImage};
use std::path::Path;

/// Encodes as PNG.
pub fn encode_png(img: &RgbImage) -> Vec<u8> {
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new_with_quality(
        &mut out,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Sub,
    )
    .write_image(
        img.as_raw(),
        img.width(),
        img.height(),
        image::ExtendedColorType::Rgb8,
    )
    .expect("PNG encoding into memory does not fail");
    out
}

/// Encodes as JPEG with `quality` (1-100).
pub fn encode_jpeg(img: &RgbImage, quality: u8) -> Vec<u8> {
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality.clamp(1, 100))
        .encode_image(img)
        .expect("JPEG encoding into memory does not fail");
    out
}

use image::ImageEncoder as _;

/// Writes PNG or JPEG by the file extension.
pub fn save_image(img: &RgbImage, path: &Path) -> std::io::Result<()> {
    let bytes = match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
    {
        Some(e) if e == "jpg" || e == "jpeg" => encode_jpeg(img, 90),
        _ => encode_png(img),
    };
    std::fs::write(path, bytes)
}

/// A stable, distinct colour per instance id (0 is black).
pub fn instance_color(id: u32) -> Rgb<u8> {
    if id == 0 {
        return Rgb([0, 0, 0]);
    }
    let h = id.wrapping_mul(2_654_435_761);
    Rgb([
        (h >> 24) as u8 | 0x40,
        (h >> 16) as u8 | 0x40,
        (h >> 8) as u8 | 0x40,
    ])
}

/// False-colour image of an instance-id buffer.
pub fn instance_image(ids: &[u32], w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| instance_color(ids[(y * w + x) as usize]))
}

/// Grey-scale depth image: near white, `max_m` and beyond black.
pub fn depth_image(depth: &[f32], w: u32, h: u32, max_m: f32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        let d = depth[(y * w + x) as usize];
        let v = if d <= 0.0 {
            0.0
        } else {
            1.0 - (d / max_m).min(1.0)
        };
        let g = (v * 255.0) as u8;
        Rgb([g, g, g])
    })
}

/// Views side by side in rows of `per_row`, with a 4 px gap.
pub fn contact_sheet(views: &[&RgbImage], per_row: usize) -> RgbImage {
    if views.is_empty() {
        return RgbImage::new(1, 1);
    }
    let (w, h) = (views[0].width(), views[0].height());
    let per_row = per_row.max(1).min(views.len());
    let rows = views.len().div_ceil(per_row);
    let gap = 4;
    let mut sheet = RgbImage::from_pixel(
        per_row as u32 * (w + gap) - gap,
        rows as u32 * (h + gap) - gap,
        Rgb([255, 255, 255]),
    );
    for (i, v) in views.iter().enumerate() {
        let (cx, cy) = (
            (i % per_row) as u32 * (w + gap),
            (i / per_row) as u32 * (h + gap),
        );
        image::imageops::overlay(&mut sheet, *v, cx as i64, cy as i64);
    }
    sheet
}
