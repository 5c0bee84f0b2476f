//! The GLB container: a 12-byte header, then chunks (JSON first, an optional BIN).
//!
//! Every length is checked against the bytes actually present; a header that claims more than
//! the file holds is a truncated download, not something to read past.

const JSON_CHUNK: u32 = 0x4E4F_534A;
const BIN_CHUNK: u32 = 0x004E_4942;

/// Splits a GLB into its JSON chunk and its first BIN chunk.
pub(super) fn split_glb(bytes: &[u8]) -> Result<(&[u8], Option<&[u8]>), String> {
    let u32_at = |o: usize| -> Option<u32> {
        let b = bytes.get(o..o.checked_add(4)?)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let version = u32_at(4).ok_or("truncated GLB header")?;
    if version != 2 {
        return Err(format!("GLB version {version}; only glTF 2.0 is supported"));
    }
    let total = u32_at(8).ok_or("truncated GLB header")? as usize;
    if total > bytes.len() {
        return Err(format!(
            "GLB header says {total} bytes but the file has {} (truncated download?)",
            bytes.len()
        ));
    }
    let mut offset = 12usize;
    let mut json = None;
    let mut bin = None;
    while offset.checked_add(8).is_some_and(|h| h <= total) {
        let (Some(len), Some(kind)) = (u32_at(offset), u32_at(offset + 4)) else {
            break;
        };
        let len = len as usize;
        let start = offset + 8;
        let end = start
            .checked_add(len)
            .filter(|&e| e <= total)
            .ok_or("a GLB chunk runs past the end of the file (truncated?)")?;
        match kind {
            JSON_CHUNK if json.is_none() => json = Some(&bytes[start..end]),
            BIN_CHUNK if bin.is_none() => bin = Some(&bytes[start..end]),
            _ => {}
        }
        // chunks are 4-byte aligned; `end <= total <= bytes.len()` so this cannot overflow
        offset = end + ((4 - len % 4) % 4);
    }
    let json = json.ok_or("GLB without a JSON chunk")?;
    Ok((json, bin))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn glb(chunks: &[(u32, &[u8])], total_delta: i64) -> Vec<u8> {
        let mut out = b"glTF".to_vec();
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        for (kind, data) in chunks {
            out.extend_from_slice(&(data.len() as u32).to_le_bytes());
            out.extend_from_slice(&kind.to_le_bytes());
            out.extend_from_slice(data);
        }
        let total = (out.len() as i64 + total_delta) as u32;
        out[8..12].copy_from_slice(&total.to_le_bytes());
        out
    }

    #[test]
    fn chunks_split_and_lies_are_refused() {
        let ok = glb(&[(JSON_CHUNK, b"{}  "), (BIN_CHUNK, b"abcd")], 0);
        let (j, b) = split_glb(&ok).unwrap();
        assert_eq!(j, b"{}  ");
        assert_eq!(b.unwrap(), b"abcd");
        // the header claims more than the file has
        assert!(split_glb(&glb(&[(JSON_CHUNK, b"{}  ")], 100))
            .unwrap_err()
            .contains("truncated"));
        // a chunk length of 2^32-1 in a tiny file
        let mut huge = glb(&[(JSON_CHUNK, b"{}  ")], 0);
        huge[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(split_glb(&huge).unwrap_err().contains("past the end"));
        // every truncation of a valid file is an error or a valid split, never a panic
        for n in 0..ok.len() {
            let _ = split_glb(&ok[..n]);
        }
    }
}
