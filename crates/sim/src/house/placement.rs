//! Where the furniture stands: each room's items against its walls (tables in the middle),
//! door approaches kept free, 0.5 m between items; the tv on the living room's cabinet; the
//! deceptive house's relocated item.

use super::furniture::{room_furniture, room_order, FurnitureItem, OBJECTNAV};
use super::layout::{Door, RoomRect};
use super::parts::{Placed, Rect};
use super::{DOOR_W, WALL_T};
use crate::scene::{canonical_category, Aabb};
use crate::SceneError;
use nalgebra::{Matrix4, Point3, Rotation3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::path::PathBuf;

/// Places the furniture of every room (in list order: the ObjectNav categories first), and
/// `relocate`'s item in its host room, off the `reserved` boxes; items that find no spot are
/// left out.
pub(super) fn furnish(
    rng: &mut ChaCha8Rng,
    rooms: &[RoomRect],
    doors: &[Door],
    relocate: Option<&str>,
    reserved: &[Aabb],
) -> Result<Vec<Placed>, SceneError> {
    let mut placed: Vec<Placed> = Vec::new();
    let mut counts: HashMap<String, usize> = HashMap::new();
    let relocated = relocation(relocate, rooms)?;
    for (room_index, RoomRect { kind, rect }) in rooms.iter().enumerate() {
        let Rect { x0, z0, x1, z1 } = *rect;
        // keep what is reserved (a staircase) and the door approaches free
        let mut taken: Vec<Aabb> = reserved.to_vec();
        for &(along_x, pos, fixed) in doors {
            let (cx, cz) = if along_x {
                (pos + DOOR_W / 2.0, fixed)
            } else {
                (fixed, pos + DOOR_W / 2.0)
            };
            taken.push(Aabb::new(
                Point3::new(cx - 0.8, 0.0, cz - 0.8),
                Point3::new(cx + 0.8, 2.0, cz + 0.8),
            ));
        }
        let mut tv_wall: Option<(Matrix4<f32>, f32)> = None;
        // in list order (an earlier item gets the better wall spot)
        let mut items: Vec<FurnitureItem> = room_furniture(kind);
        if let Some((host, item)) = relocated {
            items.retain(|it| it.0 != item.0);
            if host == room_index {
                items.insert(0, item);
            }
        }
        for &(cat, w, d, h) in &items {
            if cat == "tv" {
                // the tv stands on the cabinet placed just before it
                if let Some((m, top)) = tv_wall {
                    let m = m * Matrix4::new_translation(&Vector3::new(0.0, top, 0.0));
                    push_item(&mut placed, &mut counts, cat, kind, m, w, d, h);
                } else if let Some(m) =
                    place_against_wall(rng, (x0, z0, x1, z1), w, d.max(0.3), &mut taken, false)
                {
                    // no room for the cabinet: the tv hangs on the wall
                    let m = m * Matrix4::new_translation(&Vector3::new(
                        0.0,
                        0.9,
                        -d.max(0.3) / 2.0 + d / 2.0,
                    ));
                    push_item(&mut placed, &mut counts, cat, kind, m, w, d, h);
                }
                continue;
            }
            let placed_at =
                place_against_wall(rng, (x0, z0, x1, z1), w, d, &mut taken, cat == "table")
                    // a small ObjectNav item that found no wall spot stands free in the room
                    .or_else(|| {
                        let small = w.max(d) <= 0.6 && OBJECTNAV.contains(&cat);
                        small
                            .then(|| {
                                place_against_wall(rng, (x0, z0, x1, z1), w, d, &mut taken, true)
                            })
                            .flatten()
                    });
            let Some(m) = placed_at else {
                continue;
            };
            if cat == "cabinet" && kind == "living room" {
                tv_wall = Some((m, h));
            }
            push_item(&mut placed, &mut counts, cat, kind, m, w, d, h);
        }
    }
    Ok(placed)
}

/// For a deceptive house: the room that receives `category` (the last one whose kind does not
/// usually hold it) and the item's size from the room kind that usually holds it.
fn relocation(
    category: Option<&str>,
    rooms: &[RoomRect],
) -> Result<Option<(usize, FurnitureItem)>, SceneError> {
    let Some(category) = category else {
        return Ok(None);
    };
    let cat = canonical_category(category);
    let item = room_order()
        .flat_map(room_furniture)
        .find(|it| it.0 == cat)
        .ok_or_else(|| SceneError::Invalid {
            path: PathBuf::from("generated house"),
            detail: format!("cannot relocate '{category}': the generator places no such furniture"),
        })?;
    let host = rooms
        .iter()
        .rposition(|RoomRect { kind, .. }| !room_furniture(kind).iter().any(|it| it.0 == cat))
        .ok_or_else(|| SceneError::Invalid {
            path: PathBuf::from("generated house"),
            detail: format!(
                "every room of this house usually holds a {cat}; use more rooms to relocate it"
            ),
        })?;
    Ok(Some((host, item)))
}

#[allow(clippy::too_many_arguments)]
fn push_item(
    placed: &mut Vec<Placed>,
    counts: &mut HashMap<String, usize>,
    cat: &str,
    room: &str,
    m: Matrix4<f32>,
    w: f32,
    d: f32,
    h: f32,
) {
    let n = counts.entry(cat.to_string()).or_insert(0);
    let name = format!("{}_{}", cat.replace(' ', "_"), n);
    *n += 1;
    placed.push(Placed {
        category: cat.into(),
        name,
        room: room.into(),
        m,
        w,
        d,
        h,
    });
}

/// Finds a free spot against one of the room's walls (or in the middle for tables), facing into
/// the room; returns world_from_item.
fn place_against_wall(
    rng: &mut ChaCha8Rng,
    room: (f32, f32, f32, f32),
    w: f32,
    d: f32,
    taken: &mut Vec<Aabb>,
    centre: bool,
) -> Option<Matrix4<f32>> {
    let (x0, z0, x1, z1) = room;
    let m_in = WALL_T / 2.0 + 0.02;
    for _ in 0..200 {
        let (cx, cz, yaw) = if centre {
            let cx = rng.random_range(x0 + 1.2..(x1 - 1.2).max(x0 + 1.21));
            let cz = rng.random_range(z0 + 1.2..(z1 - 1.2).max(z0 + 1.21));
            (cx, cz, 0.0f32)
        } else {
            // along the wall: flush with a corner, or in the middle with room to pass
            let side = rng.random_range(0..4);
            let pick = rng.random_range(0..3);
            let t: f32 = rng.random_range(0.0..1.0);
            let along = |lo: f32, hi: f32| -> f32 {
                let (a, b) = (lo + m_in + w / 2.0, hi - m_in - w / 2.0);
                match pick {
                    0 => a,
                    1 => b.max(a),
                    _ => {
                        let (c, e) = (a + 0.6, b - 0.6);
                        if e > c {
                            c + t * (e - c)
                        } else {
                            a
                        }
                    }
                }
            };
            match side {
                // back against the wall at z0, facing +z
                0 => (along(x0, x1), z0 + m_in + d / 2.0, 0.0),
                1 => (along(x0, x1), z1 - m_in - d / 2.0, std::f32::consts::PI),
                2 => (
                    x0 + m_in + d / 2.0,
                    along(z0, z1),
                    std::f32::consts::FRAC_PI_2,
                ),
                _ => (
                    x1 - m_in - d / 2.0,
                    along(z0, z1),
                    -std::f32::consts::FRAC_PI_2,
                ),
            }
        };
        let m = Matrix4::new_translation(&Vector3::new(cx, 0.0, cz))
            * Rotation3::from_axis_angle(&Vector3::y_axis(), yaw).to_homogeneous();
        let fp = Aabb::new(
            Point3::new(-w / 2.0, 0.0, -d / 2.0),
            Point3::new(w / 2.0, 1.0, d / 2.0),
        )
        .transformed(&m);
        if fp.min.x < x0 + m_in - 1e-3
            || fp.max.x > x1 - m_in + 1e-3
            || fp.min.z < z0 + m_in - 1e-3
            || fp.max.z > z1 - m_in + 1e-3
        {
            continue;
        }
        // no gap to a wall that the agent (0.36 m wide) could not pass but could get lost in
        let gaps = [fp.min.x - x0, x1 - fp.max.x, fp.min.z - z0, z1 - fp.max.z];
        if gaps.iter().any(|&g| g > 0.1 && g < 0.55) {
            continue;
        }
        // keep 0.5 m between items so the agent can pass
        let grown = Aabb::new(
            fp.min - Vector3::new(0.5, 0.0, 0.5),
            fp.max + Vector3::new(0.5, 0.0, 0.5),
        );
        if taken.iter().any(|t| overlaps(t, &grown)) {
            continue;
        }
        taken.push(fp);
        return Some(m);
    }
    None
}

fn overlaps(a: &Aabb, b: &Aabb) -> bool {
    a.min.x < b.max.x && a.max.x > b.min.x && a.min.z < b.max.z && a.max.z > b.min.z
}
