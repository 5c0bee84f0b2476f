//! The offscreen wgpu renderer: one device and one upload of the scene, then any number of
//! views per frame rendered into the layers of one texture array and read back in one copy.
//! This file holds the [`Renderer`] (device set-up, scene upload, pipelines, the draw pass);
//! `device.rs` picks the adapter, `upload.rs` holds the vertex, chunk and texture uploads,
//! `pipelines.rs` the camera uniform, target formats and shading entry points, `readback.rs`
//! the render targets and the copy back into [`RenderedView`]s, `camera.rs` the camera model.
//!
//! Backend: a real GPU first; on CPU-only machines GL/EGL (llvmpipe), then Vulkan (lavapipe);
//! `WGPU_BACKEND` (`vulkan`, `gl`, ...) overrides. The bytes read back are 8-bit sRGB as
//! everywhere else in PanoNav: the shader writes sRGB-encoded colour into a plain Rgba8Unorm
//! target (see `shader.wgsl` for why).

use super::camera::CameraIntrinsics;
use super::device::pick_adapter;
use super::frustum::Frustum;
use super::pipelines::{entry_point, CameraUniform, Shading, COLOR_FORMAT, GT_FORMAT};
use super::readback::{read32, rgba_to_rgb, RenderedView, Targets};
use super::upload::{upload_texture, Draw, MaterialUniform, Vertex, CHUNK_TRIANGLES};
use crate::scene::{AlphaMode, Scene, WrapMode};
use bytemuck::Zeroable;
use image::RgbImage;
use nalgebra::{Isometry3, Vector3};
use wgpu::util::DeviceExt;

/// Rendering failed.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("no GPU or software renderer found ({detail}). On Debian/Ubuntu install the Mesa drivers: `apt-get install -y mesa-vulkan-drivers libvulkan1 libegl1 libgl1-mesa-dri` (lavapipe/llvmpipe run on the CPU), or set WGPU_BACKEND=gl / vulkan to pick one")]
    NoAdapter { detail: String },
    #[error("the graphics device could not be created: {0}")]
    Device(#[source] wgpu::RequestDeviceError),
    #[error("{0}")]
    Limits(String),
    #[error("reading the rendered image back failed: {0}")]
    Readback(#[source] crate::BoxError),
}

/// The renderer of one scene.
pub struct Renderer {
    /// Takes the process-wide lifecycle lock when the renderer drops (first field).
    _begin: super::lifecycle::Begin,
    pub(super) device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    pub(super) intrinsics: CameraIntrinsics,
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
    pub(super) targets: Vec<Targets>,
    clear: wgpu::Color,
    /// Releases the lifecycle lock once every GPU object above has dropped (last field).
    _end: super::lifecycle::End,
}

const MAX_VIEWS: u32 = 16;

pub(super) fn align(v: u32, a: u32) -> u32 {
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
        .map_err(RenderError::Device)?;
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
            .map_err(|e| RenderError::Readback(e.into()))?;
        for _ in 0..bufs.len() {
            let (_, r) = rx.recv().map_err(|e| RenderError::Readback(e.into()))?;
            r.map_err(|e| RenderError::Readback(e.into()))?;
        }
        let mut views = Vec::with_capacity(n as usize);
        {
            let map = |b: &wgpu::Buffer| {
                b.slice(..)
                    .get_mapped_range()
                    .map_err(|e| RenderError::Readback(format!("{e:?}").into()))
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
