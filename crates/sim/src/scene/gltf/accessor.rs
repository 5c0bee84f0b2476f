//! Accessors: typed views of buffer data, read with every offset checked.
//!
//! An accessor's `count`, `byteOffset` and the view's stride are checked with checked
//! arithmetic against the bytes of its buffer view before anything is allocated; accessors
//! without a view (zeros plus sparse values) draw their size from the load's budget. Integer
//! data that must stay exact (indices) is read as integers, never through `f32`.

use super::views::Doc;
use super::{index_field, invalid, uint_field};
use crate::SceneError;
use serde_json::Value;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum ComponentType {
    I8,
    U8,
    I16,
    U16,
    U32,
    F32,
}

impl ComponentType {
    fn from_gl(code: u64) -> Option<Self> {
        Some(match code {
            5120 => Self::I8,
            5121 => Self::U8,
            5122 => Self::I16,
            5123 => Self::U16,
            5125 => Self::U32,
            5126 => Self::F32,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::U32 | Self::F32 => 4,
        }
    }
    fn is_unsigned_int(self) -> bool {
        matches!(self, Self::U8 | Self::U16 | Self::U32)
    }
    /// One component as `f32`, normalised when asked (integers only, as glTF defines it).
    /// `b` holds at least `size()` bytes (checked by the caller).
    fn read_f32(self, b: &[u8], normalized: bool) -> f32 {
        match self {
            Self::I8 => {
                let v = b[0] as i8 as f32;
                if normalized {
                    (v / 127.0).max(-1.0)
                } else {
                    v
                }
            }
            Self::U8 => {
                let v = b[0] as f32;
                if normalized {
                    v / 255.0
                } else {
                    v
                }
            }
            Self::I16 => {
                let v = i16::from_le_bytes([b[0], b[1]]) as f32;
                if normalized {
                    (v / 32767.0).max(-1.0)
                } else {
                    v
                }
            }
            Self::U16 => {
                let v = u16::from_le_bytes([b[0], b[1]]) as f32;
                if normalized {
                    v / 65535.0
                } else {
                    v
                }
            }
            Self::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
            Self::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        }
    }
    /// One unsigned integer component, exactly.
    fn read_u32(self, b: &[u8]) -> u32 {
        match self {
            Self::U8 => b[0] as u32,
            Self::U16 => u16::from_le_bytes([b[0], b[1]]) as u32,
            _ => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        }
    }
}

/// A parsed accessor header.
#[derive(Debug, Clone)]
pub(super) struct Accessor<'a> {
    pub index: usize,
    pub count: usize,
    pub component: ComponentType,
    /// Components per element (1 for SCALAR ... 16 for MAT4).
    pub ncomp: usize,
    pub type_name: &'a str,
    pub normalized: bool,
    view: Option<usize>,
    byte_offset: usize,
    sparse: Option<&'a Value>,
}

impl<'a> Accessor<'a> {
    pub(super) fn parse(doc: &Doc<'a>, index: usize) -> Result<Self, SceneError> {
        let what = format!("accessors[{index}]");
        let acc = doc.get("accessors", index)?;
        let count = index_field(doc.path, acc, "count", &what)?
            .ok_or_else(|| invalid(doc.path, format!("{what} has no count")))?;
        let code = uint_field(doc.path, acc, "componentType", 0, &what)?;
        let component = ComponentType::from_gl(code)
            .ok_or_else(|| invalid(doc.path, format!("{what} has componentType {code}")))?;
        let type_name = acc.get("type").and_then(Value::as_str).unwrap_or("");
        let ncomp = match type_name {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            "VEC4" | "MAT2" => 4,
            "MAT3" => 9,
            "MAT4" => 16,
            t => return Err(invalid(doc.path, format!("{what} has unknown type '{t}'"))),
        };
        Ok(Self {
            index,
            count,
            component,
            ncomp,
            type_name,
            normalized: acc
                .get("normalized")
                .and_then(Value::as_bool)
                .unwrap_or(false)
                && component != ComponentType::F32,
            view: index_field(doc.path, acc, "bufferView", &what)?,
            byte_offset: index_field(doc.path, acc, "byteOffset", &what)?.unwrap_or(0),
            sparse: acc.get("sparse"),
        })
    }

    /// Refuses an accessor whose type does not fit the attribute that uses it.
    pub(super) fn expect(&self, doc: &Doc, ncomp: &[usize], what: &str) -> Result<(), SceneError> {
        if ncomp.contains(&self.ncomp) {
            Ok(())
        } else {
            let allowed: Vec<String> = ncomp
                .iter()
                .map(|n| {
                    if *n == 1 {
                        "SCALAR".into()
                    } else {
                        format!("VEC{n}")
                    }
                })
                .collect();
            Err(invalid(
                doc.path,
                format!(
                    "{what} uses accessors[{}] of type {}; it must be {}",
                    self.index,
                    self.type_name,
                    allowed.join(" or ")
                ),
            ))
        }
    }

    /// The elements as `f32` rows of `ncomp` (normalisation applied).
    pub(super) fn read_f32(&self, doc: &Doc) -> Result<Vec<f32>, SceneError> {
        let (c, n) = (self.component, self.normalized);
        self.read_with(doc, move |b| c.read_f32(b, n))
    }

    /// The elements as exact unsigned integers (indices): SCALAR of u8, u16 or u32.
    pub(super) fn read_indices(&self, doc: &Doc) -> Result<Vec<u32>, SceneError> {
        if self.ncomp != 1 || !self.component.is_unsigned_int() {
            return Err(invalid(
                doc.path,
                format!(
                    "accessors[{}] is used as indices but is {} of {:?}; indices must be SCALAR unsigned integers",
                    self.index, self.type_name, self.component
                ),
            ));
        }
        let c = self.component;
        self.read_with(doc, move |b| c.read_u32(b))
    }

    fn read_with<T: Copy + Default>(
        &self,
        doc: &Doc,
        read: impl Fn(&[u8]) -> T,
    ) -> Result<Vec<T>, SceneError> {
        let path = doc.path;
        let what = format!("accessors[{}]", self.index);
        let csize = self.component.size();
        let elem = csize * self.ncomp;
        let total = self.count.checked_mul(self.ncomp).ok_or_else(|| {
            invalid(
                path,
                format!("{what} has count {}, which overflows", self.count),
            )
        })?;
        let mut out: Vec<T>;
        match self.view {
            Some(view) => {
                let (bytes, stride) = doc.buffer_view(view)?;
                let stride = stride.unwrap_or(elem);
                // the last element must end inside the view: offset + stride * (count - 1) + elem
                let fits = self.count == 0
                    || stride
                        .checked_mul(self.count - 1)
                        .and_then(|s| s.checked_add(self.byte_offset))
                        .and_then(|s| s.checked_add(elem))
                        .is_some_and(|end| end <= bytes.len());
                if !fits {
                    return Err(invalid(
                        path,
                        format!(
                            "{what} ({} elements of {elem} bytes, stride {stride}, offset {}) reads past the end of its buffer view ({} bytes)",
                            self.count, self.byte_offset, bytes.len()
                        ),
                    ));
                }
                out = Vec::with_capacity(total);
                for i in 0..self.count {
                    let base = self.byte_offset + i * stride;
                    for c in 0..self.ncomp {
                        out.push(read(&bytes[base + c * csize..base + (c + 1) * csize]));
                    }
                }
            }
            None => {
                doc.take_budget((total as u64).saturating_mul(csize as u64), &what)?;
                out = vec![T::default(); total];
            }
        }
        if let Some(sparse) = self.sparse {
            self.apply_sparse(doc, sparse, &mut out, &read)?;
        }
        Ok(out)
    }

    fn apply_sparse<T>(
        &self,
        doc: &Doc,
        sparse: &Value,
        out: &mut [T],
        read: &impl Fn(&[u8]) -> T,
    ) -> Result<(), SceneError> {
        let path = doc.path;
        let what = format!("accessors[{}].sparse", self.index);
        let n = index_field(path, sparse, "count", &what)?.unwrap_or(0);
        if n > self.count {
            return Err(invalid(
                path,
                format!(
                    "{what} has count {n}, more than the accessor's {}",
                    self.count
                ),
            ));
        }
        let idx = sparse
            .get("indices")
            .ok_or_else(|| invalid(path, format!("{what} has no indices")))?;
        let val = sparse
            .get("values")
            .ok_or_else(|| invalid(path, format!("{what} has no values")))?;
        let icode = uint_field(path, idx, "componentType", 5125, &what)?;
        let itype = ComponentType::from_gl(icode)
            .filter(|t| t.is_unsigned_int())
            .ok_or_else(|| invalid(path, format!("{what}.indices has componentType {icode}")))?;
        let iview = index_field(path, idx, "bufferView", &what)?
            .ok_or_else(|| invalid(path, format!("{what}.indices has no bufferView")))?;
        let vview = index_field(path, val, "bufferView", &what)?
            .ok_or_else(|| invalid(path, format!("{what}.values has no bufferView")))?;
        let (ib, _) = doc.buffer_view(iview)?;
        let (vb, _) = doc.buffer_view(vview)?;
        let ioff = index_field(path, idx, "byteOffset", &what)?.unwrap_or(0);
        let voff = index_field(path, val, "byteOffset", &what)?.unwrap_or(0);
        let (isz, csize) = (itype.size(), self.component.size());
        let elem = csize * self.ncomp;
        let range = |off: usize, k: usize, size: usize| -> Option<usize> {
            let start = k.checked_mul(size)?.checked_add(off)?;
            start.checked_add(size).map(|_| start)
        };
        for k in 0..n {
            let ip = range(ioff, k, isz)
                .filter(|&s| s + isz <= ib.len())
                .ok_or_else(|| invalid(path, format!("{what}: indices out of range")))?;
            let target = itype.read_u32(&ib[ip..ip + isz]) as usize;
            if target >= self.count {
                return Err(invalid(
                    path,
                    format!(
                        "{what}: index {target} beyond the accessor's count {}",
                        self.count
                    ),
                ));
            }
            let vp = range(voff, k, elem)
                .filter(|&s| s + elem <= vb.len())
                .ok_or_else(|| invalid(path, format!("{what}: values out of range")))?;
            for c in 0..self.ncomp {
                let at = vp + c * csize;
                out[target * self.ncomp + c] = read(&vb[at..at + csize]);
            }
        }
        Ok(())
    }
}
