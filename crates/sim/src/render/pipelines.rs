//! The shading of a draw: the camera uniform, the target formats, and which fragment entry
//! point of `shader.wgsl` draws a material ([`Shading`]).

use bytemuck::{Pod, Zeroable};

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(super) struct CameraUniform {
    pub(super) view_proj: [[f32; 4]; 4],
    pub(super) eye: [f32; 4],
    pub(super) forward: [f32; 4],
    pub(super) light_dir: [f32; 4],
}

/// How a material's pixels are shaded: one fragment entry point of `shader.wgsl` each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Shading {
    /// Base colour factor x vertex colour.
    Plain = 0,
    /// Times the base colour texture.
    Textured = 1,
    /// Textured (a white texel without a texture) and alpha-masked: the only one that discards.
    Masked = 2,
}

/// The fragment entry point of `shader.wgsl` for a pipeline.
pub(super) fn entry_point(ground_truth: bool, shading: Shading) -> &'static str {
    match (ground_truth, shading) {
        (false, Shading::Plain) => "fs_color",
        (false, Shading::Textured) => "fs_color_textured",
        (false, Shading::Masked) => "fs_color_masked",
        (true, Shading::Plain) => "fs_ground_truth",
        (true, Shading::Textured) => "fs_ground_truth_textured",
        (true, Shading::Masked) => "fs_ground_truth_masked",
    }
}

/// The colour target: plain 8-bit RGBA holding the sRGB bytes the shader writes (an sRGB
/// format, encoded per pixel, rendered 2.5x slower on llvmpipe).
pub(super) const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// The instance-id and depth targets: four bytes of a u32 / f32 per texel (see the shader).
pub(super) const GT_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
