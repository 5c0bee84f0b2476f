//! Navigability: one surface over every storey, built the way Recast builds Habitat's navmesh
//! (a heightfield of walkable spans, joined where the agent can step), and geodesic distances
//! over it.
//!
//! The grid is a lattice of vertical columns (`nx` by `nz`, `cell_size` apart). A ray cast down
//! each column from above the scene finds every surface in it, top to bottom; each is a *span*
//! (a cell of the grid: cell indices are span indices). A span is navigable (`free`) when the
//! agent's body stands clear on it: the surface above it is at least an agent height up (a
//! cheap test) and the agent's cylinder meets no geometry there. Spans of neighbouring columns
//! are joined when their floors differ by no more than the embodiment's step (`max_step`), so
//! stairs and ramps join floors and a slab's underside or a table's top stays apart.
//!
//! Ledges: as Recast's ledge filter and erosion, the agent's footprint must stand on the
//! surface: spans within the agent's radius of a drop of more than a step are not free.
//!
//! Roofs: a span with open sky above it (nothing over the surface) within [`ROOF_BAND`] of the
//! scene's top is the top of a roof, of a ceiling or of a wall, and not free; a scene with no
//! other free span (one open floor: a plane, a courtyard) keeps them.
//!
//! Distances come from a multi-source Lazy Theta* over the 8 neighbours ([`DistanceField`]):
//! each cell keeps a parent towards the goal set that it sees in a straight line along the
//! surface, so distances are any-angle, exact up to the cell size, and measured in 3D (a flight
//! of stairs counts its rise).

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
}

impl NavGridOptions {
    /// The smallest usable cell edge (m): below 1 cm the grid grows without bound.
    pub const MIN_CELL_SIZE: f32 = 0.01;
    /// The largest usable cell edge (m): coarser cells cannot tell a door from a wall.
    pub const MAX_CELL_SIZE: f32 = 1.0;
    /// The cell edge (m) unless one is given: 5 cm, fine enough for doorways at Habitat's
    /// 0.18 m agent radius (and Habitat's `NavMeshSettings.cell_size`).
    pub const DEFAULT_CELL_SIZE: f32 = 0.05;
}

impl Default for NavGridOptions {
    fn default() -> Self {
        Self {
            cell_size: Self::DEFAULT_CELL_SIZE,
        }
    }
}

/// Surfaces a column may hold; more (a stack of thin shelves) are left out below the first.
const MAX_SPANS_PER_COLUMN: usize = 32;

/// How far below a surface the next ray down a column starts (m).
const RAY_GAP: f32 = 0.01;

/// How far below the scene's top (m) an open-sky surface counts as a roof.
pub const ROOF_BAND: f32 = 0.5;

/// Navigable spans of every storey.
#[derive(Debug, Clone)]
pub struct NavGrid {
    pub origin_x: f32,
    pub origin_z: f32,
    pub cell_size: f32,
    /// Columns along x and z.
    pub nx: usize,
    pub nz: usize,
    /// The spans of column `k` are `column_start[k]..column_start[k + 1]`, top surface first.
    pub column_start: Vec<u32>,
    /// The column of each span as (ix, iz).
    pub span_xz: Vec<[u32; 2]>,
    /// Floor height per span.
    pub ground: Vec<f32>,
    /// Body fits on the span (and it is not a roof). After the build every span kept is free
    /// (the others served the ledge test); a grid made from other sources may hold blocked ones.
    pub free: Vec<bool>,
    /// Connected component id per free span (u32::MAX for blocked spans).
    pub component: Vec<u32>,
    /// Per free span, the free span of each neighbouring column (in [`NEIGHBOURS`] order)
    /// within a step of its floor; u32::MAX where there is none.
    links: Vec<[u32; 8]>,
    /// What speeds up the lines of sight of every goal's distance field, made once.
    sight: std::sync::OnceLock<Sight>,
    pub max_step: f32,
}

const NEIGHBOURS: [(i32, i32); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

/// One column's surfaces, top first: (floor height, body fits, a roof).
pub(crate) type ColumnSpans = Vec<(f32, bool, bool)>;

/// The vertical range a column is scanned over, and where roofs begin.
#[derive(Clone, Copy)]
struct Scan {
    top: f32,
    bottom: f32,
    /// An open-sky surface at or above this height is a roof: not tested, not free.
    roof_from: f32,
}

/// The surfaces of the column at (x, z), top first.
fn column_spans(world: &CollisionWorld, e: &Embodiment, x: f32, z: f32, scan: Scan) -> ColumnSpans {
    let mut out = Vec::new();
    let mut from = scan.top;
    let mut above: Option<f32> = None;
    while out.len() < MAX_SPANS_PER_COLUMN && from > scan.bottom {
        let Some(y) = world.ground_below(x, z, from, from - scan.bottom) else {
            break;
        };
        let roof = above.is_none() && y >= scan.roof_from;
        let headroom = above.map_or(f32::INFINITY, |a| a - y);
        let fits = !roof && headroom >= e.height && world.body_is_clear(&Point3::new(x, y, z), e);
        out.push((y, fits, roof));
        above = Some(y);
        from = y - RAY_GAP;
    }
    out
}

impl NavGrid {
    /// Builds the grid over the extent of `bounds` (every storey in it), using both cores.
    pub fn build(
        world: &CollisionWorld,
        bounds: &Aabb,
        e: &Embodiment,
        options: &NavGridOptions,
    ) -> NavGrid {
        let (cs, (origin_x, origin_z), (nx, nz)) = lattice(bounds, options);
        let scan = Scan {
            top: bounds.max.y + 0.05,
            bottom: bounds.min.y - 0.05,
            roof_from: bounds.max.y - ROOF_BAND,
        };
        let columns = scan_columns(nx, nz, |ix, iz| {
            let x = origin_x + (ix as f32 + 0.5) * cs;
            let z = origin_z + (iz as f32 + 0.5) * cs;
            column_spans(world, e, x, z, scan)
        });
        let (mut grid, roof) = NavGrid::from_columns(
            (origin_x, origin_z),
            cs,
            (nx, nz),
            e.max_step_height,
            &columns,
        );
        if !grid.free.iter().any(|&f| f) {
            // nothing but roofs: the scene is one open floor (a plane, a courtyard)
            grid.test_roofs(world, e, &roof);
        }
        grid.erode_ledges(e.radius);
        grid.keep_free();
        grid.finish();
        grid
    }

    /// Keeps the free spans only (in order): what is not free (under furniture, a slab's
    /// underside, a roof, beside a ledge) has served the ledge test and is no cell.
    fn keep_free(&mut self) {
        let mut start = Vec::with_capacity(self.column_start.len());
        let (mut xz, mut ground) = (Vec::new(), Vec::new());
        for k in 0..self.nx * self.nz {
            start.push(ground.len() as u32);
            for s in self.spans(k).filter(|&s| self.free[s]) {
                xz.push(self.span_xz[s]);
                ground.push(self.ground[s]);
            }
        }
        start.push(ground.len() as u32);
        self.free = vec![true; ground.len()];
        self.column_start = start;
        self.span_xz = xz;
        self.ground = ground;
    }

    /// The grid of `columns` (row-major, `nx` by `nz`, each top first), before its ledges,
    /// links and components; and which spans are roofs.
    pub(crate) fn from_columns(
        origin: (f32, f32),
        cell_size: f32,
        (nx, nz): (usize, usize),
        max_step: f32,
        columns: &[ColumnSpans],
    ) -> (NavGrid, Vec<bool>) {
        let mut grid = NavGrid {
            origin_x: origin.0,
            origin_z: origin.1,
            cell_size,
            nx,
            nz,
            column_start: Vec::with_capacity(nx * nz + 1),
            span_xz: Vec::new(),
            ground: Vec::new(),
            free: Vec::new(),
            component: Vec::new(),
            links: Vec::new(),
            sight: std::sync::OnceLock::new(),
            max_step,
        };
        let mut roof = Vec::new();
        for (k, spans) in columns.iter().enumerate() {
            grid.column_start.push(grid.ground.len() as u32);
            for &(y, fits, is_roof) in spans {
                grid.span_xz.push([(k % nx) as u32, (k / nx) as u32]);
                grid.ground.push(y);
                grid.free.push(fits);
                roof.push(is_roof);
            }
        }
        grid.column_start.push(grid.ground.len() as u32);
        (grid, roof)
    }

    /// Tests the body on the `roof` spans after all (a scene that is one open floor).
    fn test_roofs(&mut self, world: &CollisionWorld, e: &Embodiment, roof: &[bool]) {
        for s in (0..self.ground.len()).filter(|&s| roof[s]) {
            self.free[s] = world.body_is_clear(&self.cell_center(s), e);
        }
    }

    /// The links between free spans and the components, once `free` is final.
    pub(crate) fn finish(&mut self) {
        self.links = (0..self.ground.len())
            .map(|s| {
                let mut l = [u32::MAX; 8];
                if self.free[s] {
                    for (d, &(dx, dz)) in NEIGHBOURS.iter().enumerate() {
                        if let Some(n) = self
                            .column_at(s, dx, dz)
                            .and_then(|k| self.free_near(k, self.ground[s]))
                        {
                            l[d] = n as u32;
                        }
                    }
                }
                l
            })
            .collect();
        self.component = vec![u32::MAX; self.ground.len()];
        self.label_components();
        self.sight = std::sync::OnceLock::new();
    }

    /// Recast's ledge filter: a free span is a ledge when beside it (one of the four
    /// neighbouring columns) the floor drops by more than a step, or ends; the agent's whole
    /// footprint must stand on the surface, so free spans within `radius` of a ledge (on the
    /// same surface) are left out. A wall beside a span is no ledge: the body test keeps the
    /// radius from it already.
    fn erode_ledges(&mut self, radius: f32) {
        let ledge: Vec<usize> = (0..self.ground.len())
            .filter(|&s| self.free[s] && self.is_ledge(s))
            .collect();
        let r = (radius / self.cell_size).floor() as i32;
        let r2 = (radius / self.cell_size).powi(2);
        let mut out = Vec::new();
        for &s in &ledge {
            for dz in -r..=r {
                for dx in -r..=r {
                    if (dx * dx + dz * dz) as f32 > r2 {
                        continue;
                    }
                    let Some(k) = self.column_at(s, dx, dz) else {
                        continue;
                    };
                    out.extend(self.spans(k).filter(|&m| {
                        self.free[m] && (self.ground[m] - self.ground[s]).abs() <= self.max_step
                    }));
                }
            }
        }
        for s in out {
            self.free[s] = false;
        }
    }

    /// Whether the floor beside span `s` drops by more than a step (or ends) in one of the four
    /// directions.
    fn is_ledge(&self, s: usize) -> bool {
        let y = self.ground[s];
        [(1, 0), (-1, 0), (0, 1), (0, -1)].iter().any(|&(dx, dz)| {
            let Some(k) = self.column_at(s, dx, dz) else {
                return true;
            };
            // the neighbour's floor under the span's height plus a step (top first)
            match self.spans(k).find(|&m| self.ground[m] <= y + self.max_step) {
                Some(m) => self.ground[m] < y - self.max_step,
                None => true,
            }
        })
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
                for d in 0..8 {
                    if let Some(n) = self.step(c, d) {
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

    /// The spans of column `k`.
    pub fn spans(&self, k: usize) -> std::ops::Range<usize> {
        self.column_start[k] as usize..self.column_start[k + 1] as usize
    }

    /// The column of span `c` as (ix, iz).
    pub fn column_xz(&self, c: usize) -> (usize, usize) {
        let [ix, iz] = self.span_xz[c];
        (ix as usize, iz as usize)
    }

    /// The column at (ix + dx, iz + dz) of span `c`'s, if on the grid.
    fn column_at(&self, c: usize, dx: i32, dz: i32) -> Option<usize> {
        let (ix, iz) = self.column_xz(c);
        let (jx, jz) = (ix as i32 + dx, iz as i32 + dz);
        (jx >= 0 && jz >= 0 && (jx as usize) < self.nx && (jz as usize) < self.nz)
            .then(|| jz as usize * self.nx + jx as usize)
    }

    /// The free span of column `k` nearest `y`, within a step of it.
    fn free_near(&self, k: usize, y: f32) -> Option<usize> {
        self.spans(k)
            .filter(|&s| self.free[s] && (self.ground[s] - y).abs() <= self.max_step)
            .min_by(|&a, &b| {
                (self.ground[a] - y)
                    .abs()
                    .total_cmp(&(self.ground[b] - y).abs())
            })
    }

    /// The neighbour of cell `c` in direction `d` (of [`NEIGHBOURS`]) if the agent can move
    /// there directly: a free span of that column within a step of `c`'s floor (a diagonal move
    /// also needs the two columns it cuts through).
    fn step(&self, c: usize, d: usize) -> Option<usize> {
        let l = &self.links[c];
        let n = l[d];
        if n == u32::MAX {
            return None;
        }
        if d >= 4 {
            let (dx, dz) = NEIGHBOURS[d];
            let along_x = if dx > 0 { 0 } else { 1 };
            let along_z = if dz > 0 { 2 } else { 3 };
            if l[along_x] == u32::MAX || l[along_z] == u32::MAX {
                return None;
            }
        }
        Some(n as usize)
    }

    /// The cell `p` stands on: in `p`'s column, the free span whose floor is within a step (and
    /// 5 cm) of `p`'s height, the highest if two are. None off the grid or where no free floor
    /// is there (a wall, furniture, a ledge).
    pub fn cell_of(&self, p: &Point3<f32>) -> Option<usize> {
        let k = self.column_of(p.x, p.z)?;
        let tolerance = self.max_step + 0.05;
        // spans run top first
        self.spans(k)
            .find(|&s| self.free[s] && (self.ground[s] - p.y).abs() <= tolerance)
    }

    /// The column under (x, z), if on the grid.
    pub fn column_of(&self, x: f32, z: f32) -> Option<usize> {
        let fx = (x - self.origin_x) / self.cell_size;
        let fz = (z - self.origin_z) / self.cell_size;
        if !(fx >= 0.0 && fz >= 0.0) {
            return None;
        }
        let (ix, iz) = (fx as usize, fz as usize);
        (ix < self.nx && iz < self.nz).then(|| iz * self.nx + ix)
    }

    pub fn cell_center(&self, c: usize) -> Point3<f32> {
        let (ix, iz) = self.column_xz(c);
        Point3::new(
            self.origin_x + (ix as f32 + 0.5) * self.cell_size,
            self.ground[c],
            self.origin_z + (iz as f32 + 0.5) * self.cell_size,
        )
    }

    /// The navigable cell nearest to `p` within `radius` (m), horizontally, on `p`'s floor
    /// (within a step and 5 cm of its height), preferring `p`'s own column.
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
                let k = iz as usize * self.nx + ix as usize;
                for c in self.spans(k) {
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

    /// The free span a map shows at column `k`: the one nearest `y` (a storey's floor height).
    pub fn shown_span(&self, k: usize, y: f32) -> Option<usize> {
        self.spans(k).filter(|&s| self.free[s]).min_by(|&a, &b| {
            (self.ground[a] - y)
                .abs()
                .total_cmp(&(self.ground[b] - y).abs())
        })
    }

    /// 3D distance (m) between two cells' centres.
    fn distance(&self, a: usize, b: usize) -> f32 {
        let (ax, az) = self.column_xz(a);
        let (bx, bz) = self.column_xz(b);
        let h = ((ax as f32 - bx as f32).powi(2) + (az as f32 - bz as f32).powi(2)).sqrt()
            * self.cell_size;
        let v = self.ground[a] - self.ground[b];
        if v == 0.0 {
            h
        } else {
            (h * h + v * v).sqrt()
        }
    }
}

/// A storey of the navigable surface: free floor at about one height.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Level {
    /// The median floor height of its spans (m).
    pub floor_y: f32,
    /// Its free floor (m²).
    pub area_m2: f32,
    /// The components its floor belongs to, largest first (a component on two levels joins
    /// them: stairs or a ramp).
    pub components: Vec<u32>,
}

/// Free floor of at least this much (m²) at one height is a storey, not a table top.
pub const MIN_LEVEL_AREA: f32 = 4.0;

impl NavGrid {
    /// The storeys, lowest first: the free spans in 5 cm height bins; a bin holding at least
    /// [`MIN_LEVEL_AREA`] and 1 m or more above the last storey's bin starts a storey, made of
    /// the spans within 0.2 m of it. The spans of a staircase or a ramp lie between storeys and
    /// belong to none.
    pub fn levels(&self) -> Vec<Level> {
        let cell_area = self.cell_size * self.cell_size;
        // heights in 5 cm bins
        let mut bins: std::collections::BTreeMap<i32, Vec<usize>> = Default::default();
        for s in (0..self.ground.len()).filter(|&s| self.free[s]) {
            bins.entry((self.ground[s] / 0.05).round() as i32)
                .or_default()
                .push(s);
        }
        // a storey is a bin holding MIN_LEVEL_AREA with the bins within 0.2 m of it
        let mut levels: Vec<Level> = Vec::new();
        let mut last_y = f32::NEG_INFINITY;
        for (&bin, spans) in &bins {
            let y = bin as f32 * 0.05;
            if (spans.len() as f32) * cell_area < MIN_LEVEL_AREA || y - last_y < 1.0 {
                continue;
            }
            let members: Vec<usize> = bins
                .range(bin - 4..=bin + 4)
                .flat_map(|(_, v)| v.iter().copied())
                .collect();
            let mut heights: Vec<f32> = members.iter().map(|&s| self.ground[s]).collect();
            heights.sort_by(f32::total_cmp);
            let mut counts: std::collections::HashMap<u32, usize> = Default::default();
            for &s in &members {
                *counts.entry(self.component[s]).or_default() += 1;
            }
            let mut components: Vec<(u32, usize)> = counts.into_iter().collect();
            components.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
            levels.push(Level {
                floor_y: heights[heights.len() / 2],
                area_m2: members.len() as f32 * cell_area,
                components: components.into_iter().map(|(c, _)| c).collect(),
            });
            last_y = y;
        }
        levels
    }
}

/// The columns over the extent of `bounds`: the cell edge, the origin (x, z) and the columns
/// along x and z (at least one each).
pub(crate) fn lattice(
    bounds: &Aabb,
    options: &NavGridOptions,
) -> (f32, (f32, f32), (usize, usize)) {
    let cs = options.cell_size.max(NavGridOptions::MIN_CELL_SIZE);
    let nx = (((bounds.max.x - bounds.min.x) / cs).ceil() as usize).max(1);
    let nz = (((bounds.max.z - bounds.min.z) / cs).ceil() as usize).max(1);
    (cs, (bounds.min.x, bounds.min.z), (nx, nz))
}

/// `scan(ix, iz)` for every column, rows split over the cores.
fn scan_columns(
    nx: usize,
    nz: usize,
    scan: impl Fn(usize, usize) -> ColumnSpans + Sync,
) -> Vec<ColumnSpans> {
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .min(8);
    let rows_per = nz.div_ceil(threads).max(1);
    let mut out: Vec<ColumnSpans> = vec![Vec::new(); nx * nz];
    std::thread::scope(|s| {
        for (chunk, cols) in out.chunks_mut(rows_per * nx).enumerate() {
            let scan = &scan;
            s.spawn(move || {
                for (k, col) in cols.iter_mut().enumerate() {
                    let idx = chunk * rows_per * nx + k;
                    *col = scan(idx % nx, idx / nx);
                }
            });
        }
    });
    out
}

impl NavGrid {
    /// Whether the straight segment between two cell centres stays on free cells of one
    /// surface: at every sample the columns the body sweeps have a free span within a step of
    /// the floor before it, and the segment ends on `b` (not on another storey's span of `b`'s
    /// column).
    pub fn line_of_sight(&self, a: usize, b: usize) -> bool {
        self.sight_with(a, b, None)
    }

    /// [`Self::free_near`] of column (cx, cz) at free span `prev`'s floor, through `prev`'s links
    /// when that column is `prev`'s or a neighbouring one (always, along a line of sight's
    /// samples).
    fn beside(&self, prev: usize, cx: usize, cz: usize) -> Option<usize> {
        let [px, pz] = self.span_xz[prev];
        let dx = cx as i64 - px as i64;
        let dz = cz as i64 - pz as i64;
        let d = match (dx, dz) {
            (0, 0) => return Some(prev),
            (1, 0) => 0,
            (-1, 0) => 1,
            (0, 1) => 2,
            (0, -1) => 3,
            (1, 1) => 4,
            (1, -1) => 5,
            (-1, 1) => 6,
            (-1, -1) => 7,
            _ => return self.free_near(cz * self.nx + cx, self.ground[prev]),
        };
        match self.links[prev][d] {
            u32::MAX => None,
            n => Some(n as usize),
        }
    }

    /// The free span of column `k`, when it is the column's only one.
    fn only_free(&self, k: usize) -> Option<usize> {
        let mut it = self.spans(k).filter(|&s| self.free[s]);
        let first = it.next()?;
        it.next().is_none().then_some(first)
    }

    /// Per cell, its "core clearance" (see [`Sight`]).
    fn sight(&self) -> &Sight {
        self.sight.get_or_init(|| self.core_clearance())
    }

    fn core_clearance(&self) -> Sight {
        let (nx, nz) = (self.nx, self.nz);
        let n = self.ground.len();
        let mut clearance = vec![0u16; n];
        // core: the 3 x 3 columns around it hold one free span each (one storey there), within
        // a step of each other
        for (k, s) in (0..nx * nz).filter_map(|k| Some((k, self.only_free(k)?))) {
            let (ix, iz) = (k % nx, k / nx);
            if ix == 0 || iz == 0 || ix + 1 >= nx || iz + 1 >= nz {
                continue;
            }
            let (mut lo, mut hi, mut ok) = (f32::INFINITY, f32::NEG_INFINITY, true);
            'block: for dz in 0..3 {
                for dx in 0..3 {
                    match self.only_free((iz + dz - 1) * nx + ix + dx - 1) {
                        Some(m) => {
                            lo = lo.min(self.ground[m]);
                            hi = hi.max(self.ground[m]);
                        }
                        None => {
                            ok = false;
                            break 'block;
                        }
                    }
                }
            }
            if ok && hi - lo <= self.max_step {
                clearance[s] = u16::MAX;
            }
        }
        // Chebyshev distance to the nearest non-core cell: a two-pass chamfer over the 8
        // neighbours (exact for this metric: core cells sit in one-storey columns, so around
        // them the surface is a plain grid); a missing neighbour counts as a non-core one
        let pass = |clearance: &mut Vec<u16>, s: usize, dirs: &[usize]| {
            for &d in dirs {
                let (dx, dz) = NEIGHBOURS[d];
                if self.column_at(s, dx, dz).is_none() {
                    continue;
                }
                let v = match self.links[s][d] {
                    u32::MAX => 1,
                    m => clearance[m as usize].saturating_add(1),
                };
                clearance[s] = clearance[s].min(v);
            }
        };
        // NEIGHBOURS' order: (1,0) (-1,0) (0,1) (0,-1) (1,1) (1,-1) (-1,1) (-1,-1)
        for s in 0..n {
            if clearance[s] > 0 {
                pass(&mut clearance, s, &[7, 3, 5, 1]);
            }
        }
        for s in (0..n).rev() {
            if clearance[s] > 0 {
                pass(&mut clearance, s, &[4, 2, 6, 0]);
            }
        }
        Sight { clearance }
    }

    /// [`Self::line_of_sight`], skipping the samples that [`Sight`] proves pass: the same
    /// answer, without walking the open stretches of the segment.
    fn sight_with(&self, a: usize, b: usize, sight: Option<&Sight>) -> bool {
        let centre_xz = |c: usize| {
            let (ix, iz) = self.column_xz(c);
            (ix as f32 + 0.5, iz as f32 + 0.5)
        };
        let ((ax, az), (bx, bz)) = (centre_xz(a), centre_xz(b));
        let len = ((bx - ax).powi(2) + (bz - az).powi(2)).sqrt();
        let n = (len * 3.0).ceil().max(1.0) as usize;
        let sample = |i: usize| {
            let t = i as f32 / n as f32;
            (ax + (bx - ax) * t, az + (bz - az) * t)
        };
        // every sample and its four points lie at 0.25 or more on both axes (cell centres are at
        // 0.5 and more), so truncation is the floor there (and no libm call)
        let column = |(x, z): (f32, f32)| (x as usize, z as usize);
        // Sample i lies (1 - t) L cells (Chebyshev) from b's centre, so its cell is at most
        // (1 - t) L + 0.5 cells from b's cell, and core when that is below b's clearance; the
        // same from a. Skip those samples, with a cell of margin for rounding.
        let (mut first, mut last) = (1, n);
        if let Some(sight) = sight {
            let l = (bx - ax).abs().max((bz - az).abs());
            if l > 0.0 {
                let free_run = |c: usize| (sight.clearance[c] as f32 - 2.0).max(0.0) / l;
                first = first.max((free_run(a) * n as f32).floor() as usize);
                last = last.min(n - ((free_run(b) * n as f32).floor() as usize).min(n));
            }
        }
        if first > last {
            // the whole segment lies in a's and b's core stretches: one surface
            return true;
        }
        let mut prev = a;
        if first > 1 {
            // a core stretch: the columns there hold one free span each
            let (cx, cz) = column(sample(first - 1));
            match self.free_near(cz * self.nx + cx, self.ground[a]) {
                Some(s) => prev = s,
                None => return false,
            }
        }
        for i in first..=last {
            let (x, z) = sample(i);
            let (cx, cz) = column((x, z));
            let centre = self.beside(prev, cx, cz);
            if let (Some(c), Some(s)) = (centre, sight) {
                if s.clearance[c] > 0 {
                    prev = c;
                    continue;
                }
            }
            // the four columns around the sample point need a free span within a step (the
            // body sweeps them); the centre's is among them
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
                if self.beside(prev, cx, cz).is_none() {
                    return false;
                }
            }
            match centre {
                Some(c) => prev = c,
                None => return false,
            }
        }
        // the walk ends on b's storey, unless b's own core stretch was skipped
        last < n || prev == b
    }
}

/// What makes [`NavGrid::line_of_sight`] cheap for [`DistanceField::new`]. A "core" cell has
/// the 3 x 3 columns around it holding one free span each, within a step of each other in
/// height: a sample of the line whose own cell is core passes, because the four cells around
/// the sample and the previous sample's cell all lie in that block. `clearance` is each cell's
/// Chebyshev distance (cells) to the nearest cell that is not core (0 for those), so every cell
/// nearer than that is core.
#[derive(Debug, Clone)]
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

/// Geodesic distance (m) from every navigable cell to a goal set, along the surface in 3D.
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
        let goals: Vec<(usize, f32)> = goal_cells.iter().map(|&c| (c, 0.0)).collect();
        Self::build(grid, &goals, Some(grid.sight()))
    }

    /// The field to goal points that are not cell centres: each goal cell with the distance (m)
    /// from its centre to the goal point it stands for, where the field starts (so that a
    /// dataset's view point snapped to a cell is still measured to, not moved).
    pub fn to_points(grid: &NavGrid, goals: &[(usize, f32)]) -> DistanceField {
        Self::build(grid, goals, Some(grid.sight()))
    }

    /// The field, with line-of-sight checks sped up by `sight` (the same answers) or not.
    fn build(grid: &NavGrid, goal_cells: &[(usize, f32)], sight: Option<&Sight>) -> DistanceField {
        let n = grid.free.len();
        let mut g = vec![f32::INFINITY; n];
        let mut parent = vec![u32::MAX; n];
        let mut goals = vec![false; n];
        let mut closed = vec![false; n];
        let mut heap = BinaryHeap::new();
        for &(c, offset) in goal_cells {
            if grid.free[c] && offset < g[c] {
                g[c] = offset;
                parent[c] = c as u32;
                goals[c] = true;
                heap.push(Entry(offset, c));
            }
        }
        while let Some(Entry(d, s)) = heap.pop() {
            if closed[s] || d > g[s] + 1e-6 {
                continue;
            }
            // lazy check: if the parent is not visible, take the best closed neighbour instead
            let p = parent[s] as usize;
            if p != s && !grid.sight_with(p, s, sight) {
                let mut best = (f32::INFINITY, s);
                for d in 0..8 {
                    if let Some(m) = grid.step(s, d) {
                        if closed[m] {
                            let v = g[m] + grid.distance(m, s);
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
            for d in 0..8 {
                if let Some(m) = grid.step(s, d) {
                    if closed[m] {
                        continue;
                    }
                    let v = g[ps] + grid.distance(ps, m);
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

    /// Column `k`'s spans as (floor, free, roof), top first.
    type Columns = Vec<ColumnSpans>;

    fn grid_of(nx: usize, nz: usize, columns: &Columns) -> NavGrid {
        let (mut grid, _) = NavGrid::from_columns((0.0, 0.0), 0.05, (nx, nz), 0.2, columns);
        grid.finish();
        grid
    }

    /// Random walls over every column.
    fn walls(rng: &mut impl Rng, nx: usize, nz: usize, n: usize) -> Vec<bool> {
        let mut blocked = vec![false; nx * nz];
        for _ in 0..n {
            let (x0, z0) = (rng.random_range(0..nx), rng.random_range(0..nz));
            let (w, h) = (rng.random_range(1..12), rng.random_range(1..4));
            let (w, h) = if rng.random_bool(0.5) { (w, h) } else { (h, w) };
            for z in z0..(z0 + h).min(nz) {
                for x in x0..(x0 + w).min(nx) {
                    blocked[z * nx + x] = true;
                }
            }
        }
        blocked
    }

    /// One storey with walls, pillars and a raised platform reached by no ramp.
    fn cluttered_grid(seed: u64) -> NavGrid {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (nx, nz) = (90, 70);
        let blocked = walls(&mut rng, nx, nz, 25);
        let columns = (0..nx * nz)
            .map(|k| {
                let (x, z) = (k % nx, k / nx);
                let y = if (40..60).contains(&z) && (10..30).contains(&x) {
                    if (x + z) % 7 == 0 {
                        0.1
                    } else {
                        0.5
                    }
                } else {
                    0.0
                };
                vec![(y, !blocked[k], false)]
            })
            .collect();
        grid_of(nx, nz, &columns)
    }

    /// Two storeys: a ground floor everywhere, an upper floor 1.2 m up over the columns
    /// x >= 40 (its slab's underside under it, not free), joined by a ramp along z in 0..8
    /// (x from 20 to 40 rising 6 cm a column); walls on both floors.
    fn two_storey_grid(seed: u64) -> NavGrid {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (nx, nz) = (90, 70);
        let down = walls(&mut rng, nx, nz, 20);
        let up = walls(&mut rng, nx, nz, 20);
        let columns = (0..nx * nz)
            .map(|k| {
                let (x, z) = (k % nx, k / nx);
                let ramp = z < 8 && (20..40).contains(&x);
                if ramp {
                    vec![((x - 19) as f32 * 0.06, true, false)]
                } else if x >= 40 {
                    vec![
                        (1.2, !up[k] || z < 8, false),
                        (1.1, false, false),
                        (0.0, !down[k] && z >= 8, false),
                    ]
                } else {
                    vec![(0.0, !down[k] || z < 8, false)]
                }
            })
            .collect();
        grid_of(nx, nz, &columns)
    }

    fn grids() -> Vec<NavGrid> {
        (0..4)
            .map(cluttered_grid)
            .chain((0..4).map(two_storey_grid))
            .collect()
    }

    #[test]
    fn the_fast_line_of_sight_answers_as_the_plain_one() {
        for (i, grid) in grids().into_iter().enumerate() {
            let sight = grid.sight();
            let free: Vec<usize> = (0..grid.free.len()).filter(|&c| grid.free[c]).collect();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(100 + i as u64);
            let (mut seen, mut blocked) = (0, 0);
            for _ in 0..20_000 {
                let a = free[rng.random_range(0..free.len())];
                let b = free[rng.random_range(0..free.len())];
                let plain = grid.line_of_sight(a, b);
                assert_eq!(grid.sight_with(a, b, Some(sight)), plain, "{a} -> {b}");
                if plain {
                    seen += 1;
                } else {
                    blocked += 1;
                }
            }
            // both answers are common on these grids, so the comparison means something
            assert!(
                seen > 1000 && blocked > 1000,
                "grid {i}: {seen} seen, {blocked} blocked"
            );
        }
    }

    #[test]
    fn the_distance_field_is_the_same_with_the_fast_line_of_sight() {
        for grid in grids() {
            let goals: Vec<usize> = (0..grid.free.len())
                .filter(|&c| {
                    let (ix, iz) = grid.column_xz(c);
                    grid.free[c] && ix > 80 && iz > 60
                })
                .collect();
            assert!(!goals.is_empty());
            let fast = DistanceField::new(&grid, &goals);
            let with_zero: Vec<(usize, f32)> = goals.iter().map(|&c| (c, 0.0)).collect();
            let plain = DistanceField::build(&grid, &with_zero, None);
            assert_eq!(fast.distance, plain.distance);
            assert_eq!(fast.parent, plain.parent);
            let reachable = fast.distance.iter().filter(|d| d.is_finite()).count();
            assert!(reachable > grid.free.len() / 3, "{reachable} reachable");
        }
    }

    #[test]
    fn a_ramp_joins_the_storeys_and_a_slab_does_not() {
        let grid = two_storey_grid(7);
        let at = |ix: usize, iz: usize, y: f32| {
            grid.spans(iz * grid.nx + ix)
                .find(|&s| grid.free[s] && (grid.ground[s] - y).abs() < 0.05)
                .unwrap()
        };
        // upstairs and the room under it, one column apart in plan
        let (upper, under) = (at(60, 30, 1.2), at(39, 30, 0.0));
        assert_eq!(grid.component[upper], grid.component[at(30, 2, 0.66)]);
        let field = DistanceField::new(&grid, &[upper]);
        let d = field.at(under);
        // the way round: to the ramp's foot, up it, and back over the upper floor
        assert!(d.is_finite() && d > 1.5, "{d}");
        // straight up through the slab is no line of sight
        assert!(!grid.line_of_sight(under, upper));
        // a point under the upper floor is not on it: its column's free span is the ground's
        let below = at(60, 30, 0.0);
        assert_ne!(below, upper);
        assert_eq!(
            grid.cell_of(&Point3::new(60.5 * 0.05, 0.0, 30.5 * 0.05)),
            Some(below)
        );
        assert_eq!(
            grid.cell_of(&Point3::new(60.5 * 0.05, 1.2, 30.5 * 0.05)),
            Some(upper)
        );
    }

    #[test]
    fn distances_count_the_rise_of_a_ramp() {
        let grid = two_storey_grid(3);
        let top = grid
            .spans(2 * grid.nx + 39)
            .find(|&s| grid.free[s])
            .unwrap();
        let foot = grid
            .spans(2 * grid.nx + 20)
            .find(|&s| grid.free[s])
            .unwrap();
        let d = DistanceField::new(&grid, &[top]).at(foot);
        let run = 19.0 * 0.05;
        let rise = grid.ground[top] - grid.ground[foot];
        assert!(
            (d - (run * run + rise * rise).sqrt()).abs() < 1e-4,
            "{d} vs run {run} rise {rise}"
        );
    }
}
