//! A navmesh's polygons as the navigable surface: each column of the grid whose centre lies in
//! a walkable polygon's detail triangles holds a span there, at the scene's floor under the
//! polygon (the polygon's own height where no floor is within [`FLOOR_SEARCH`]: Recast's
//! heights are quantised to its cell height, 0.2 m in Habitat's settings, and the agent stands
//! on the scene). Neighbouring spans join within the agent's step, as on a built surface; the
//! navmesh is already eroded by its agent's radius, so no ledge or body test is made again.

use super::{NavMesh, PolyType};
use crate::collision::CollisionWorld;
use crate::navgrid::{lattice, ColumnSpans, NavGrid, NavGridOptions};
use crate::scene::Aabb;
use crate::Embodiment;

/// How far above and below a polygon's height the scene's floor is looked for (m).
pub const FLOOR_SEARCH: f32 = 0.25;

/// Two heights in one column closer than this are one surface (m): shared polygon edges and
/// detail triangles report a point twice.
const SAME_SURFACE: f32 = 0.1;

impl NavGrid {
    /// The surface of `mesh` over the extent of `bounds`, on the grid a built surface would
    /// use (see the module docs).
    pub fn from_navmesh(
        mesh: &NavMesh,
        world: &CollisionWorld,
        bounds: &Aabb,
        e: &Embodiment,
        options: &NavGridOptions,
    ) -> NavGrid {
        let (cs, (ox, oz), (nx, nz)) = lattice(bounds, options);
        let mut heights: Vec<Vec<f32>> = vec![Vec::new(); nx * nz];
        for tile in &mesh.tiles {
            for (p, poly) in tile.polys.iter().enumerate() {
                if poly.kind != PolyType::Ground || poly.flags == 0 {
                    continue;
                }
                for tri in tile.triangles(p) {
                    cover(&tri, (ox, oz), cs, (nx, nz), &mut heights);
                }
            }
        }
        let columns: Vec<ColumnSpans> = heights
            .into_iter()
            .enumerate()
            .map(|(k, ys)| {
                let x = ox + ((k % nx) as f32 + 0.5) * cs;
                let z = oz + ((k / nx) as f32 + 0.5) * cs;
                let floors: Vec<f32> = ys
                    .into_iter()
                    .map(|y| {
                        world
                            .ground_below(x, z, y + FLOOR_SEARCH, 2.0 * FLOOR_SEARCH)
                            .unwrap_or(y)
                    })
                    .collect();
                surfaces(floors)
                    .into_iter()
                    .map(|y| (y, true, false))
                    .collect()
            })
            .collect();
        let (mut grid, _) =
            NavGrid::from_columns((ox, oz), cs, (nx, nz), e.max_step_height, &columns);
        grid.finish();
        grid
    }
}

/// Heights of one column, top first, one per surface.
fn surfaces(mut ys: Vec<f32>) -> Vec<f32> {
    ys.sort_by(|a, b| b.total_cmp(a));
    let mut out: Vec<f32> = Vec::with_capacity(ys.len());
    for y in ys {
        if out.last().is_none_or(|&l| l - y > SAME_SURFACE) {
            out.push(y);
        }
    }
    out
}

/// Adds the height of triangle `t` at every column centre inside it (edges included).
fn cover(
    t: &[[f32; 3]; 3],
    (ox, oz): (f32, f32),
    cs: f32,
    (nx, nz): (usize, usize),
    heights: &mut [Vec<f32>],
) {
    let [a, b, c] = t;
    let area = (b[0] - a[0]) * (c[2] - a[2]) - (c[0] - a[0]) * (b[2] - a[2]);
    if area.abs() < 1e-9 {
        return;
    }
    let lo = |i: usize| a[i].min(b[i]).min(c[i]);
    let hi = |i: usize| a[i].max(b[i]).max(c[i]);
    // columns whose centre (o + (i + 0.5) cs) lies in [lo, hi]
    let first = |v: f32, o: f32| ((v - o) / cs - 0.5).ceil().max(0.0) as usize;
    let last = |v: f32, o: f32, n: usize| {
        let l = ((v - o) / cs - 0.5).floor();
        (l >= 0.0).then(|| (l as usize).min(n - 1))
    };
    let (Some(x1), Some(z1)) = (last(hi(0), ox, nx), last(hi(2), oz, nz)) else {
        return;
    };
    let eps = 1e-5 * area.abs();
    for iz in first(lo(2), oz)..=z1 {
        let z = oz + (iz as f32 + 0.5) * cs;
        for ix in first(lo(0), ox)..=x1 {
            let x = ox + (ix as f32 + 0.5) * cs;
            // barycentric weights from the sub-triangles' signed areas
            let w0 = (b[0] - x) * (c[2] - z) - (c[0] - x) * (b[2] - z);
            let w1 = (c[0] - x) * (a[2] - z) - (a[0] - x) * (c[2] - z);
            let w2 = area - w0 - w1;
            let inside = if area > 0.0 {
                w0 >= -eps && w1 >= -eps && w2 >= -eps
            } else {
                w0 <= eps && w1 <= eps && w2 <= eps
            };
            if inside {
                let y = (w0 * a[1] + w1 * b[1] + w2 * c[1]) / area;
                heights[iz * nx + ix].push(y);
            }
        }
    }
}
