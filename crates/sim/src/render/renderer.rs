//! The offscreen wgpu renderer: one device and one upload of the scene, then any number of
//! views per frame rendered into the layers of one texture array and read back in one copy.
//!
//! Backend: a real GPU first; on CPU-only machines GL/EGL (llvmpipe), then Vulkan (lavapipe);
//! `WGPU_BACKEND` (`vulkan`, `gl`, ...) overrides. The bytes read back are 8-bit sRGB as
//! everywhere else in PanoNav: the shader writes sRGB-encoded colour into a plain Rgba8Unorm
//! target (see `shader.wgsl` for why).

use super::frustum::Frustum;
use crate::scene::{AlphaMode, Scene, WrapMode};
use bytemuck::{Pod, Zeroable};
use image::RgbImage;
use nalgebra::{Isometry3, Matrix4, Perspective3, Point3, Vector3};
use wgpu::util::DeviceExt;

/// Rendering failed.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("no GPU or software renderer found ({detail}). On Debian/Ubuntu install the Mesa drivers: `apt-get install -y mesa-vulkan-drivers libvulkan1 libegl1 libgl1-mesa-dri` (lavapipe/llvmpipe run on the CPU), or set WGPU_BACKEND=gl / vulkan to pick one")]
    NoAdapter { detail: String },
    #[error("the graphics device could not be created: {0}")]
    Device(String),
    #[error("{0}")]
    Limits(String),
    #[error("reading the rendered image back failed: {0}")]
    Readback(String),
}

/// Image size and field of view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraIntrinsics {
    pub width: u32,
    pub height: u32,
    pub hfov_deg: f32,
}

impl CameraIntrinsics {
    pub fn vfov_rad(&self) -> f32 {
        let t = (self.hfov_deg.to_radians() * 0.5).tan() * self.height as f32 / self.width as f32;
        2.0 * t.atan()
    }
    /// Projection matrix with wgpu's [0, 1] depth range.
    pub fn projection(&self, near: f32, far: f32) -> Matrix4<f32> {
        let gl = Perspective3::new(
            self.width as f32 / self.height as f32,
            self.vfov_rad(),
            near,
            far,
        )
        .to_homogeneous();
        #[rustfmt::skip]
        let to_wgpu = Matrix4::new(
            1.0, 0.0, 0.0, 0.0,
            0.0, 1.0, 0.0, 0.0,
            0.0, 0.0, 0.5, 0.5,
            0.0, 0.0, 0.0, 1.0,
        );
        to_wgpu * gl
    }
    /// The direction (camera frame: x right, y up, -z forward; z = -1) of the ray through an
    /// image point (x right, y down, in pixels; pixel (u, v)'s centre is (u + 0.5, v + 0.5)):
    /// the inverse of [`CameraIntrinsics::project`].
    pub fn ray_through(&self, x: f32, y: f32) -> Vector3<f32> {
        let fx = self.width as f32 * 0.5 / (self.hfov_deg.to_radians() * 0.5).tan();
        Vector3::new(
            (x - self.width as f32 * 0.5) / fx,
            -(y - self.height as f32 * 0.5) / fx,
            -1.0,
        )
    }

    /// Pixel of a camera-frame point (x right, y up, -z forward), if in front of the camera.
    pub fn project(&self, point_in_camera: &Point3<f32>) -> Option<(f32, f32)> {
        if point_in_camera.z >= -1e-6 {
            return None;
        }
        let fx = self.width as f32 * 0.5 / (self.hfov_deg.to_radians() * 0.5).tan();
        let x = self.width as f32 * 0.5 + fx * point_in_camera.x / -point_in_camera.z;
        let y = self.height as f32 * 0.5 - fx * point_in_camera.y / -point_in_camera.z;
        Some((x, y))
    }
}

/// One rendered view.
#[derive(Debug, Clone)]
pub struct RenderedView {
    pub rgb: RgbImage,
    /// Per-pixel object instance id (0 = no object), row-major, when ground truth was asked.
    pub instance: Option<Vec<u32>>,
    /// Per-pixel depth along the optical axis in metres (0 where nothing was hit).
    pub depth: Option<Vec<f32>>,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Vertex {
    pos: [f32; 3],
    normal: [f32; 3],
    uv: [f32; 2],
    color: [f32; 4],
    id: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct CameraUniform {
    view_proj: [[f32; 4]; 4],
    eye: [f32; 4],
    forward: [f32; 4],
    light_dir: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct MaterialUniform {
    color: [f32; 4],
    params: [f32; 4],
}

struct Targets {
    layers: u32,
    /// Per layer: the views of colour, instance, depth-out and depth, made once (the depth
    /// buffer lives on in its views).
    layer_views: Vec<[wgpu::TextureView; 4]>,
    color: wgpu::Texture,
    id: wgpu::Texture,
    depth_out: wgpu::Texture,
    color_buf: wgpu::Buffer,
    id_buf: wgpu::Buffer,
    depth_buf: wgpu::Buffer,
}

/// The renderer of one scene.
pub struct Renderer {
    /// Takes the process-wide lifecycle lock when the renderer drops (first field).
    _begin: super::lifecycle::Begin,
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    intrinsics: CameraIntrinsics,
    vertex_buf: wgpu::Buffer,
    index_buf: wgpu::Buffer,
    /// Index ranges in material order, each with its world box for frustum culling.
    draws: Vec<Draw>,
    material_groups: Vec<wgpu::BindGroup>,
    /// Per material: which fragment entry point draws it.
    material_shading: Vec<Shading>,
    camera_buf: wgpu::Buffer,
    camera_group: wgpu::BindGroup,
    camera_stride: u64,
    max_views: u32,
    /// `[ground truth][shading]`: the fragment entry points of `shader.wgsl`.
    pipelines: [[wgpu::RenderPipeline; 3]; 2],
    /// Render targets by batch size (a panorama's 6 views, an approach look's 1 view, ...),
    /// made on first use and kept: episodes alternate between sizes.
    targets: Vec<Targets>,
    clear: wgpu::Color,
    /// Releases the lifecycle lock once every GPU object above has dropped (last field).
    _end: super::lifecycle::End,
}

/// A range of the index buffer drawn with one material, and the world box of its vertices.
#[derive(Debug, Clone, Copy)]
struct Draw {
    material: usize,
    first: u32,
    count: u32,
    min: [f32; 3],
    max: [f32; 3],
}

/// How a material's pixels are shaded: one fragment entry point of `shader.wgsl` each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Shading {
    /// Base colour factor x vertex colour.
    Plain = 0,
    /// Times the base colour texture.
    Textured = 1,
    /// Textured (a white texel without a texture) and alpha-masked: the only one that discards.
    Masked = 2,
}

/// The fragment entry point of `shader.wgsl` for a pipeline.
fn entry_point(ground_truth: bool, shading: Shading) -> &'static str {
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
const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// Triangles per culling chunk: big meshes are split so that a view skips what it cannot see.
const CHUNK_TRIANGLES: usize = 2048;

const MAX_VIEWS: u32 = 16;
/// The instance-id and depth targets: four bytes of a u32 / f32 per texel (see the shader).
const GT_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const MAX_TEXTURE: u32 = 2048;

fn align(v: u32, a: u32) -> u32 {
    v.div_ceil(a) * a
}

impl Renderer {
    /// Creates the device and uploads the scene (geometry, materials, mipmapped textures).
    pub fn new(scene: &Scene, intrinsics: CameraIntrinsics) -> Result<Renderer, RenderError> {
        let _creating = super::lifecycle::creating();
        // wgpu panics on empty textures and NaN projections: refuse them here
        if intrinsics.width == 0 || intrinsics.height == 0 {
            return Err(RenderError::Limits(format!(
                "{}x{} images: width and height must be at least 1 px",
                intrinsics.width, intrinsics.height
            )));
        }
        let hfov = intrinsics.hfov_deg;
        if !(hfov.is_finite() && hfov > 0.0 && hfov < 180.0) {
            return Err(RenderError::Limits(format!(
                "horizontal field of view {hfov}°: must be above 0° and below 180°"
            )));
        }
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        // no validation layers unless asked for (WGPU_VALIDATION=1, WGPU_DEBUG=1): they cost
        // several times the frame time on software rasterisers
        desc.flags = wgpu::InstanceFlags::empty().with_env();
        let forced = wgpu::Backends::from_env();
        desc.backends = forced.unwrap_or(
            wgpu::Backends::VULKAN
                | wgpu::Backends::GL
                | wgpu::Backends::METAL
                | wgpu::Backends::DX12,
        );
        let instance = wgpu::Instance::new(desc);
        let adapter = pick_adapter(&instance, forced.is_some())?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        if intrinsics.width > limits.max_texture_dimension_2d
            || intrinsics.height > limits.max_texture_dimension_2d
        {
            return Err(RenderError::Limits(format!(
                "{}x{} images exceed this adapter's {} px texture limit",
                intrinsics.width, intrinsics.height, limits.max_texture_dimension_2d
            )));
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("panonav"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            experimental_features: Default::default(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: Default::default(),
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        let max_views = MAX_VIEWS.min(limits.max_texture_array_layers);

        // geometry, sorted by material so that each material is one draw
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

        // bind group layouts
        let camera_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("camera"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let material_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("material"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });

        // textures (mipmapped on the CPU) and one bind group per material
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
                let v = upload_texture(&device, &queue, &t.image, &t.mips);
                uploaded.push((t, v.clone()));
                v
            })
            .collect();
        let white_view = upload_texture(&device, &queue, &white, &[]);
        let address = |w: WrapMode| match w {
            WrapMode::Repeat => wgpu::AddressMode::Repeat,
            WrapMode::MirroredRepeat => wgpu::AddressMode::MirrorRepeat,
            WrapMode::ClampToEdge => wgpu::AddressMode::ClampToEdge,
        };
        let default_material = crate::scene::Material::default();
        let mut material_groups = Vec::new();
        let mut material_shading = Vec::new();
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
            material_shading.push(match (mat.alpha_mode, tex) {
                (AlphaMode::Mask(_), _) => Shading::Masked,
                (_, Some(_)) => Shading::Textured,
                _ => Shading::Plain,
            });
            let view = tex.map(|t| &texture_views[t]).unwrap_or(&white_view);
            material_groups.push(device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("material"),
                layout: &material_layout,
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

        let camera_stride = align(
            std::mem::size_of::<CameraUniform>() as u32,
            limits.min_uniform_buffer_offset_alignment,
        ) as u64;
        let camera_buf = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("cameras"),
            size: camera_stride * max_views as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let camera_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("camera"),
            layout: &camera_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &camera_buf,
                    offset: 0,
                    size: wgpu::BufferSize::new(std::mem::size_of::<CameraUniform>() as u64),
                }),
            }],
        });

        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("panonav shader"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("panonav"),
            bind_group_layouts: &[Some(&camera_layout), Some(&material_layout)],
            immediate_size: 0,
        });
        let attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x2, 3 => Float32x4, 4 => Uint32];
        let vlayout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attrs,
        };
        let make_pipeline = |gt: bool, shading: Shading| {
            let color_targets: Vec<Option<wgpu::ColorTargetState>> = if gt {
                vec![
                    Some(COLOR_FORMAT.into()),
                    Some(GT_FORMAT.into()),
                    Some(GT_FORMAT.into()),
                ]
            } else {
                vec![Some(COLOR_FORMAT.into())]
            };
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(entry_point(gt, shading)),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: &[Some(vlayout.clone())],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    cull_mode: None,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: wgpu::TextureFormat::Depth32Float,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(entry_point(gt, shading)),
                    compilation_options: Default::default(),
                    targets: &color_targets,
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let shadings =
            |gt| [Shading::Plain, Shading::Textured, Shading::Masked].map(|s| make_pipeline(gt, s));
        let pipelines = [shadings(false), shadings(true)];
        // the sky / outside colour: a neutral grey-blue, as the sRGB bytes the target holds
        // (linear 0.45, 0.5, 0.56)
        let clear = wgpu::Color {
            r: 0.7014,
            g: 0.7354,
            b: 0.7736,
            a: 1.0,
        };
        Ok(Renderer {
            _begin: super::lifecycle::Begin,
            device,
            queue,
            info,
            intrinsics,
            vertex_buf,
            index_buf,
            draws,
            material_groups,
            material_shading,
            camera_buf,
            camera_group,
            camera_stride,
            max_views,
            pipelines,
            targets: Vec::new(),
            clear,
            _end: super::lifecycle::End,
        })
    }

    /// "Vulkan llvmpipe (LLVM 15.0.6, 256 bits)" and the like.
    pub fn adapter_description(&self) -> String {
        format!(
            "{:?} {} ({})",
            self.info.backend, self.info.name, self.info.driver_info
        )
    }

    /// The backend in use: "vulkan", "gl", ...
    pub fn backend(&self) -> String {
        format!("{:?}", self.info.backend).to_lowercase()
    }

    pub fn intrinsics(&self) -> CameraIntrinsics {
        self.intrinsics
    }

    /// The index of the targets for a batch of `layers` views (made on first use).
    fn targets_for(&mut self, layers: u32) -> usize {
        if let Some(i) = self.targets.iter().position(|t| t.layers == layers) {
            return i;
        }
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        let tex = |label, format, extra: wgpu::TextureUsages| {
            self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: layers,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | extra,
                view_formats: &[],
            })
        };
        let row = align(w * 4, wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) as u64;
        let buf = |label| {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: row * h as u64 * layers as u64,
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            })
        };
        let color = tex("colour", COLOR_FORMAT, wgpu::TextureUsages::COPY_SRC);
        let id = tex("instance", GT_FORMAT, wgpu::TextureUsages::COPY_SRC);
        let depth_out = tex("depth out", GT_FORMAT, wgpu::TextureUsages::COPY_SRC);
        let depth = tex(
            "depth",
            wgpu::TextureFormat::Depth32Float,
            wgpu::TextureUsages::empty(),
        );
        let layer_view = |tex: &wgpu::Texture, layer: u32| {
            tex.create_view(&wgpu::TextureViewDescriptor {
                dimension: Some(wgpu::TextureViewDimension::D2),
                base_array_layer: layer,
                array_layer_count: Some(1),
                ..Default::default()
            })
        };
        let layer_views = (0..layers)
            .map(|l| {
                [
                    layer_view(&color, l),
                    layer_view(&id, l),
                    layer_view(&depth_out, l),
                    layer_view(&depth, l),
                ]
            })
            .collect();
        self.targets.push(Targets {
            layers,
            layer_views,
            color,
            id,
            depth_out,
            color_buf: buf("colour readback"),
            id_buf: buf("instance readback"),
            depth_buf: buf("depth readback"),
        });
        self.targets.len() - 1
    }

    /// Renders one view per camera pose (`world_from_camera`, glTF camera convention); with
    /// `ground_truth` also the instance-id and depth images, from the same draw.
    pub fn render(
        &mut self,
        world_from_cameras: &[Isometry3<f32>],
        ground_truth: bool,
    ) -> Result<Vec<RenderedView>, RenderError> {
        if world_from_cameras.is_empty() {
            return Ok(vec![]);
        }
        let mut out = Vec::with_capacity(world_from_cameras.len());
        for chunk in world_from_cameras.chunks(self.max_views as usize) {
            out.extend(self.render_batch(chunk, ground_truth)?);
        }
        Ok(out)
    }

    fn render_batch(
        &mut self,
        cams: &[Isometry3<f32>],
        gt: bool,
    ) -> Result<Vec<RenderedView>, RenderError> {
        let n = cams.len() as u32;
        let targets = self.targets_for(n);
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        let proj = self.intrinsics.projection(0.05, 100.0);
        let mut uniforms = vec![0u8; (self.camera_stride * n as u64) as usize];
        let light = Vector3::new(-0.35f32, -0.8, -0.45).normalize();
        let mut clip_from_world = Vec::with_capacity(cams.len());
        for (i, c) in cams.iter().enumerate() {
            let view = c.inverse().to_homogeneous();
            let vp = proj * view;
            clip_from_world.push(vp);
            let fwd = c.rotation * -Vector3::z();
            let u = CameraUniform {
                view_proj: vp.into(),
                eye: [c.translation.x, c.translation.y, c.translation.z, 1.0],
                forward: [fwd.x, fwd.y, fwd.z, 0.0],
                light_dir: [light.x, light.y, light.z, 0.0],
            };
            let off = i * self.camera_stride as usize;
            uniforms[off..off + std::mem::size_of::<CameraUniform>()]
                .copy_from_slice(bytemuck::bytes_of(&u));
        }
        self.queue.write_buffer(&self.camera_buf, 0, &uniforms);
        let t = &self.targets[targets];
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("panorama"),
            });
        for layer in 0..n {
            let [cv, iv, dv, zv] = &t.layer_views[layer as usize];
            let att = |v| {
                Some(wgpu::RenderPassColorAttachment {
                    view: v,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                        store: wgpu::StoreOp::Store,
                    },
                })
            };
            let mut colors = vec![Some(wgpu::RenderPassColorAttachment {
                view: cv,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(self.clear),
                    store: wgpu::StoreOp::Store,
                },
            })];
            if gt {
                colors.push(att(iv));
                colors.push(att(dv));
            }
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("view"),
                color_attachments: &colors,
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: zv,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(
                0,
                &self.camera_group,
                &[(layer as u64 * self.camera_stride) as u32],
            );
            pass.set_vertex_buffer(0, self.vertex_buf.slice(..));
            pass.set_index_buffer(self.index_buf.slice(..), wgpu::IndexFormat::Uint32);
            // the visible ranges, neighbours of one material merged into one draw
            let frustum = Frustum::from_clip_from_world(&clip_from_world[layer as usize]);
            let mut bound: Option<usize> = None;
            let mut pipeline: Option<Shading> = None;
            let mut run: Option<(usize, u32, u32)> = None;
            let mut flush = |pass: &mut wgpu::RenderPass, run: (usize, u32, u32)| {
                let shading = self.material_shading[run.0];
                if pipeline != Some(shading) {
                    pass.set_pipeline(&self.pipelines[gt as usize][shading as usize]);
                    pipeline = Some(shading);
                }
                if bound != Some(run.0) {
                    pass.set_bind_group(1, &self.material_groups[run.0], &[]);
                    bound = Some(run.0);
                }
                pass.draw_indexed(run.1..run.1 + run.2, 0, 0..1);
            };
            for d in self
                .draws
                .iter()
                .filter(|d| frustum.intersects_box(&d.min, &d.max))
            {
                run = match run {
                    Some((m, first, count)) if m == d.material && first + count == d.first => {
                        Some((m, first, count + d.count))
                    }
                    Some(r) => {
                        flush(&mut pass, r);
                        Some((d.material, d.first, d.count))
                    }
                    None => Some((d.material, d.first, d.count)),
                };
            }
            if let Some(r) = run {
                flush(&mut pass, r);
            }
        }
        let row = align(w * 4, wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let copy = |enc: &mut wgpu::CommandEncoder, tex: &wgpu::Texture, buf: &wgpu::Buffer| {
            enc.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture: tex,
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer: buf,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(row),
                        rows_per_image: Some(h),
                    },
                },
                wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: n,
                },
            );
        };
        copy(&mut enc, &t.color, &t.color_buf);
        if gt {
            copy(&mut enc, &t.id, &t.id_buf);
            copy(&mut enc, &t.depth_out, &t.depth_buf);
        }
        self.queue.submit(Some(enc.finish()));
        let bufs: Vec<&wgpu::Buffer> = if gt {
            vec![&t.color_buf, &t.id_buf, &t.depth_buf]
        } else {
            vec![&t.color_buf]
        };
        let (tx, rx) = std::sync::mpsc::channel();
        for (k, b) in bufs.iter().enumerate() {
            let tx = tx.clone();
            b.slice(..).map_async(wgpu::MapMode::Read, move |r| {
                let _ = tx.send((k, r));
            });
        }
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        for _ in 0..bufs.len() {
            let (_, r) = rx
                .recv()
                .map_err(|e| RenderError::Readback(e.to_string()))?;
            r.map_err(|e| RenderError::Readback(e.to_string()))?;
        }
        let mut views = Vec::with_capacity(n as usize);
        {
            let map = |b: &wgpu::Buffer| {
                b.slice(..)
                    .get_mapped_range()
                    .map_err(|e| RenderError::Readback(format!("{e:?}")))
            };
            let color = map(&t.color_buf)?;
            let ids = if gt { Some(map(&t.id_buf)?) } else { None };
            let depth = if gt { Some(map(&t.depth_buf)?) } else { None };
            let layer_bytes = (row * h) as usize;
            for layer in 0..n as usize {
                let rows = |y: usize| {
                    let at = layer * layer_bytes + y * row as usize;
                    at..at + w as usize * 4
                };
                let mut rgb = RgbImage::new(w, h);
                for (y, dst) in rgb.chunks_exact_mut(w as usize * 3).enumerate() {
                    rgba_to_rgb(&color[rows(y)], dst);
                }
                // 4-byte texels, little-endian, as u32 / f32
                fn read32<T: bytemuck::Pod>(
                    m: &[u8],
                    rows: impl Fn(usize) -> std::ops::Range<usize>,
                    h: usize,
                ) -> Vec<T> {
                    let (first, last) = (rows(0), rows(h - 1));
                    if last.start - first.start == (h - 1) * first.len() {
                        // rows are contiguous: one copy
                        return bytemuck::pod_collect_to_vec(&m[first.start..last.end]);
                    }
                    (0..h)
                        .flat_map(|y| bytemuck::pod_collect_to_vec::<u8, T>(&m[rows(y)]))
                        .collect()
                }
                views.push(RenderedView {
                    rgb,
                    instance: ids.as_ref().map(|m| read32::<u32>(m, rows, h as usize)),
                    depth: depth.as_ref().map(|m| read32::<f32>(m, rows, h as usize)),
                });
            }
        }
        t.color_buf.unmap();
        if gt {
            t.id_buf.unmap();
            t.depth_buf.unmap();
        }
        Ok(views)
    }
}

/// Drops the alpha byte of every RGBA texel of `src` into `dst` (RGB, 3/4 of its length).
fn rgba_to_rgb(src: &[u8], dst: &mut [u8]) {
    // four texels at a time: 16 bytes in, 12 out (the compiler vectorises the fixed-size copies)
    let mut s4 = src.chunks_exact(16);
    let mut d4 = dst.chunks_exact_mut(12);
    for (s, d) in (&mut s4).zip(&mut d4) {
        d[0..3].copy_from_slice(&s[0..3]);
        d[3..6].copy_from_slice(&s[4..7]);
        d[6..9].copy_from_slice(&s[8..11]);
        d[9..12].copy_from_slice(&s[12..15]);
    }
    for (s, d) in s4
        .remainder()
        .chunks_exact(4)
        .zip(d4.into_remainder().chunks_exact_mut(3))
    {
        d.copy_from_slice(&s[..3]);
    }
}

/// The adapter: a real GPU first (Vulkan, Metal, DX12, then GL); among software rasterisers
/// (lavapipe, llvmpipe) GL, as fast as lavapipe or faster (up to 1.4x) in every run of
/// `cargo bench -p panonav-sim --bench render` here.
/// With `WGPU_BACKEND` set, the first adapter of that backend.
fn pick_adapter(instance: &wgpu::Instance, forced: bool) -> Result<wgpu::Adapter, RenderError> {
    let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
    if adapters.is_empty() {
        return Err(RenderError::NoAdapter {
            detail: "no adapter on any backend".into(),
        });
    }
    let rank = |a: &wgpu::Adapter| {
        let i = a.get_info();
        let software = i.device_type == wgpu::DeviceType::Cpu;
        let backend = match i.backend {
            wgpu::Backend::Vulkan => 0,
            wgpu::Backend::Metal | wgpu::Backend::Dx12 => 1,
            wgpu::Backend::Gl => 2,
            _ => 3,
        };
        if forced {
            (0, backend)
        } else if software {
            (
                1,
                if i.backend == wgpu::Backend::Gl {
                    0
                } else {
                    1 + backend
                },
            )
        } else {
            (0, backend)
        }
    };
    Ok(adapters.into_iter().min_by_key(rank).expect("non-empty"))
}

/// Uploads an sRGB texture with its mip chain, capped at 2048 px: the file's own levels where
/// it has them (Basis Universal, KTX2; the first one within the cap becomes level 0), the rest
/// box-filtered on the CPU.
fn upload_texture(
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
