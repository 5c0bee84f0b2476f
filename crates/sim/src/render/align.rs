//! Rounding sizes up to wgpu's alignments (uniform offsets, copy rows).

/// `v` rounded up to a multiple of `a`.
pub(super) fn align(v: u32, a: u32) -> u32 {
    v.div_ceil(a) * a
}
