//! The floor area the navigable grid covers, and the grid's budget.
//!
//! A scene's bounds can be dominated by one stray vertex (an export error 10 km away), and a
//! grid over such bounds asks for gigabytes and minutes. So the grid covers the scene's
//! bounds when they fit the budget ([`GridLimits`]); when they do not, isolated outlier
//! vertices (few, and far from the rest along an axis) are left out and reported; when even
//! the rest does not fit, the error names the extent and the override (`--max-extent`).

use crate::scene::{Aabb, Scene};
use crate::NavError;

/// Bounds of the navigable grid.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GridLimits {
    /// Largest horizontal side (m) the grid may cover.
    pub max_extent: f32,
    /// Largest number of cells (memory: about 30 bytes a cell with a goal's distance field).
    pub max_cells: usize,
}

impl GridLimits {
    /// The default largest side (m): a large multi-storey house or a small campus.
    pub const DEFAULT_MAX_EXTENT: f32 = 200.0;
    /// The default cell budget: 2^24 cells (200 m x 200 m at 5 cm, about 0.5 GB).
    pub const DEFAULT_MAX_CELLS: usize = 1 << 24;
}

impl GridLimits {
    /// Limits for a larger largest side: the cell budget grows in proportion (a long scene
    /// at the same cell size), never below the default.
    pub fn with_max_extent(max_extent: f32) -> Self {
        let factor = (max_extent / Self::DEFAULT_MAX_EXTENT).max(1.0);
        Self {
            max_extent,
            max_cells: (Self::DEFAULT_MAX_CELLS as f64 * factor as f64).min(usize::MAX as f64 / 2.0)
                as usize,
        }
    }
}

impl Default for GridLimits {
    fn default() -> Self {
        Self {
            max_extent: Self::DEFAULT_MAX_EXTENT,
            max_cells: Self::DEFAULT_MAX_CELLS,
        }
    }
}

/// What the grid covers.
#[derive(Debug, Clone, PartialEq)]
pub struct GridExtent {
    /// The box the grid is built over.
    pub bounds: Aabb,
    /// The scene's whole bounds.
    pub scene_bounds: Aabb,
    /// Vertices left out as outliers (0 when the grid covers the whole scene).
    pub outliers: usize,
    /// Set when outliers were left out: what to tell the user.
    pub warning: Option<String>,
}

/// A gap (m) along an axis that separates outliers from the rest.
const OUTLIER_GAP: f32 = 10.0;

/// The extent of the grid for `scene` at `cell_size`, within `limits`.
pub fn grid_extent(
    scene: &Scene,
    cell_size: f32,
    limits: &GridLimits,
) -> Result<GridExtent, NavError> {
    let scene_bounds = scene.bounds();
    if scene_bounds.is_empty() {
        return Err(NavError::NoFloor(
            "the scene has no finite vertices to build a navigable grid over".into(),
        ));
    }
    if fits(&scene_bounds, cell_size, limits) {
        return Ok(GridExtent {
            bounds: scene_bounds,
            scene_bounds,
            outliers: 0,
            warning: None,
        });
    }
    // leave out isolated vertices: at most 0.1 % of them (at least 4) per end of an axis, and
    // always fewer than the rest
    let mut xs: Vec<f32> = Vec::new();
    let mut zs: Vec<f32> = Vec::new();
    for p in scene.primitives.iter().flat_map(|p| &p.positions) {
        xs.push(p.x);
        zs.push(p.z);
    }
    let budget = (xs.len() / 1000).max(4);
    let (x0, x1, ox) = trim_axis(&mut xs, budget);
    let (z0, z1, oz) = trim_axis(&mut zs, budget);
    let mut core = scene_bounds;
    core.min.x = x0;
    core.max.x = x1;
    core.min.z = z0;
    core.max.z = z1;
    let outliers = ox + oz;
    if outliers == 0 || !fits(&core, cell_size, limits) {
        let e = scene_bounds.extents();
        let c = core.extents();
        return Err(NavError::ExtentTooLarge {
            x: e.x,
            z: e.z,
            detail: if outliers > 0 {
                format!(
                    "without its {outliers} outlier vertices it still spans {:.1} m x {:.1} m",
                    c.x, c.z
                )
            } else {
                "no isolated outlier vertices explain it".into()
            },
            max_extent: limits.max_extent,
            cells: cells(&core, cell_size),
            max_cells: limits.max_cells,
        });
    }
    let warning = format!(
        "{outliers} isolated vertices lie more than {OUTLIER_GAP} m beyond the rest of the scene (which spans x {:.1}..{:.1}, z {:.1}..{:.1}; with them x {:.1}..{:.1}, z {:.1}..{:.1}): the navigable grid leaves them out. Fix the stray geometry, or pass --max-extent {:.0} to cover it",
        core.min.x, core.max.x, core.min.z, core.max.z,
        scene_bounds.min.x, scene_bounds.max.x, scene_bounds.min.z, scene_bounds.max.z,
        scene_bounds.extents().x.max(scene_bounds.extents().z).ceil()
    );
    Ok(GridExtent {
        bounds: core,
        scene_bounds,
        outliers,
        warning: Some(warning),
    })
}

fn cells(b: &Aabb, cell_size: f32) -> f64 {
    let e = b.extents();
    ((e.x / cell_size).ceil().max(1.0) as f64) * ((e.z / cell_size).ceil().max(1.0) as f64)
}

fn fits(b: &Aabb, cell_size: f32, limits: &GridLimits) -> bool {
    let e = b.extents();
    e.x <= limits.max_extent
        && e.z <= limits.max_extent
        && cells(b, cell_size) <= limits.max_cells as f64
}

/// The range of `v` without up to `budget` isolated values at each end (separated from the
/// rest by more than [`OUTLIER_GAP`]), and how many were left out.
fn trim_axis(v: &mut [f32], budget: usize) -> (f32, f32, usize) {
    v.sort_unstable_by(f32::total_cmp);
    let n = v.len();
    let mut lo = 0;
    for i in 0..budget.min(n.saturating_sub(1)) {
        // outliers are the minority beyond the gap
        if v[i + 1] - v[i] > OUTLIER_GAP && 2 * (i + 1) < n {
            lo = i + 1;
        }
    }
    let mut hi = n; // exclusive
    for k in 0..budget.min(n.saturating_sub(1)) {
        let i = n - 1 - k;
        if i <= lo {
            break;
        }
        if v[i] - v[i - 1] > OUTLIER_GAP && 2 * (n - i) < n - lo {
            hi = i;
        }
    }
    (v[lo], v[hi - 1], lo + (n - hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isolated_values_are_trimmed_and_clusters_kept() {
        let mut v = vec![-10000.0, 0.0, 1.0, 2.0, 3.0, 12.0];
        assert_eq!(trim_axis(&mut v, 16), (0.0, 12.0, 1));
        let mut v = vec![0.0, 1.0, 2.0, 5000.0, 5001.0];
        assert_eq!(trim_axis(&mut v, 16), (0.0, 2.0, 2));
        // an evenly spread scene loses nothing
        let mut v: Vec<f32> = (0..100).map(|i| i as f32 * 5.0).collect();
        assert_eq!(trim_axis(&mut v, 16), (0.0, 495.0, 0));
        let mut one = vec![3.0];
        assert_eq!(trim_axis(&mut one, 16), (3.0, 3.0, 0));
    }
}
