//! Writes a scene in HM3D v0.2's files, as Habitat reads them: the Z-up `<hash>.basis.glb`
//! (Basis Universal or KTX2 textures), `<hash>.semantic.glb` (the same surface painted with
//! each annotation's colour: in a texture, as HM3D-Semantics v0.2 does, or in vertex colours
//! stored linear so that habitat-sim's sRGB conversion gives back the descriptor's bytes),
//! `<hash>.semantic.txt` and the dataset's `hm3d_annotated_basis.scene_dataset_config.json`.
//!
//! Generated houses become test scenes in the exact formats of an HM3D download: objects keep
//! their boxes and get HM3D-style raw names (`couch`, `tv`); the structure is split into
//! triangles of at most [`MAX_EDGE`] and each room's floor, walls and ceiling become
//! annotations of its region, so regions are the house's rooms.

use super::super::write::{write_glb_with, TextureEncoding, WriteOptions};
use super::super::{Material, Primitive, Scene, SceneNode, UpAxis};
use crate::SceneError;
use nalgebra::Point3;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The config file name HM3D's annotated release uses.
pub const CONFIG_NAME: &str = "hm3d_annotated_basis.scene_dataset_config.json";

/// The raw name an HM3D annotator wrote for objects of these categories.
const RAW_NAMES: &[(&str, &str)] = &[("sofa", "couch"), ("tv", "tv"), ("chair", "dining chair")];

/// What [`write_hm3d_scene`] wrote.
#[derive(Debug, Clone)]
pub struct Hm3dScene {
    pub stage: PathBuf,
    pub semantic_mesh: PathBuf,
    pub descriptor: PathBuf,
    /// The HM3D instance id of each of the scene's objects (index = object index).
    pub object_ids: Vec<u32>,
}

fn srgb_to_linear(c: u8) -> f32 {
    let s = c as f32 / 255.0;
    if s <= 0.04045 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

/// A distinct, non-black colour per annotation index.
fn color_of(i: usize) -> [u8; 3] {
    let v = ((i as u32 + 1).wrapping_mul(2_654_435_761) >> 8) & 0xFF_FFFF;
    let v = if v == 0 { 0x10_2030 } else { v };
    [(v >> 16) as u8, (v >> 8) as u8, v as u8]
}

/// Longest edge (m) of an exported structure triangle: a scan's triangles are small, so each
/// lies in one room; a generated house's floors and walls are a few large triangles.
pub const MAX_EDGE: f32 = 1.0;

/// `scene` with the triangles of its structure (primitives of no object) split into four at
/// their edges' midpoints, as often as the primitive's longest edge needs to be at most
/// `max_edge` (the same count for a whole primitive, so that it has no T-junctions).
pub fn refine_structure(scene: &Scene, max_edge: f32) -> Scene {
    let mut out = scene.clone();
    for (pi, prim) in out.primitives.iter_mut().enumerate() {
        if scene.primitive_object.get(pi).copied().unwrap_or(0) != 0 {
            continue;
        }
        let longest = prim
            .indices
            .chunks_exact(3)
            .flat_map(|t| {
                let p = |i: usize| prim.positions[t[i] as usize];
                [
                    (p(0) - p(1)).norm(),
                    (p(1) - p(2)).norm(),
                    (p(2) - p(0)).norm(),
                ]
            })
            .fold(0.0f32, f32::max);
        let mut levels = 0;
        while longest / (1u32 << levels) as f32 > max_edge && levels < 8 {
            levels += 1;
        }
        for _ in 0..levels {
            *prim = split4(prim);
        }
    }
    out
}

/// Every triangle of `p` split into four at its edges' midpoints (shared midpoints once).
fn split4(p: &Primitive) -> Primitive {
    let mut out = p.clone();
    out.indices.clear();
    let mut mids: std::collections::HashMap<(u32, u32), u32> = std::collections::HashMap::new();
    let mut mid = |a: u32, b: u32, out: &mut Primitive| -> u32 {
        let key = (a.min(b), a.max(b));
        *mids.entry(key).or_insert_with(|| {
            let (i, j) = (a as usize, b as usize);
            out.positions
                .push(nalgebra::center(&p.positions[i], &p.positions[j]));
            if let (Some(n), Some(m)) = (p.normals.get(i), p.normals.get(j)) {
                out.normals.push((n + m).try_normalize(1e-9).unwrap_or(*n));
            }
            if let (Some(u), Some(su)) = (out.uvs.as_mut(), p.uvs.as_ref()) {
                u.push([(su[i][0] + su[j][0]) / 2.0, (su[i][1] + su[j][1]) / 2.0]);
            }
            if let (Some(c), Some(sc)) = (out.colors.as_mut(), p.colors.as_ref()) {
                c.push([0, 1, 2, 3].map(|k| (sc[i][k] + sc[j][k]) / 2.0));
            }
            out.positions.len() as u32 - 1
        })
    };
    for t in p.indices.chunks_exact(3) {
        let (a, b, c) = (t[0], t[1], t[2]);
        let (ab, bc, ca) = (
            mid(a, b, &mut out),
            mid(b, c, &mut out),
            mid(c, a, &mut out),
        );
        out.indices
            .extend_from_slice(&[a, ab, ca, ab, b, bc, ca, bc, c, ab, bc, ca]);
    }
    out
}

struct Entry {
    raw: String,
    region: i32,
}

/// How the semantic mesh carries the annotations' colours.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SemanticPaint {
    /// In its base-colour texture, as HM3D-Semantics v0.2 does (`has_semantic_textures`): an
    /// atlas of one flat block per annotation, every triangle mapped into its block.
    #[default]
    Texture,
    /// In its vertex colours (linear, so that the sRGB conversion gives the descriptor's bytes).
    VertexColors,
}

/// Writes `scene` as `dir/<hash>.basis.glb`, `.semantic.glb` and `.semantic.txt`.
pub fn write_hm3d_scene(
    scene: &Scene,
    dir: &Path,
    hash: &str,
    textures: TextureEncoding,
    paint: SemanticPaint,
) -> Result<Hm3dScene, SceneError> {
    let werr = |path: &Path, source: std::io::Error| SceneError::WriteFile {
        path: path.to_path_buf(),
        source,
    };
    std::fs::create_dir_all(dir).map_err(|e| werr(dir, e))?;
    let refined = refine_structure(scene, MAX_EDGE);
    let scene = &refined;
    let stage = dir.join(format!("{hash}.basis.glb"));
    write_glb_with(
        scene,
        &stage,
        &WriteOptions {
            textures,
            up_axis: UpAxis::Z,
        },
    )?;
    let a = annotations(scene);
    // semantic mesh: one vertex per triangle corner, coloured with its annotation
    let mut sem = Scene {
        source: dir.join(format!("{hash}.semantic.glb")),
        materials: vec![Material {
            name: "semantic".into(),
            unlit: true,
            ..Default::default()
        }],
        nodes: vec![SceneNode {
            name: "semantic".into(),
            parent: None,
            world_from_node: nalgebra::Matrix4::identity(),
        }],
        ..Default::default()
    };
    // the texture paint: an atlas of 4x4-texel blocks, one per annotation (and a black one)
    let atlas_cells = ((a.entries.len() + 1) as f64).sqrt().ceil().max(1.0) as usize;
    if paint == SemanticPaint::Texture {
        sem.textures
            .push(atlas_texture(a.entries.len(), atlas_cells));
        sem.materials[0].base_color_texture = Some(0);
    }
    for (pi, prim) in scene.primitives.iter().enumerate() {
        let out = semantic_primitive(scene, pi, prim, &a, paint, atlas_cells);
        if !out.indices.is_empty() {
            sem.primitives.push(out);
        }
    }
    sem.primitive_object = vec![0; sem.primitives.len()];
    let semantic_mesh = sem.source.clone();
    write_glb_with(
        &sem,
        &semantic_mesh,
        &WriteOptions {
            textures: TextureEncoding::Png,
            up_axis: UpAxis::Z,
        },
    )?;
    let descriptor = dir.join(format!("{hash}.semantic.txt"));
    std::fs::write(&descriptor, descriptor_text(&a.entries)).map_err(|e| werr(&descriptor, e))?;
    Ok(Hm3dScene {
        stage,
        semantic_mesh,
        descriptor,
        object_ids: a.object_entry.iter().map(|&e| e as u32 + 1).collect(),
    })
}

/// The annotations of a scene, in descriptor order (ids from 1): each room's floor, walls and
/// ceiling, then the objects.
struct Annotations {
    entries: Vec<Entry>,
    /// (room, "floor" | "wall" | "ceiling") → entry
    structure: std::collections::HashMap<(usize, &'static str), usize>,
    /// object (by index) → entry
    object_entry: Vec<usize>,
}

fn annotations(scene: &Scene) -> Annotations {
    let mut entries: Vec<Entry> = Vec::new();
    let mut structure = std::collections::HashMap::new();
    for (ri, _) in scene.rooms.iter().enumerate() {
        for kind in ["floor", "wall", "ceiling"] {
            structure.insert((ri, kind), entries.len());
            entries.push(Entry {
                raw: kind.into(),
                region: ri as i32,
            });
        }
    }
    let mut object_entry = Vec::new();
    for o in &scene.objects {
        let raw = RAW_NAMES
            .iter()
            .find(|(c, _)| *c == o.category)
            .map(|(_, r)| r.to_string())
            .unwrap_or_else(|| o.category.clone());
        object_entry.push(entries.len());
        entries.push(Entry {
            raw,
            region: room_index(scene, &o.bounds.center())
                .map(|r| r as i32)
                .unwrap_or(-1),
        });
    }
    Annotations {
        entries,
        structure,
        object_entry,
    }
}

/// The room holding a point (its footprint, and its height give or take 0.5 m: storeys).
fn room_index(scene: &Scene, p: &Point3<f32>) -> Option<usize> {
    scene.rooms.iter().position(|r| {
        p.x >= r.bounds.min.x
            && p.x <= r.bounds.max.x
            && p.z >= r.bounds.min.z
            && p.z <= r.bounds.max.z
            && p.y >= r.bounds.min.y - 0.5
            && p.y <= r.bounds.max.y + 0.5
    })
}

/// The semantic texture: an atlas of `cells` x `cells` blocks of 4x4 texels, block `i` in
/// annotation `i`'s colour, the rest black.
fn atlas_texture(n_entries: usize, atlas_cells: usize) -> super::super::Texture {
    let side = (atlas_cells * 4) as u32;
    let atlas = image::RgbaImage::from_fn(side, side, |x, y| {
        let slot = (y as usize / 4) * atlas_cells + x as usize / 4;
        let c = if slot < n_entries {
            color_of(slot)
        } else {
            [0, 0, 0]
        };
        image::Rgba([c[0], c[1], c[2], 255])
    });
    super::super::Texture {
        image: std::sync::Arc::new(atlas),
        mips: Vec::new(),
        wrap_u: super::super::WrapMode::ClampToEdge,
        wrap_v: super::super::WrapMode::ClampToEdge,
    }
}

/// Primitive `pi` of the scene as the semantic mesh has it: one vertex per triangle corner,
/// each triangle painted with its annotation (its object's, else its room's floor, wall or
/// ceiling by its normal and height; black where it has none).
fn semantic_primitive(
    scene: &Scene,
    pi: usize,
    prim: &Primitive,
    a: &Annotations,
    paint: SemanticPaint,
    atlas_cells: usize,
) -> Primitive {
    let object = scene.primitive_object.get(pi).copied().unwrap_or(0);
    let mut out = Primitive {
        material: Some(0),
        node: 0,
        colors: (paint == SemanticPaint::VertexColors).then(Vec::new),
        uvs: (paint == SemanticPaint::Texture).then(Vec::new),
        ..Default::default()
    };
    for t in prim.indices.chunks_exact(3) {
        let p: Vec<Point3<f32>> = t.iter().map(|&i| prim.positions[i as usize]).collect();
        let c = Point3::from((p[0].coords + p[1].coords + p[2].coords) / 3.0);
        let n = (p[1] - p[0]).cross(&(p[2] - p[0]));
        let entry = if object > 0 {
            a.object_entry.get(object as usize - 1).copied()
        } else {
            room_index(scene, &c).and_then(|r| {
                let b = &scene.rooms[r].bounds;
                let kind = if n.norm() > 0.0 && n.y.abs() > 0.7 * n.norm() {
                    if c.y < (b.min.y + b.max.y) / 2.0 {
                        "floor"
                    } else {
                        "ceiling"
                    }
                } else {
                    "wall"
                };
                a.structure.get(&(r, kind)).copied()
            })
        };
        let rgb = entry.map(color_of).unwrap_or([0, 0, 0]);
        let lin = [
            srgb_to_linear(rgb[0]),
            srgb_to_linear(rgb[1]),
            srgb_to_linear(rgb[2]),
            1.0,
        ];
        // the texel block of the annotation (the last one: no annotation, black)
        let slot = entry.unwrap_or(a.entries.len());
        let uv = [
            ((slot % atlas_cells) as f32 + 0.5) / atlas_cells as f32,
            ((slot / atlas_cells) as f32 + 0.5) / atlas_cells as f32,
        ];
        for q in p {
            out.indices.push(out.positions.len() as u32);
            out.positions.push(q);
            out.normals.push(if n.norm() > 0.0 {
                n.normalize()
            } else {
                nalgebra::Vector3::y()
            });
            match paint {
                SemanticPaint::VertexColors => out.colors.as_mut().expect("set").push(lin),
                SemanticPaint::Texture => out.uvs.as_mut().expect("set").push(uv),
            }
        }
    }
    out
}

/// The descriptor (`<hash>.semantic.txt`): ids from 1 in entry order, colour, raw name, region.
fn descriptor_text(entries: &[Entry]) -> String {
    let mut txt = String::from("HM3D Semantic Annotations\n");
    for (i, e) in entries.iter().enumerate() {
        let c = color_of(i);
        let _ = writeln!(
            txt,
            "{},{:02X}{:02X}{:02X},\"{}\",{}",
            i + 1,
            c[0],
            c[1],
            c[2],
            e.raw,
            e.region
        );
    }
    txt
}

/// Writes `root/hm3d_annotated_basis.scene_dataset_config.json` covering `stage_globs`
/// (relative to `root`), with HM3D's frame and semantic file templates.
pub fn write_dataset_config(root: &Path, stage_globs: &[String]) -> Result<PathBuf, SceneError> {
    let path = root.join(CONFIG_NAME);
    let json = serde_json::json!({
        "stages": {
            "default_attributes": {
                "origin": [0.0, 0.0, 0.0],
                "up": [0.0, 0.0, 1.0],
                "front": [0.0, 1.0, 0.0],
                "semantic_asset": "%%CONFIG_NAME_AS_ASSET_FILENAME%%.semantic.glb",
                "semantic_descriptor_filename": "%%CONFIG_NAME_AS_ASSET_FILENAME%%.semantic.txt",
                "has_semantic_textures": true,
            },
            "paths": {".glb": stage_globs},
        },
    });
    std::fs::create_dir_all(root)
        .and_then(|_| {
            std::fs::write(
                &path,
                serde_json::to_string_pretty(&json).unwrap_or_default(),
            )
        })
        .map_err(|source| SceneError::WriteFile {
            path: path.clone(),
            source,
        })?;
    Ok(path)
}

/// A 256x256 tile pattern (sRGB) with fine detail, for [`texture_structure`].
pub fn tile_texture(seed: u32) -> image::RgbaImage {
    image::RgbaImage::from_fn(256, 256, |x, y| {
        let tile = ((x / 64) + (y / 64) + seed) % 2;
        let grain = ((x.wrapping_mul(7) ^ y.wrapping_mul(13)).wrapping_add(seed * 31) % 23) as u8;
        let base: [u8; 3] = if tile == 0 {
            [180, 150, 110]
        } else {
            [120, 95, 70]
        };
        let edge = x % 64 < 2 || y % 64 < 2;
        let k = |c: u8| if edge { c / 3 } else { c.saturating_add(grain) };
        image::Rgba([k(base[0]), k(base[1]), k(base[2]), 255])
    })
}

/// Gives the scene's structure (the primitives of no object) `texture` with planar texture
/// coordinates (1 m a tile, projected along each vertex normal's main axis), so that an export
/// carries real textures as HM3D's scans do.
pub fn texture_structure(scene: &mut Scene, texture: image::RgbaImage) {
    let tex = scene.textures.len();
    scene.textures.push(super::super::Texture {
        image: std::sync::Arc::new(texture),
        mips: Vec::new(),
        wrap_u: super::super::WrapMode::Repeat,
        wrap_v: super::super::WrapMode::Repeat,
    });
    let mut remap = std::collections::HashMap::new();
    for (pi, prim) in scene.primitives.iter_mut().enumerate() {
        if scene.primitive_object.get(pi).copied().unwrap_or(0) != 0 {
            continue;
        }
        let old = prim.material;
        let m = *remap.entry(old).or_insert_with(|| {
            let mut mat = old
                .and_then(|m| scene.materials.get(m).cloned())
                .unwrap_or_default();
            mat.name = format!("{}_textured", mat.name);
            mat.base_color_texture = Some(tex);
            scene.materials.push(mat);
            scene.materials.len() - 1
        });
        prim.material = Some(m);
        prim.uvs = Some(
            prim.positions
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let n = prim
                        .normals
                        .get(i)
                        .copied()
                        .unwrap_or_else(nalgebra::Vector3::y);
                    if n.y.abs() >= n.x.abs() && n.y.abs() >= n.z.abs() {
                        [p.x, p.z]
                    } else if n.x.abs() >= n.z.abs() {
                        [p.z, -p.y]
                    } else {
                        [p.x, -p.y]
                    }
                })
                .collect(),
        );
    }
}
