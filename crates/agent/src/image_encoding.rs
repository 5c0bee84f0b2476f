//! Images as PNG or JPEG bytes, for the model requests (`client/`) and the episode log
//! (`mcap_log/`, `episode/log.rs`): one encoder for both, the simulator's
//! (`panonav_sim::render::image_io`), so that the log does not depend on the HTTP client.

use image::RgbImage;
use panonav_sim::render::image_io;
use serde::{Deserialize, Serialize};

/// How images are encoded (model requests' data URLs, log images).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ImageFormat {
    /// Lossless; larger requests.
    #[default]
    Png,
    /// Lossy with [`crate::client::ModelConfig::jpeg_quality`]; several times smaller.
    #[serde(alias = "jpg")]
    Jpeg,
}

/// Why an image could not be encoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    #[error("cannot encode an empty {width}x{height} image; check the renderer's output")]
    Empty { width: u32, height: u32 },
}

/// The image as PNG or JPEG (`jpeg_quality` 1-100) bytes, with its MIME type.
pub fn encode_image(
    img: &RgbImage,
    format: ImageFormat,
    jpeg_quality: u8,
) -> Result<(&'static str, Vec<u8>), EncodeError> {
    let (width, height) = img.dimensions();
    if width == 0 || height == 0 {
        return Err(EncodeError::Empty { width, height });
    }
    Ok(match format {
        ImageFormat::Png => ("image/png", image_io::encode_png(img)),
        ImageFormat::Jpeg => ("image/jpeg", image_io::encode_jpeg(img, jpeg_quality)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_and_jpeg_decode_and_an_empty_image_is_an_error() {
        let img = RgbImage::from_fn(8, 6, |x, y| image::Rgb([x as u8 * 30, y as u8 * 40, 7]));
        let (mime, png) = encode_image(&img, ImageFormat::Png, 90).unwrap();
        assert_eq!(mime, "image/png");
        assert_eq!(image::load_from_memory(&png).unwrap().to_rgb8(), img);
        let (mime, jpeg) = encode_image(&img, ImageFormat::Jpeg, 80).unwrap();
        assert_eq!(mime, "image/jpeg");
        assert_eq!(image::load_from_memory(&jpeg).unwrap().width(), 8);
        let e = encode_image(&RgbImage::new(0, 3), ImageFormat::Png, 90).unwrap_err();
        assert!(e.to_string().contains("empty 0x3"), "{e}");
    }
}
