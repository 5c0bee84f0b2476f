//! Navigability: a grid of floor cells where the agent's cylinder fits, connected by steps it
//! can climb, and geodesic distances over it.
//!
//! A cell is navigable when a vertical ray finds floor under its centre and the body stands
//! clear there. Distances come from a multi-source Lazy Theta* over the 8 neighbours
//! ([`DistanceField`]): each cell keeps a parent towards the goal set that it sees in a straight
//! line, so distances are any-angle, exact up to the cell size.

use crate::collision::CollisionWorld;
use crate::scene::Aabb;
use crate::Embodiment;
use nalgebra::Point3;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// How the grid is built.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NavGridOptions {
    /// Cell edge (m).
    pub cell_size: f32,
    /// Floor height (m) of the level to map; rays start one agent height above it.
    pub floor_y: f32,
}

impl NavGridOptions {
    /// The smallest usable cell edge (m): below 1 cm the grid grows without bound.
    pub const MIN_CELL_SIZE: f32 = 0.01;
    /// The largest usable cell edge (m): coarser cells cannot tell a door from a wall.
    pub const MAX_CELL_SIZE: f32 = 1.0;
}

impl Default for NavGridOptions {
    fn default() -> Self {
        Self {
            cell_size: 0.05,
            floor_y: 0.0,
        }
    }
}

/// Navigable cells of one floor level.
#[derive(Debug, Clone)]
pub struct NavGrid {
    pub origin_x: f32,
    pub origin_z: f32,
    pub cell_size: f32,
    pub nx: usize,
    pub nz: usize,
    /// Floor height per cell (NaN where no floor was found).
    pub ground: Vec<f32>,
    /// Body fits and floor found.
    pub free: Vec<bool>,
    /// Connected component id per free cell (u32::MAX for blocked cells).
    pub component: Vec<u32>,
    pub max_step: f32,
}

const NEIGHBOURS: [(i32, i32); 16] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
    (2, 1),
    (2, -1),
    (-2, 1),
    (-2, -1),
    (1, 2),
    (1, -2),
    (-1, 2),
    (-1, -2),
];

impl NavGrid {
    /// Builds the grid over the horizontal extent of `bounds`, using both cores.
    pub fn build(
        world: &CollisionWorld,
        bounds: &Aabb,
        e: &Embodiment,
        options: &NavGridOptions,
    ) -> NavGrid {
        let cs = options.cell_size.max(NavGridOptions::MIN_CELL_SIZE);
        let origin_x = bounds.min.x;
        let origin_z = bounds.min.z;
        let nx = (((bounds.max.x - bounds.min.x) / cs).ceil() as usize).max(1);
        let nz = (((bounds.max.z - bounds.min.z) / cs).ceil() as usize).max(1);
        let mut ground = vec![f32::NAN; nx * nz];
        let mut free = vec![false; nx * nz];
        let threads = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
            .min(8);
        let rows_per = nz.div_ceil(threads);
        std::thread::scope(|s| {
            for (chunk, (g, f)) in ground
                .chunks_mut(rows_per * nx)
                .zip(free.chunks_mut(rows_per * nx))
                .enumerate()
            {
                s.spawn(move || {
                    for (k, (gc, fc)) in g.iter_mut().zip(f.iter_mut()).enumerate() {
                        let idx = chunk * rows_per * nx + k;
                        let (ix, iz) = (idx % nx, idx / nx);
                        let x = origin_x + (ix as f32 + 0.5) * cs;
                        let z = origin_z + (iz as f32 + 0.5) * cs;
                        let from = options.floor_y + e.height;
                        if let Some(y) = world.ground_below(x, z, from, e.height + 1.0) {
                            *gc = y;
                            *fc = (y - options.floor_y).abs() <= e.height
                                && world.body_is_clear(&Point3::new(x, y, z), e);
                        }
                    }
                });
            }
        });
        let mut grid = NavGrid {
            origin_x,
            origin_z,
            cell_size: cs,
            nx,
            nz,
            ground,
            free,
            component: vec![u32::MAX; nx * nz],
            max_step: e.max_step_height,
        };
        grid.label_components();
        grid
    }

    fn label_components(&mut self) {
        let mut next = 0u32;
        let mut stack = Vec::new();
        for start in 0..self.free.len() {
            if !self.free[start] || self.component[start] != u32::MAX {
                continue;
            }
            self.component[start] = next;
            stack.push(start);
            while let Some(c) = stack.pop() {
                for &(dx, dz) in &NEIGHBOURS[..8] {
                    if let Some(n) = self.step(c, dx, dz) {
                        if self.component[n] == u32::MAX {
                            self.component[n] = next;
                            stack.push(n);
                        }
                    }
                }
            }
            next += 1;
        }
    }

    /// The neighbour of cell `c` at (dx, dz) if the agent can move there directly.
    fn step(&self, c: usize, dx: i32, dz: i32) -> Option<usize> {
        let (ix, iz) = ((c % self.nx) as i32, (c / self.nx) as i32);
        let (jx, jz) = (ix + dx, iz + dz);
        if jx < 0 || jz < 0 || jx >= self.nx as i32 || jz >= self.nz as i32 {
            return None;
        }
        let n = jz as usize * self.nx + jx as usize;
        if !self.free[n] || (self.ground[n] - self.ground[c]).abs() > self.max_step {
            return None;
        }
        // diagonal and knight moves need the cells they cut through
        if dx.abs() + dz.abs() > 1 {
            let sx = dx.signum();
            let sz = dz.signum();
            for (ax, az) in [(sx, 0), (0, sz), (dx - sx, dz - sz)] {
                if (ax, az) == (0, 0) || (ax, az) == (dx, dz) {
                    continue;
                }
                let m = (iz + az) as usize * self.nx + (ix + ax) as usize;
                if !self.free[m] {
                    return None;
                }
            }
        }
        Some(n)
    }

    pub fn cell_of(&self, p: &Point3<f32>) -> Option<usize> {
        let fx = (p.x - self.origin_x) / self.cell_size;
        let fz = (p.z - self.origin_z) / self.cell_size;
        if fx < 0.0 || fz < 0.0 {
            return None;
        }
        let (ix, iz) = (fx as usize, fz as usize);
        (ix < self.nx && iz < self.nz).then(|| iz * self.nx + ix)
    }

    pub fn cell_center(&self, c: usize) -> Point3<f32> {
        let (ix, iz) = (c % self.nx, c / self.nx);
        Point3::new(
            self.origin_x + (ix as f32 + 0.5) * self.cell_size,
            self.ground[c],
            self.origin_z + (iz as f32 + 0.5) * self.cell_size,
        )
    }

    /// The navigable cell nearest to `p` within `radius` (m), preferring `p`'s own cell.
    pub fn nearest_free(&self, p: &Point3<f32>, radius: f32) -> Option<usize> {
        let r = (radius / self.cell_size).ceil() as i32;
        let fx = ((p.x - self.origin_x) / self.cell_size).floor() as i32;
        let fz = ((p.z - self.origin_z) / self.cell_size).floor() as i32;
        let mut best: Option<(f32, usize)> = None;
        for dz in -r..=r {
            for dx in -r..=r {
                let (ix, iz) = (fx + dx, fz + dz);
                if ix < 0 || iz < 0 || ix >= self.nx as i32 || iz >= self.nz as i32 {
                    continue;
                }
                let c = iz as usize * self.nx + ix as usize;
                if !self.free[c] || (self.ground[c] - p.y).abs() > self.max_step + 0.05 {
                    continue;
                }
                let q = self.cell_center(c);
                let d = ((q.x - p.x).powi(2) + (q.z - p.z).powi(2)).sqrt();
                if d <= radius && best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, c));
                }
            }
        }
        best.map(|(_, c)| c)
    }

    /// Number of navigable cells in each component, largest first: (component, cells).
    pub fn components_by_size(&self) -> Vec<(u32, usize)> {
        let mut counts = std::collections::HashMap::new();
        for &c in &self.component {
            if c != u32::MAX {
                *counts.entry(c).or_insert(0usize) += 1;
            }
        }
        let mut v: Vec<(u32, usize)> = counts.into_iter().collect();
        v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
        v
    }

    /// Navigable area (m²) of the largest component.
    pub fn largest_area(&self) -> f32 {
        self.components_by_size()
            .first()
            .map(|&(_, n)| n as f32 * self.cell_size * self.cell_size)
            .unwrap_or(0.0)
    }

    /// Cells of one component.
    pub fn cells_of_component(&self, comp: u32) -> Vec<usize> {
        (0..self.free.len())
            .filter(|&c| self.component[c] == comp)
            .collect()
    }

    /// Whether the straight segment between two cell centres stays on free cells whose floor
    /// changes by no more than a step between neighbours.
    pub fn line_of_sight(&self, a: usize, b: usize) -> bool {
        let (ax, az) = ((a % self.nx) as f32 + 0.5, (a / self.nx) as f32 + 0.5);
        let (bx, bz) = ((b % self.nx) as f32 + 0.5, (b / self.nx) as f32 + 0.5);
        let len = ((bx - ax).powi(2) + (bz - az).powi(2)).sqrt();
        let n = (len * 3.0).ceil().max(1.0) as usize;
        let mut prev = a;
        for i in 1..=n {
            let t = i as f32 / n as f32;
            let (x, z) = (ax + (bx - ax) * t, az + (bz - az) * t);
            // the four cells around the sample point must be free (the body sweeps them)
            for (ox, oz) in [
                (-0.25f32, -0.25f32),
                (0.25, -0.25),
                (-0.25, 0.25),
                (0.25, 0.25),
            ] {
                let (cx, cz) = ((x + ox).floor(), (z + oz).floor());
                if cx < 0.0 || cz < 0.0 || cx as usize >= self.nx || cz as usize >= self.nz {
                    return false;
                }
                let c = cz as usize * self.nx + cx as usize;
                if !self.free[c] || (self.ground[c] - self.ground[prev]).abs() > self.max_step {
                    return false;
                }
            }
            prev = (z.floor() as usize) * self.nx + x.floor() as usize;
        }
        true
    }
}

#[derive(PartialEq)]
struct Entry(f32, usize);
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

/// Geodesic distance (m) from every navigable cell to a goal set.
///
/// Built with a multi-source Lazy Theta* (Nash et al. 2010): every cell keeps a parent towards
/// the goal set that it sees in a straight line, so distances are any-angle (exact up to the
/// cell size), not the 8- or 16-neighbour grid metric.
#[derive(Debug, Clone)]
pub struct DistanceField {
    pub distance: Vec<f32>,
    parent: Vec<u32>,
    goals: Vec<bool>,
}

impl DistanceField {
    pub fn new(grid: &NavGrid, goal_cells: &[usize]) -> DistanceField {
        let n = grid.free.len();
        let mut g = vec![f32::INFINITY; n];
        let mut parent = vec![u32::MAX; n];
        let mut goals = vec![false; n];
        let mut closed = vec![false; n];
        let mut heap = BinaryHeap::new();
        for &c in goal_cells {
            if grid.free[c] {
                g[c] = 0.0;
                parent[c] = c as u32;
                goals[c] = true;
                heap.push(Entry(0.0, c));
            }
        }
        let dist = |a: usize, b: usize| {
            let (ax, az) = ((a % grid.nx) as f32, (a / grid.nx) as f32);
            let (bx, bz) = ((b % grid.nx) as f32, (b / grid.nx) as f32);
            ((ax - bx).powi(2) + (az - bz).powi(2)).sqrt() * grid.cell_size
        };
        while let Some(Entry(d, s)) = heap.pop() {
            if closed[s] || d > g[s] + 1e-6 {
                continue;
            }
            // lazy check: if the parent is not visible, take the best closed neighbour instead
            let p = parent[s] as usize;
            if p != s && !grid.line_of_sight(p, s) {
                let mut best = (f32::INFINITY, s);
                for &(dx, dz) in &NEIGHBOURS[..8] {
                    if let Some(m) = grid.step(s, dx, dz) {
                        if closed[m] {
                            let v = g[m] + dist(m, s);
                            if v < best.0 {
                                best = (v, m);
                            }
                        }
                    }
                }
                if best.1 != s {
                    g[s] = best.0;
                    parent[s] = best.1 as u32;
                }
            }
            closed[s] = true;
            let ps = parent[s] as usize;
            for &(dx, dz) in &NEIGHBOURS[..8] {
                if let Some(m) = grid.step(s, dx, dz) {
                    if closed[m] {
                        continue;
                    }
                    let v = g[ps] + dist(ps, m);
                    if v < g[m] {
                        g[m] = v;
                        parent[m] = ps as u32;
                        heap.push(Entry(v, m));
                    }
                }
            }
        }
        DistanceField {
            distance: g,
            parent,
            goals,
        }
    }

    /// Distance (m) from a cell's centre to the goal set.
    pub fn at(&self, cell: usize) -> f32 {
        self.distance[cell]
    }

    pub fn is_goal(&self, cell: usize) -> bool {
        self.goals[cell]
    }

    /// The shortest path from `from` to the goal set as cell indices, start first: straight
    /// segments between corners. None when unreachable.
    pub fn path(&self, _grid: &NavGrid, from: usize) -> Option<Vec<usize>> {
        if !self.distance[from].is_finite() {
            return None;
        }
        let mut out = vec![from];
        let mut c = from;
        while !self.goals[c] && out.len() < 100_000 {
            c = self.parent[c] as usize;
            out.push(c);
        }
        Some(out)
    }

    /// Geodesic distance (m) from a cell to the goal set.
    pub fn geodesic(&self, _grid: &NavGrid, from: usize) -> f32 {
        self.distance[from]
    }
}
