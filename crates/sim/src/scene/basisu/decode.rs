//! Basis Universal textures decoded to RGBA8 with their mip levels: `.basis` files
//! (`GOOGLE_texture_basis`, `image/x-basis`, as habitat-sim's HM3D `.basis.glb` carry them) and
//! KTX2 (`KHR_texture_basisu`: ETC1S in BasisLZ, UASTC raw or zstd-supercompressed).
//!
//! The container is checked here first ([`super::container`], the `ktx2` crate), sizes are
//! bounded by the load's texture limit before anything is allocated, and only then does the
//! C++ transcoder (the `basis-universal` crate) see the bytes. ETC1S KTX2 is re-packed into the
//! `.basis` container it is equivalent to (same codebooks, tables and slices), and UASTC
//! levels (after zstd) into the UASTC `.basis` file whose slices they are.
//!
//! Row order: glTF's texture space has its first row at the top. A `.basis` file flagged
//! Y-flipped (Magnum's converter, which habitat-sim's tools use, writes them so) stores its
//! rows bottom-up and is flipped back; KTX2 says so with `KTXorientation` (`rd`, the default,
//! is top-down; `ru` is flipped back).

use super::container::{
    self, Parts, SliceDesc, FLAG_ETC1S, FLAG_HAS_ALPHA_SLICES, FLAG_SRGB, FLAG_Y_FLIPPED,
    SLICE_HAS_ALPHA,
};
use super::error::TextureError;
use basis_universal::{TranscodeParameters, Transcoder, TranscoderTextureFormat};
use image::RgbaImage;

/// A decoded texture: level 0 and the file's own smaller levels (each half the one before,
/// rounded down, at least 1), possibly none.
pub(crate) type Levels = Vec<RgbaImage>;

/// The file's KTX2 identifier.
pub(crate) const KTX2_MAGIC: [u8; 12] = [
    0xAB, b'K', b'T', b'X', b' ', b'2', b'0', 0xBB, b'\r', b'\n', 0x1A, b'\n',
];

/// True when `bytes` start as a `.basis` file.
pub(crate) fn is_basis(bytes: &[u8]) -> bool {
    bytes.starts_with(b"sB")
}

/// True when `bytes` start as a KTX2 file.
pub(crate) fn is_ktx2(bytes: &[u8]) -> bool {
    bytes.starts_with(&KTX2_MAGIC)
}

fn check_side(w: u32, h: u32, max_side: u32) -> Result<(), TextureError> {
    if w == 0 || h == 0 {
        return Err(TextureError::Malformed(format!(
            "a texture of {w}x{h} pixels"
        )));
    }
    if w > max_side || h > max_side {
        return Err(TextureError::Malformed(format!(
            "a texture of {w}x{h} pixels, larger than the limit of {max_side} a side"
        )));
    }
    Ok(())
}

/// Keeps the levels that form a proper chain below level 0 (each half the previous one).
fn proper_chain(mut levels: Levels) -> Levels {
    let mut keep = 1;
    while keep < levels.len() {
        let (pw, ph) = levels[keep - 1].dimensions();
        let (w, h) = levels[keep].dimensions();
        if (w, h) != ((pw / 2).max(1), (ph / 2).max(1)) {
            break;
        }
        keep += 1;
    }
    levels.truncate(keep);
    levels
}

/// Decodes a `.basis` file's first image, every level.
pub(crate) fn decode_basis(bytes: &[u8], max_side: u32) -> Result<Levels, TextureError> {
    let header = container::parse(bytes)?;
    let y_flipped = header.flags & FLAG_Y_FLIPPED != 0;
    let mut t = Transcoder::new();
    if !t.validate_header(bytes) {
        return Err("a .basis file the transcoder refuses (its header is inconsistent)".into());
    }
    let levels = t.image_level_count(bytes, 0);
    if levels == 0 {
        return Err("a .basis file whose first image has no levels".into());
    }
    // sizes first: nothing is transcoded into a buffer the limit does not admit
    let mut sizes = Vec::new();
    for level in 0..levels {
        let d = t
            .image_level_description(bytes, 0, level)
            .ok_or_else(|| format!("a .basis file whose level {level} cannot be described"))?;
        check_side(d.original_width, d.original_height, max_side)?;
        sizes.push((d.original_width, d.original_height));
    }
    t.prepare_transcoding(bytes).map_err(|_| {
        "a .basis file whose codebooks do not decode (the file is damaged)".to_string()
    })?;
    let mut out = Vec::new();
    for (level, &(w, h)) in sizes.iter().enumerate() {
        let rgba = t
            .transcode_image_level(
                bytes,
                TranscoderTextureFormat::RGBA32,
                TranscodeParameters {
                    image_index: 0,
                    level_index: level as u32,
                    ..Default::default()
                },
            )
            .map_err(|code| TextureError::Transcode { level, code })?;
        let mut img = to_image(rgba, w, h, level)?;
        if y_flipped {
            image::imageops::flip_vertical_in_place(&mut img);
        }
        out.push(img);
    }
    t.end_transcoding();
    Ok(proper_chain(out))
}

fn to_image(rgba: Vec<u8>, w: u32, h: u32, level: usize) -> Result<RgbaImage, TextureError> {
    let need = w as usize * h as usize * 4;
    if rgba.len() < need {
        return Err(TextureError::Malformed(format!(
            "level {level} transcoded to {} bytes, {need} expected",
            rgba.len()
        )));
    }
    let mut rgba = rgba;
    rgba.truncate(need);
    RgbaImage::from_raw(w, h, rgba)
        .ok_or_else(|| format!("level {level} has no {w}x{h} image").into())
}

/// What a KTX2 file's basic data format descriptor says.
struct Dfd {
    model: u8,
    srgb: bool,
    /// Channel ids of the samples (ETC1S: RGB 0, AAA 15; UASTC: RGB 0, RGBA 3).
    channels: Vec<u8>,
}

fn basic_dfd(r: &ktx2::Reader<&[u8]>) -> Result<Dfd, TextureError> {
    let b = r
        .basic_dfd()
        .ok_or("a KTX2 file without a basic data format descriptor")?;
    Ok(Dfd {
        model: b.color_model.map(|m| m.value()).unwrap_or(0),
        srgb: b.transfer_function.map(|t| t.value()) == Some(2),
        channels: b
            .sample_information
            .iter()
            .map(|s| s.channel_type)
            .collect(),
    })
}

/// Decodes a KTX2 file holding Basis Universal data (ETC1S/BasisLZ or UASTC), every level.
pub(crate) fn decode_ktx2(bytes: &[u8], max_side: u32) -> Result<Levels, TextureError> {
    let r = ktx2::Reader::new(bytes).map_err(TextureError::Ktx2)?;
    let h = r.header();
    if let Some(f) = h.format {
        return Err(TextureError::Malformed(format!(
            "a KTX2 file of vkFormat {}; only Basis Universal KTX2 (vkFormat 0: ETC1S or UASTC) is read",
            f.value()
        )));
    }
    if h.pixel_depth > 1 || h.layer_count > 1 || h.face_count != 1 {
        return Err(TextureError::Malformed(format!(
            "a KTX2 file of {} layers, {} faces and depth {}; only single 2D images are read",
            h.layer_count, h.face_count, h.pixel_depth
        )));
    }
    check_side(h.pixel_width, h.pixel_height.max(1), max_side)?;
    let dfd = basic_dfd(&r)?;
    let flip = r
        .key_value_data()
        .any(|(k, v)| k == "KTXorientation" && v.first() == Some(&b'r') && v.get(1) == Some(&b'u'));
    let scheme = h.supercompression_scheme.map(|s| s.value()).unwrap_or(0);
    let mut levels = match (scheme, dfd.model) {
        (1, 163) => ktx2_etc1s(&r, &dfd, max_side)?,
        (1, m) => {
            return Err(TextureError::Malformed(format!(
                "a BasisLZ KTX2 file of colour model {m} (ETC1S is 163)"
            )))
        }
        (0 | 2, 166) => ktx2_uastc(&r, &dfd, scheme == 2, max_side)?,
        (0 | 2, m) => {
            return Err(TextureError::Malformed(format!(
                "a KTX2 file of colour model {m}; only ETC1S (163) and UASTC (166) are read"
            )))
        }
        (s, _) => {
            return Err(TextureError::Malformed(format!(
                "a KTX2 file with supercompression scheme {s}; BasisLZ (1) and zstd (2) are read"
            )))
        }
    };
    if flip {
        for l in &mut levels {
            image::imageops::flip_vertical_in_place(l);
        }
    }
    Ok(proper_chain(levels))
}

fn level_size(w: u32, h: u32, level: usize) -> (u32, u32) {
    let s = level.min(31) as u32;
    ((w >> s).max(1), (h >> s).max(1))
}

/// ETC1S in BasisLZ: the global data's codebooks, tables and per-level slices, re-packed as
/// the `.basis` file they are.
fn ktx2_etc1s(r: &ktx2::Reader<&[u8]>, dfd: &Dfd, max_side: u32) -> Result<Levels, TextureError> {
    let h = r.header();
    let sgd = r.supercompression_global_data();
    let n_levels = h.level_count.max(1) as usize;
    let rd = |at: usize, n: usize| -> Result<u32, TextureError> {
        sgd.get(at..at + n)
            .map(|b| b.iter().rev().fold(0u32, |v, &x| (v << 8) | x as u32))
            .ok_or_else(|| "a BasisLZ KTX2 file whose global data is cut short".into())
    };
    let endpoint_count = rd(0, 2)? as u16;
    let selector_count = rd(2, 2)? as u16;
    let (ep_len, sel_len, tab_len) = (rd(4, 4)? as usize, rd(8, 4)? as usize, rd(12, 4)? as usize);
    let descs_at = 20usize;
    let cb_at = descs_at + 20 * n_levels;
    let span = |at: usize, len: usize| -> Result<&[u8], TextureError> {
        at.checked_add(len)
            .and_then(|end| sgd.get(at..end))
            .ok_or_else(|| "a BasisLZ KTX2 file whose codebooks lie beyond its global data".into())
    };
    let endpoints = span(cb_at, ep_len)?;
    let selectors = span(cb_at + ep_len, sel_len)?;
    let tables = span(cb_at + ep_len + sel_len, tab_len)?;
    let alpha = dfd.channels.contains(&15);
    let levels: Vec<ktx2::Level> = r.levels().collect();
    let mut slices = Vec::new();
    for (li, level) in levels.iter().enumerate() {
        let d = descs_at + 20 * li;
        let (w, hh) = level_size(h.pixel_width, h.pixel_height.max(1), li);
        let blocks = |v: u32| v.div_ceil(4) as u16;
        let desc = |flags: u8| SliceDesc {
            image: 0,
            level: li as u8,
            flags,
            width: w as u16,
            height: hh as u16,
            blocks_x: blocks(w),
            blocks_y: blocks(hh),
            offset: 0,
            length: 0,
        };
        let piece = |ofs: u32, len: u32| -> Result<&[u8], TextureError> {
            (ofs as usize)
                .checked_add(len as usize)
                .and_then(|end| level.data.get(ofs as usize..end))
                .ok_or_else(|| {
                    format!(
                        "a BasisLZ KTX2 file whose level {li} slice lies beyond the level's data"
                    )
                    .into()
                })
        };
        if w > u16::MAX as u32 || hh > u16::MAX as u32 {
            return Err(TextureError::Malformed(format!(
                "a BasisLZ KTX2 level of {w}x{hh}, beyond 65535 a side"
            )));
        }
        slices.push((desc(0), piece(rd(d + 4, 4)?, rd(d + 8, 4)?)?));
        if alpha {
            slices.push((
                desc(SLICE_HAS_ALPHA),
                piece(rd(d + 12, 4)?, rd(d + 16, 4)?)?,
            ));
        }
    }
    let mut flags = FLAG_ETC1S;
    if alpha {
        flags |= FLAG_HAS_ALPHA_SLICES;
    }
    if dfd.srgb {
        flags |= FLAG_SRGB;
    }
    let basis = container::assemble(&Parts {
        flags,
        tex_format: 0,
        total_endpoints: endpoint_count,
        total_selectors: selector_count,
        endpoints,
        selectors,
        tables,
        slices,
    })?;
    decode_basis(&basis, max_side)
}

/// UASTC: 16 bytes per 4x4 block, zstd-compressed per level when `zstd` is set; the levels
/// become the slices of the UASTC `.basis` file they are. (The `basis-universal` crate's
/// low-level UASTC call passes a row pitch in blocks where the C++ expects pixels for RGBA
/// output, and writes out of bounds; the file-level transcoder is not affected.)
fn ktx2_uastc(
    r: &ktx2::Reader<&[u8]>,
    dfd: &Dfd,
    zstd: bool,
    max_side: u32,
) -> Result<Levels, TextureError> {
    let h = r.header();
    let mut data: Vec<Vec<u8>> = Vec::new();
    let mut descs = Vec::new();
    for (li, level) in r.levels().enumerate() {
        let (w, hh) = level_size(h.pixel_width, h.pixel_height.max(1), li);
        if w > u16::MAX as u32 || hh > u16::MAX as u32 {
            return Err(TextureError::Malformed(format!(
                "a UASTC KTX2 level of {w}x{hh}, beyond 65535 a side"
            )));
        }
        let (bx, by) = (w.div_ceil(4), hh.div_ceil(4));
        let need = bx as usize * by as usize * 16;
        let raw = if zstd {
            zstd::bulk::decompress(level.data, need).map_err(|source| TextureError::Zstd {
                level: li,
                need,
                source,
            })?
        } else {
            level.data.to_vec()
        };
        if raw.len() != need {
            return Err(TextureError::Malformed(format!(
                "KTX2 level {li} ({w}x{hh}) holds {} bytes of UASTC; {need} expected",
                raw.len()
            )));
        }
        descs.push(SliceDesc {
            image: 0,
            level: li as u8,
            flags: 0,
            width: w as u16,
            height: hh as u16,
            blocks_x: bx as u16,
            blocks_y: by as u16,
            offset: 0,
            length: 0,
        });
        data.push(raw);
    }
    let basis = container::assemble(&Parts {
        flags: if dfd.srgb { FLAG_SRGB } else { 0 },
        tex_format: 1,
        total_endpoints: 0,
        total_selectors: 0,
        endpoints: &[],
        selectors: &[],
        tables: &[],
        slices: descs
            .into_iter()
            .zip(data.iter().map(Vec::as_slice))
            .collect(),
    })?;
    decode_basis(&basis, max_side)
}
