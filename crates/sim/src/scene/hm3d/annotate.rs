//! Object instances and rooms of an HM3D scene from its semantic mesh and descriptor.
//!
//! The semantic GLB (`<hash>.semantic.glb`) is the scene's geometry painted with each
//! instance's colour: in its base-colour texture (HM3D v0.2, `has_semantic_textures`) or in its
//! vertex colours, which habitat-sim converts to sRGB bytes before looking the colour up
//! (`BaseMesh::convertMeshColors`); so does `triangle_colors`. Each semantic triangle takes
//! the colour at its centroid (texture) or its vertices' majority colour, and with it the
//! descriptor's instance.
//!
//! The render mesh's triangles then take the instance of the semantic triangle whose centroid
//! is nearest theirs within [`MATCH_RADIUS`] (the meshes are the same surface, so the distance
//! is zero where the triangles are the same), and each render primitive is split by instance
//! so that the renderer's instance pass, the collision mesh's ray hits and the goal boxes see
//! HM3D's objects. Walls, floors and ceilings get no instance; every region becomes a room
//! whose footprint is its floors' (all its annotated surfaces' when it has none).

use super::categories::map_category;
use super::descriptor::Descriptor;
use crate::scene::{Aabb, ObjectInstance, Primitive, Room, Scene, WrapMode};
use nalgebra::Point3;
use std::collections::HashMap;

/// How far (m) a render triangle's centroid may lie from the semantic triangle it takes its
/// instance from.
pub const MATCH_RADIUS: f32 = 0.05;

/// What the annotation found.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct AnnotationStats {
    /// Semantic triangles whose colour is an instance's.
    pub labelled_semantic_triangles: usize,
    /// Semantic triangles whose colour is no instance's.
    pub unknown_color_triangles: usize,
    /// Render triangles that took an instance (walls and floors included).
    pub labelled_render_triangles: usize,
    /// Render triangles whose nearest semantic triangle within the match radius has no
    /// instance's colour, or that have none within it.
    pub unmatched_render_triangles: usize,
}

fn linear_to_srgb8(c: f32) -> u8 {
    let c = c.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0).round() as u8
}

fn wrap(t: f32, mode: WrapMode) -> f32 {
    match mode {
        WrapMode::ClampToEdge => t.clamp(0.0, 1.0),
        WrapMode::Repeat => t.rem_euclid(1.0),
        WrapMode::MirroredRepeat => {
            let m = t.rem_euclid(2.0);
            if m > 1.0 {
                2.0 - m
            } else {
                m
            }
        }
    }
}

/// The instance (index into the descriptor) of each triangle of a semantic primitive.
fn triangle_colors(sem: &Scene, prim: &Primitive, desc: &Descriptor) -> Vec<Option<usize>> {
    let lookup = |c: [u8; 3]| desc.by_color.get(&c).copied();
    let material = prim.material.and_then(|m| sem.materials.get(m));
    let texture = material
        .and_then(|m| m.base_color_texture)
        .and_then(|t| sem.textures.get(t))
        .filter(|_| prim.uvs.is_some());
    let tris = prim.indices.chunks_exact(3);
    if let (Some(tex), Some(uvs)) = (texture, prim.uvs.as_ref()) {
        let img = &tex.image;
        let (w, h) = img.dimensions();
        return tris
            .map(|t| {
                let uv = |i: u32| uvs.get(i as usize).copied().unwrap_or([0.0, 0.0]);
                let (a, b, c) = (uv(t[0]), uv(t[1]), uv(t[2]));
                let u = wrap((a[0] + b[0] + c[0]) / 3.0, tex.wrap_u);
                let v = wrap((a[1] + b[1] + c[1]) / 3.0, tex.wrap_v);
                let x = ((u * w as f32) as u32).min(w - 1);
                let y = ((v * h as f32) as u32).min(h - 1);
                let p = img.get_pixel(x, y);
                lookup([p[0], p[1], p[2]])
            })
            .collect();
    }
    if let Some(colors) = prim.colors.as_ref() {
        let vertex = |i: u32| {
            colors.get(i as usize).and_then(|c| {
                lookup([
                    linear_to_srgb8(c[0]),
                    linear_to_srgb8(c[1]),
                    linear_to_srgb8(c[2]),
                ])
            })
        };
        return tris
            .map(|t| {
                let (a, b, c) = (vertex(t[0]), vertex(t[1]), vertex(t[2]));
                if b == c && b.is_some() {
                    b
                } else {
                    a.or(b).or(c)
                }
            })
            .collect();
    }
    let flat = material.and_then(|m| {
        let c = m.base_color;
        lookup([
            linear_to_srgb8(c[0]),
            linear_to_srgb8(c[1]),
            linear_to_srgb8(c[2]),
        ])
    });
    tris.map(|_| flat).collect()
}

fn centroid(p: &[Point3<f32>], t: &[u32]) -> Option<Point3<f32>> {
    let (a, b, c) = (
        p.get(t[0] as usize)?,
        p.get(t[1] as usize)?,
        p.get(t[2] as usize)?,
    );
    Some(Point3::from((a.coords + b.coords + c.coords) / 3.0))
}

type Cell = (i32, i32, i32);

/// Semantic triangle centroids by grid cell, with their instance (None: an unknown colour).
type CentroidGrid = HashMap<Cell, Vec<(Point3<f32>, Option<usize>)>>;

fn cell(p: &Point3<f32>) -> Cell {
    let f = |v: f32| (v / MATCH_RADIUS).floor() as i32;
    (f(p.x), f(p.y), f(p.z))
}

/// The rooms (regions) of an annotation: the box of each one's floors (a wall may run along
/// several rooms), else of all its annotated surfaces.
fn rooms(desc: &Descriptor, annotation_bounds: &[Aabb]) -> Vec<Room> {
    // the box of each one's floors (a wall may run along several rooms), else of
    // all its annotated surfaces
    let mut regions: std::collections::BTreeMap<i32, (Aabb, Aabb)> = Default::default();
    for (a, ann) in desc.annotations.iter().enumerate() {
        if ann.region >= 0 && !annotation_bounds[a].is_empty() {
            let (floor, all) = regions
                .entry(ann.region)
                .or_insert_with(|| (Aabb::empty(), Aabb::empty()));
            *all = all.union(&annotation_bounds[a]);
            if super::categories::mpcat40(&ann.raw_category) == Some("floor") {
                *floor = floor.union(&annotation_bounds[a]);
            }
        }
    }
    regions
        .into_iter()
        .map(|(r, (floor, all))| Room {
            name: region_name(r),
            bounds: if floor.is_empty() {
                all
            } else {
                // the floor's footprint, the height of everything in the room
                Aabb::new(
                    Point3::new(floor.min.x, all.min.y, floor.min.z),
                    Point3::new(floor.max.x, all.max.y, floor.max.z),
                )
            },
        })
        .collect()
}

/// Labels `scene`'s triangles from `semantic` and `desc`: splits primitives per instance and
/// fills `objects`, `primitive_object` and `rooms`.
pub fn annotate(scene: &mut Scene, semantic: &Scene, desc: &Descriptor) -> AnnotationStats {
    let mut stats = AnnotationStats::default();
    // semantic triangle centroids by grid cell
    // (unlabelled ones too: a render triangle whose twin is unlabelled stays unlabelled)
    let mut grid: CentroidGrid = HashMap::new();
    for prim in &semantic.primitives {
        let labels = triangle_colors(semantic, prim, desc);
        for (t, label) in prim.indices.chunks_exact(3).zip(labels) {
            if label.is_some() {
                stats.labelled_semantic_triangles += 1;
            } else {
                stats.unknown_color_triangles += 1;
            }
            if let Some(c) = centroid(&prim.positions, t) {
                grid.entry(cell(&c)).or_default().push((c, label));
            }
        }
    }
    let nearest = |c: &Point3<f32>| -> Option<usize> {
        let (x, y, z) = cell(c);
        // the same triangle (the usual case): its own cell holds it at distance ~0
        if let Some(&(_, l)) = grid
            .get(&(x, y, z))
            .into_iter()
            .flatten()
            .find(|(p, _)| (p - c).norm_squared() < 1e-10)
        {
            return l;
        }
        let mut best: Option<(f32, Option<usize>)> = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    for (p, l) in grid.get(&(x + dx, y + dy, z + dz)).into_iter().flatten() {
                        let d = (p - c).norm_squared();
                        if d <= MATCH_RADIUS * MATCH_RADIUS && best.is_none_or(|(bd, _)| d < bd) {
                            best = Some((d, *l));
                        }
                    }
                }
            }
        }
        best.and_then(|(_, l)| l)
    };
    // objects: one per non-structural annotation that labels a render triangle
    let mapped: Vec<_> = desc
        .annotations
        .iter()
        .map(|a| map_category(&a.raw_category))
        .collect();
    let mut annotation_bounds = vec![Aabb::empty(); desc.annotations.len()];
    let mut new_prims: Vec<(Primitive, Option<usize>)> = Vec::new();
    for prim in std::mem::take(&mut scene.primitives) {
        let labels: Vec<Option<usize>> = prim
            .indices
            .chunks_exact(3)
            .map(|t| centroid(&prim.positions, t).and_then(|c| nearest(&c)))
            .collect();
        for l in &labels {
            match l {
                Some(_) => stats.labelled_render_triangles += 1,
                None => stats.unmatched_render_triangles += 1,
            }
        }
        // the instance of each triangle (None: structure or unlabelled)
        let instance: Vec<Option<usize>> = labels
            .iter()
            .map(|l| l.filter(|&a| !mapped[a].structure))
            .collect();
        for (t, l) in prim.indices.chunks_exact(3).zip(&labels) {
            if let Some(a) = l {
                for &i in t {
                    if let Some(p) = prim.positions.get(i as usize) {
                        annotation_bounds[*a].grow(p);
                    }
                }
            }
        }
        let mut groups: Vec<Option<usize>> = instance.clone();
        groups.sort();
        groups.dedup();
        if groups.len() <= 1 {
            new_prims.push((prim, groups.first().copied().flatten()));
            continue;
        }
        for g in groups {
            new_prims.push((sub_primitive(&prim, &instance, g), g));
        }
    }
    // dense instance ids in descriptor order
    let mut object_of: Vec<Option<u32>> = vec![None; desc.annotations.len()];
    let used: std::collections::BTreeSet<usize> =
        new_prims.iter().filter_map(|(_, g)| *g).collect();
    scene.objects.clear();
    for &a in &used {
        let ann = &desc.annotations[a];
        let id = scene.objects.len() as u32 + 1;
        object_of[a] = Some(id);
        scene.objects.push(ObjectInstance {
            id,
            category: mapped[a].category.clone(),
            name: format!(
                "{}_{}",
                ann.raw_category.to_lowercase().replace(' ', "_"),
                ann.id
            ),
            node: None,
            bounds: annotation_bounds[a],
            room: (ann.region >= 0).then(|| region_name(ann.region)),
            raw_category: Some(ann.raw_category.clone()),
            source_id: Some(ann.id),
        });
    }
    scene.primitive_object = new_prims
        .iter()
        .map(|(_, g)| g.and_then(|a| object_of[a]).unwrap_or(0))
        .collect();
    scene.primitives = new_prims.into_iter().map(|(p, _)| p).collect();
    scene.rooms = rooms(desc, &annotation_bounds);
    stats
}

/// The room name of an HM3D region (the descriptor numbers regions; it does not name them).
pub fn region_name(region: i32) -> String {
    format!("region {region}")
}

/// The triangles of `prim` whose instance is `g`, with only the vertices they use.
fn sub_primitive(prim: &Primitive, instance: &[Option<usize>], g: Option<usize>) -> Primitive {
    let mut remap: HashMap<u32, u32> = HashMap::new();
    let mut out = Primitive {
        material: prim.material,
        node: prim.node,
        uvs: prim.uvs.as_ref().map(|_| Vec::new()),
        colors: prim.colors.as_ref().map(|_| Vec::new()),
        ..Default::default()
    };
    for (t, inst) in prim.indices.chunks_exact(3).zip(instance) {
        if *inst != g {
            continue;
        }
        for &i in t {
            let n = *remap.entry(i).or_insert_with(|| {
                let k = i as usize;
                out.positions.push(prim.positions[k]);
                if let Some(n) = prim.normals.get(k) {
                    out.normals.push(*n);
                }
                if let (Some(dst), Some(src)) = (out.uvs.as_mut(), prim.uvs.as_ref()) {
                    dst.push(src.get(k).copied().unwrap_or([0.0, 0.0]));
                }
                if let (Some(dst), Some(src)) = (out.colors.as_mut(), prim.colors.as_ref()) {
                    dst.push(src.get(k).copied().unwrap_or([1.0; 4]));
                }
                out.positions.len() as u32 - 1
            });
            out.indices.push(n);
        }
    }
    out
}
