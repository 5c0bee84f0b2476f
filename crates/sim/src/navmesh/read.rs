//! Parsing a `.navmesh` file: every count is checked against the bytes that hold it before
//! anything is allocated, every index against what it indexes, every coordinate for being
//! finite. A malformed file is an error naming the field and its byte offset, never a panic.

use super::{
    NavMesh, NavMeshParams, NavMeshSettings, Poly, PolyDetail, PolyType, Tile, DT_NAVMESH_MAGIC,
    DT_NAVMESH_VERSION, DT_VERTS_PER_POLYGON, NAVMESHSET_MAGIC,
};
use std::path::{Path, PathBuf};

/// Bytes of the set header (`magic`, `version`, `numTiles`, `dtNavMeshParams`).
const SET_HEADER_BYTES: usize = 40;
/// Bytes of habitat-sim's `NavMeshSettings` (13 floats and 3 or 4 bools, padded to 4).
const SETTINGS_BYTES: usize = 56;
/// Bytes of a `dtMeshHeader`.
const MESH_HEADER_BYTES: usize = 100;
const POLY_BYTES: usize = 32;
const DETAIL_BYTES: usize = 12;
const BV_NODE_BYTES: usize = 16;
const OFF_MESH_CON_BYTES: usize = 36;

/// What is wrong in a navmesh's bytes: the field, where it is, and why it cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} at byte {offset}: {problem}")]
pub struct NavMeshFormatError {
    pub field: String,
    pub offset: usize,
    pub problem: String,
}

/// Reading a `.navmesh` file failed.
#[derive(Debug, thiserror::Error)]
pub enum NavMeshError {
    #[error("cannot read navmesh {path} (check that the path exists and is readable)")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("navmesh {path} is {bytes} bytes, more than the {max}-byte limit on files read")]
    TooLarge { path: PathBuf, bytes: u64, max: u64 },
    #[error("{path} is not a usable Habitat/Detour navmesh (rebuild it with habitat-sim's PathFinder.save_nav_mesh, or pass --navmesh build to build the surface from the scene)")]
    Format {
        path: PathBuf,
        #[source]
        source: NavMeshFormatError,
    },
    /// `--navmesh recast`: the build failed (pass --navmesh build instead).
    #[error("the Recast navmesh of the scene could not be built (pass --navmesh build)")]
    Build(#[from] super::RecastBuildError),
}

/// Reads and parses `path`; files over `max_bytes` are refused before they are read.
pub fn read_navmesh(path: &Path, max_bytes: u64) -> Result<NavMesh, NavMeshError> {
    let io = |source| NavMeshError::Io {
        path: path.to_path_buf(),
        source,
    };
    let bytes = std::fs::metadata(path).map_err(io)?.len();
    if bytes > max_bytes {
        return Err(NavMeshError::TooLarge {
            path: path.to_path_buf(),
            bytes,
            max: max_bytes,
        });
    }
    let data = std::fs::read(path).map_err(io)?;
    parse_navmesh(&data).map_err(|source| NavMeshError::Format {
        path: path.to_path_buf(),
        source,
    })
}

/// A position in the file and the bytes from it.
struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
}

type Parsed<T> = Result<T, NavMeshFormatError>;

fn bad<T>(field: impl Into<String>, offset: usize, problem: impl Into<String>) -> Parsed<T> {
    Err(NavMeshFormatError {
        field: field.into(),
        offset,
        problem: problem.into(),
    })
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize, field: &str) -> Parsed<&'a [u8]> {
        match self.pos.checked_add(n) {
            Some(end) if end <= self.data.len() => {
                let s = &self.data[self.pos..end];
                self.pos = end;
                Ok(s)
            }
            _ => bad(
                field,
                self.pos,
                format!(
                    "needs {n} bytes, the file has {} left (truncated?)",
                    self.data.len() - self.pos.min(self.data.len())
                ),
            ),
        }
    }
    fn u32(&mut self, field: &str) -> Parsed<u32> {
        let b = self.take(4, field)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn i32(&mut self, field: &str) -> Parsed<i32> {
        Ok(self.u32(field)? as i32)
    }
    fn u64(&mut self, field: &str) -> Parsed<u64> {
        let lo = self.u32(field)? as u64;
        let hi = self.u32(field)? as u64;
        Ok(lo | (hi << 32))
    }
    fn u16(&mut self, field: &str) -> Parsed<u16> {
        let b = self.take(2, field)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    fn u8(&mut self, field: &str) -> Parsed<u8> {
        Ok(self.take(1, field)?[0])
    }
    fn f32(&mut self, field: &str) -> Parsed<f32> {
        let at = self.pos;
        let v = f32::from_bits(self.u32(field)?);
        if !v.is_finite() {
            return bad(field, at, format!("{v} is not a finite number"));
        }
        Ok(v)
    }
    fn vec3(&mut self, field: &str) -> Parsed<[f32; 3]> {
        Ok([self.f32(field)?, self.f32(field)?, self.f32(field)?])
    }
    /// A count that must be >= 0 and whose `unit`-byte items must fit in what is left.
    fn count(&mut self, field: &str, unit: usize, left: usize) -> Parsed<usize> {
        let at = self.pos;
        let n = self.i32(field)?;
        if n < 0 {
            return bad(field, at, format!("{n} is negative"));
        }
        let n = n as usize;
        if n.saturating_mul(unit) > left {
            return bad(
                field,
                at,
                format!("{n} items of {unit} bytes do not fit in the {left} bytes that hold them"),
            );
        }
        Ok(n)
    }
}

/// Parses a whole `.navmesh` file.
pub fn parse_navmesh(data: &[u8]) -> Result<NavMesh, NavMeshFormatError> {
    let mut c = Cursor { data, pos: 0 };
    let magic = c.u32("set header magic")?;
    if magic != NAVMESHSET_MAGIC {
        return bad(
            "set header magic",
            0,
            format!(
                "{:?} is not 'MSET' (a Detour tile cache or another format?)",
                String::from_utf8_lossy(&magic.to_be_bytes())
            ),
        );
    }
    let version = c.i32("set header version")?;
    if !(1..=2).contains(&version) {
        return bad(
            "set header version",
            4,
            format!("{version} is not 1 or 2 (the versions habitat-sim reads)"),
        );
    }
    let tiles = c.count("set header numTiles", 8 + MESH_HEADER_BYTES, data.len())?;
    let params = NavMeshParams {
        origin: c.vec3("params.orig")?,
        tile_width: c.f32("params.tileWidth")?,
        tile_height: c.f32("params.tileHeight")?,
        max_tiles: c.i32("params.maxTiles")?,
        max_polys: c.i32("params.maxPolys")?,
    };
    debug_assert_eq!(c.pos, SET_HEADER_BYTES);
    if params.max_tiles < (tiles as i32).max(1) {
        return bad(
            "params.maxTiles",
            32,
            format!(
                "{} is below the file's {} tiles",
                params.max_tiles,
                tiles.max(1)
            ),
        );
    }
    if params.max_polys < 1 {
        return bad(
            "params.maxPolys",
            36,
            format!("{} is not a polygon count (>= 1)", params.max_polys),
        );
    }
    // Detour's references: tile and polygon bits below the salt's 10 (32-bit references)
    let bits = |n: i32| (n as u32).next_power_of_two().trailing_zeros();
    let poly_bits = bits(params.max_polys);
    let settings = if version >= 2 {
        Some(settings(&mut c)?)
    } else {
        None
    };
    let wide_refs = tiles > 0 && uses_wide_refs(data, c.pos);
    let mut out = Vec::with_capacity(tiles);
    for i in 0..tiles {
        let field = |f: &str| format!("tile {i} {f}");
        let tile_ref = if wide_refs {
            c.u64(&field("tileRef"))?
        } else {
            c.u32(&field("tileRef"))? as u64
        };
        let size = c.count(&field("dataSize"), 1, data.len() - c.pos.min(data.len()))?;
        if wide_refs {
            c.take(4, &field("header padding"))?;
        }
        if tile_ref == 0 || size == 0 {
            // habitat-sim stops reading at an empty tile record
            break;
        }
        let start = c.pos;
        let bytes = c.take(size, &field("data"))?;
        let t = tile(bytes, start, i, tile_ref, wide_refs)?;
        if t.polys.len() > 1usize << poly_bits {
            return bad(
                field("polyCount"),
                start + 24,
                format!(
                    "{} polygons, more than params.maxPolys = {} allows",
                    t.polys.len(),
                    params.max_polys
                ),
            );
        }
        out.push(t);
    }
    if !wide_refs && bits(params.max_tiles) + poly_bits > 22 {
        return bad(
            "params.maxTiles",
            32,
            format!(
                "{} tiles of {} polygons do not fit Detour's 32-bit references",
                params.max_tiles, params.max_polys
            ),
        );
    }
    Ok(NavMesh {
        version,
        params,
        settings,
        wide_refs,
        tiles: out,
    })
}

/// Whether the first tile record uses 64-bit references: its data then starts 16 bytes after
/// the record, not 8.
fn uses_wide_refs(data: &[u8], at: usize) -> bool {
    let magic_at = |o: usize| {
        data.get(at + o..at + o + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) == DT_NAVMESH_MAGIC)
            .unwrap_or(false)
    };
    !magic_at(8) && magic_at(16)
}

fn settings(c: &mut Cursor) -> Parsed<NavMeshSettings> {
    let at = c.pos;
    let mut f = [0f32; 13];
    for v in f.iter_mut() {
        *v = c.f32("NavMeshSettings")?;
    }
    let b = c.take(4, "NavMeshSettings flags")?;
    debug_assert_eq!(c.pos - at, SETTINGS_BYTES);
    Ok(NavMeshSettings {
        cell_size: f[0],
        cell_height: f[1],
        agent_height: f[2],
        agent_radius: f[3],
        agent_max_climb: f[4],
        agent_max_slope: f[5],
        region_min_size: f[6],
        region_merge_size: f[7],
        edge_max_len: f[8],
        edge_max_error: f[9],
        verts_per_poly: f[10],
        detail_sample_dist: f[11],
        detail_sample_max_error: f[12],
        filter_low_hanging_obstacles: b[0] != 0,
        filter_ledge_spans: b[1] != 0,
        filter_walkable_low_height_spans: b[2] != 0,
        include_static_objects: b[3] == 1,
    })
}

/// One tile's data (`bytes`, starting at byte `base` of the file).
fn tile(bytes: &[u8], base: usize, i: usize, tile_ref: u64, wide: bool) -> Parsed<Tile> {
    let field = |f: &str| format!("tile {i} {f}");
    let err = |e: NavMeshFormatError| NavMeshFormatError {
        offset: e.offset + base,
        ..e
    };
    let mut c = Cursor {
        data: bytes,
        pos: 0,
    };
    let header = (|| -> Parsed<_> {
        let magic = c.u32(&field("magic"))?;
        if magic != DT_NAVMESH_MAGIC {
            return bad(field("magic"), 0, "is not 'DNAV' (not Detour tile data)");
        }
        let version = c.i32(&field("version"))?;
        if version != DT_NAVMESH_VERSION {
            return bad(
                field("version"),
                4,
                format!("{version} is not Detour's tile version {DT_NAVMESH_VERSION}"),
            );
        }
        Ok(())
    })();
    header.map_err(err)?;
    parse_tile(&mut c, i, tile_ref, wide).map_err(err)
}

fn parse_tile(c: &mut Cursor, i: usize, tile_ref: u64, wide: bool) -> Parsed<Tile> {
    let field = |f: &str| format!("tile {i} {f}");
    let n = c.data.len();
    let (x, y, layer) = (
        c.i32(&field("x"))?,
        c.i32(&field("y"))?,
        c.i32(&field("layer"))?,
    );
    let user_id = c.u32(&field("userId"))?;
    let link_bytes = if wide { 16 } else { 12 };
    let counts_at = c.pos;
    let poly_count = c.count(&field("polyCount"), POLY_BYTES, n)?;
    let vert_count = c.count(&field("vertCount"), 12, n)?;
    let max_link_count = c.count(&field("maxLinkCount"), link_bytes, n)?;
    let detail_mesh_count = c.count(&field("detailMeshCount"), DETAIL_BYTES, n)?;
    let detail_vert_count = c.count(&field("detailVertCount"), 12, n)?;
    let detail_tri_count = c.count(&field("detailTriCount"), 4, n)?;
    let bv_node_count = c.count(&field("bvNodeCount"), BV_NODE_BYTES, n)?;
    let off_mesh_con_count = c.count(&field("offMeshConCount"), OFF_MESH_CON_BYTES, n)?;
    let off_mesh_base = c.count(&field("offMeshBase"), 0, n)?;
    let walkable_height = c.f32(&field("walkableHeight"))?;
    let walkable_radius = c.f32(&field("walkableRadius"))?;
    let walkable_climb = c.f32(&field("walkableClimb"))?;
    let bmin = c.vec3(&field("bmin"))?;
    let bmax = c.vec3(&field("bmax"))?;
    let bv_quant_factor = c.f32(&field("bvQuantFactor"))?;
    debug_assert_eq!(c.pos, MESH_HEADER_BYTES);
    let body = vert_count * 12
        + poly_count * POLY_BYTES
        + max_link_count * link_bytes
        + detail_mesh_count * DETAIL_BYTES
        + detail_vert_count * 12
        + detail_tri_count * 4
        + bv_node_count * BV_NODE_BYTES
        + off_mesh_con_count * OFF_MESH_CON_BYTES;
    if MESH_HEADER_BYTES + body > n {
        return bad(
            field("counts"),
            counts_at,
            format!(
                "the arrays they give need {} bytes, the tile has {n}",
                MESH_HEADER_BYTES + body
            ),
        );
    }
    if detail_mesh_count > poly_count || off_mesh_base > poly_count {
        return bad(
            field("detailMeshCount"),
            counts_at + 12,
            format!(
                "{detail_mesh_count} detail meshes (off-mesh base {off_mesh_base}) for {poly_count} polygons"
            ),
        );
    }
    let verts = (0..vert_count)
        .map(|_| c.vec3(&field("verts")))
        .collect::<Parsed<Vec<_>>>()?;
    let polys = (0..poly_count)
        .map(|p| poly(c, &field(&format!("polys[{p}]")), vert_count))
        .collect::<Parsed<Vec<_>>>()?;
    c.take(max_link_count * link_bytes, &field("links"))?;
    let details_at = c.pos;
    let detail_meshes = (0..detail_mesh_count)
        .map(|_| -> Parsed<PolyDetail> {
            let d = PolyDetail {
                vert_base: c.u32(&field("detailMeshes"))?,
                tri_base: c.u32(&field("detailMeshes"))?,
                vert_count: c.u8(&field("detailMeshes"))?,
                tri_count: c.u8(&field("detailMeshes"))?,
            };
            c.take(2, &field("detailMeshes"))?;
            Ok(d)
        })
        .collect::<Parsed<Vec<_>>>()?;
    let detail_verts = (0..detail_vert_count)
        .map(|_| c.vec3(&field("detailVerts")))
        .collect::<Parsed<Vec<_>>>()?;
    let tris_at = c.pos;
    let detail_tris = (0..detail_tri_count)
        .map(|_| -> Parsed<[u8; 4]> {
            let b = c.take(4, &field("detailTris"))?;
            Ok([b[0], b[1], b[2], b[3]])
        })
        .collect::<Parsed<Vec<_>>>()?;
    check_details(
        i,
        &polys,
        (&detail_meshes, details_at),
        (&detail_tris, tris_at),
        detail_vert_count,
    )?;
    c.take(bv_node_count * BV_NODE_BYTES, &field("bvTree"))?;
    c.take(
        off_mesh_con_count * OFF_MESH_CON_BYTES,
        &field("offMeshCons"),
    )?;
    Ok(Tile {
        tile_ref,
        x,
        y,
        layer,
        user_id,
        walkable_height,
        walkable_radius,
        walkable_climb,
        bmin,
        bmax,
        bv_quant_factor,
        verts,
        polys,
        max_link_count: max_link_count as u32,
        detail_meshes,
        detail_verts,
        detail_tris,
        bv_node_count: bv_node_count as u32,
        off_mesh_con_count: off_mesh_con_count as u32,
        off_mesh_base: off_mesh_base as u32,
    })
}

/// Every detail mesh's vertices and triangles within the tile's arrays, and every detail
/// triangle's vertices within its polygon's and its own.
fn check_details(
    i: usize,
    polys: &[Poly],
    (detail_meshes, details_at): (&[PolyDetail], usize),
    (detail_tris, tris_at): (&[[u8; 4]], usize),
    detail_vert_count: usize,
) -> Parsed<()> {
    let field = |f: &str| format!("tile {i} {f}");
    let detail_tri_count = detail_tris.len();
    for (p, d) in detail_meshes.iter().enumerate() {
        let at = details_at + p * DETAIL_BYTES;
        let f = field(&format!("detailMeshes[{p}]"));
        if d.vert_base as usize + d.vert_count as usize > detail_vert_count
            || d.tri_base as usize + d.tri_count as usize > detail_tri_count
        {
            return bad(
                f,
                at,
                format!(
                    "vertices {}+{} / triangles {}+{} run past the tile's {detail_vert_count} detail vertices / {detail_tri_count} triangles",
                    d.vert_base, d.vert_count, d.tri_base, d.tri_count
                ),
            );
        }
        let limit = polys[p].verts.len() + d.vert_count as usize;
        for t in 0..d.tri_count as usize {
            let k = d.tri_base as usize + t;
            if detail_tris[k][..3].iter().any(|&v| v as usize >= limit) {
                return bad(
                    field(&format!("detailTris[{k}]")),
                    tris_at + 4 * k,
                    format!(
                        "a vertex index of {:?} is past polygon {p}'s {limit} vertices",
                        &detail_tris[k][..3]
                    ),
                );
            }
        }
    }
    Ok(())
}

fn poly(c: &mut Cursor, field: &str, vert_count: usize) -> Parsed<Poly> {
    let at = c.pos;
    let _first_link = c.u32(field)?;
    let mut verts = [0u16; DT_VERTS_PER_POLYGON];
    for v in verts.iter_mut() {
        *v = c.u16(field)?;
    }
    let mut neis = [0u16; DT_VERTS_PER_POLYGON];
    for v in neis.iter_mut() {
        *v = c.u16(field)?;
    }
    let flags = c.u16(field)?;
    let n = c.u8(field)? as usize;
    let area_type = c.u8(field)?;
    let kind = if area_type >> 6 == 1 {
        PolyType::OffMeshConnection
    } else {
        PolyType::Ground
    };
    let min = if kind == PolyType::Ground { 3 } else { 2 };
    if !(min..=DT_VERTS_PER_POLYGON).contains(&n) {
        return bad(
            format!("{field} vertCount"),
            at + 30,
            format!("{n} vertices (a polygon has {min} to {DT_VERTS_PER_POLYGON})"),
        );
    }
    if let Some(&v) = verts[..n].iter().find(|&&v| v as usize >= vert_count) {
        return bad(
            format!("{field} verts"),
            at + 4,
            format!("vertex {v} is past the tile's {vert_count} vertices"),
        );
    }
    Ok(Poly {
        verts: verts[..n].to_vec(),
        neis,
        flags,
        area: area_type & 0x3f,
        kind,
    })
}
