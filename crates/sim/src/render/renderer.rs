//! The offscreen wgpu renderer: one device and one upload of the scene, then any number of
//! views per frame rendered into the layers of one texture array and read back in one copy.
//! This file holds the [`Renderer`]: [`Renderer::new`] in stages (check the camera, open the
//! device, upload geometry, lay out bind groups, upload materials, the camera buffer, the
//! pipelines) and the draw pass. `device.rs` picks the adapter and opens its device,
//! `upload.rs` holds the geometry, chunk, texture and material uploads, `pipelines.rs` the bind
//! group layouts, camera uniform and buffer, target formats, shading entry points and the
//! pipelines, `readback.rs` the render targets and the copy back into [`RenderedView`]s,
//! `occlusion.rs` the occlusion test of large scenes, `camera.rs` the camera model.
//!
//! Backend: a real GPU first; on CPU-only machines GL/EGL (llvmpipe), then Vulkan (lavapipe);
//! `WGPU_BACKEND` (`vulkan`, `gl`, ...) overrides. The bytes read back are 8-bit sRGB as
//! everywhere else in PanoNav: the shader writes sRGB-encoded colour into a plain Rgba8Unorm
//! target (see `shader.wgsl` for why).

use super::align::align;
use super::camera::CameraIntrinsics;
use super::device::open_device;
use super::error::RenderError;
use super::frustum::Frustum;
use super::occlusion::{
    shows, Assignment, History, Occlusion, Queried, ViewPlan, MIN_FAR_TRIANGLES,
};
use super::pipelines::{
    render_pipelines, shader_module, BindLayouts, CameraBuffer, CameraUniform, Look, Pipelines,
    COLOR_FORMAT, GT_FORMAT,
};
use super::readback::{RenderedView, Targets};
use super::upload::{upload_geometry, upload_materials, Draw};
use crate::scene::Scene;
use nalgebra::{Isometry3, Matrix4, Vector3};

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
    pub(super) draws: Vec<Draw>,
    material_groups: Vec<wgpu::BindGroup>,
    /// Per material: which fragment entry point draws it, and which faces.
    material_looks: Vec<Look>,
    camera_buf: wgpu::Buffer,
    camera_group: wgpu::BindGroup,
    camera_stride: u64,
    max_views: u32,
    pipelines: Pipelines,
    /// The occlusion test of large scenes' far chunks.
    occlusion: Occlusion,
    /// Whether batches with many far triangles are occlusion-culled (on by default).
    occlusion_culling: bool,
    /// What the last batch's occlusion test culled, if it ran.
    last_occlusion: Option<OcclusionStats>,
    /// Render targets by batch size (a panorama's 6 views, an approach look's 1 view, ...),
    /// made on first use and kept: episodes alternate between sizes.
    pub(super) targets: Vec<Targets>,
    clear: wgpu::Color,
    /// Releases the lifecycle lock once every GPU object above has dropped (last field).
    _end: super::lifecycle::End,
}

const MAX_VIEWS: u32 = 16;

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
        let shader = shader_module(device);
        let pipelines = render_pipelines(device, &layouts, &shader);
        let occlusion = Occlusion::new(device, &layouts, &shader, &geometry.draws);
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
            occlusion,
            occlusion_culling: true,
            last_occlusion: None,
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

    /// Turns occlusion culling of large scenes on (the default) or off. The pictures are the
    /// same either way, up to which of two coplanar surfaces wins a depth tie.
    pub fn set_occlusion_culling(&mut self, on: bool) {
        self.occlusion_culling = on;
    }

    /// What the occlusion test of the last [`Renderer::render`] batch culled, or `None` where
    /// the batch drew every chunk in its views' frusta: few far triangles, culling off, or no
    /// history to go on (the first batch of its size, or the camera moved more than 3 m since
    /// the last culled one; such a batch counts what its far chunks show for the next).
    pub fn last_occlusion(&self) -> Option<OcclusionStats> {
        self.last_occlusion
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

    /// One batch of at most `max_views` views: camera uniforms, each view's plan (the chunks
    /// its frustum keeps, near and far), one render pass per view, the copy into the readback
    /// buffers, and the views read back. Where the far chunks are many, each view draws its
    /// near chunks and tests the far ones' boxes first, then draws the far chunks that showed
    /// a sample; without a history to go on, it draws everything, counting what the far chunks
    /// show for the next batch (`occlusion.rs`).
    fn render_batch(
        &mut self,
        cams: &[Isometry3<f32>],
        gt: bool,
    ) -> Result<Vec<RenderedView>, RenderError> {
        let n = cams.len() as u32;
        let targets = self.targets_for(n);
        let clip_from_world = self.write_cameras(cams);
        let eye_of = |c: &Isometry3<f32>| {
            let v = c.translation.vector;
            [v.x, v.y, v.z]
        };
        let first_eye = cams.first().map(eye_of).unwrap_or_default();
        let plans: Vec<ViewPlan> = clip_from_world
            .iter()
            .zip(cams)
            .map(|(m, c)| {
                ViewPlan::new(
                    &self.draws,
                    &Frustum::from_clip_from_world(m),
                    eye_of(c),
                    &self.targets[targets].history.seen,
                )
            })
            .collect();
        let far: u64 = plans.iter().map(|p| p.far_triangles(&self.draws)).sum();
        let t = &self.targets[targets];
        let mut enc = self.encoder("panorama");
        let mut stats = None;
        // the queries whose results become the next batch's history, with their results where
        // the test read them already
        let counted = if far < MIN_FAR_TRIANGLES || !self.occlusion_culling {
            self.encode_all(&mut enc, t, &plans, gt);
            None
        } else if !t.history.usable_at(first_eye) {
            Some((self.encode_counting(&mut enc, t, &plans, gt), None))
        } else {
            let (queried, seen, culled) = self.encode_culled(&mut enc, t, &plans, gt)?;
            stats = Some(OcclusionStats {
                far_triangles: far,
                culled_triangles: culled,
            });
            Some((queried, Some(seen)))
        };
        let size = (self.intrinsics.width, self.intrinsics.height);
        t.copy_out(&mut enc, size, gt);
        self.queue.submit(Some(enc.finish()));
        let views = t.read_views(&self.device, size, gt)?;
        if let Some(((queried, queries), samples)) = counted {
            let samples = match samples {
                Some(s) => s,
                None => self.occlusion.read(&self.device, queries)?,
            };
            self.targets[targets]
                .history
                .record(&queried, &samples, first_eye);
        }
        self.last_occlusion = stats;
        Ok(views)
    }

    fn encoder(&self, label: &str) -> wgpu::CommandEncoder {
        self.device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) })
    }

    /// Each view draws every chunk its frustum keeps (no occlusion test).
    fn encode_all(
        &self,
        enc: &mut wgpu::CommandEncoder,
        t: &Targets,
        plans: &[ViewPlan],
        gt: bool,
    ) {
        for (layer, plan) in plans.iter().enumerate() {
            let mut pass = self.begin_view(enc, t, layer, gt, Phase::Only);
            self.draw_chunks(&mut pass, &plan.all(), gt);
        }
    }

    /// A batch without a usable history: each view draws every chunk its frustum keeps, the
    /// near ones first, the others each counted by a query (resolved into the readback buffer
    /// with this encoder); the queries, for the next batch's history.
    fn encode_counting(
        &self,
        enc: &mut wgpu::CommandEncoder,
        t: &Targets,
        plans: &[ViewPlan],
        gt: bool,
    ) -> Assignment {
        let (queried, queries) = Occlusion::assign(plans);
        for (layer, (plan, [recent, far])) in plans.iter().zip(&queried).enumerate() {
            let mut pass = self.begin_view(enc, t, layer, gt, Phase::Counted);
            self.draw_chunks(&mut pass, &plan.near, gt);
            self.draw_counted(&mut pass, recent, gt);
            self.draw_counted(&mut pass, far, gt);
        }
        self.occlusion.resolve(enc, queries);
        (queried, queries)
    }

    /// The occlusion test: each view draws its near and recent chunks and tests the far ones'
    /// boxes; `enc` is submitted and the results read back (the round trip), then `enc` becomes
    /// a fresh encoder in which each view draws the far chunks whose box showed a sample. The
    /// queries, whether each saw a sample, and the far triangles left out.
    fn encode_culled(
        &self,
        enc: &mut wgpu::CommandEncoder,
        t: &Targets,
        plans: &[ViewPlan],
        gt: bool,
    ) -> Result<(Assignment, Vec<bool>, u64), RenderError> {
        let (queried, queries) = Occlusion::assign(plans);
        for (layer, (plan, [recent, far])) in plans.iter().zip(&queried).enumerate() {
            let mut pass = self.begin_view(enc, t, layer, gt, Phase::Near);
            self.draw_chunks(&mut pass, &plan.near, gt);
            self.draw_counted(&mut pass, recent, gt);
            self.occlusion.encode_tests(&mut pass, far, gt);
        }
        self.occlusion.resolve(enc, queries);
        let near_pass = std::mem::replace(enc, self.encoder("panorama, far chunks"));
        self.queue.submit(Some(near_pass.finish()));
        let seen = self.occlusion.read(&self.device, queries)?;
        let culled = (queried.iter().flat_map(|[_, far]| far))
            .filter(|&&(_, q)| !shows(&seen, q))
            .map(|&(k, _)| self.draws[k].count as u64 / 3)
            .sum();
        for (layer, [_, far]) in queried.iter().enumerate() {
            let shown: Vec<usize> = far
                .iter()
                .filter(|&&(_, q)| shows(&seen, q))
                .map(|&(k, _)| k)
                .collect();
            let mut pass = self.begin_view(enc, t, layer, gt, Phase::Far);
            self.draw_chunks(&mut pass, &shown, gt);
        }
        Ok(((queried, queries), seen, culled))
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

    /// The render pass of view `layer`: in [`Phase::Only`], [`Phase::Near`] and
    /// [`Phase::Counted`] it clears the colour and depth (the ground truth is never cleared:
    /// see `split_ground_truth`), in [`Phase::Far`] it goes on from the near pass, whose depth
    /// is kept for it; the near and counted passes carry the occlusion queries.
    fn begin_view<'e>(
        &self,
        enc: &'e mut wgpu::CommandEncoder,
        t: &Targets,
        layer: usize,
        gt: bool,
        phase: Phase,
    ) -> wgpu::RenderPass<'e> {
        let [cv, gv, zv] = &t.layer_views[layer];
        let first = phase != Phase::Far;
        let color = |view, clear: wgpu::Color, cleared: bool| {
            Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: if cleared {
                        wgpu::LoadOp::Clear(clear)
                    } else {
                        wgpu::LoadOp::Load
                    },
                    store: wgpu::StoreOp::Store,
                },
            })
        };
        let mut colors = vec![color(cv, self.clear, first)];
        if gt {
            colors.push(color(gv, wgpu::Color::TRANSPARENT, false));
        }
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("view"),
            color_attachments: &colors,
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: zv,
                depth_ops: Some(wgpu::Operations {
                    load: if first {
                        wgpu::LoadOp::Clear(1.0)
                    } else {
                        wgpu::LoadOp::Load
                    },
                    store: if phase == Phase::Near {
                        wgpu::StoreOp::Store
                    } else {
                        wgpu::StoreOp::Discard
                    },
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: matches!(phase, Phase::Near | Phase::Counted)
                .then_some(&self.occlusion.queries),
            multiview_mask: None,
        });
        pass.set_bind_group(
            0,
            &self.camera_group,
            &[(layer as u64 * self.camera_stride) as u32],
        );
        pass
    }

    /// Draws each chunk of `chunks` on its own, inside its query where it has one.
    fn draw_counted(&self, pass: &mut wgpu::RenderPass, chunks: &Queried, gt: bool) {
        for &(k, q) in chunks {
            if let Some(q) = q {
                pass.begin_occlusion_query(q);
            }
            self.draw_chunks(pass, &[k], gt);
            if q.is_some() {
                pass.end_occlusion_query();
            }
        }
    }

    /// Draws the chunks `chunks` (indices into `draws`, ascending), neighbouring chunks of one
    /// material merged into one draw.
    fn draw_chunks(&self, pass: &mut wgpu::RenderPass, chunks: &[usize], gt: bool) {
        pass.set_vertex_buffer(0, self.vertex_buf.slice(..));
        pass.set_index_buffer(self.index_buf.slice(..), wgpu::IndexFormat::Uint32);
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
        for d in chunks.iter().map(|&k| &self.draws[k]) {
            run = match run {
                Some((m, first, count)) if m == d.material && first + count == d.first => {
                    Some((m, first, count + d.count))
                }
                Some(r) => {
                    flush(pass, r);
                    Some((d.material, d.first, d.count))
                }
                None => Some((d.material, d.first, d.count)),
            };
        }
        if let Some(r) = run {
            flush(pass, r);
        }
    }
}

/// What one batch's occlusion test did: the triangles of the chunks beyond the near ones in its
/// views' frusta (summed over the views) and how many of them it left out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OcclusionStats {
    pub far_triangles: u64,
    pub culled_triangles: u64,
}

/// Which pass of a view [`Renderer::begin_view`] begins.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// The view's only pass: every chunk its frustum keeps.
    Only,
    /// The near chunks and the far chunks' occlusion tests.
    Near,
    /// The far chunks that passed their test, over the near pass.
    Far,
    /// Every chunk its frustum keeps, those beyond the near ones each inside a query (a batch
    /// without a usable history: `occlusion::History`).
    Counted,
}

impl Renderer {
    /// The index of the targets for a batch of `layers` views (made on first use).
    pub(super) fn targets_for(&mut self, layers: u32) -> usize {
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
        let buf = |label, texel: u32| {
            let row = align(w * texel, wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) as u64;
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: row * h as u64 * layers as u64,
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            })
        };
        let color = tex("colour", COLOR_FORMAT, wgpu::TextureUsages::COPY_SRC);
        let gtt = tex("ground truth", GT_FORMAT, wgpu::TextureUsages::COPY_SRC);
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
                    layer_view(&gtt, l),
                    layer_view(&depth, l),
                ]
            })
            .collect();
        self.targets.push(Targets {
            layers,
            history: History::new(self.draws.len()),
            layer_views,
            color,
            gt: gtt,
            color_buf: buf("colour readback", 4),
            gt_buf: buf("ground truth readback", 8),
        });
        self.targets.len() - 1
    }
}
