//! Habitat's `.navmesh` files: Recast/Detour navigation meshes as habitat-sim saves and loads
//! them (`PathFinder::saveNavMesh` / `loadNavMesh`), and HM3D ships beside each scene
//! (`X.basis.navmesh` beside `X.basis.glb`).
//!
//! The file (little-endian, C struct layout):
//! - a set header: `magic` (`'MSET'` as an int), `version` (1; habitat-sim writes 2), the tile
//!   count, and Detour's `dtNavMeshParams` (origin, tile width and height, max tiles, max
//!   polygons per tile);
//! - version 2 only: habitat-sim's `NavMeshSettings` (13 floats and the filter flags, 56 bytes);
//! - per tile: its `tileRef` and byte count, then the tile as Detour's `dtCreateNavMeshData`
//!   lays it out (`'DNAV'`, version 7): a `dtMeshHeader`, then vertices, polygons, links,
//!   detail meshes, detail vertices, detail triangles, the BV tree and off-mesh connections,
//!   each section 4-byte aligned.
//!
//! [`read`] parses and checks a file (every count against the bytes that hold it, every index
//! against what it indexes): a malformed file is a [`NavMeshFormatError`] naming the field and
//! its byte offset. [`raster`] turns the polygons into the navigable surface the simulator
//! measures on ([`crate::NavGrid::from_navmesh`]); [`recast`] builds a scene's navmesh as
//! habitat-sim does, and [`write`](mod@write) saves one in the same format (`episodes to-hm3d`).

pub mod raster;
pub mod read;
pub mod recast;
pub mod source;
pub mod write;

pub use read::{parse_navmesh, read_navmesh, NavMeshError, NavMeshFormatError};
pub use recast::{build_recast, RecastBuildError};
pub use source::{NavMeshChoice, NavMeshOrigin};

/// `'MSET'` as habitat-sim writes it (`'M' << 24 | 'S' << 16 | 'E' << 8 | 'T'`).
pub const NAVMESHSET_MAGIC: u32 = u32::from_be_bytes(*b"MSET");
/// `'DNAV'`, Detour's tile magic.
pub const DT_NAVMESH_MAGIC: u32 = u32::from_be_bytes(*b"DNAV");
/// The tile data version Detour writes and reads (`DT_NAVMESH_VERSION`).
pub const DT_NAVMESH_VERSION: i32 = 7;
/// A polygon edge whose neighbour is in another tile (`DT_EXT_LINK`).
pub const DT_EXT_LINK: u16 = 0x8000;
/// Detour's most vertices a polygon has (`DT_VERTS_PER_POLYGON`).
pub const DT_VERTS_PER_POLYGON: usize = 6;

/// Detour's `dtNavMeshParams`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavMeshParams {
    pub origin: [f32; 3],
    pub tile_width: f32,
    pub tile_height: f32,
    pub max_tiles: i32,
    pub max_polys: i32,
}

/// habitat-sim's `NavMeshSettings` (saved in version 2 files): what the navmesh was built for.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct NavMeshSettings {
    pub cell_size: f32,
    pub cell_height: f32,
    pub agent_height: f32,
    pub agent_radius: f32,
    pub agent_max_climb: f32,
    pub agent_max_slope: f32,
    pub region_min_size: f32,
    pub region_merge_size: f32,
    pub edge_max_len: f32,
    pub edge_max_error: f32,
    pub verts_per_poly: f32,
    pub detail_sample_dist: f32,
    pub detail_sample_max_error: f32,
    pub filter_low_hanging_obstacles: bool,
    pub filter_ledge_spans: bool,
    pub filter_walkable_low_height_spans: bool,
    /// The fourth flag of newer habitat-sim versions (`includeStaticObjects`); its byte is
    /// struct padding in older ones.
    pub include_static_objects: bool,
}

impl NavMeshSettings {
    /// habitat-sim's defaults for the body `e` (radius, height, climb, slope), with a cell
    /// height of 0.05 m instead of 0.2 m so that a 0.2 m climb is not rounded against 0.19 m
    /// stair risers.
    pub fn for_body(e: &crate::Embodiment) -> Self {
        Self {
            cell_height: 0.05,
            agent_height: e.height,
            agent_radius: e.radius,
            agent_max_climb: e.max_step_height,
            ..Self::default()
        }
    }
}

impl Default for NavMeshSettings {
    /// habitat-sim's `NavMeshSettings::setDefaults`.
    fn default() -> Self {
        Self {
            cell_size: 0.05,
            cell_height: 0.2,
            agent_height: 1.5,
            agent_radius: 0.1,
            agent_max_climb: 0.2,
            agent_max_slope: 45.0,
            region_min_size: 20.0,
            region_merge_size: 20.0,
            edge_max_len: 12.0,
            edge_max_error: 1.3,
            verts_per_poly: 6.0,
            detail_sample_dist: 6.0,
            detail_sample_max_error: 1.0,
            filter_low_hanging_obstacles: true,
            filter_ledge_spans: true,
            filter_walkable_low_height_spans: true,
            include_static_objects: false,
        }
    }
}

/// Polygon kinds (`dtPolyTypes`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PolyType {
    Ground,
    OffMeshConnection,
}

/// One `dtPoly`.
#[derive(Debug, Clone, PartialEq)]
pub struct Poly {
    /// Indices into the tile's vertices (3 to 6).
    pub verts: Vec<u16>,
    /// Per edge: 0 (a wall), the neighbouring polygon's index + 1 in this tile, or
    /// [`DT_EXT_LINK`] with the side (0 +x, 2 +z, 4 -x, 6 -z) for a neighbour in another tile.
    pub neis: [u16; DT_VERTS_PER_POLYGON],
    /// Detour's filter flags: a polygon with no flag set is not walkable (habitat-sim walks
    /// `POLYFLAGS_WALK`, 1).
    pub flags: u16,
    pub area: u8,
    pub kind: PolyType,
}

/// One `dtPolyDetail`: the polygon's detail triangles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PolyDetail {
    pub vert_base: u32,
    pub tri_base: u32,
    pub vert_count: u8,
    pub tri_count: u8,
}

/// One tile (`dtMeshHeader` and its arrays). Links, the BV tree and off-mesh connections are
/// checked for size and kept as counts: Detour rebuilds links at load, and neither the BV tree
/// nor off-mesh connections change where the agent may stand.
#[derive(Debug, Clone, PartialEq)]
pub struct Tile {
    pub tile_ref: u64,
    pub x: i32,
    pub y: i32,
    pub layer: i32,
    pub user_id: u32,
    pub walkable_height: f32,
    pub walkable_radius: f32,
    pub walkable_climb: f32,
    pub bmin: [f32; 3],
    pub bmax: [f32; 3],
    pub bv_quant_factor: f32,
    pub verts: Vec<[f32; 3]>,
    pub polys: Vec<Poly>,
    pub max_link_count: u32,
    pub detail_meshes: Vec<PolyDetail>,
    pub detail_verts: Vec<[f32; 3]>,
    /// Detail triangles: three vertex indices (below the polygon's vertex count: a polygon
    /// vertex; else a detail vertex after `vert_base`) and the edge flags.
    pub detail_tris: Vec<[u8; 4]>,
    pub bv_node_count: u32,
    pub off_mesh_con_count: u32,
    pub off_mesh_base: u32,
}

impl Tile {
    /// The detail triangles of polygon `p` in world coordinates (the polygon as a fan when it
    /// has no detail mesh).
    pub fn triangles(&self, p: usize) -> Vec<[[f32; 3]; 3]> {
        let poly = &self.polys[p];
        let vert = |i: u16| self.verts[i as usize];
        match self.detail_meshes.get(p) {
            Some(d) if d.tri_count > 0 => (0..d.tri_count as usize)
                .map(|t| {
                    let tri = self.detail_tris[d.tri_base as usize + t];
                    [0, 1, 2].map(|k| {
                        let i = tri[k] as usize;
                        if i < poly.verts.len() {
                            vert(poly.verts[i])
                        } else {
                            self.detail_verts[d.vert_base as usize + i - poly.verts.len()]
                        }
                    })
                })
                .collect(),
            _ => (1..poly.verts.len().saturating_sub(1))
                .map(|i| {
                    [
                        vert(poly.verts[0]),
                        vert(poly.verts[i]),
                        vert(poly.verts[i + 1]),
                    ]
                })
                .collect(),
        }
    }
}

/// A navigation mesh as a `.navmesh` file holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct NavMesh {
    /// The set version: 1 (Recast's own sample format) or 2 (habitat-sim's, with settings).
    pub version: i32,
    pub params: NavMeshParams,
    /// habitat-sim's build settings (version 2 files).
    pub settings: Option<NavMeshSettings>,
    /// Whether polygon and tile references are 64-bit (`DT_POLYREF64`).
    pub wide_refs: bool,
    pub tiles: Vec<Tile>,
}

impl NavMesh {
    /// Walkable ground polygons over all tiles.
    pub fn walkable_polys(&self) -> usize {
        self.tiles
            .iter()
            .flat_map(|t| &t.polys)
            .filter(|p| p.kind == PolyType::Ground && p.flags != 0)
            .count()
    }

    /// The agent the navmesh was built for: (height, radius, climb), from the settings when
    /// the file has them, else from the first tile's header.
    pub fn agent(&self) -> Option<(f32, f32, f32)> {
        if let Some(s) = &self.settings {
            return Some((s.agent_height, s.agent_radius, s.agent_max_climb));
        }
        self.tiles
            .first()
            .map(|t| (t.walkable_height, t.walkable_radius, t.walkable_climb))
    }
}
