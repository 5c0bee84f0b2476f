//! Saving a navmesh as a `.navmesh` file: habitat-sim's version 2 (with its settings), or
//! version 1 without them (Recast's own sample format, which recast-navigation-js imports).
//! The inverse of [`super::read`]: links are written as Detour allocates them (zeroed; Detour
//! makes them at load), the BV tree and off-mesh connections as their counts say.

use super::{
    NavMesh, PolyType, Tile, DT_NAVMESH_MAGIC, DT_NAVMESH_VERSION, DT_VERTS_PER_POLYGON,
    NAVMESHSET_MAGIC,
};

impl NavMesh {
    /// The file's bytes; version 1 leaves the settings out (Recast's own sample format).
    pub fn to_bytes(&self, version: i32) -> Vec<u8> {
        let mut out = Vec::new();
        let put = |out: &mut Vec<u8>, v: u32| out.extend_from_slice(&v.to_le_bytes());
        let putf = |out: &mut Vec<u8>, v: f32| out.extend_from_slice(&v.to_le_bytes());
        put(&mut out, NAVMESHSET_MAGIC);
        put(&mut out, version as u32);
        put(&mut out, self.tiles.len() as u32);
        for v in self.params.origin {
            putf(&mut out, v);
        }
        putf(&mut out, self.params.tile_width);
        putf(&mut out, self.params.tile_height);
        put(&mut out, self.params.max_tiles as u32);
        put(&mut out, self.params.max_polys as u32);
        if version >= 2 {
            let s = self.settings.unwrap_or_default();
            for v in [
                s.cell_size,
                s.cell_height,
                s.agent_height,
                s.agent_radius,
                s.agent_max_climb,
                s.agent_max_slope,
                s.region_min_size,
                s.region_merge_size,
                s.edge_max_len,
                s.edge_max_error,
                s.verts_per_poly,
                s.detail_sample_dist,
                s.detail_sample_max_error,
            ] {
                putf(&mut out, v);
            }
            out.extend_from_slice(&[
                s.filter_low_hanging_obstacles as u8,
                s.filter_ledge_spans as u8,
                s.filter_walkable_low_height_spans as u8,
                s.include_static_objects as u8,
            ]);
        }
        for t in &self.tiles {
            let data = tile_bytes(t);
            // 32-bit references (`wide_refs` files are written narrow)
            put(&mut out, t.tile_ref as u32);
            put(&mut out, data.len() as u32);
            out.extend_from_slice(&data);
        }
        out
    }
}

/// A tile as Detour's `dtCreateNavMeshData` lays it out.
fn tile_bytes(t: &Tile) -> Vec<u8> {
    let mut o = Vec::new();
    let put = |o: &mut Vec<u8>, v: u32| o.extend_from_slice(&v.to_le_bytes());
    let putf = |o: &mut Vec<u8>, v: f32| o.extend_from_slice(&v.to_le_bytes());
    for v in [
        DT_NAVMESH_MAGIC,
        DT_NAVMESH_VERSION as u32,
        t.x as u32,
        t.y as u32,
        t.layer as u32,
        t.user_id,
        t.polys.len() as u32,
        t.verts.len() as u32,
        t.max_link_count,
        t.detail_meshes.len() as u32,
        t.detail_verts.len() as u32,
        t.detail_tris.len() as u32,
        t.bv_node_count,
        t.off_mesh_con_count,
        t.off_mesh_base,
    ] {
        put(&mut o, v);
    }
    for v in [t.walkable_height, t.walkable_radius, t.walkable_climb]
        .into_iter()
        .chain(t.bmin)
        .chain(t.bmax)
        .chain([t.bv_quant_factor])
    {
        putf(&mut o, v);
    }
    for v in t.verts.iter().flatten() {
        putf(&mut o, *v);
    }
    for p in &t.polys {
        put(&mut o, u32::MAX); // firstLink: DT_NULL_LINK until Detour links the tile
        for i in 0..DT_VERTS_PER_POLYGON {
            o.extend_from_slice(&p.verts.get(i).copied().unwrap_or(0).to_le_bytes());
        }
        for n in p.neis {
            o.extend_from_slice(&n.to_le_bytes());
        }
        o.extend_from_slice(&p.flags.to_le_bytes());
        let kind = match p.kind {
            PolyType::Ground => 0u8,
            PolyType::OffMeshConnection => 1,
        };
        o.extend_from_slice(&[p.verts.len() as u8, (p.area & 0x3f) | (kind << 6)]);
    }
    o.resize(o.len() + 12 * t.max_link_count as usize, 0); // 32-bit references
    for d in &t.detail_meshes {
        put(&mut o, d.vert_base);
        put(&mut o, d.tri_base);
        o.extend_from_slice(&[d.vert_count, d.tri_count, 0, 0]);
    }
    for v in t.detail_verts.iter().flatten() {
        putf(&mut o, *v);
    }
    for tri in &t.detail_tris {
        o.extend_from_slice(tri);
    }
    o.resize(
        o.len() + 16 * t.bv_node_count as usize + 36 * t.off_mesh_con_count as usize,
        0,
    );
    o
}
