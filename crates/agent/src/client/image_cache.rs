//! The images of model requests as data URLs ([`image_data_url`]), and a cache of recently sent
//! ones, shared by a client's concurrent requests: the global summary request of a step carries
//! the six views that the local requests encode at the same time, and waits for their encodings
//! instead of repeating them.

use super::config::ImageFormat;
use crate::image_encoding::encode_image;
use base64::Engine as _;
use image::RgbImage;
use panonav_panorama::ModelError;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex, OnceLock};

type Url = Arc<OnceLock<Result<String, ModelError>>>;

struct Entry {
    /// Held so that the pointer identifying the image cannot be reused while cached.
    image: Arc<RgbImage>,
    format: ImageFormat,
    quality: u8,
    url: Url,
}

/// The last `capacity` images (by identity: the same `Arc`) and their data URLs.
pub struct ImageCache {
    entries: Mutex<VecDeque<Entry>>,
    capacity: usize,
}

impl ImageCache {
    pub fn new(capacity: usize) -> Self {
        Self {
            entries: Mutex::new(VecDeque::new()),
            capacity,
        }
    }

    /// The data URL of `image`, encoded once: a second caller waits for the first one's result.
    pub fn data_url(
        &self,
        image: &Arc<RgbImage>,
        format: ImageFormat,
        quality: u8,
    ) -> Result<String, ModelError> {
        if self.capacity == 0 {
            return image_data_url(image, format, quality);
        }
        let url: Url = {
            let mut e = self.entries.lock().unwrap_or_else(|p| p.into_inner());
            match e.iter().find(|x| {
                Arc::ptr_eq(&x.image, image) && x.format == format && x.quality == quality
            }) {
                Some(x) => x.url.clone(),
                None => {
                    let url: Url = Arc::default();
                    e.push_back(Entry {
                        image: image.clone(),
                        format,
                        quality,
                        url: url.clone(),
                    });
                    while e.len() > self.capacity {
                        e.pop_front();
                    }
                    url
                }
            }
        };
        url.get_or_init(|| image_data_url(image, format, quality))
            .clone()
    }
}

/// `data:image/png;base64,...` or `data:image/jpeg;base64,...`.
pub fn image_data_url(
    img: &RgbImage,
    format: ImageFormat,
    jpeg_quality: u8,
) -> Result<String, ModelError> {
    let (mime, bytes) = encode_image(img, format, jpeg_quality)
        .map_err(|e| ModelError::Backend(format!("the image for the model: {e}")))?;
    Ok(format!(
        "data:{mime};base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes)
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_image_is_encoded_once_and_others_are_not_confused() {
        let cache = ImageCache::new(2);
        let a = Arc::new(RgbImage::from_pixel(8, 8, image::Rgb([255, 0, 0])));
        let b = Arc::new(RgbImage::from_pixel(8, 8, image::Rgb([0, 0, 255])));
        let ua = cache.data_url(&a, ImageFormat::Png, 90).unwrap();
        assert_eq!(ua, image_data_url(&a, ImageFormat::Png, 90).unwrap());
        let ub = cache.data_url(&b, ImageFormat::Png, 90).unwrap();
        assert_ne!(ua, ub);
        assert_eq!(cache.data_url(&a, ImageFormat::Png, 90).unwrap(), ua);
        // same pixels, another image: encoded on its own (identity, not content)
        let a2 = Arc::new((*a).clone());
        assert_eq!(cache.data_url(&a2, ImageFormat::Png, 90).unwrap(), ua);
        assert_eq!(cache.entries.lock().unwrap().len(), 2, "bounded");
        let jpeg = cache.data_url(&b, ImageFormat::Jpeg, 80).unwrap();
        assert!(jpeg.starts_with("data:image/jpeg;base64,"));
    }

    #[test]
    fn concurrent_callers_share_one_encoding() {
        let cache = ImageCache::new(4);
        let img = Arc::new(RgbImage::from_fn(64, 64, |x, y| {
            image::Rgb([x as u8, y as u8, 7])
        }));
        let urls: Vec<String> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..4)
                .map(|_| s.spawn(|| cache.data_url(&img, ImageFormat::Png, 90).unwrap()))
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        assert!(urls.windows(2).all(|w| w[0] == w[1]));
        assert_eq!(cache.entries.lock().unwrap().len(), 1);
    }
}
