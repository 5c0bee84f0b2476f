//! Occlusion culling for large scenes, exact: a view first draws the chunks near its camera
//! (within [`NEAR_M`]: the room it stands in) and the chunks some view of the last batch of
//! the same size showed (an episode's next panorama is a step or a few away, so they are the
//! visible ones, counted again by a query each), then tests the world box of every other chunk
//! in its frustum against that depth with an occlusion query, and draws in a second pass only
//! the chunks whose box showed a sample. A chunk lies inside its box, so a box whose every
//! sample is behind the first pass's depth hides a chunk the final image could not show
//! either: the pictures are the ones drawing everything gives, up to which of two coplanar
//! surfaces wins a depth tie (1–2 of 18.4M pixels along a walk through the 1.33M-triangle
//! HM3D-format scene).
//!
//! The test costs a round trip (the first pass must finish before the second is recorded), so
//! it is only used where much geometry lies beyond the near chunks: when a batch's far chunks
//! hold at least [`MIN_FAR_TRIANGLES`] triangles (summed over its views), and only with a
//! history to go on: a batch without one (the first of its size, or one whose camera moved
//! more than [`JUMP_M`]) draws everything in one pass and counts what its far chunks show
//! ([`History`]). Measured on the HM3D-format scene (GL): along a random walk, a panorama every
//! 4 steps, 124–130 → 72–74 ms RGB; jumping between distant poses every panorama 3–7 % slower
//! than drawing everything (18–22 % before jumps dropped the history).

use super::frustum::Frustum;
use super::pipelines::BindLayouts;
use super::upload::Draw;
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

/// Chunks whose box is within this distance of the camera (m) are drawn first, untested:
/// the occluders. It is also what keeps a box the camera stands in (clipped by the near plane,
/// it could show no sample) out of the test.
pub(super) const NEAR_M: f32 = 2.0;

/// A batch is culled when its views' far chunks hold at least this many triangles (summed
/// over the views).
pub(super) const MIN_FAR_TRIANGLES: u64 = 150_000;

/// A batch whose first camera stands farther than this (m) from where the last culled batch of
/// its size stood does not use that batch's history (see [`History`]).
pub(super) const JUMP_M: f32 = 3.0;

/// Test boxes are the chunk boxes grown by this much (m), so that a box's faces are strictly
/// in front of the triangles inside it, never tied with them in depth.
const BOX_MARGIN_M: f32 = 0.01;

/// The most queries one batch may use (wgpu's limit per query set); far chunks beyond it are
/// drawn untested.
const MAX_QUERIES: u32 = wgpu::QUERY_SET_MAX_QUERIES;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct TestBox {
    lo: [f32; 3],
    hi: [f32; 3],
}

/// What the last culled batch of one size showed, and where its first camera stood. A batch
/// without a usable history (the first of its size, or one whose camera jumped more than
/// [`JUMP_M`]) gains nothing from the test (from a history-less test: 3–35 % of the far
/// triangles culled, slower everywhere; after a jump, 18–22 % slower than drawing everything
/// on the HM3D-format scene), so it draws every chunk in one pass instead, the chunks beyond
/// the near ones each inside a query: what they showed is the next batch's history.
pub(super) struct History {
    /// Per chunk: whether a view of that batch showed it (a panorama's history is not a single
    /// look's).
    pub(super) seen: Vec<bool>,
    eye: Option<[f32; 3]>,
}

impl History {
    /// No history yet, for `chunks` chunks.
    pub(super) fn new(chunks: usize) -> Self {
        Self {
            seen: vec![false; chunks],
            eye: None,
        }
    }

    /// Whether a batch whose first camera is at `eye` may use this history.
    pub(super) fn usable_at(&self, eye: [f32; 3]) -> bool {
        self.eye.is_some_and(|e| {
            let d2: f32 = (0..3).map(|a| (e[a] - eye[a]) * (e[a] - eye[a])).sum();
            d2 <= JUMP_M * JUMP_M
        })
    }

    /// The history of a batch whose first camera was at `eye`: per chunk, whether any of its
    /// views showed it (`queried`, each chunk's query if it had one, and `samples`, whether each
    /// query saw a sample; a chunk drawn without a query counts as shown).
    pub(super) fn record(&mut self, queried: &[[Queried; 2]], samples: &[bool], eye: [f32; 3]) {
        self.seen.fill(false);
        for [recent, far] in queried {
            for &(k, q) in recent.iter().chain(far) {
                self.seen[k] |= shows(samples, q);
            }
        }
        self.eye = Some(eye);
    }
}

/// Whether a chunk counted by query `q` (`None`: drawn without one) showed a sample.
pub(super) fn shows(samples: &[bool], q: Option<u32>) -> bool {
    q.is_none_or(|q| samples[q as usize])
}

/// What a view draws: the chunks near its camera, those some view of the last batch showed
/// (drawn first too, each counted by a query), and the others in its frustum.
pub(super) struct ViewPlan {
    pub(super) near: Vec<usize>,
    pub(super) recent: Vec<usize>,
    pub(super) far: Vec<usize>,
}

impl ViewPlan {
    /// Splits the chunks in the frustum of `clip_from_world` by their distance from `eye` and
    /// by whether the last batch saw them (`seen`).
    pub(super) fn new(draws: &[Draw], frustum: &Frustum, eye: [f32; 3], seen: &[bool]) -> Self {
        let (mut near, mut recent, mut far) = (Vec::new(), Vec::new(), Vec::new());
        for (k, d) in draws.iter().enumerate() {
            if !frustum.intersects_box(&d.min, &d.max) {
                continue;
            }
            let gap2: f32 = (0..3)
                .map(|a| {
                    let g = (d.min[a] - eye[a]).max(eye[a] - d.max[a]).max(0.0);
                    g * g
                })
                .sum();
            if gap2 <= NEAR_M * NEAR_M {
                near.push(k);
            } else if seen.get(k).copied().unwrap_or(false) {
                recent.push(k);
            } else {
                far.push(k);
            }
        }
        Self { near, recent, far }
    }

    /// Every chunk the view keeps, in draw order (what a batch without the test draws).
    pub(super) fn all(&self) -> Vec<usize> {
        let mut all = [
            self.near.as_slice(),
            self.recent.as_slice(),
            self.far.as_slice(),
        ]
        .concat();
        all.sort_unstable();
        all
    }

    /// The triangles of the chunks beyond the near ones.
    pub(super) fn far_triangles(&self, draws: &[Draw]) -> u64 {
        (self.recent.iter().chain(&self.far))
            .map(|&k| draws[k].count as u64 / 3)
            .sum()
    }
}

/// Chunks with the query that counts their samples, if any.
pub(super) type Queried = Vec<(usize, Option<u32>)>;

/// Per view, its recent and far chunks with their queries; and how many queries are used.
pub(super) type Assignment = (Vec<[Queried; 2]>, u32);

/// The test's device objects: the unit cube, one box per chunk, the depth-only box pipelines
/// (`[ground truth]`, matching the view passes' targets), the query set and its buffers.
pub(super) struct Occlusion {
    cube_corners: wgpu::Buffer,
    cube_indices: wgpu::Buffer,
    boxes: wgpu::Buffer,
    pipelines: [wgpu::RenderPipeline; 2],
    pub(super) queries: wgpu::QuerySet,
    resolved: wgpu::Buffer,
    readback: wgpu::Buffer,
}

impl Occlusion {
    pub(super) fn new(
        device: &wgpu::Device,
        layouts: &BindLayouts,
        shader: &wgpu::ShaderModule,
        draws: &[Draw],
    ) -> Self {
        let corners: Vec<[f32; 3]> = (0..8)
            .map(|i| [(i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32])
            .collect();
        // the six faces, two triangles each (winding does not matter: nothing is culled)
        let quads = [
            [0u16, 1, 3, 2],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 3, 7, 6],
            [0, 2, 6, 4],
            [1, 3, 7, 5],
        ];
        let indices: Vec<u16> = quads
            .iter()
            .flat_map(|q| [q[0], q[1], q[2], q[0], q[2], q[3]])
            .collect();
        let boxes: Vec<TestBox> = draws
            .iter()
            .map(|d| TestBox {
                lo: d.min.map(|v| v - BOX_MARGIN_M),
                hi: d.max.map(|v| v + BOX_MARGIN_M),
            })
            .collect();
        let init = |label, contents: &[u8], usage| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
        };
        let boxes_bytes: &[u8] = if boxes.is_empty() {
            &[0; std::mem::size_of::<TestBox>()]
        } else {
            bytemuck::cast_slice(&boxes)
        };
        let buffer = |label, usage| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: MAX_QUERIES as u64 * 8,
                usage,
                mapped_at_creation: false,
            })
        };
        Self {
            cube_corners: init(
                "test cube",
                bytemuck::cast_slice(&corners),
                wgpu::BufferUsages::VERTEX,
            ),
            cube_indices: init(
                "test cube faces",
                bytemuck::cast_slice(&indices),
                wgpu::BufferUsages::INDEX,
            ),
            boxes: init("test boxes", boxes_bytes, wgpu::BufferUsages::VERTEX),
            pipelines: [false, true].map(|gt| box_pipeline(device, layouts, shader, gt)),
            queries: device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("occlusion"),
                ty: wgpu::QueryType::Occlusion,
                count: MAX_QUERIES,
            }),
            resolved: buffer(
                "occlusion results",
                wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            ),
            readback: buffer(
                "occlusion readback",
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
        }
    }

    /// Assigns queries to the views' recent and far chunks in order, as many as the query set
    /// holds: per view and kind, `(chunk, Some(query))` for a counted chunk and `(chunk, None)`
    /// for one drawn uncounted.
    pub(super) fn assign(plans: &[ViewPlan]) -> Assignment {
        let mut next = 0u32;
        let mut assign = |chunks: &[usize]| -> Queried {
            chunks
                .iter()
                .map(|&k| {
                    let q = (next < MAX_QUERIES).then_some(next);
                    next += q.is_some() as u32;
                    (k, q)
                })
                .collect()
        };
        let tests = plans
            .iter()
            .map(|p| [assign(&p.recent), assign(&p.far)])
            .collect();
        (tests, next)
    }

    /// Draws the boxes of a view's tested chunks inside `pass`, one query each (the scene's
    /// vertex and index buffers must be bound again after this).
    pub(super) fn encode_tests(
        &self,
        pass: &mut wgpu::RenderPass,
        tests: &[(usize, Option<u32>)],
        gt: bool,
    ) {
        pass.set_pipeline(&self.pipelines[gt as usize]);
        pass.set_vertex_buffer(0, self.cube_corners.slice(..));
        pass.set_vertex_buffer(1, self.boxes.slice(..));
        pass.set_index_buffer(self.cube_indices.slice(..), wgpu::IndexFormat::Uint16);
        for &(k, q) in tests {
            if let Some(q) = q {
                pass.begin_occlusion_query(q);
                pass.draw_indexed(0..36, 0, k as u32..k as u32 + 1);
                pass.end_occlusion_query();
            }
        }
    }

    /// Resolves the first `count` queries into the readback buffer.
    pub(super) fn resolve(&self, enc: &mut wgpu::CommandEncoder, count: u32) {
        if count == 0 {
            return;
        }
        enc.resolve_query_set(&self.queries, 0..count, &self.resolved, 0);
        enc.copy_buffer_to_buffer(&self.resolved, 0, &self.readback, 0, count as u64 * 8);
    }

    /// Whether each of the first `count` queries saw a sample (after the resolve's submit).
    pub(super) fn read(
        &self,
        device: &wgpu::Device,
        count: u32,
    ) -> Result<Vec<bool>, super::error::RenderError> {
        use super::error::RenderError;
        if count == 0 {
            return Ok(Vec::new());
        }
        let slice = self.readback.slice(..count as u64 * 8);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.into()))?;
        rx.recv()
            .map_err(|e| RenderError::Readback(e.into()))?
            .map_err(|e| RenderError::Readback(e.into()))?;
        let seen = {
            let bytes = slice
                .get_mapped_range()
                .map_err(|e| RenderError::Readback(e.into()))?;
            bytes
                .chunks_exact(8)
                .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")) != 0)
                .collect()
        };
        self.readback.unmap();
        Ok(seen)
    }
}

/// The pipeline that draws test boxes: depth-tested against the near chunks, writing nothing
/// (colour masks empty, depth writes off), both faces (the camera may look at a box's inside).
fn box_pipeline(
    device: &wgpu::Device,
    layouts: &BindLayouts,
    shader: &wgpu::ShaderModule,
    gt: bool,
) -> wgpu::RenderPipeline {
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("occlusion test"),
        bind_group_layouts: &[Some(&layouts.camera)],
        immediate_size: 0,
    });
    let silent = |format: wgpu::TextureFormat| {
        Some(wgpu::ColorTargetState {
            format,
            blend: None,
            write_mask: wgpu::ColorWrites::empty(),
        })
    };
    let mut targets = vec![silent(super::pipelines::COLOR_FORMAT)];
    if gt {
        targets.push(silent(super::pipelines::GT_FORMAT));
    }
    let corner_attrs = wgpu::vertex_attr_array![0 => Float32x3];
    let box_attrs = wgpu::vertex_attr_array![1 => Float32x3, 2 => Float32x3];
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("occlusion test"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: shader,
            entry_point: Some("vs_test_box"),
            compilation_options: Default::default(),
            buffers: &[
                Some(wgpu::VertexBufferLayout {
                    array_stride: 12,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &corner_attrs,
                }),
                Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<TestBox>() as u64,
                    step_mode: wgpu::VertexStepMode::Instance,
                    attributes: &box_attrs,
                }),
            ],
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: Some(super::pipelines::depth_test(false)),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: shader,
            entry_point: Some("fs_test_box"),
            compilation_options: Default::default(),
            targets: &targets,
        }),
        multiview_mask: None,
        cache: None,
    })
}
