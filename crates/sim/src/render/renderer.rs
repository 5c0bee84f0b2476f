//! The offscreen wgpu renderer: one device and one upload of the scene, then any number of
//! views per frame rendered into the layers of one texture array and read back in one copy.
//! This file holds the [`Renderer`]: [`Renderer::new`] in stages (check the camera, open the
//! device, upload geometry, lay out bind groups, upload materials, the camera buffer, the
//! pipelines) and the draw pass. `device.rs` picks the adapter and opens its device,
//! `upload.rs` holds the geometry, chunk, texture and material uploads, `pipelines.rs` the bind
//! group layouts, camera uniform and buffer, target formats, shading entry points and the
//! pipelines, `readback.rs` the render targets and the copy back into [`RenderedView`]s,
//! `camera.rs` the camera model.
//!
//! Backend: a real GPU first; on CPU-only machines GL/EGL (llvmpipe), then Vulkan (lavapipe);
//! `WGPU_BACKEND` (`vulkan`, `gl`, ...) overrides. The bytes read back are 8-bit sRGB as
//! everywhere else in PanoNav: the shader writes sRGB-encoded colour into a plain Rgba8Unorm
//! target (see `shader.wgsl` for why).

use super::camera::CameraIntrinsics;
use super::device::open_device;
use super::frustum::Frustum;
use super::pipelines::{
    render_pipelines, BindLayouts, CameraBuffer, CameraUniform, Look, Pipelines,
};
use super::readback::{RenderedView, Targets};
use super::upload::{upload_geometry, upload_materials, Draw};
use crate::scene::Scene;
use nalgebra::{Isometry3, Matrix4, Vector3};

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
    /// Per material: which fragment entry point draws it, and which faces.
    material_looks: Vec<Look>,
    camera_buf: wgpu::Buffer,
    camera_group: wgpu::BindGroup,
    camera_stride: u64,
    max_views: u32,
    pipelines: Pipelines,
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
        intrinsics.check()?;
        let gpu = open_device(&intrinsics)?;
        let device = &gpu.device;
        let max_views = MAX_VIEWS.min(gpu.limits.max_texture_array_layers);
        let geometry = upload_geometry(device, scene);
        let layouts = BindLayouts::new(device);
        let materials = upload_materials(device, &gpu.queue, scene, &layouts.material);
        let cameras = CameraBuffer::new(device, &layouts.camera, &gpu.limits, max_views);
        let pipelines = render_pipelines(device, &layouts);
        // the sky / outside colour: a neutral grey-blue, as the sRGB bytes the target holds
        // (linear 0.45, 0.5, 0.56); alpha 0 marks the pixels nothing was drawn on (every
        // shading writes alpha 1), which is how the ground truth, never cleared, is read
        let clear = wgpu::Color {
            r: 0.7014,
            g: 0.7354,
            b: 0.7736,
            a: 0.0,
        };
        Ok(Renderer {
            _begin: super::lifecycle::Begin,
            device: gpu.device,
            queue: gpu.queue,
            info: gpu.info,
            intrinsics,
            vertex_buf: geometry.vertex_buf,
            index_buf: geometry.index_buf,
            draws: geometry.draws,
            material_groups: materials.groups,
            material_looks: materials.looks,
            camera_buf: cameras.buf,
            camera_group: cameras.group,
            camera_stride: cameras.stride,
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

    /// One batch of at most `max_views` views: camera uniforms, one render pass per view (its
    /// frustum's chunks), the copy into the readback buffers, and the views read back.
    fn render_batch(
        &mut self,
        cams: &[Isometry3<f32>],
        gt: bool,
    ) -> Result<Vec<RenderedView>, RenderError> {
        let n = cams.len() as u32;
        let targets = self.targets_for(n);
        let clip_from_world = self.write_cameras(cams);
        let t = &self.targets[targets];
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("panorama"),
            });
        for (layer, clip_from_world) in clip_from_world.iter().enumerate() {
            self.encode_view(&mut enc, t, layer, clip_from_world, gt);
        }
        let size = (self.intrinsics.width, self.intrinsics.height);
        t.copy_out(&mut enc, size, gt);
        self.queue.submit(Some(enc.finish()));
        t.read_views(&self.device, size, gt)
    }

    /// Writes each view's camera uniform (view-projection, eye, forward, light) into the
    /// camera buffer; the views' clip-from-world matrices, for culling.
    fn write_cameras(&self, cams: &[Isometry3<f32>]) -> Vec<Matrix4<f32>> {
        let proj = self.intrinsics.projection(0.05, 100.0);
        let mut uniforms = vec![0u8; self.camera_stride as usize * cams.len()];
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
        clip_from_world
    }

    /// The render pass of view `layer`: clear its targets, then draw the chunks its frustum
    /// keeps, neighbouring chunks of one material merged into one draw.
    fn encode_view(
        &self,
        enc: &mut wgpu::CommandEncoder,
        t: &Targets,
        layer: usize,
        clip_from_world: &Matrix4<f32>,
        gt: bool,
    ) {
        let [cv, gv, zv] = &t.layer_views[layer];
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
            // not cleared: a texel is this view's where the colour's alpha says something was
            // drawn, and is read as "nothing hit" elsewhere (`split_ground_truth`)
            colors.push(Some(wgpu::RenderPassColorAttachment {
                view: gv,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Load,
                    store: wgpu::StoreOp::Store,
                },
            }));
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
        let frustum = Frustum::from_clip_from_world(clip_from_world);
        let mut bound: Option<usize> = None;
        let mut pipeline: Option<Look> = None;
        let mut run: Option<(usize, u32, u32)> = None;
        let mut flush = |pass: &mut wgpu::RenderPass, run: (usize, u32, u32)| {
            let look = self.material_looks[run.0];
            if pipeline != Some(look) {
                pass.set_pipeline(self.pipelines.get(gt, look));
                pipeline = Some(look);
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
}
