//! The house's layout: a grid of rooms in rows, the walls between them with a doorway into
//! each room, floors and ceilings.

use super::builder::Builder;
use super::furniture::room_order;
use super::parts::{srgb, Rect};
use super::{DOOR_H, DOOR_W, WALL_H, WALL_T};
use nalgebra::Matrix4;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A room of the layout: its kind and its floor rectangle.
pub(super) struct RoomRect {
    pub kind: String,
    pub rect: Rect,
}

/// A doorway: whether its wall runs along x, its start along the wall, the wall's fixed
/// coordinate.
pub(super) type Door = (bool, f32, f32);

/// The rooms and their doorways.
pub(super) struct Layout {
    pub rooms: Vec<RoomRect>,
    pub doors: Vec<Door>,
}

/// Lays out `k` rooms: their kinds (the living room first, the rest shuffled by `rng`), sizes,
/// walls with doorways, floors and ceilings, built into `b`.
pub(super) fn lay_out(rng: &mut ChaCha8Rng, b: &mut Builder, k: usize) -> Layout {
    let cols = (k as f32).sqrt().ceil() as usize;
    let rows = k.div_ceil(cols);
    // rows of rooms: row r has n_r rooms; depths per row, widths per room
    let mut per_row = vec![cols; rows];
    per_row[rows - 1] = k - cols * (rows - 1);
    let total_w: f32 = cols as f32 * rng.random_range(3.6..4.6);
    let depths: Vec<f32> = (0..rows).map(|_| rng.random_range(3.4..4.6)).collect();
    let wall_m = b.material("wall", srgb(225, 218, 200));
    let ceiling_m = b.material("ceiling", srgb(245, 245, 245));
    let structure = b.node("structure");
    let mut kinds: Vec<&str> = room_order().cycle().take(k).collect();
    // the living room stays first; the rest are shuffled by the seed
    for i in (2..kinds.len()).rev() {
        let j = rng.random_range(1..=i);
        kinds.swap(i, j);
    }
    let mut rooms: Vec<RoomRect> = Vec::new();
    let mut z = 0.0f32;
    let mut kind_iter = kinds.iter();
    let mut row_splits: Vec<Vec<f32>> = Vec::new();
    for r in 0..rows {
        let n = per_row[r];
        let mut xs = vec![0.0f32];
        let weights: Vec<f32> = (0..n).map(|_| rng.random_range(0.8..1.2)).collect();
        let wsum: f32 = weights.iter().sum();
        for wgt in &weights {
            let last = *xs.last().unwrap();
            xs.push(last + total_w * wgt / wsum);
        }
        for i in 0..n {
            let kind = kind_iter.next().unwrap().to_string();
            let rect = Rect {
                x0: xs[i],
                z0: z,
                x1: xs[i + 1],
                z1: z + depths[r],
            };
            rooms.push(RoomRect { kind, rect });
        }
        row_splits.push(xs);
        z += depths[r];
    }
    let mut doors: Vec<Door> = Vec::new();
    // walls along x (constant z): the outer ones and those between rows
    let mut zs = vec![0.0f32];
    let mut acc = 0.0;
    for d in &depths {
        acc += d;
        zs.push(acc);
    }
    for (ri, &wz) in zs.iter().enumerate() {
        let mut openings = Vec::new();
        if ri > 0 && ri < rows {
            // one door into each room of the row below, placed where the row above has a room too
            let below = &row_splits[ri];
            let above = &row_splits[ri - 1];
            for i in 0..below.len() - 1 {
                let lo = below[i] + 0.7;
                let hi = below[i + 1].min(*above.last().unwrap()) - 0.7 - DOOR_W;
                if hi > lo {
                    let mut x = rng.random_range(lo..hi);
                    // keep away from the row above's internal walls
                    for &ax in &above[1..above.len() - 1] {
                        if (x - ax).abs() < 0.5
                            || (x + DOOR_W - ax).abs() < 0.5
                            || (x < ax && x + DOOR_W > ax)
                        {
                            x = if ax + 0.5 + DOOR_W <= hi + DOOR_W {
                                ax + 0.5
                            } else {
                                ax - 0.5 - DOOR_W
                            };
                        }
                    }
                    openings.push(x);
                }
            }
        }
        add_wall(
            b, structure, wall_m, true, wz, 0.0, total_w, &openings, &mut doors,
        );
    }
    // walls along z (constant x): outer left/right and between rooms of a row
    for r in 0..rows {
        let xs = row_splits[r].clone();
        let (z0, z1) = (zs[r], zs[r + 1]);
        for (i, &wx) in xs.iter().enumerate() {
            let inner = i > 0 && i < xs.len() - 1;
            let openings = if inner {
                vec![rng.random_range(z0 + 0.7..(z1 - 0.7 - DOOR_W).max(z0 + 0.71))]
            } else {
                vec![]
            };
            add_wall(
                b, structure, wall_m, false, wx, z0, z1, &openings, &mut doors,
            );
        }
        // a shorter last row leaves a gap on the right: close it
        let end = *xs.last().unwrap();
        if end < total_w - 1e-3 {
            add_wall(b, structure, wall_m, false, end, z0, z1, &[], &mut doors);
        }
    }
    // floors and ceilings per room
    for RoomRect { kind, rect } in &rooms {
        let color = match kind.as_str() {
            "kitchen" | "bathroom" => srgb(200, 200, 195),
            "bedroom" => srgb(170, 130, 95),
            _ => srgb(150, 110, 75),
        };
        let fm = b.material(&format!("floor_{kind}"), color);
        let floor = b.node(&format!("floor_{kind}"));
        b.add_quad(floor, rect, 0.0, true, fm);
        b.add_quad(structure, rect, WALL_H, false, ceiling_m);
    }
    Layout { rooms, doors }
}

/// A wall segment list along x (at z = fixed) or along z (at x = fixed) from `a` to `b`, with
/// door openings starting at the given positions.
#[allow(clippy::too_many_arguments)]
pub(super) fn add_wall(
    b: &mut Builder,
    node: usize,
    mat: usize,
    along_x: bool,
    fixed: f32,
    a: f32,
    bnd: f32,
    openings: &[f32],
    doors: &mut Vec<Door>,
) {
    let mut cuts: Vec<f32> = openings.to_vec();
    cuts.sort_by(f32::total_cmp);
    let mut start = a;
    let id = Matrix4::identity();
    let seg = |b: &mut Builder, s: f32, e: f32, y0: f32, y1: f32| {
        if e - s < 1e-3 {
            return;
        }
        let (min, max) = if along_x {
            ([s, y0, fixed - WALL_T / 2.0], [e, y1, fixed + WALL_T / 2.0])
        } else {
            ([fixed - WALL_T / 2.0, y0, s], [fixed + WALL_T / 2.0, y1, e])
        };
        b.add_box(node, min, max, mat, &id);
    };
    for &o in &cuts {
        seg(b, start, o, 0.0, WALL_H);
        seg(b, o, o + DOOR_W, DOOR_H, WALL_H); // lintel
        doors.push((along_x, o, fixed));
        start = o + DOOR_W;
    }
    seg(b, start, bnd, 0.0, WALL_H);
}
