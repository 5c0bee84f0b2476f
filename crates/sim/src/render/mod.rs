//! Headless rendering: the wgpu renderer, panoramic capture and image output.

mod floor;
mod frustum;
pub mod image_io;
mod lifecycle;
mod panorama;
mod renderer;

pub use floor::floor_point;
pub use panorama::{capture_panorama, Panorama, PanoramaView, ViewLayout};
pub use renderer::{CameraIntrinsics, RenderError, RenderedView, Renderer};
