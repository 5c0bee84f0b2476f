//! Headless rendering: the wgpu renderer, panoramic capture and image output.

mod align;
mod camera;
mod device;
mod error;
mod floor;
mod frustum;
pub mod image_io;
mod lifecycle;
mod occlusion;
mod panorama;
mod pipelines;
mod readback;
mod renderer;
mod runtime_dir;
mod upload;

pub use camera::CameraIntrinsics;
pub use error::RenderError;
pub use floor::floor_point;
pub use panorama::{capture_panorama, Panorama, PanoramaView, ViewLayout};
pub use readback::RenderedView;
pub use renderer::{OcclusionStats, Renderer};
pub use runtime_dir::ensure_runtime_dir;
