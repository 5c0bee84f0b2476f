//! What goes to the device once per scene: vertices and indices in material order, cut into
//! culling chunks with their world boxes ([`Draw`]), material uniforms, and textures with their
//! mip chains.

use super::pipelines::{Look, Shading, Sides, Vertex};
use crate::scene::{AlphaMode, Scene, WrapMode};
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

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

/// The scene's geometry on the device.
pub(super) struct Geometry {
    pub(super) vertex_buf: wgpu::Buffer,
    pub(super) index_buf: wgpu::Buffer,
    /// Index ranges in material order, each with its world box for frustum culling.
    pub(super) draws: Vec<Draw>,
}

/// Uploads the vertices (with each primitive's instance id) and indices sorted by material, so
/// that each material is one run of draws, cut into culling chunks of [`CHUNK_TRIANGLES`].
pub(super) fn upload_geometry(device: &wgpu::Device, scene: &Scene) -> Geometry {
    let n_mat = scene.materials.len();
    let mut by_mat: Vec<Vec<usize>> = vec![Vec::new(); n_mat + 1];
    for (pi, p) in scene.primitives.iter().enumerate() {
        by_mat[p.material.filter(|&m| m < n_mat).unwrap_or(n_mat)].push(pi);
    }
    let mut vertices: Vec<Vertex> = Vec::new();
    let mut indices: Vec<u32> = Vec::new();
    let mut draws = Vec::new();
    for (m, prims) in by_mat.iter().enumerate() {
        for &pi in prims {
            let p = &scene.primitives[pi];
            let id = scene.primitive_object.get(pi).copied().unwrap_or(0);
            let base = vertices.len() as u32;
            for (k, pos) in p.positions.iter().enumerate() {
                vertices.push(Vertex {
                    pos: [pos.x, pos.y, pos.z],
                    normal: p
                        .normals
                        .get(k)
                        .map(|n| [n.x, n.y, n.z])
                        .unwrap_or([0.0, 1.0, 0.0]),
                    uv: p.uvs.as_ref().map(|u| u[k]).unwrap_or([0.0, 0.0]),
                    color: p.colors.as_ref().map(|c| c[k]).unwrap_or([1.0; 4]),
                    id,
                });
            }
            for chunk in p.indices.chunks(CHUNK_TRIANGLES * 3) {
                let first = indices.len() as u32;
                let (mut min, mut max) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
                for &i in chunk {
                    let q = p.positions[i as usize];
                    for a in 0..3 {
                        min[a] = min[a].min(q[a]);
                        max[a] = max[a].max(q[a]);
                    }
                }
                indices.extend(chunk.iter().map(|i| i + base));
                draws.push(Draw {
                    material: m,
                    first,
                    count: chunk.len() as u32,
                    min,
                    max,
                });
            }
        }
    }
    if vertices.is_empty() {
        vertices.push(Vertex::zeroed());
        indices.extend_from_slice(&[0, 0, 0]);
    }
    let vertex_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("vertices"),
        contents: bytemuck::cast_slice(&vertices),
        usage: wgpu::BufferUsages::VERTEX,
    });
    let index_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("indices"),
        contents: bytemuck::cast_slice(&indices),
        usage: wgpu::BufferUsages::INDEX,
    });
    Geometry {
        vertex_buf,
        index_buf,
        draws,
    }
}

/// Each material's bind group (uniform, base-colour texture, sampler) and how it is drawn, in
/// material order, the default material last (for primitives without one).
pub(super) struct Materials {
    pub(super) groups: Vec<wgpu::BindGroup>,
    pub(super) looks: Vec<Look>,
}

/// Uploads the textures (once per distinct image, mipmapped) and makes one bind group per
/// material.
pub(super) fn upload_materials(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    scene: &Scene,
    material_layout: &wgpu::BindGroupLayout,
) -> Materials {
    let n_mat = scene.materials.len();
    let white = image::RgbaImage::from_pixel(1, 1, image::Rgba([255, 255, 255, 255]));
    // one upload per distinct image: textures showing the same image share its view
    let mut uploaded: Vec<(&crate::scene::Texture, wgpu::TextureView)> = Vec::new();
    let texture_views: Vec<wgpu::TextureView> = scene
        .textures
        .iter()
        .map(|t| {
            if let Some((_, v)) = uploaded.iter().find(|(u, _)| u.same_image(t)) {
                return v.clone();
            }
            let v = upload_texture(device, queue, &t.image, &t.mips);
            uploaded.push((t, v.clone()));
            v
        })
        .collect();
    let white_view = upload_texture(device, queue, &white, &[]);
    let address = |w: WrapMode| match w {
        WrapMode::Repeat => wgpu::AddressMode::Repeat,
        WrapMode::MirroredRepeat => wgpu::AddressMode::MirrorRepeat,
        WrapMode::ClampToEdge => wgpu::AddressMode::ClampToEdge,
    };
    let default_material = crate::scene::Material::default();
    let mut material_groups = Vec::new();
    let mut material_looks = Vec::new();
    for m in 0..=n_mat {
        let mat = scene.materials.get(m).unwrap_or(&default_material);
        let tex = mat.base_color_texture.filter(|&t| t < texture_views.len());
        let (wu, wv) = tex
            .map(|t| (scene.textures[t].wrap_u, scene.textures[t].wrap_v))
            .unwrap_or((WrapMode::Repeat, WrapMode::Repeat));
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("base colour"),
            address_mode_u: address(wu),
            address_mode_v: address(wv),
            address_mode_w: wgpu::AddressMode::Repeat,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        let cutoff = match mat.alpha_mode {
            AlphaMode::Mask(c) => c,
            _ => -1.0,
        };
        let uniform = MaterialUniform {
            color: mat.base_color,
            params: [if mat.unlit { 1.0 } else { 0.0 }, cutoff, 0.0, 0.0],
        };
        let buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("material"),
            contents: bytemuck::bytes_of(&uniform),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        material_looks.push(Look {
            shading: match (mat.alpha_mode, tex) {
                (AlphaMode::Mask(_), _) => Shading::Masked,
                (_, Some(_)) => Shading::Textured,
                _ => Shading::Plain,
            },
            sides: if mat.double_sided {
                Sides::Both
            } else {
                Sides::Front
            },
        });
        let view = tex.map(|t| &texture_views[t]).unwrap_or(&white_view);
        material_groups.push(device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("material"),
            layout: material_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(view),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&sampler),
                },
            ],
        }));
    }
    Materials {
        groups: material_groups,
        looks: material_looks,
    }
}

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
