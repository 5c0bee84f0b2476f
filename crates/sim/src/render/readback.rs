//! Render targets and reading views back: the colour and ground-truth (instance id + depth)
//! targets of a batch of views (texture arrays, one layer per view, kept per batch size), and
//! turning the mapped bytes into [`RenderedView`]s.

use super::align::align;
use super::error::RenderError;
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
    /// What the last occlusion-culled batch of this size showed.
    pub(super) history: super::occlusion::History,
    /// Per layer: the views of colour, ground truth and depth, made once (the depth
    /// buffer lives on in its views).
    pub(super) layer_views: Vec<[wgpu::TextureView; 3]>,
    pub(super) color: wgpu::Texture,
    pub(super) gt: wgpu::Texture,
    pub(super) color_buf: wgpu::Buffer,
    pub(super) gt_buf: wgpu::Buffer,
}

/// Appends the RGB bytes of the RGBA texels of `src` to `dst`, dropping the alpha bytes.
pub(super) fn rgba_to_rgb(src: &[u8], dst: &mut Vec<u8>) {
    // four texels at a time, as two little-endian words: 16 bytes in, 12 out, by shifts and
    // masks (about 5x faster than copying three bytes at a time; the copy-out runs after the
    // draw, so it is on the panorama's critical path)
    let mut s4 = src.chunks_exact(16);
    for s in &mut s4 {
        let word = |k: usize| u64::from_le_bytes(s[k..k + 8].try_into().expect("8 bytes"));
        let (a, b) = (word(0), word(8));
        let lo = (a & 0xFF_FFFF) | ((a >> 8) & 0xFFFF_FF00_0000) | (b << 48);
        let hi = (((b >> 16) & 0xFF) | ((b >> 24) & 0xFFFF_FF00)) as u32;
        let mut out = [0u8; 12];
        out[..8].copy_from_slice(&lo.to_le_bytes());
        out[8..].copy_from_slice(&hi.to_le_bytes());
        dst.extend_from_slice(&out);
    }
    for s in s4.remainder().chunks_exact(4) {
        dst.extend_from_slice(&s[..3]);
    }
}

impl Targets {
    /// Copies the colour (and with `gt` the ground-truth) layers into the readback
    /// buffers, rows padded to wgpu's copy alignment.
    pub(super) fn copy_out(&self, enc: &mut wgpu::CommandEncoder, (w, h): (u32, u32), gt: bool) {
        let (t, n) = (self, self.layers);
        let copy = |enc: &mut wgpu::CommandEncoder,
                    tex: &wgpu::Texture,
                    buf: &wgpu::Buffer,
                    texel: u32| {
            let row = align(w * texel, wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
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
        copy(enc, &t.color, &t.color_buf, 4);
        if gt {
            copy(enc, &t.gt, &t.gt_buf, 8);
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
        let bufs: Vec<&wgpu::Buffer> = if gt {
            vec![&t.color_buf, &t.gt_buf]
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
        let views = {
            let map = |b: &wgpu::Buffer| {
                b.slice(..)
                    .get_mapped_range()
                    .map_err(|e| RenderError::Readback(e.into()))
            };
            let color = map(&t.color_buf)?;
            let truth = if gt { Some(map(&t.gt_buf)?) } else { None };
            let (color, truth): (&[u8], Option<&[u8]>) = (&color, truth.as_deref());
            // the outputs are allocated here, on the calling thread: memory a helper thread
            // allocated would come from its own arena and fault in page by page each time
            let texels = w as usize * h as usize;
            let mut views: Vec<RenderedView> = (0..n)
                .map(|_| RenderedView {
                    rgb: RgbImage::new(0, 0),
                    instance: gt.then(|| Vec::with_capacity(texels)),
                    depth: gt.then(|| Vec::with_capacity(texels)),
                })
                .collect();
            let mut rgbs: Vec<Vec<u8>> = (0..n).map(|_| Vec::with_capacity(texels * 3)).collect();
            let fill = |layer: usize, rgb: &mut Vec<u8>, view: &mut RenderedView| {
                for row in layer_rows(color, layer, (w, h), 4) {
                    rgba_to_rgb(row, rgb);
                }
                if let (Some(m), Some(ids), Some(depth)) =
                    (truth, view.instance.as_mut(), view.depth.as_mut())
                {
                    split_ground_truth(
                        layer_rows(m, layer, (w, h), 8),
                        layer_rows(color, layer, (w, h), 4),
                        ids,
                        depth,
                    );
                }
            };
            // the copy-out runs after the draw, when the rasteriser's threads are idle: the
            // first half of the layers on a helper thread, the rest here
            let half = if n > 1 && parallel() {
                n as usize / 2
            } else {
                0
            };
            let (rgb_a, rgb_b) = rgbs.split_at_mut(half);
            let (views_a, views_b) = views.split_at_mut(half);
            std::thread::scope(|s| {
                if half > 0 {
                    s.spawn(|| {
                        for (k, (rgb, v)) in rgb_a.iter_mut().zip(views_a.iter_mut()).enumerate() {
                            fill(k, rgb, v);
                        }
                    });
                }
                for (k, (rgb, v)) in rgb_b.iter_mut().zip(views_b.iter_mut()).enumerate() {
                    fill(half + k, rgb, v);
                }
            });
            for (v, rgb) in views.iter_mut().zip(rgbs) {
                v.rgb = RgbImage::from_raw(w, h, rgb).expect("w x h RGB texels");
            }
            views
        };
        t.color_buf.unmap();
        if gt {
            t.gt_buf.unmap();
        }
        Ok(views)
    }
}

/// The rows of layer `layer` of a mapped readback buffer holding `w x h` texels of `texel`
/// bytes per layer, each row padded to wgpu's copy alignment.
pub(super) fn layer_rows(
    m: &[u8],
    layer: usize,
    (w, h): (u32, u32),
    texel: u32,
) -> impl Iterator<Item = &[u8]> {
    let row = align(w * texel, wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) as usize;
    let at = layer * row * h as usize;
    m[at..at + row * h as usize]
        .chunks_exact(row)
        .map(move |r| &r[..(w * texel) as usize])
}

/// Appends the instance ids and depths of the ground-truth target's rows to `ids` and
/// `depth`: each texel is a pair of u32 (the id, the bits of the f32 depth) in the host's byte
/// order. The target is not cleared between views (clearing it cost more than this check):
/// where the colour rows' alpha is 0 nothing was drawn, and the id and depth are 0 whatever
/// the texel holds.
pub(super) fn split_ground_truth<'a>(
    rows: impl Iterator<Item = &'a [u8]>,
    color_rows: impl Iterator<Item = &'a [u8]>,
    ids: &mut Vec<u32>,
    depth: &mut Vec<f32>,
) {
    for (row, color) in rows.zip(color_rows) {
        let copied;
        // the mapped rows are 256-byte aligned; the copy is for a buffer that would not be
        let pairs: &[[u32; 2]] = match bytemuck::try_cast_slice(row) {
            Ok(p) => p,
            Err(_) => {
                copied = bytemuck::pod_collect_to_vec::<u8, [u32; 2]>(row);
                &copied
            }
        };
        let drawn = || color.chunks_exact(4).map(|c| c[3] != 0);
        ids.extend(
            pairs
                .iter()
                .zip(drawn())
                .map(|(p, d)| if d { p[0] } else { 0 }),
        );
        depth.extend(
            pairs
                .iter()
                .zip(drawn())
                .map(|(p, d)| if d { f32::from_bits(p[1]) } else { 0.0 }),
        );
    }
}

/// Whether the copy-out may use a second thread (more than one core).
fn parallel() -> bool {
    static CORES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get())) > 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgb_keeps_every_texels_colour_and_drops_alpha() {
        // lengths around the four-texel step, bytes that differ everywhere
        for texels in [0usize, 1, 3, 4, 5, 8, 17, 640] {
            let src: Vec<u8> = (0..texels * 4).map(|i| (i * 37 % 251) as u8).collect();
            let mut got = Vec::new();
            rgba_to_rgb(&src, &mut got);
            let want: Vec<u8> = src
                .chunks_exact(4)
                .flat_map(|t| [t[0], t[1], t[2]])
                .collect();
            assert_eq!(got, want, "{texels} texels");
        }
    }

    #[test]
    fn ground_truth_rows_skip_the_padding_and_are_empty_where_nothing_was_drawn() {
        // 3 x 2 texels of 8 bytes: rows of 24 bytes padded to 256, two layers
        let (w, h) = (3u32, 2u32);
        let row = 256usize;
        let mut m = vec![0xEEu8; row * h as usize * 2];
        for layer in 0..2usize {
            for y in 0..h as usize {
                for x in 0..w as usize {
                    let at = (layer * h as usize + y) * row + x * 8;
                    let id = (layer * 100 + y * 10 + x) as u32;
                    m[at..at + 4].copy_from_slice(&id.to_ne_bytes());
                    m[at + 4..at + 8].copy_from_slice(&(id as f32 * 0.5).to_bits().to_ne_bytes());
                }
            }
        }
        // colour rows (4-byte texels, padded too): alpha 0 where nothing was drawn
        let mut color = vec![0xEEu8; row * h as usize * 2];
        for (k, alpha) in [255u8, 255, 0, 255, 0, 255].into_iter().enumerate() {
            color[(h as usize + k / 3) * row + (k % 3) * 4 + 3] = alpha;
        }
        let (mut ids, mut depth) = (Vec::new(), Vec::new());
        split_ground_truth(
            layer_rows(&m, 1, (w, h), 8),
            layer_rows(&color, 1, (w, h), 4),
            &mut ids,
            &mut depth,
        );
        assert_eq!(ids, [100, 101, 0, 110, 0, 112]);
        assert_eq!(depth, [50.0, 50.5, 0.0, 55.0, 0.0, 56.0]);
    }
}
