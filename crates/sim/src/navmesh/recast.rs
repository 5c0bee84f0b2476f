//! A Recast navmesh of a scene, built as habitat-sim's `PathFinder::build` builds one (a single
//! tile: heightfield, the three span filters, erosion by the agent's radius, watershed regions,
//! contours, polygons of up to 6 vertices, the detail mesh) with the pure-Rust port `rerecast`,
//! and laid out as Detour's `dtCreateNavMeshData` lays out a tile, so that the file
//! `episodes to-hm3d` writes beside a scene is what habitat-sim would have saved. The tile has
//! no BV tree (Detour then scans its polygons; queries are slower, answers the same).

use super::{
    NavMesh, NavMeshParams, NavMeshSettings, Poly, PolyDetail, PolyType, Tile, DT_VERTS_PER_POLYGON,
};
use crate::scene::Scene;
use crate::BoxError;
use glam::{UVec3, Vec3A};
use rerecast::{AreaType, BuildContoursFlags, DetailNavmesh, HeightfieldBuilder, TriMesh};

/// A Recast build that failed, at its stage.
#[derive(Debug, thiserror::Error)]
#[error("building a Recast navmesh of the scene failed at {stage}")]
pub struct RecastBuildError {
    pub stage: &'static str,
    #[source]
    pub source: BoxError,
}

fn stage<E: std::error::Error + Send + Sync + 'static>(
    stage: &'static str,
) -> impl FnOnce(E) -> RecastBuildError {
    move |e| RecastBuildError {
        stage,
        source: Box::new(e),
    }
}

/// habitat-sim's `POLYFLAGS_WALK`.
const POLYFLAGS_WALK: u16 = 1;

/// Builds the navmesh of `scene`'s triangles with `s` (cell sizes, agent, region and detail
/// parameters as habitat-sim reads them).
pub fn build_recast(scene: &Scene, s: &NavMeshSettings) -> Result<NavMesh, RecastBuildError> {
    let mut trimesh = TriMesh::default();
    for p in &scene.primitives {
        let base = trimesh.vertices.len() as u32;
        trimesh
            .vertices
            .extend(p.positions.iter().map(|v| Vec3A::new(v.x, v.y, v.z)));
        trimesh.indices.extend(
            p.indices
                .chunks_exact(3)
                .map(|t| UVec3::new(base + t[0], base + t[1], base + t[2])),
        );
    }
    trimesh.area_types = vec![AreaType::NOT_WALKABLE; trimesh.indices.len()];
    trimesh.mark_walkable_triangles(s.agent_max_slope.to_radians());
    let Some(aabb) = trimesh.compute_aabb() else {
        return Err(RecastBuildError {
            stage: "the input",
            source: "the scene has no triangles".into(),
        });
    };
    let (cs, ch) = (s.cell_size, s.cell_height);
    let walkable_height = (s.agent_height / ch).ceil() as u16;
    let walkable_climb = (s.agent_max_climb / ch).floor() as u16;
    let walkable_radius = (s.agent_radius / cs).ceil() as u16;
    let mut hf = HeightfieldBuilder {
        aabb,
        cell_size: cs,
        cell_height: ch,
    }
    .build()
    .map_err(stage("the heightfield"))?;
    hf.rasterize_triangles(&trimesh, walkable_climb)
        .map_err(stage("rasterising the triangles"))?;
    if s.filter_low_hanging_obstacles {
        hf.filter_low_hanging_walkable_obstacles(walkable_climb);
    }
    if s.filter_ledge_spans {
        hf.filter_ledge_spans(walkable_height, walkable_climb);
    }
    if s.filter_walkable_low_height_spans {
        hf.filter_walkable_low_height_spans(walkable_height);
    }
    let mut chf = hf
        .into_compact(walkable_height, walkable_climb)
        .map_err(stage("the compact heightfield"))?;
    chf.erode_walkable_area(walkable_radius);
    chf.build_distance_field();
    let area = |size: f32| (size * size).min(u16::MAX as f32) as u16;
    chf.build_regions(0, area(s.region_min_size), area(s.region_merge_size))
        .map_err(stage("the regions"))?;
    let contours = chf.build_contours(
        s.edge_max_error,
        (s.edge_max_len / cs) as u16,
        BuildContoursFlags::TESSELLATE_SOLID_WALL_EDGES,
    );
    let nvp = (s.verts_per_poly as u16).clamp(3, DT_VERTS_PER_POLYGON as u16);
    let pmesh = contours
        .into_polygon_mesh(nvp)
        .map_err(stage("the polygons"))?;
    let sample = if s.detail_sample_dist < 0.9 {
        0.0
    } else {
        cs * s.detail_sample_dist
    };
    let dmesh = DetailNavmesh::new(&pmesh, &chf, sample, ch * s.detail_sample_max_error)
        .map_err(stage("the detail mesh"))?;
    Ok(single_tile(&pmesh, &dmesh, s))
}

/// The polygon and detail meshes as one Detour tile, and the set around it.
fn single_tile(
    pmesh: &rerecast::PolygonNavmesh,
    dmesh: &DetailNavmesh,
    s: &NavMeshSettings,
) -> NavMesh {
    let (min, cs, ch) = (pmesh.aabb.min, pmesh.cell_size, pmesh.cell_height);
    let verts: Vec<[f32; 3]> = pmesh
        .vertices
        .iter()
        .map(|v| {
            [
                min.x + v.x as f32 * cs,
                min.y + v.y as f32 * ch,
                min.z + v.z as f32 * cs,
            ]
        })
        .collect();
    let nvp = pmesh.max_vertices_per_polygon as usize;
    let mut polys = Vec::new();
    let mut links = 0usize;
    for p in 0..pmesh.polygon_count() {
        let idx = &pmesh.polygons[p * nvp..(p + 1) * nvp];
        let nei = &pmesh.polygon_neighbors[p * nvp..(p + 1) * nvp];
        let n = idx
            .iter()
            .position(|&v| v == rerecast::PolygonNavmesh::NO_INDEX)
            .unwrap_or(nvp);
        let mut neis = [0u16; DT_VERTS_PER_POLYGON];
        for j in 0..n {
            // a single tile has no portals to other tiles: only polygon indices connect
            if nei[j] != rerecast::PolygonNavmesh::NO_CONNECTION && nei[j] & 0x8000 == 0 {
                neis[j] = nei[j] + 1;
            }
        }
        // Detour allocates a link per edge
        links += n;
        let walkable = pmesh.areas[p] != AreaType::NOT_WALKABLE;
        polys.push(Poly {
            verts: idx[..n].to_vec(),
            neis,
            flags: if walkable { POLYFLAGS_WALK } else { 0 },
            area: 0,
            kind: PolyType::Ground,
        });
    }
    // detail meshes keep only the vertices beyond each polygon's own, as Detour stores them
    let mut detail_meshes = Vec::with_capacity(polys.len());
    let mut detail_verts = Vec::new();
    let mut detail_tris = Vec::new();
    for (p, m) in dmesh.meshes.iter().enumerate() {
        let own = polys[p].verts.len();
        let extra = (m.vertex_count as usize).saturating_sub(own);
        detail_meshes.push(PolyDetail {
            vert_base: detail_verts.len() as u32,
            tri_base: detail_tris.len() as u32,
            vert_count: extra as u8,
            tri_count: m.triangle_count as u8,
        });
        let base = m.base_vertex_index as usize + own;
        detail_verts.extend(
            dmesh.vertices[base..base + extra]
                .iter()
                .map(|v| [v.x, v.y, v.z]),
        );
        let tb = m.base_triangle_index as usize;
        for t in tb..tb + m.triangle_count as usize {
            let [a, b, c] = dmesh.triangles[t];
            detail_tris.push([a, b, c, dmesh.triangle_flags[t]]);
        }
    }
    let n = polys.len();
    let max = pmesh.aabb.max;
    let tile = Tile {
        // Detour's reference of the only tile: salt 1 above the polygon bits
        tile_ref: 1u64 << n.max(1).next_power_of_two().trailing_zeros(),
        x: 0,
        y: 0,
        layer: 0,
        user_id: 0,
        walkable_height: s.agent_height,
        walkable_radius: s.agent_radius,
        walkable_climb: s.agent_max_climb,
        bmin: [min.x, min.y, min.z],
        bmax: [max.x, max.y, max.z],
        bv_quant_factor: 1.0 / cs,
        verts,
        polys,
        max_link_count: links.max(1) as u32,
        detail_meshes,
        detail_verts,
        detail_tris,
        bv_node_count: 0,
        off_mesh_con_count: 0,
        off_mesh_base: n as u32,
    };
    NavMesh {
        version: 2,
        params: NavMeshParams {
            origin: tile.bmin,
            tile_width: max.x - min.x,
            tile_height: max.z - min.z,
            max_tiles: 1,
            max_polys: n.max(1) as i32,
        },
        settings: Some(*s),
        wide_refs: false,
        tiles: vec![tile],
    }
}
