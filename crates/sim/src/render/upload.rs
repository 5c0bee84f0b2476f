//! What goes to the device once per scene: vertices and indices in material order, cut into
//! culling chunks with their world boxes ([`Draw`]), material uniforms, and textures with their
//! mip chains.

use bytemuck::{Pod, Zeroable};

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(super) struct Vertex {
    pub(super) pos: [f32; 3],
    pub(super) normal: [f32; 3],
    pub(super) uv: [f32; 2],
    pub(super) color: [f32; 4],
    pub(super) id: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(super) struct MaterialUniform {
    pub(super) color: [f32; 4],
    pub(super) params: [f32; 4],
}

/// A range of the index buffer drawn with one material, and the world box of its vertices.
#[derive(Debug, Clone, Copy)]
pub(super) struct Draw {
    pub(super) material: usize,
    pub(super) first: u32,
    pub(super) count: u32,
    pub(super) min: [f32; 3],
    pub(super) max: [f32; 3],
}

/// Triangles per culling chunk: big meshes are split so that a view skips what it cannot see.
pub(super) const CHUNK_TRIANGLES: usize = 2048;

pub(super) const MAX_TEXTURE: u32 = 2048;

/// Uploads an sRGB texture with its mip chain, capped at 2048 px: the file's own levels where
/// it has them (Basis Universal, KTX2; the first one within the cap becomes level 0), the rest
/// box-filtered on the CPU.
pub(super) fn upload_texture(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    img: &image::RgbaImage,
    file_mips: &[std::sync::Arc<image::RgbaImage>],
) -> wgpu::TextureView {
    // the file's chain from the first level within the cap
    let mut stored: Vec<&image::RgbaImage> = std::iter::once(img)
        .chain(file_mips.iter().map(|m| m.as_ref()))
        .skip_while(|l| l.width().max(l.height()) > MAX_TEXTURE)
        .collect();
    let mut level = match stored.first() {
        Some(l) => (*l).clone(),
        None => img.clone(),
    };
    if !stored.is_empty() {
        stored.remove(0);
    }
    let longest = level.width().max(level.height());
    if longest > MAX_TEXTURE {
        let s = MAX_TEXTURE as f32 / longest as f32;
        level = image::imageops::resize(
            &level,
            ((level.width() as f32 * s) as u32).max(1),
            ((level.height() as f32 * s) as u32).max(1),
            image::imageops::FilterType::Triangle,
        );
    }
    let mips = 32 - level.width().max(level.height()).leading_zeros();
    let tex = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("base colour"),
        size: wgpu::Extent3d {
            width: level.width(),
            height: level.height(),
            depth_or_array_layers: 1,
        },
        mip_level_count: mips,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        // the sRGB bytes as they are: shader.wgsl works in sRGB space
        format: wgpu::TextureFormat::Rgba8Unorm,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let mut stored = stored.into_iter();
    for mip in 0..mips {
        if mip > 0 {
            let (nw, nh) = ((level.width() / 2).max(1), (level.height() / 2).max(1));
            level = match stored.next() {
                Some(l) if l.dimensions() == (nw, nh) => l.clone(),
                _ => {
                    // the file's chain ends (or never began): filter from here on
                    stored = Vec::new().into_iter();
                    image::imageops::resize(&level, nw, nh, image::imageops::FilterType::Triangle)
                }
            };
        }
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &tex,
                mip_level: mip,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            level.as_raw(),
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(level.width() * 4),
                rows_per_image: Some(level.height()),
            },
            wgpu::Extent3d {
                width: level.width(),
                height: level.height(),
                depth_or_array_layers: 1,
            },
        );
    }
    tex.create_view(&Default::default())
}
