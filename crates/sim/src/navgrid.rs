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
    /// The cell edge (m) unless one is given: 5 cm, fine enough for doorways at Habitat's
    /// 0.18 m agent radius.
    pub const DEFAULT_CELL_SIZE: f32 = 0.05;
}

impl Default for NavGridOptions {
    fn default() -> Self {
        Self {
            cell_size: Self::DEFAULT_CELL_SIZE,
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
        self.sight_with(a, b, None)
    }

    /// Per cell, its "core clearance" (see [`Sight`]).
    fn sight(&self) -> Sight {
        let (nx, nz) = (self.nx, self.nz);
        // core: the 3 x 3 cells around it on the grid, free, and within a step of each other
        let mut clearance = vec![0u16; nx * nz];
        for iz in 1..nz.saturating_sub(1) {
            for ix in 1..nx.saturating_sub(1) {
                let (mut lo, mut hi, mut ok) = (f32::INFINITY, f32::NEG_INFINITY, true);
                'block: for dz in 0..3 {
                    for dx in 0..3 {
                        let c = (iz + dz - 1) * nx + ix + dx - 1;
                        if !self.free[c] {
                            ok = false;
                            break 'block;
                        }
                        lo = lo.min(self.ground[c]);
                        hi = hi.max(self.ground[c]);
                    }
                }
                if ok && hi - lo <= self.max_step {
                    clearance[iz * nx + ix] = u16::MAX;
                }
            }
        }
        // Chebyshev distance to the nearest non-core cell: a two-pass chamfer over the 8
        // neighbours (exact for this metric); cells on the border are never core
        let at = |ix: isize, iz: isize| -> Option<usize> {
            (ix >= 0 && iz >= 0 && (ix as usize) < nx && (iz as usize) < nz)
                .then(|| iz as usize * nx + ix as usize)
        };
        for iz in 0..nz as isize {
            for ix in 0..nx as isize {
                let c = iz as usize * nx + ix as usize;
                for (dx, dz) in [(-1, -1), (0, -1), (1, -1), (-1, 0)] {
                    if let Some(m) = at(ix + dx, iz + dz) {
                        clearance[c] = clearance[c].min(clearance[m].saturating_add(1));
                    }
                }
            }
        }
        for iz in (0..nz as isize).rev() {
            for ix in (0..nx as isize).rev() {
                let c = iz as usize * nx + ix as usize;
                for (dx, dz) in [(1, 1), (0, 1), (-1, 1), (1, 0)] {
                    if let Some(m) = at(ix + dx, iz + dz) {
                        clearance[c] = clearance[c].min(clearance[m].saturating_add(1));
                    }
                }
            }
        }
        Sight { clearance }
    }

    /// [`Self::line_of_sight`], skipping the samples that [`Sight`] proves pass: the same
    /// answer, without walking the open stretches of the segment.
    fn sight_with(&self, a: usize, b: usize, sight: Option<&Sight>) -> bool {
        let (ax, az) = ((a % self.nx) as f32 + 0.5, (a / self.nx) as f32 + 0.5);
        let (bx, bz) = ((b % self.nx) as f32 + 0.5, (b / self.nx) as f32 + 0.5);
        let len = ((bx - ax).powi(2) + (bz - az).powi(2)).sqrt();
        let n = (len * 3.0).ceil().max(1.0) as usize;
        let sample = |i: usize| {
            let t = i as f32 / n as f32;
            (ax + (bx - ax) * t, az + (bz - az) * t)
        };
        // every sample and its four points lie at 0.25 or more on both axes (cell centres are at
        // 0.5 and more), so truncation is the floor there (and no libm call)
        let centre_of = |(x, z): (f32, f32)| (z as usize) * self.nx + x as usize;
        // Sample i lies (1 - t) L cells (Chebyshev) from b's centre, so its cell is at most
        // (1 - t) L + 0.5 cells from b's cell, and core when that is below b's clearance; the
        // same from a. Skip those samples, with a cell of margin for rounding.
        let (mut first, mut last) = (1, n);
        if let Some(sight) = sight {
            let l = (bx - ax).abs().max((bz - az).abs());
            if l > 0.0 {
                let free_run = |c: usize| (sight.clearance[c] as f32 - 2.0).max(0.0) / l;
                // t < free_run(a): core; t > 1 - free_run(b): core
                first = first.max((free_run(a) * n as f32).floor() as usize);
                last = last.min(n - ((free_run(b) * n as f32).floor() as usize).min(n));
            }
        }
        let mut prev = if first > 1 {
            centre_of(sample(first - 1))
        } else {
            a
        };
        for i in first..=last {
            let (x, z) = sample(i);
            // the sample's own cell
            let centre = centre_of((x, z));
            if sight.is_some_and(|s| s.clearance[centre] > 0) {
                prev = centre;
                continue;
            }
            // the four cells around the sample point must be free (the body sweeps them)
            for (ox, oz) in [
                (-0.25f32, -0.25f32),
                (0.25, -0.25),
                (-0.25, 0.25),
                (0.25, 0.25),
            ] {
                let (cx, cz) = ((x + ox) as usize, (z + oz) as usize);
                if cx >= self.nx || cz >= self.nz {
                    return false;
                }
                let c = cz * self.nx + cx;
                if !self.free[c] || (self.ground[c] - self.ground[prev]).abs() > self.max_step {
                    return false;
                }
            }
            prev = centre;
        }
        true
    }
}

/// What makes [`NavGrid::line_of_sight`] cheap for [`DistanceField::new`]. A "core" cell has
/// the 3 x 3 cells around it on the grid, free and within a step of each other in height: a
/// sample of the line whose own cell is core passes, because the four cells around the sample
/// and the previous sample's cell all lie in that block. `clearance` is each cell's Chebyshev
/// distance (cells) to the nearest cell that is not core (0 for those), so every cell nearer
/// than that is core.
struct Sight {
    clearance: Vec<u16>,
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
        Self::build(grid, goal_cells, Some(&grid.sight()))
    }

    /// The field, with line-of-sight checks sped up by `sight` (the same answers) or not.
    fn build(grid: &NavGrid, goal_cells: &[usize], sight: Option<&Sight>) -> DistanceField {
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
            if p != s && !grid.sight_with(p, s, sight) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A grid with walls, pillars and a raised platform reached by no ramp, one cell per unit.
    fn cluttered_grid(seed: u64) -> NavGrid {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (nx, nz) = (90, 70);
        let mut free = vec![true; nx * nz];
        let mut ground = vec![0.0f32; nx * nz];
        for _ in 0..25 {
            let (x0, z0) = (rng.random_range(0..nx), rng.random_range(0..nz));
            let (w, h) = (rng.random_range(1..12), rng.random_range(1..4));
            let (w, h) = if rng.random_bool(0.5) { (w, h) } else { (h, w) };
            for z in z0..(z0 + h).min(nz) {
                for x in x0..(x0 + w).min(nx) {
                    free[z * nx + x] = false;
                }
            }
        }
        for z in 40..60 {
            for x in 10..30 {
                ground[z * nx + x] = if (x + z) % 7 == 0 { 0.1 } else { 0.5 };
            }
        }
        let mut grid = NavGrid {
            origin_x: 0.0,
            origin_z: 0.0,
            cell_size: 0.05,
            nx,
            nz,
            ground,
            free,
            component: vec![u32::MAX; nx * nz],
            max_step: 0.2,
        };
        grid.label_components();
        grid
    }

    #[test]
    fn the_fast_line_of_sight_answers_as_the_plain_one() {
        for seed in 0..4 {
            let grid = cluttered_grid(seed);
            let sight = grid.sight();
            let free: Vec<usize> = (0..grid.free.len()).filter(|&c| grid.free[c]).collect();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(100 + seed);
            let (mut seen, mut blocked) = (0, 0);
            for _ in 0..20_000 {
                let a = free[rng.random_range(0..free.len())];
                let b = free[rng.random_range(0..free.len())];
                let plain = grid.line_of_sight(a, b);
                assert_eq!(grid.sight_with(a, b, Some(&sight)), plain, "{a} -> {b}");
                if plain {
                    seen += 1;
                } else {
                    blocked += 1;
                }
            }
            // both answers are common on these grids, so the comparison means something
            assert!(
                seen > 1000 && blocked > 1000,
                "{seen} seen, {blocked} blocked"
            );
        }
    }

    #[test]
    fn the_distance_field_is_the_same_with_the_fast_line_of_sight() {
        for seed in 0..4 {
            let grid = cluttered_grid(seed);
            let goals: Vec<usize> = (0..grid.free.len())
                .filter(|&c| grid.free[c] && c % grid.nx > 80 && c / grid.nx < 10)
                .collect();
            assert!(!goals.is_empty());
            let fast = DistanceField::new(&grid, &goals);
            let plain = DistanceField::build(&grid, &goals, None);
            assert_eq!(fast.distance, plain.distance);
            assert_eq!(fast.parent, plain.parent);
            let reachable = fast.distance.iter().filter(|d| d.is_finite()).count();
            assert!(reachable > grid.free.len() / 2, "{reachable} reachable");
        }
    }
}
