//! View points: the navigable places from which a goal object is in view — the goal region of
//! ObjectNav as Habitat defines it (its datasets ship them per goal object; success, SPL's
//! shortest path and the distance to goal all measure to them).
//!
//! A cell of the navigable grid is a view point of an object when
//! 1. it lies within [`VIEW_POINT_RADIUS`] (1.0 m, Habitat's) of the object's box, horizontally;
//! 2. it is on the object's storey: the object's top is above the cell's floor and its bottom
//!    below the first surface over the cell's camera (the ceiling there), so a bed upstairs is
//!    no goal for the room under it;
//! 3. the object is in line of sight from the camera (the embodiment's camera height above the
//!    cell): a ray from the camera to one of a few sample points of the object's box first meets
//!    the object's own triangles (the scene's instance ids), or, for an object known only by its
//!    box, a point inside the box, or nothing before the sample point.
//!
//! Ray casts rather than the renderer's instance pass: they need no GPU and no choice of
//! heading, cost microseconds per cell on the collision mesh the simulator has anyway, and are
//! exact at the cell's centre where an image would be limited by its resolution. Habitat's own
//! generator additionally requires a minimum share of the object in a rendered frame; line of
//! sight from any heading is the criterion an agent that may turn can satisfy.

use crate::collision::CollisionWorld;
use crate::navgrid::NavGrid;
use crate::scene::Aabb;
use crate::Embodiment;
use nalgebra::{Point3, Vector3};

/// Habitat's view-point radius (m): view points lie within this distance of the object.
pub const VIEW_POINT_RADIUS: f32 = 1.0;

/// How far outside its box a ray may meet a box-only object's surface (m), and how close to a
/// sample point a ray may stop short of it and still count as reaching it.
const BOX_SLACK: f32 = 0.02;

/// A goal object: its box, and the instance id of its triangles when the scene has them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalObject {
    pub bounds: Aabb,
    /// The scene instance whose triangles are the object (None: known only by its box).
    pub instance: Option<u32>,
}

/// The navigable cells from which `object` is in view (see the module doc), in cell order.
pub fn view_point_cells(
    grid: &NavGrid,
    world: &CollisionWorld,
    embodiment: &Embodiment,
    object: &GoalObject,
    radius: f32,
) -> Vec<usize> {
    let b = &object.bounds;
    let finite = b
        .min
        .coords
        .iter()
        .chain(b.max.coords.iter())
        .all(|c| c.is_finite());
    if !finite || b.is_empty() || !(radius.is_finite() && radius >= 0.0) {
        return Vec::new();
    }
    let samples = sample_points(b);
    // the cells of the box's footprint grown by the radius (clamped to the grid)
    let lo = |v: f32, origin: f32| (((v - radius - origin) / grid.cell_size).floor()).max(0.0);
    let (x0, z0) = (lo(b.min.x, grid.origin_x), lo(b.min.z, grid.origin_z));
    let x1 = ((b.max.x + radius - grid.origin_x) / grid.cell_size).ceil();
    let z1 = ((b.max.z + radius - grid.origin_z) / grid.cell_size).ceil();
    let x1 = x1.min(grid.nx as f32 - 1.0);
    let z1 = z1.min(grid.nz as f32 - 1.0);
    if x1 < x0 || z1 < z0 {
        return Vec::new();
    }
    let mut out = Vec::new();
    let cells = (z0 as usize..=z1 as usize)
        .flat_map(|iz| (x0 as usize..=x1 as usize).map(move |ix| iz * grid.nx + ix))
        .flat_map(|k| grid.spans(k));
    for c in cells {
        if !grid.free[c] {
            continue;
        }
        let p = grid.cell_center(c);
        if b.horizontal_distance(&p) > radius {
            continue;
        }
        let eye = Point3::new(p.x, p.y + embodiment.camera_height, p.z);
        if on_same_storey(world, b, &p, &eye) && in_view(world, object, &samples, &eye) {
            out.push(c);
        }
    }
    out
}

/// The object's top is above the floor at `foot` and its bottom below the ceiling over `eye`.
fn on_same_storey(world: &CollisionWorld, b: &Aabb, foot: &Point3<f32>, eye: &Point3<f32>) -> bool {
    if b.max.y <= foot.y + BOX_SLACK {
        return false; // on a storey below (or sunk into this floor)
    }
    match world.surface_above(eye.x, eye.z, eye.y, 1e3) {
        Some(ceiling) => b.min.y < ceiling,
        None => true,
    }
}

/// Whether a ray from `eye` reaches one of `samples` on the object first.
fn in_view(
    world: &CollisionWorld,
    o: &GoalObject,
    samples: &[Point3<f32>],
    eye: &Point3<f32>,
) -> bool {
    let grown = Aabb::new(
        o.bounds.min - Vector3::repeat(BOX_SLACK),
        o.bounds.max + Vector3::repeat(BOX_SLACK),
    );
    samples.iter().any(|s| {
        let to = s - eye;
        let dist = to.norm();
        if dist < 1e-4 {
            return true; // the camera is at the sample point: inside the object's box
        }
        match world.ray_hit(*eye, to, dist) {
            None => true,
            Some(hit) if hit.distance >= dist - BOX_SLACK => true,
            Some(hit) => match o.instance {
                Some(id) if hit.instance == id => true,
                // a box-only object: what the ray meets inside its box is the object
                None => grown.distance(&(eye + to * (hit.distance / dist))) == 0.0,
                Some(_) => false,
            },
        }
    })
}

/// Points of the box a camera may see the object by: its centre, the centre of its top, and
/// the eight corners pulled a fifth of the way in (a thin object's corners stay inside it).
fn sample_points(b: &Aabb) -> Vec<Point3<f32>> {
    let c = b.center();
    let mut out = vec![c, Point3::new(c.x, b.max.y - 0.2 * (b.max.y - c.y), c.z)];
    for i in 0..8 {
        let corner = Point3::new(
            if i & 1 == 0 { b.min.x } else { b.max.x },
            if i & 2 == 0 { b.min.y } else { b.max.y },
            if i & 4 == 0 { b.min.z } else { b.max.z },
        );
        out.push(corner + (c - corner) * 0.2);
    }
    out
}
