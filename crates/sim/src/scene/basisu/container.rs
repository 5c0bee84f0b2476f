//! The `.basis` container (Basis Universal's own file format), read and assembled without the
//! C++ library: the header and slice descriptions, checked against the bytes present, and the
//! CRC-16 the transcoder checks.
//!
//! Layout (all fields little-endian, packed): a 77-byte header (signature `sB`, version 0x13,
//! header and data CRC-16s, slice and image counts, format, flags, the ETC1S codebooks' and
//! Huffman tables' offsets and sizes, the slice-description array's offset), then one 23-byte
//! description per slice (image, level, flags, size in pixels and 4x4 blocks, data offset,
//! length and CRC-16). KTX2's BasisLZ payload holds the same codebooks, tables and slices,
//! which is how [`super::decode`] reads ETC1S KTX2 and [`super::encode`] writes it.

/// Size of the `.basis` header.
pub(crate) const HEADER_LEN: usize = 77;
/// Size of one slice description.
pub(crate) const SLICE_DESC_LEN: usize = 23;
/// The file version the bundled transcoder reads.
const VERSION: u16 = 0x13;
/// Header flag: ETC1S (else UASTC).
pub(crate) const FLAG_ETC1S: u16 = 1;
/// Header flag: the image rows were flipped when encoded (Magnum writes its files so).
pub(crate) const FLAG_Y_FLIPPED: u16 = 2;
/// Header flag: every image has an alpha slice after its colour slice.
pub(crate) const FLAG_HAS_ALPHA_SLICES: u16 = 4;
/// Header flag: the colours are sRGB.
pub(crate) const FLAG_SRGB: u16 = 16;
/// Slice flag: this slice holds alpha.
pub(crate) const SLICE_HAS_ALPHA: u8 = 1;

/// Basis Universal's CRC-16 (as its transcoder computes it).
pub(crate) fn crc16(bytes: &[u8]) -> u16 {
    let mut crc: u16 = !0;
    for &b in bytes {
        let q = (b as u16) ^ (crc >> 8);
        let k = (q >> 4) ^ q;
        crc = (((crc << 8) ^ k) ^ (k << 5)) ^ (k << 12);
    }
    !crc
}

fn le(bytes: &[u8], at: usize, n: usize) -> u32 {
    bytes[at..at + n]
        .iter()
        .rev()
        .fold(0u32, |v, &b| (v << 8) | b as u32)
}

fn put(out: &mut [u8], at: usize, n: usize, v: u32) {
    for i in 0..n {
        out[at + i] = (v >> (8 * i)) as u8;
    }
}

/// One slice of a `.basis` file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct SliceDesc {
    pub image: u32,
    pub level: u8,
    pub flags: u8,
    pub width: u16,
    pub height: u16,
    pub blocks_x: u16,
    pub blocks_y: u16,
    pub offset: u32,
    pub length: u32,
}

/// What the header of a `.basis` file says, checked against the file's bytes.
#[derive(Debug, Clone)]
pub(crate) struct BasisHeader {
    pub flags: u16,
    pub total_endpoints: u16,
    pub total_selectors: u16,
    pub endpoints: std::ops::Range<usize>,
    pub selectors: std::ops::Range<usize>,
    pub tables: std::ops::Range<usize>,
    pub slices: Vec<SliceDesc>,
}

fn range(
    what: &str,
    ofs: u32,
    len: u32,
    file_len: usize,
) -> Result<std::ops::Range<usize>, String> {
    let end = (ofs as u64) + (len as u64);
    if end > file_len as u64 {
        return Err(format!(
            "its {what} ({len} bytes at offset {ofs}) lie beyond the file's {file_len} bytes"
        ));
    }
    Ok(ofs as usize..end as usize)
}

/// Reads and checks a `.basis` header: signature, version, sizes, both CRC-16s, every slice
/// inside the file.
pub(crate) fn parse(bytes: &[u8]) -> Result<BasisHeader, String> {
    if bytes.len() <= HEADER_LEN || &bytes[0..2] != b"sB" {
        return Err("not a .basis file (no 'sB' signature and 77-byte header)".into());
    }
    let version = le(bytes, 2, 2) as u16;
    if version != VERSION {
        return Err(format!(
            "a .basis file of version {version:#x}; this reader decodes version {VERSION:#x} (re-encode it with a current basisu)"
        ));
    }
    if le(bytes, 4, 2) as usize != HEADER_LEN {
        return Err("a .basis header whose size is not 77 bytes".into());
    }
    let data_size = le(bytes, 8, 4) as usize;
    if HEADER_LEN as u64 + data_size as u64 > bytes.len() as u64 {
        return Err(format!(
            "a .basis file cut short: its header announces {data_size} bytes of data, {} are present",
            bytes.len() - HEADER_LEN
        ));
    }
    if crc16(&bytes[8..HEADER_LEN]) != le(bytes, 6, 2) as u16 {
        return Err(
            "a .basis file whose header checksum does not match (the file is damaged)".into(),
        );
    }
    if crc16(&bytes[HEADER_LEN..HEADER_LEN + data_size]) != le(bytes, 12, 2) as u16 {
        return Err(
            "a .basis file whose data checksum does not match (the file is damaged)".into(),
        );
    }
    let total_slices = le(bytes, 14, 3) as usize;
    let total_images = le(bytes, 17, 3);
    let tex_format = bytes[20];
    if tex_format > 1 {
        return Err(format!(
            "a .basis file of texture format {tex_format} (0 ETC1S and 1 UASTC exist)"
        ));
    }
    if total_slices == 0 || total_images == 0 {
        return Err("a .basis file without images".into());
    }
    let len = bytes.len();
    let endpoints = range("endpoint codebook", le(bytes, 41, 4), le(bytes, 45, 3), len)?;
    let selectors = range("selector codebook", le(bytes, 50, 4), le(bytes, 54, 3), len)?;
    let tables = range("Huffman tables", le(bytes, 57, 4), le(bytes, 61, 4), len)?;
    let descs_at = le(bytes, 65, 4) as usize;
    let descs = range(
        "slice descriptions",
        descs_at as u32,
        (total_slices.saturating_mul(SLICE_DESC_LEN)).min(u32::MAX as usize) as u32,
        len,
    )?;
    let mut slices = Vec::with_capacity(total_slices);
    for s in 0..total_slices {
        let at = descs.start + s * SLICE_DESC_LEN;
        let d = SliceDesc {
            image: le(bytes, at, 3),
            level: bytes[at + 3],
            flags: bytes[at + 4],
            width: le(bytes, at + 5, 2) as u16,
            height: le(bytes, at + 7, 2) as u16,
            blocks_x: le(bytes, at + 9, 2) as u16,
            blocks_y: le(bytes, at + 11, 2) as u16,
            offset: le(bytes, at + 13, 4),
            length: le(bytes, at + 17, 4),
        };
        range(&format!("slice {s}'s data"), d.offset, d.length, len)?;
        slices.push(d);
    }
    Ok(BasisHeader {
        flags: le(bytes, 21, 2) as u16,
        total_endpoints: le(bytes, 39, 2) as u16,
        total_selectors: le(bytes, 48, 2) as u16,
        endpoints,
        selectors,
        tables,
        slices,
    })
}

/// The parts of a single-image file to assemble: slices in order (per level its colour slice,
/// then its alpha slice when `flags` has [`FLAG_HAS_ALPHA_SLICES`]), each with its bytes.
pub(crate) struct Parts<'a> {
    pub flags: u16,
    pub tex_format: u8,
    pub total_endpoints: u16,
    pub total_selectors: u16,
    pub endpoints: &'a [u8],
    pub selectors: &'a [u8],
    pub tables: &'a [u8],
    pub slices: Vec<(SliceDesc, &'a [u8])>,
}

/// Assembles a `.basis` file (offsets, lengths and checksums computed here).
pub(crate) fn assemble(parts: &Parts) -> Result<Vec<u8>, String> {
    let n = parts.slices.len();
    let too_big = || "a texture too large for the .basis container (over 4 GiB)".to_string();
    let mut ofs = HEADER_LEN + n * SLICE_DESC_LEN;
    let mut out = vec![0u8; ofs];
    let mut place = |out: &mut Vec<u8>, b: &[u8]| -> Result<u32, String> {
        let at = u32::try_from(ofs).map_err(|_| too_big())?;
        out.extend_from_slice(b);
        ofs += b.len();
        Ok(at)
    };
    let ep = place(&mut out, parts.endpoints)?;
    let sel = place(&mut out, parts.selectors)?;
    let tab = place(&mut out, parts.tables)?;
    for (i, (d, bytes)) in parts.slices.iter().enumerate() {
        let at = place(&mut out, bytes)?;
        let o = HEADER_LEN + i * SLICE_DESC_LEN;
        put(&mut out, o, 3, d.image);
        out[o + 3] = d.level;
        out[o + 4] = d.flags;
        put(&mut out, o + 5, 2, d.width as u32);
        put(&mut out, o + 7, 2, d.height as u32);
        put(&mut out, o + 9, 2, d.blocks_x as u32);
        put(&mut out, o + 11, 2, d.blocks_y as u32);
        put(&mut out, o + 13, 4, at);
        put(&mut out, o + 17, 4, bytes.len() as u32);
        put(&mut out, o + 21, 2, crc16(bytes) as u32);
    }
    let data_size = u32::try_from(out.len() - HEADER_LEN).map_err(|_| too_big())?;
    out[0..2].copy_from_slice(b"sB");
    put(&mut out, 2, 2, VERSION as u32);
    put(&mut out, 4, 2, HEADER_LEN as u32);
    put(&mut out, 8, 4, data_size);
    put(&mut out, 14, 3, n as u32);
    let images = parts
        .slices
        .iter()
        .map(|(d, _)| d.image + 1)
        .max()
        .unwrap_or(1);
    put(&mut out, 17, 3, images);
    out[20] = parts.tex_format;
    put(&mut out, 21, 2, parts.flags as u32);
    put(&mut out, 39, 2, parts.total_endpoints as u32);
    put(&mut out, 41, 4, ep);
    put(&mut out, 45, 3, parts.endpoints.len() as u32);
    put(&mut out, 48, 2, parts.total_selectors as u32);
    put(&mut out, 50, 4, sel);
    put(&mut out, 54, 3, parts.selectors.len() as u32);
    put(&mut out, 57, 4, tab);
    put(&mut out, 61, 4, parts.tables.len() as u32);
    put(&mut out, 65, 4, HEADER_LEN as u32);
    seal(&mut out);
    Ok(out)
}

/// Recomputes both checksums after the header or data changed.
pub(crate) fn seal(file: &mut [u8]) {
    let data_crc = crc16(&file[HEADER_LEN..]);
    put(file, 12, 2, data_crc as u32);
    let header_crc = crc16(&file[8..HEADER_LEN]);
    put(file, 6, 2, header_crc as u32);
}

/// Sets or clears header flags of an assembled file and re-seals it.
pub(crate) fn set_flags(file: &mut [u8], set: u16, clear: u16) {
    let flags = (le(file, 21, 2) as u16 | set) & !clear;
    put(file, 21, 2, flags as u32);
    seal(file);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc16_matches_the_transcoders_on_known_input() {
        // CRC-16/GENIBUS (poly 0x1021, init and final xor 0xFFFF): its published check value;
        // files from the C++ encoder pass `parse`'s checks with it (the encode tests)
        assert_eq!(crc16(b"123456789"), 0xD64E);
        assert_eq!(crc16(b""), 0x0000);
    }

    #[test]
    fn assembled_files_parse_back_and_damage_is_named() {
        let slice = [7u8; 16];
        let parts = Parts {
            flags: 0,
            tex_format: 1,
            total_endpoints: 0,
            total_selectors: 0,
            endpoints: &[],
            selectors: &[],
            tables: &[],
            slices: vec![(
                SliceDesc {
                    image: 0,
                    level: 0,
                    flags: 0,
                    width: 4,
                    height: 4,
                    blocks_x: 1,
                    blocks_y: 1,
                    offset: 0,
                    length: 16,
                },
                &slice[..],
            )],
        };
        let mut file = assemble(&parts).unwrap();
        let h = parse(&file).unwrap();
        assert_eq!(h.slices.len(), 1);
        assert_eq!(h.slices[0].width, 4);
        assert_eq!(&file[h.slices[0].offset as usize..][..16], &slice);
        set_flags(&mut file, FLAG_Y_FLIPPED, 0);
        assert_eq!(parse(&file).unwrap().flags & FLAG_Y_FLIPPED, FLAG_Y_FLIPPED);
        let last = file.len() - 1;
        file[last] ^= 1;
        assert!(parse(&file).unwrap_err().contains("data checksum"));
        assert!(parse(&file[..file.len() - 4])
            .unwrap_err()
            .contains("cut short"));
    }
}
