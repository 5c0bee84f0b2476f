//! What can go wrong in the renderer.

/// Rendering failed.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("no GPU or software renderer found ({detail}). On Debian/Ubuntu install the Mesa drivers: `apt-get install -y mesa-vulkan-drivers libvulkan1 libegl1 libgl1-mesa-dri` (lavapipe/llvmpipe run on the CPU), or set WGPU_BACKEND=gl / vulkan to pick one")]
    NoAdapter { detail: String },
    #[error("the graphics device could not be created")]
    Device(#[source] wgpu::RequestDeviceError),
    #[error("{0}")]
    Limits(String),
    #[error("reading the rendered image back failed")]
    Readback(#[source] crate::BoxError),
}
