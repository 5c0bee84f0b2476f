//! The shading of a draw: the bind group layouts, the camera uniform and its buffer, the
//! target formats, which fragment entry point of `shader.wgsl` draws a material ([`Shading`]),
//! and the render pipelines made from them.

use bytemuck::{Pod, Zeroable};

/// A vertex as the pipelines read it (world space; the instance id for the ground truth).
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

/// Which faces of a material's triangles are drawn: glTF's `doubleSided`. A single-sided
/// material (glTF's default) is seen from the front only, as the glTF specification, pyrender
/// and habitat-sim draw it; its back faces are dropped before they are rasterised, which on a
/// software rasteriser saves the fragments of every closed mesh's far side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Sides {
    /// Back faces culled (counter-clockwise is the front, as in glTF).
    Front = 0,
    /// Both faces drawn and lit alike.
    Both = 1,
}

/// How a material is drawn: its fragment entry point and the faces it shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Look {
    pub(super) shading: Shading,
    pub(super) sides: Sides,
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

/// The ground-truth target: per texel the instance id and the bits of the f32 depth, two u32
/// (see the shader).
pub(super) const GT_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rg32Uint;

/// The bind group layouts: group 0 the camera (one uniform, dynamic offset per view), group 1
/// a material (uniform, base-colour texture, sampler).
pub(super) struct BindLayouts {
    pub(super) camera: wgpu::BindGroupLayout,
    pub(super) material: wgpu::BindGroupLayout,
}

impl BindLayouts {
    pub(super) fn new(device: &wgpu::Device) -> Self {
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
        Self {
            camera: camera_layout,
            material: material_layout,
        }
    }
}

/// The cameras' uniform buffer: one [`CameraUniform`] per view of a batch, `stride` bytes
/// apart (the adapter's uniform offset alignment), bound with a dynamic offset.
pub(super) struct CameraBuffer {
    pub(super) buf: wgpu::Buffer,
    pub(super) group: wgpu::BindGroup,
    pub(super) stride: u64,
}

impl CameraBuffer {
    pub(super) fn new(
        device: &wgpu::Device,
        camera_layout: &wgpu::BindGroupLayout,
        limits: &wgpu::Limits,
        max_views: u32,
    ) -> Self {
        let camera_stride = super::align::align(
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
            layout: camera_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &camera_buf,
                    offset: 0,
                    size: wgpu::BufferSize::new(std::mem::size_of::<CameraUniform>() as u64),
                }),
            }],
        });
        Self {
            buf: camera_buf,
            group: camera_group,
            stride: camera_stride,
        }
    }
}

/// The twelve render pipelines, `[ground truth][shading][sides]`: colour only, or colour with
/// the ground-truth target; plain, textured or alpha-masked shading; front faces or both.
pub(super) struct Pipelines([[[wgpu::RenderPipeline; 2]; 3]; 2]);

impl Pipelines {
    /// The pipeline that draws a material of `look`, with or without ground truth.
    pub(super) fn get(&self, ground_truth: bool, look: Look) -> &wgpu::RenderPipeline {
        &self.0[ground_truth as usize][look.shading as usize][look.sides as usize]
    }
}

/// The depth test every pipeline uses (nearer wins, Depth32Float); `write`: whether what passes
/// is written (scene draws) or only counted (occlusion-test boxes).
pub(super) fn depth_test(write: bool) -> wgpu::DepthStencilState {
    wgpu::DepthStencilState {
        format: wgpu::TextureFormat::Depth32Float,
        depth_write_enabled: Some(write),
        depth_compare: Some(wgpu::CompareFunction::Less),
        stencil: Default::default(),
        bias: Default::default(),
    }
}

/// The module of `shader.wgsl`.
pub(super) fn shader_module(device: &wgpu::Device) -> wgpu::ShaderModule {
    device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("panonav shader"),
        source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
    })
}

/// Makes the [`Pipelines`].
pub(super) fn render_pipelines(
    device: &wgpu::Device,
    layouts: &BindLayouts,
    shader: &wgpu::ShaderModule,
) -> Pipelines {
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("panonav"),
        bind_group_layouts: &[Some(&layouts.camera), Some(&layouts.material)],
        immediate_size: 0,
    });
    let attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x2, 3 => Float32x4, 4 => Uint32];
    let vlayout = wgpu::VertexBufferLayout {
        array_stride: std::mem::size_of::<Vertex>() as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &attrs,
    };
    let make_pipeline = |gt: bool, shading: Shading, sides: Sides| {
        let color_targets: Vec<Option<wgpu::ColorTargetState>> = if gt {
            vec![Some(COLOR_FORMAT.into()), Some(GT_FORMAT.into())]
        } else {
            vec![Some(COLOR_FORMAT.into())]
        };
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(entry_point(gt, shading)),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(vlayout.clone())],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                front_face: wgpu::FrontFace::Ccw,
                cull_mode: match sides {
                    Sides::Front => Some(wgpu::Face::Back),
                    Sides::Both => None,
                },
                ..Default::default()
            },
            depth_stencil: Some(depth_test(true)),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: shader,
                entry_point: Some(entry_point(gt, shading)),
                compilation_options: Default::default(),
                targets: &color_targets,
            }),
            multiview_mask: None,
            cache: None,
        })
    };
    let shadings = |gt| {
        [Shading::Plain, Shading::Textured, Shading::Masked]
            .map(|s| [Sides::Front, Sides::Both].map(|f| make_pipeline(gt, s, f)))
    };
    Pipelines([shadings(false), shadings(true)])
}
