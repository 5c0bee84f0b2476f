//! Mesh primitives: attributes read through typed accessors, indices checked against the
//! vertex count, strips and fans expanded, non-finite vertices dropped with a warning.

use super::accessor::Accessor;
use super::views::Doc;
use super::{arr, index_field, invalid};
use crate::scene::{Primitive, Scene};
use crate::SceneError;
use nalgebra::{Matrix3, Matrix4, Point3, Vector3};
use serde_json::Value;

/// What a primitive needs of its material to read its UVs.
pub(super) struct MaterialInfo {
    pub uv_transform: Matrix3<f32>,
    pub tex_coord: usize,
}

/// Vertices farther than this (m) from the origin on any axis are treated like non-finite
/// ones: no scene is 10,000 km wide, and such values (a flipped exponent bit) overflow the
/// collision world's bounding-volume arithmetic.
pub(super) const MAX_COORDINATE: f32 = 1e7;

/// Bytes of one output vertex (position, normal, UV, colour) and index, for the output budget.
const VERTEX_BYTES: u64 = 12 + 12 + 8 + 16;

pub(super) fn load_mesh(
    doc: &Doc,
    mesh_index: usize,
    node_slot: usize,
    world: &Matrix4<f32>,
    infos: &[MaterialInfo],
    scene: &mut Scene,
) -> Result<(), SceneError> {
    let path = doc.path;
    let mesh = doc.get("meshes", mesh_index)?;
    let normal_m = world.fixed_view::<3, 3>(0, 0).into_owned();
    let normal_m = normal_m
        .try_inverse()
        .map(|m| m.transpose())
        .unwrap_or(normal_m);
    let flips = world.fixed_view::<3, 3>(0, 0).determinant() < 0.0;
    for (pi, prim) in arr(mesh, "primitives").iter().enumerate() {
        let what = format!("meshes[{mesh_index}].primitives[{pi}]");
        if prim
            .pointer("/extensions/KHR_draco_mesh_compression")
            .is_some()
        {
            return Err(SceneError::UnsupportedExtension {
                path: path.to_path_buf(),
                extension: "KHR_draco_mesh_compression".into(),
                hint: ": decompress it first (e.g. with gltf-transform)".into(),
            });
        }
        let mode = prim.get("mode").and_then(Value::as_u64).unwrap_or(4);
        if !(4..=6).contains(&mode) {
            continue; // points and lines have no surface to see or collide with
        }
        let attrs = prim
            .get("attributes")
            .ok_or_else(|| invalid(path, format!("{what} has no attributes")))?;
        let attr = |k: &str| -> Result<Option<Accessor>, SceneError> {
            index_field(path, attrs, k, &format!("{what}.attributes"))?
                .map(|a| Accessor::parse(doc, a))
                .transpose()
        };
        let pos_acc =
            attr("POSITION")?.ok_or_else(|| invalid(path, format!("{what} has no POSITION")))?;
        pos_acc.expect(doc, &[3], &format!("{what}.POSITION"))?;
        let n_verts = pos_acc.count;
        let pos = pos_acc.read_f32(doc)?;
        let mut positions: Vec<Point3<f32>> = pos
            .chunks_exact(3)
            .map(|p| {
                world
                    .transform_point(&Point3::new(p[0], p[1], p[2]))
                    .map(flush_tiny)
            })
            .collect();
        let mut indices = triangle_indices(doc, prim, mode, n_verts, flips, &what)?;
        // instancing can multiply a small file's geometry: the output draws on the budget too
        doc.take_output(
            (n_verts as u64)
                .saturating_mul(VERTEX_BYTES)
                .saturating_add((indices.len() as u64).saturating_mul(4)),
            &what,
        )?;
        let dropped = drop_non_finite(&mut positions, &mut indices);
        if dropped.vertices > 0 {
            scene.warnings.push(format!(
                "{what}: {} vertices have non-finite coordinates (NaN, infinite, or beyond 10,000 km); the {} triangles that use them were dropped",
                dropped.vertices, dropped.triangles
            ));
            if dropped.vertices == n_verts {
                continue; // nothing finite left: no vertex may widen the scene's bounds
            }
        }
        let material = index_field(path, prim, "material", &what)?;
        if let Some(m) = material {
            if m >= scene.materials.len() {
                return Err(invalid(
                    path,
                    format!("{what} uses materials[{m}], which does not exist"),
                ));
            }
        }
        let normals = read_normals(doc, attr("NORMAL")?, &normal_m, n_verts, &what)?;
        let normals = if normals.len() == n_verts {
            normals
        } else {
            compute_normals(&positions, &indices)
        };
        let info = material.and_then(|m| infos.get(m));
        let tex_coord = info.map(|i| i.tex_coord).unwrap_or(0);
        let uvs = read_uvs(
            doc,
            attr(&format!("TEXCOORD_{tex_coord}"))?,
            info,
            tex_coord,
            n_verts,
            &what,
        )?;
        let colors = read_colors(doc, attr("COLOR_0")?, n_verts, &what)?;
        scene.primitives.push(Primitive {
            positions,
            normals,
            uvs,
            colors,
            indices,
            material,
            node: node_slot,
        });
    }
    Ok(())
}

/// A primitive's triangles as an index list: its indices (or 0..n), each checked against the
/// vertex count, strips and fans expanded, the winding flipped under a mirroring transform.
fn triangle_indices(
    doc: &Doc,
    prim: &Value,
    mode: u64,
    n_verts: usize,
    flips: bool,
    what: &str,
) -> Result<Vec<u32>, SceneError> {
    let path = doc.path;
    let mut indices = match index_field(path, prim, "indices", what)? {
        Some(i) => Accessor::parse(doc, i)?.read_indices(doc)?,
        None => (0..u32::try_from(n_verts).map_err(|_| {
            invalid(
                path,
                format!("{what} has {n_verts} vertices, more than 2^32"),
            )
        })?)
            .collect(),
    };
    if let Some(bad) = indices.iter().find(|&&i| i as usize >= n_verts) {
        return Err(invalid(
            path,
            format!("{what} has index {bad} but only {n_verts} vertices"),
        ));
    }
    indices = match mode {
        5 => strip_to_list(&indices),
        6 => fan_to_list(&indices),
        _ => {
            indices.truncate(indices.len() / 3 * 3);
            indices
        }
    };
    if flips {
        for t in indices.chunks_exact_mut(3) {
            t.swap(1, 2);
        }
    }
    Ok(indices)
}

/// World-space unit normals, or none (to be computed) when the attribute is missing or its
/// count does not match.
fn read_normals(
    doc: &Doc,
    acc: Option<Accessor>,
    normal_m: &Matrix3<f32>,
    n_verts: usize,
    what: &str,
) -> Result<Vec<Vector3<f32>>, SceneError> {
    Ok(match acc {
        Some(a) if a.ncomp == 3 && a.count == n_verts => a
            .read_f32(doc)?
            .chunks_exact(3)
            .map(|v| {
                let w = normal_m * Vector3::new(v[0], v[1], v[2]);
                w.try_normalize(1e-12)
                    .filter(|n| n.iter().all(|c| c.is_finite()))
                    .unwrap_or(Vector3::y())
            })
            .collect::<Vec<_>>(),
        Some(a) => {
            a.expect(doc, &[3], &format!("{what}.NORMAL"))?;
            Vec::new() // a count that does not match: computed below
        }
        None => Vec::new(),
    })
}

/// The material's texture coordinates through its UV transform (non-finite ones as 0), when
/// there is one per vertex.
fn read_uvs(
    doc: &Doc,
    acc: Option<Accessor>,
    info: Option<&MaterialInfo>,
    tex_coord: usize,
    n_verts: usize,
    what: &str,
) -> Result<Option<Vec<[f32; 2]>>, SceneError> {
    Ok(match acc {
        Some(a) => {
            a.expect(doc, &[2], &format!("{what}.TEXCOORD_{tex_coord}"))?;
            let m = info
                .map(|i| i.uv_transform)
                .unwrap_or_else(Matrix3::identity);
            Some(
                a.read_f32(doc)?
                    .chunks_exact(2)
                    .map(|uv| {
                        let v = m * Vector3::new(uv[0], uv[1], 1.0);
                        let f = |x: f32| if x.is_finite() { x } else { 0.0 };
                        [f(v.x), f(v.y)]
                    })
                    .collect::<Vec<_>>(),
            )
        }
        None => None,
    }
    .filter(|u| u.len() == n_verts))
}

/// Vertex colours as RGBA (non-finite components as 1), when there is one per vertex.
fn read_colors(
    doc: &Doc,
    acc: Option<Accessor>,
    n_verts: usize,
    what: &str,
) -> Result<Option<Vec<[f32; 4]>>, SceneError> {
    Ok(match acc {
        Some(a) => {
            a.expect(doc, &[3, 4], &format!("{what}.COLOR_0"))?;
            let nc = a.ncomp;
            Some(
                a.read_f32(doc)?
                    .chunks_exact(nc)
                    .map(|c| {
                        let f = |x: f32| if x.is_finite() { x } else { 1.0 };
                        [
                            f(c[0]),
                            f(c[1]),
                            f(c[2]),
                            if nc == 4 { f(c[3]) } else { 1.0 },
                        ]
                    })
                    .collect::<Vec<_>>(),
            )
        }
        None => None,
    }
    .filter(|c| c.len() == n_verts))
}

/// Coordinates below 1e-20 m become 0: subnormal floats (a flipped bit) make the collision
/// world's bounding-volume binning index out of range.
fn flush_tiny(c: f32) -> f32 {
    if c.abs() < 1e-20 {
        0.0
    } else {
        c
    }
}

struct Dropped {
    vertices: usize,
    triangles: usize,
}

/// Removes the triangles that use a non-finite vertex, and moves those vertices (no longer
/// used) onto a finite one so that bounds and collision stay finite.
fn drop_non_finite(positions: &mut [Point3<f32>], indices: &mut Vec<u32>) -> Dropped {
    let bad: Vec<bool> = positions
        .iter()
        .map(|p| !p.iter().all(|c| c.is_finite() && c.abs() <= MAX_COORDINATE))
        .collect();
    let vertices = bad.iter().filter(|&&b| b).count();
    if vertices == 0 {
        return Dropped {
            vertices: 0,
            triangles: 0,
        };
    }
    let before = indices.len() / 3;
    let kept: Vec<u32> = indices
        .chunks_exact(3)
        .filter(|t| t.iter().all(|&i| !bad[i as usize]))
        .flatten()
        .copied()
        .collect();
    *indices = kept;
    let finite = positions
        .iter()
        .copied()
        .find(|p| p.iter().all(|c| c.is_finite() && c.abs() <= MAX_COORDINATE))
        .unwrap_or_else(Point3::origin);
    for (p, b) in positions.iter_mut().zip(&bad) {
        if *b {
            *p = finite;
        }
    }
    Dropped {
        vertices,
        triangles: before - indices.len() / 3,
    }
}

fn strip_to_list(s: &[u32]) -> Vec<u32> {
    let mut out = Vec::with_capacity(s.len().saturating_sub(2) * 3);
    for i in 2..s.len() {
        if i % 2 == 0 {
            out.extend_from_slice(&[s[i - 2], s[i - 1], s[i]]);
        } else {
            out.extend_from_slice(&[s[i - 1], s[i - 2], s[i]]);
        }
    }
    out
}

fn fan_to_list(s: &[u32]) -> Vec<u32> {
    let mut out = Vec::with_capacity(s.len().saturating_sub(2) * 3);
    for i in 2..s.len() {
        out.extend_from_slice(&[s[0], s[i - 1], s[i]]);
    }
    out
}

/// Area-weighted vertex normals for geometry that has none. `indices` are in range.
pub(crate) fn compute_normals(positions: &[Point3<f32>], indices: &[u32]) -> Vec<Vector3<f32>> {
    let mut n = vec![Vector3::zeros(); positions.len()];
    for t in indices.chunks_exact(3) {
        let (a, b, c) = (
            positions[t[0] as usize],
            positions[t[1] as usize],
            positions[t[2] as usize],
        );
        let f = (b - a).cross(&(c - a));
        for &i in t {
            n[i as usize] += f;
        }
    }
    n.into_iter()
        .map(|v| {
            v.try_normalize(1e-20)
                .filter(|n| n.iter().all(|c| c.is_finite()))
                .unwrap_or(Vector3::y())
        })
        .collect()
}
