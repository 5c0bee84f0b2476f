//! A second storey: the ground floor's rooms again one storey up, joined by a straight flight of
//! stairs against a wall of one room (solid steps, a hole over them in the ground floor's
//! ceiling and in the upper floor), so that a goal can be upstairs.
//!
//! Measures: a storey is [`STOREY_H`] (the walls and a 0.1 m slab); the flight climbs it in
//! [`RISERS`] risers of 0.193 m (the body climbs 0.2 m) on treads of [`TREAD`] (longer than a
//! 0.25 m step, so that a step forward climbs one riser at most), with [`FOOT`] of floor before
//! it and a [`LANDING`] of upper floor after it, in the run's direction.

use super::builder::Builder;
use super::layout::{Door, RoomRect};
use super::parts::{srgb, Placed, Rect};
use super::{DOOR_W, WALL_H, WALL_T};
use crate::scene::{Aabb, Primitive};
use crate::SceneError;
use nalgebra::{Matrix4, Point3, Vector3};

/// Floor to floor (m): the walls and a 0.1 m slab.
pub const STOREY_H: f32 = WALL_H + 0.1;
/// Risers of the flight: 14 of 0.193 m.
pub const RISERS: usize = 14;
/// Tread depth (m).
pub const TREAD: f32 = 0.26;
/// Width of the flight (m).
pub const STAIR_W: f32 = 1.0;
/// Clear floor kept beside the flight (m), for the way on at its foot and its top.
const APPROACH: f32 = 0.8;
/// Floor before the first step (m): the flight is climbed head-on (from its side, the second
/// step is within the body's radius of the first).
pub const FOOT: f32 = 0.5;
/// Upper floor beyond the last step (m), before the wall: the landing the flight leads onto
/// head-on. Without it the way off the top is sideways past the open edge, which Recast's ledge
/// filter (and PanoNav's) leaves too narrow for the agent.
pub const LANDING: f32 = 0.5;
/// Layouts tried for a house of two storeys before giving up (a layout needs a room with a wall
/// long enough for the foot and the flight).
pub const LAYOUT_ATTEMPTS: u64 = 32;

/// Where the flight stands: its footprint, and which way it climbs.
#[derive(Debug, Clone, Copy)]
pub(super) struct Flight {
    /// The footprint (the hole above it has the same).
    pub rect: Rect,
    /// The flight climbs along +x (else along +z).
    pub along_x: bool,
    /// The room it stands in.
    pub room: usize,
}

impl Flight {
    /// The run of the flight (m): one tread per riser but the last (the upper floor is the
    /// last step).
    pub fn run() -> f32 {
        (RISERS - 1) as f32 * TREAD
    }

    /// Furniture keeps off the flight and the floor beside it (both storeys).
    pub fn keep_free(&self) -> Aabb {
        let r = &self.rect;
        Aabb::new(
            Point3::new(r.x0 - APPROACH, 0.0, r.z0 - APPROACH),
            Point3::new(r.x1 + APPROACH, 2.0, r.z1 + APPROACH),
        )
    }
}

/// The first place, largest room first, where a flight fits against a wall: its run along the
/// wall from one corner, and no doorway within the approach of it.
pub(super) fn site(rooms: &[RoomRect], doors: &[Door]) -> Result<Flight, SceneError> {
    let run = Flight::run();
    let inset = WALL_T / 2.0 + 0.02;
    let mut order: Vec<usize> = (0..rooms.len()).collect();
    let area = |r: &Rect| (r.x1 - r.x0) * (r.z1 - r.z0);
    order.sort_by(|&a, &b| area(&rooms[b].rect).total_cmp(&area(&rooms[a].rect)));
    for i in order {
        let r = rooms[i].rect;
        let candidates = candidate_sites(&r, run, inset);
        for (along_x, length, rect) in candidates {
            if length < FOOT + run + LANDING + 2.0 * inset {
                continue;
            }
            let near_door = doors.iter().any(|&(door_along_x, pos, fixed)| {
                let (cx, cz) = if door_along_x {
                    (pos + DOOR_W / 2.0, fixed)
                } else {
                    (fixed, pos + DOOR_W / 2.0)
                };
                let m = APPROACH + DOOR_W / 2.0;
                cx > rect.x0 - m && cx < rect.x1 + m && cz > rect.z0 - m && cz < rect.z1 + m
            });
            if !near_door {
                return Ok(Flight {
                    rect,
                    along_x,
                    room: i,
                });
            }
        }
    }
    Err(SceneError::Invalid {
        path: "generated house".into(),
        detail: format!(
            "no room of this layout has a wall {:.1} m long without a doorway by it for the \
             staircase; try another seed or more rooms",
            run + 0.2
        ),
    })
}

/// The four ways a flight may stand in room `r`: along x against the wall at z0 or z1, along z
/// against the wall at x0 or x1, its foot [`FOOT`] from the corner; with the room's length
/// along the flight.
fn candidate_sites(r: &Rect, run: f32, inset: f32) -> [(bool, f32, Rect); 4] {
    let (a, w) = (inset + FOOT, STAIR_W);
    let along_x = |z0: f32| Rect {
        x0: r.x0 + a,
        z0,
        x1: r.x0 + a + run,
        z1: z0 + w,
    };
    let along_z = |x0: f32| Rect {
        x0,
        z0: r.z0 + a,
        x1: x0 + w,
        z1: r.z0 + a + run,
    };
    let (x_len, z_len) = (r.x1 - r.x0, r.z1 - r.z0);
    [
        (true, x_len, along_x(r.z0 + inset)),
        (true, x_len, along_x(r.z1 - inset - w)),
        (false, z_len, along_z(r.x0 + inset)),
        (false, z_len, along_z(r.x1 - inset - w)),
    ]
}

/// The steps of `flight`: solid blocks, step `i` of `RISERS - 1` topped at (i + 1) risers.
pub(super) fn add_flight(b: &mut Builder, flight: &Flight) -> usize {
    let node = b.node("stairs");
    let mat = b.material("stairs", srgb(160, 120, 90));
    let riser = STOREY_H / RISERS as f32;
    let r = flight.rect;
    for i in 0..RISERS - 1 {
        let (a, c) = (i as f32 * TREAD, (i + 1) as f32 * TREAD);
        let top = (i + 1) as f32 * riser;
        let (min, max) = if flight.along_x {
            ([r.x0 + a, 0.0, r.z0], [r.x0 + c, top, r.z1])
        } else {
            ([r.x0, 0.0, r.z0 + a], [r.x1, top, r.z0 + c])
        };
        b.add_box(node, min, max, mat, &Matrix4::identity());
    }
    node
}

/// The ground floor's structure (`b`'s primitives up to `structure_end`: walls, floors,
/// ceilings) again one storey up, and the holes over the flight in the ground floor's ceiling
/// and in the upper floor.
pub(super) fn add_upper_structure(b: &mut Builder, structure_end: usize, flight: &Flight) {
    let up = Vector3::new(0.0, STOREY_H, 0.0);
    let copies: Vec<Primitive> = b.scene.primitives[..structure_end]
        .iter()
        .map(|p| {
            let mut q = p.clone();
            for v in &mut q.positions {
                *v += up;
            }
            q
        })
        .collect();
    b.scene.primitives.extend(copies);
    for y in [WALL_H, STOREY_H] {
        cut_holes(&mut b.scene.primitives, y, &flight.rect);
    }
}

/// Replaces every horizontal quad at height `y` that covers `hole` with the quads around it.
fn cut_holes(prims: &mut Vec<Primitive>, y: f32, hole: &Rect) {
    let mut out = Vec::with_capacity(prims.len() + 4);
    for p in prims.drain(..) {
        let b = p.bounds();
        let flat =
            p.positions.len() == 4 && (b.min.y - y).abs() < 1e-4 && (b.max.y - y).abs() < 1e-4;
        let covers = flat
            && b.min.x <= hole.x0 + 1e-4
            && b.max.x >= hole.x1 - 1e-4
            && b.min.z <= hole.z0 + 1e-4
            && b.max.z >= hole.z1 - 1e-4;
        if !covers {
            out.push(p);
            continue;
        }
        let up = p.normals.first().is_some_and(|n| n.y > 0.0);
        let (x0, z0, x1, z1) = (b.min.x, b.min.z, b.max.x, b.max.z);
        let frame = [
            Rect {
                x0,
                z0,
                x1,
                z1: hole.z0,
            },
            Rect {
                x0,
                z0: hole.z1,
                x1,
                z1,
            },
            Rect {
                x0,
                z0: hole.z0,
                x1: hole.x0,
                z1: hole.z1,
            },
            Rect {
                x0: hole.x1,
                z0: hole.z0,
                x1,
                z1: hole.z1,
            },
        ];
        for r in frame {
            if r.x1 - r.x0 > 1e-3 && r.z1 - r.z0 > 1e-3 {
                out.push(quad(&p, &r, y, up));
            }
        }
    }
    *prims = out;
}

/// A quad like `like` (material, node) over `r` at height `y`, facing up or down.
fn quad(like: &Primitive, r: &Rect, y: f32, up: bool) -> Primitive {
    let n = if up { Vector3::y() } else { -Vector3::y() };
    Primitive {
        positions: vec![
            Point3::new(r.x0, y, r.z0),
            Point3::new(r.x0, y, r.z1),
            Point3::new(r.x1, y, r.z1),
            Point3::new(r.x1, y, r.z0),
        ],
        normals: vec![n; 4],
        uvs: None,
        colors: None,
        indices: if up {
            vec![0, 1, 2, 0, 2, 3]
        } else {
            vec![0, 2, 1, 0, 3, 2]
        },
        material: like.material,
        node: like.node,
    }
}

/// The upper storey's furniture: the ground floor's items one storey up (named `… upstairs`),
/// without `left_out` categories.
pub(super) fn upper_items(placed: &[Placed], left_out: &[&str]) -> Vec<Placed> {
    placed
        .iter()
        .filter(|p| !left_out.contains(&p.category.as_str()))
        .map(|p| Placed {
            category: p.category.clone(),
            name: format!("{} upstairs", p.name),
            room: p.room.clone(),
            m: Matrix4::new_translation(&Vector3::new(0.0, STOREY_H, 0.0)) * p.m,
            w: p.w,
            d: p.d,
            h: p.h,
        })
        .collect()
}
