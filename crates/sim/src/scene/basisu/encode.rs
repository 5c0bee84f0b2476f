//! Basis Universal textures written from RGBA8 images: `.basis` files (ETC1S or UASTC, with
//! mip levels, optionally Y-flipped as Magnum's converter writes them for habitat-sim) and KTX2
//! (`KHR_texture_basisu`: ETC1S in BasisLZ, UASTC zstd-supercompressed).
//!
//! The encoder is the `basis-universal` crate's (the C++ basisu compressor); the KTX2 file is
//! assembled here from the `.basis` file's codebooks, tables and slices, which BasisLZ holds
//! unchanged. The project's own tests and test scenes are written with it.

use super::container::{self, FLAG_Y_FLIPPED, HEADER_LEN, SLICE_HAS_ALPHA};
use super::decode::KTX2_MAGIC;
use basis_universal::{BasisTextureFormat, ColorSpace, Compressor, CompressorParams};
use image::RgbaImage;

/// Which Basis Universal codec to encode with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BasisCodec {
    /// ETC1S: small files, lower quality (the codec of HM3D's `.basis.glb`).
    Etc1s,
    /// UASTC 4x4: near-lossless, larger.
    Uastc,
}

/// Why a texture could not be encoded.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    #[error("the Basis Universal encoder failed: {0}")]
    Encoder(String),
    #[error("cannot write the texture container: {0}")]
    Container(String),
    #[error("cannot zstd-compress a KTX2 level")]
    Zstd(#[source] std::io::Error),
}

/// Encodes `img` (sRGB RGBA8) as a `.basis` file with a full mip chain. `y_flipped` stores
/// the rows bottom-up with the header's Y-flipped flag, as Magnum's `BasisImageConverter`
/// writes the files habitat-sim's `create_basis_compressed_glbs.py` bundles.
pub fn encode_basis(
    img: &RgbaImage,
    codec: BasisCodec,
    y_flipped: bool,
) -> Result<Vec<u8>, EncodeError> {
    let mut src = img.clone();
    if y_flipped {
        image::imageops::flip_vertical_in_place(&mut src);
    }
    let mut params = CompressorParams::new();
    params.set_basis_format(match codec {
        BasisCodec::Etc1s => BasisTextureFormat::ETC1S,
        BasisCodec::Uastc => BasisTextureFormat::UASTC4x4,
    });
    params.set_color_space(ColorSpace::Srgb);
    params.set_generate_mipmaps(true);
    params.set_mipmap_smallest_dimension(1);
    params.set_etc1s_quality_level(basis_universal::ETC1S_QUALITY_DEFAULT);
    params.set_uastc_quality_level(basis_universal::UASTC_QUALITY_DEFAULT);
    params
        .source_image_mut(0)
        .init(src.as_raw(), src.width(), src.height(), 4);
    let mut compressor = Compressor::new(1);
    // SAFETY: the parameters are the crate's defaults plus a format, colour space, mip
    // settings and one source image whose buffer is exactly width x height x 4 bytes
    let file = unsafe {
        if !compressor.init(&params) {
            return Err(EncodeError::Encoder(
                "the compressor refused its parameters".into(),
            ));
        }
        compressor
            .process()
            .map_err(|e| EncodeError::Encoder(format!("{e:?}")))?;
        compressor.basis_file().to_vec()
    };
    let mut file = file;
    if y_flipped {
        container::set_flags(&mut file, FLAG_Y_FLIPPED, 0);
    }
    Ok(file)
}

fn u32le(out: &mut Vec<u8>, v: u32) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// The basic data format descriptor (with its total-size word) of a Basis KTX2 file.
fn dfd(codec: BasisCodec, alpha: bool) -> Vec<u8> {
    let samples: Vec<(u16, u8, u8)> = match (codec, alpha) {
        (BasisCodec::Etc1s, false) => vec![(0, 63, 0)],
        (BasisCodec::Etc1s, true) => vec![(0, 63, 0), (64, 63, 15)],
        (BasisCodec::Uastc, false) => vec![(0, 127, 0)],
        (BasisCodec::Uastc, true) => vec![(0, 127, 3)],
    };
    let block_size = 24 + 16 * samples.len() as u16;
    let mut b = Vec::new();
    u32le(&mut b, 4 + block_size as u32);
    u32le(&mut b, 0); // vendor 0 (Khronos), descriptor type 0 (basic)
    b.extend_from_slice(&2u16.to_le_bytes()); // version 1.3
    b.extend_from_slice(&block_size.to_le_bytes());
    b.push(match codec {
        BasisCodec::Etc1s => 163,
        BasisCodec::Uastc => 166,
    });
    b.push(1); // BT.709 primaries
    b.push(2); // sRGB transfer
    b.push(0); // straight alpha
    b.extend_from_slice(&[3, 3, 0, 0]); // 4x4 texel blocks
    let plane0 = if codec == BasisCodec::Uastc { 16 } else { 0 };
    b.extend_from_slice(&[plane0, 0, 0, 0, 0, 0, 0, 0]);
    for (offset, len, channel) in samples {
        b.extend_from_slice(&offset.to_le_bytes());
        b.push(len);
        b.push(channel);
        b.extend_from_slice(&[0, 0, 0, 0]);
        u32le(&mut b, 0);
        u32le(&mut b, u32::MAX);
    }
    b
}

fn kvd() -> Vec<u8> {
    let mut b = Vec::new();
    for (k, v) in [("KTXorientation", "rd"), ("KTXwriter", "panonav")] {
        let mut entry = Vec::new();
        entry.extend_from_slice(k.as_bytes());
        entry.push(0);
        entry.extend_from_slice(v.as_bytes());
        entry.push(0);
        u32le(&mut b, entry.len() as u32);
        b.extend_from_slice(&entry);
        while b.len() % 4 != 0 {
            b.push(0);
        }
    }
    b
}

/// The KTX2 levels of a `.basis` file's slices (ETC1S: the RGB slice, then the alpha slice, of
/// each level; UASTC: each level's slice) and, for ETC1S, the BasisLZ supercompression global
/// data (the codebooks and each level's image descriptor).
fn ktx2_levels(
    basis: &[u8],
    h: &container::BasisHeader,
    codec: BasisCodec,
    alpha: bool,
    n_levels: usize,
) -> Result<(Vec<Vec<u8>>, Vec<u8>), EncodeError> {
    let slice = |level: usize, alpha_slice: bool| -> Result<&[u8], EncodeError> {
        h.slices
            .iter()
            .find(|s| {
                s.image == 0
                    && s.level as usize == level
                    && (s.flags & SLICE_HAS_ALPHA != 0) == alpha_slice
            })
            .map(|s| &basis[s.offset as usize..(s.offset + s.length) as usize])
            .ok_or_else(|| {
                EncodeError::Container(format!("the .basis file has no slice for level {level}"))
            })
    };
    let mut levels: Vec<Vec<u8>> = Vec::new();
    let mut sgd = Vec::new();
    match codec {
        BasisCodec::Etc1s => {
            sgd.extend_from_slice(&h.total_endpoints.to_le_bytes());
            sgd.extend_from_slice(&h.total_selectors.to_le_bytes());
            let (ep, sel, tab) = (
                &basis[h.endpoints.clone()],
                &basis[h.selectors.clone()],
                &basis[h.tables.clone()],
            );
            u32le(&mut sgd, ep.len() as u32);
            u32le(&mut sgd, sel.len() as u32);
            u32le(&mut sgd, tab.len() as u32);
            u32le(&mut sgd, 0);
            for l in 0..n_levels {
                let rgb = slice(l, false)?;
                let mut data = rgb.to_vec();
                u32le(&mut sgd, 0); // image flags: an I-frame
                u32le(&mut sgd, 0);
                u32le(&mut sgd, rgb.len() as u32);
                if alpha {
                    let a = slice(l, true)?;
                    u32le(&mut sgd, rgb.len() as u32);
                    u32le(&mut sgd, a.len() as u32);
                    data.extend_from_slice(a);
                } else {
                    u32le(&mut sgd, 0);
                    u32le(&mut sgd, 0);
                }
                levels.push(data);
            }
            sgd.extend_from_slice(ep);
            sgd.extend_from_slice(sel);
            sgd.extend_from_slice(tab);
        }
        BasisCodec::Uastc => {
            for l in 0..n_levels {
                levels.push(slice(l, false)?.to_vec());
            }
        }
    }
    Ok((levels, sgd))
}

/// Encodes `img` as a KTX2 file for `KHR_texture_basisu` with a full mip chain: ETC1S as
/// BasisLZ, UASTC with each level zstd-compressed.
pub fn encode_ktx2(img: &RgbaImage, codec: BasisCodec) -> Result<Vec<u8>, EncodeError> {
    let basis = encode_basis(img, codec, false)?;
    let h = container::parse(&basis).map_err(EncodeError::Container)?;
    let alpha = h.flags & container::FLAG_HAS_ALPHA_SLICES != 0;
    let n_levels = h
        .slices
        .iter()
        .filter(|s| s.image == 0)
        .map(|s| s.level as usize + 1)
        .max()
        .unwrap_or(1);
    let (levels, sgd) = ktx2_levels(&basis, &h, codec, alpha, n_levels)?;
    let mut levels = levels;
    let uncompressed: Vec<u64> = levels
        .iter()
        .map(|l| {
            if codec == BasisCodec::Uastc {
                l.len() as u64
            } else {
                0
            }
        })
        .collect();
    if codec == BasisCodec::Uastc {
        for l in levels.iter_mut() {
            *l = zstd::bulk::compress(l, 6).map_err(EncodeError::Zstd)?;
        }
    }
    let dfd = dfd(codec, alpha);
    let kvd = kvd();
    let index_end = 80 + 24 * n_levels;
    let dfd_at = index_end;
    let kvd_at = dfd_at + dfd.len();
    let mut sgd_at = kvd_at + kvd.len();
    if !sgd.is_empty() {
        sgd_at = sgd_at.div_ceil(8) * 8;
    }
    let mut data_at = sgd_at + sgd.len();
    // levels are stored smallest first
    let mut offsets = vec![0usize; n_levels];
    for l in (0..n_levels).rev() {
        offsets[l] = data_at;
        data_at += levels[l].len();
    }
    let mut out = Vec::with_capacity(data_at);
    out.extend_from_slice(&KTX2_MAGIC);
    u32le(&mut out, 0); // vkFormat: undefined (Basis Universal)
    u32le(&mut out, 1); // typeSize
    let (w, hh) = img.dimensions();
    u32le(&mut out, w);
    u32le(&mut out, hh);
    u32le(&mut out, 0); // depth
    u32le(&mut out, 0); // layers
    u32le(&mut out, 1); // faces
    u32le(&mut out, n_levels as u32);
    u32le(&mut out, if codec == BasisCodec::Etc1s { 1 } else { 2 });
    u32le(&mut out, dfd_at as u32);
    u32le(&mut out, dfd.len() as u32);
    u32le(&mut out, kvd_at as u32);
    u32le(&mut out, kvd.len() as u32);
    out.extend_from_slice(&(if sgd.is_empty() { 0 } else { sgd_at as u64 }).to_le_bytes());
    out.extend_from_slice(&(sgd.len() as u64).to_le_bytes());
    for l in 0..n_levels {
        out.extend_from_slice(&(offsets[l] as u64).to_le_bytes());
        out.extend_from_slice(&(levels[l].len() as u64).to_le_bytes());
        out.extend_from_slice(&uncompressed[l].to_le_bytes());
    }
    out.extend_from_slice(&dfd);
    out.extend_from_slice(&kvd);
    out.resize(sgd_at, 0);
    out.extend_from_slice(&sgd);
    for l in (0..n_levels).rev() {
        out.extend_from_slice(&levels[l]);
    }
    debug_assert!(out.len() >= HEADER_LEN);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::decode::{decode_basis, decode_ktx2};
    use super::*;

    fn pattern(w: u32, h: u32) -> RgbaImage {
        RgbaImage::from_fn(w, h, |x, y| {
            let band = if y < h / 2 { 200 } else { 30 };
            image::Rgba([band, ((x * 255) / w.max(1)) as u8, 90, 255])
        })
    }

    fn mean_error(a: &RgbaImage, b: &RgbaImage) -> f64 {
        let s: u64 = a
            .as_raw()
            .iter()
            .zip(b.as_raw())
            .map(|(x, y)| (*x as i32 - *y as i32).unsigned_abs() as u64)
            .sum();
        s as f64 / a.as_raw().len() as f64
    }

    #[test]
    fn every_codec_and_container_round_trips_with_its_mip_chain_and_row_order() {
        let img = pattern(64, 32);
        for codec in [BasisCodec::Etc1s, BasisCodec::Uastc] {
            for flipped in [false, true] {
                let basis = encode_basis(&img, codec, flipped).unwrap();
                let levels = decode_basis(&basis, 16384).unwrap();
                assert_eq!(levels.len(), 7, "64x32 down to 1x1");
                assert_eq!(levels[6].dimensions(), (1, 1));
                let e = mean_error(&levels[0], &img);
                assert!(e < 8.0, "{codec:?} flipped {flipped}: mean error {e}");
                // the top band is the bright one: rows come back top-down
                assert!(levels[0].get_pixel(3, 2)[0] > 150 && levels[0].get_pixel(3, 30)[0] < 80);
            }
            let ktx = encode_ktx2(&img, codec).unwrap();
            let levels = decode_ktx2(&ktx, 16384).unwrap();
            assert_eq!(levels.len(), 7);
            let e = mean_error(&levels[0], &img);
            assert!(e < 8.0, "{codec:?} KTX2: mean error {e}");
            assert!(levels[0].get_pixel(3, 2)[0] > 150 && levels[0].get_pixel(3, 30)[0] < 80);
        }
    }

    #[test]
    fn textures_beyond_the_side_limit_are_refused_before_transcoding() {
        let img = pattern(64, 64);
        let basis = encode_basis(&img, BasisCodec::Etc1s, false).unwrap();
        assert!(decode_basis(&basis, 32)
            .unwrap_err()
            .to_string()
            .contains("limit of 32"));
        let ktx = encode_ktx2(&img, BasisCodec::Uastc).unwrap();
        assert!(decode_ktx2(&ktx, 32)
            .unwrap_err()
            .to_string()
            .contains("limit of 32"));
    }
}
