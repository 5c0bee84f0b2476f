//! Render targets and reading views back: the colour, instance-id and depth targets of a batch
//! of views (texture arrays, one layer per view, kept per batch size), and turning the mapped
//! bytes into [`RenderedView`]s.

use super::pipelines::{COLOR_FORMAT, GT_FORMAT};
use super::renderer::{align, RenderError, Renderer};
use image::RgbImage;

/// One rendered view.
#[derive(Debug, Clone)]
pub struct RenderedView {
    pub rgb: RgbImage,
    /// Per-pixel object instance id (0 = no object), row-major, when ground truth was asked.
    pub instance: Option<Vec<u32>>,
    /// Per-pixel depth along the optical axis in metres (0 where nothing was hit).
    pub depth: Option<Vec<f32>>,
}

pub(super) struct Targets {
    pub(super) layers: u32,
    /// Per layer: the views of colour, instance, depth-out and depth, made once (the depth
    /// buffer lives on in its views).
    pub(super) layer_views: Vec<[wgpu::TextureView; 4]>,
    pub(super) color: wgpu::Texture,
    pub(super) id: wgpu::Texture,
    pub(super) depth_out: wgpu::Texture,
    pub(super) color_buf: wgpu::Buffer,
    pub(super) id_buf: wgpu::Buffer,
    pub(super) depth_buf: wgpu::Buffer,
}

/// Drops the alpha byte of every RGBA texel of `src` into `dst` (RGB, 3/4 of its length).
pub(super) fn rgba_to_rgb(src: &[u8], dst: &mut [u8]) {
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

impl Targets {
    /// Copies the colour (and with `gt` the instance-id and depth) layers into the readback
    /// buffers, rows padded to wgpu's copy alignment.
    pub(super) fn copy_out(&self, enc: &mut wgpu::CommandEncoder, (w, h): (u32, u32), gt: bool) {
        let (t, n) = (self, self.layers);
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
        copy(enc, &t.color, &t.color_buf);
        if gt {
            copy(enc, &t.id, &t.id_buf);
            copy(enc, &t.depth_out, &t.depth_buf);
        }
    }

    /// Maps the readback buffers once the copies are done and turns each layer into a
    /// [`RenderedView`] (RGB without alpha; ids and depth from their bytes).
    pub(super) fn read_views(
        &self,
        device: &wgpu::Device,
        (w, h): (u32, u32),
        gt: bool,
    ) -> Result<Vec<RenderedView>, RenderError> {
        let (t, n) = (self, self.layers);
        let row = align(w * 4, wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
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
        device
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
}

/// One view's 4-byte texels (the bytes of a u32 / f32, in the host's byte order: the targets
/// hold them least significant byte first, as every little-endian host reads them) from the
/// mapped buffer `m`, whose row `y` is `rows(y)`.
pub(super) fn read32<T: bytemuck::Pod>(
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
