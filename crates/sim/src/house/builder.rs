//! Scenes from boxes and quads, and GLB furniture assets placed into them.

use super::parts::{Placed, Rect};
use crate::scene::{
    categories_in_name, load_scene, LoadOptions, Material, Primitive, Scene, SceneNode,
};
use crate::SceneError;
use nalgebra::{Matrix4, Point3, Vector3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Builds scenes from boxes.
pub(super) struct Builder {
    pub scene: Scene,
    pub materials: HashMap<String, usize>,
}

impl Builder {
    pub(super) fn material(&mut self, name: &str, color: [f32; 4]) -> usize {
        if let Some(&m) = self.materials.get(name) {
            return m;
        }
        self.scene.materials.push(Material {
            name: name.into(),
            base_color: color,
            ..Default::default()
        });
        let m = self.scene.materials.len() - 1;
        self.materials.insert(name.into(), m);
        m
    }
    pub(super) fn node(&mut self, name: &str) -> usize {
        self.scene.nodes.push(SceneNode {
            name: name.into(),
            parent: None,
            world_from_node: Matrix4::identity(),
        });
        self.scene.nodes.len() - 1
    }
    /// A box given by its min/max corner in a local frame, placed by `m`.
    pub(super) fn add_box(
        &mut self,
        node: usize,
        min: [f32; 3],
        max: [f32; 3],
        material: usize,
        m: &Matrix4<f32>,
    ) {
        let faces: [([f32; 3], [usize; 4]); 6] = [
            ([1.0, 0.0, 0.0], [1, 3, 7, 5]),
            ([-1.0, 0.0, 0.0], [0, 4, 6, 2]),
            ([0.0, 1.0, 0.0], [2, 6, 7, 3]),
            ([0.0, -1.0, 0.0], [0, 1, 5, 4]),
            ([0.0, 0.0, 1.0], [4, 5, 7, 6]),
            ([0.0, 0.0, -1.0], [0, 2, 3, 1]),
        ];
        let corner = |i: usize| {
            Point3::new(
                if i & 1 == 0 { min[0] } else { max[0] },
                if i & 2 == 0 { min[1] } else { max[1] },
                if i & 4 == 0 { min[2] } else { max[2] },
            )
        };
        let mut prim = Primitive {
            material: Some(material),
            node,
            ..Default::default()
        };
        let nm = m.fixed_view::<3, 3>(0, 0).into_owned();
        for (n, quad) in faces {
            let base = prim.positions.len() as u32;
            let wn = (nm * Vector3::new(n[0], n[1], n[2])).normalize();
            for &c in &quad {
                prim.positions.push(m.transform_point(&corner(c)));
                prim.normals.push(wn);
            }
            prim.indices
                .extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
        }
        self.scene.primitives.push(prim);
    }
    /// An upward-facing floor or downward-facing ceiling quad over `rect` at height `y`.
    pub(super) fn add_quad(&mut self, node: usize, rect: &Rect, y: f32, up: bool, material: usize) {
        let Rect { x0, z0, x1, z1 } = *rect;
        let mut prim = Primitive {
            material: Some(material),
            node,
            ..Default::default()
        };
        let n = if up { Vector3::y() } else { -Vector3::y() };
        prim.positions = vec![
            Point3::new(x0, y, z0),
            Point3::new(x0, y, z1),
            Point3::new(x1, y, z1),
            Point3::new(x1, y, z0),
        ];
        prim.normals = vec![n; 4];
        prim.indices = if up {
            vec![0, 1, 2, 0, 2, 3]
        } else {
            vec![0, 2, 1, 0, 3, 2]
        };
        self.scene.primitives.push(prim);
    }
}

/// Asset files of a furniture folder by category (first file per category, sorted by name).
pub(super) fn asset_catalog(dir: &Path) -> Result<HashMap<String, PathBuf>, SceneError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| SceneError::Io {
            path: dir.to_path_buf(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .is_some_and(|x| x.eq_ignore_ascii_case("glb") || x.eq_ignore_ascii_case("gltf"))
        })
        .collect();
    files.sort();
    let mut out = HashMap::new();
    for f in files {
        let stem = f.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        if let Some(c) = categories_in_name(stem) {
            // "armchair" is a chair; a real sofa file beats a "lounge sofa" one equally: first wins
            out.entry(c).or_insert(f);
        }
    }
    Ok(out)
}

/// The asset files a house places, each read once however many copies the house has.
#[derive(Default)]
pub(super) struct Assets {
    loaded: HashMap<PathBuf, Scene>,
}

impl Assets {
    fn get(&mut self, path: &Path) -> Result<&Scene, SceneError> {
        if !self.loaded.contains_key(path) {
            let asset = load_scene(
                path,
                &LoadOptions {
                    ignore_sidecar: true,
                    ..Default::default()
                },
            )?;
            self.loaded.insert(path.to_path_buf(), asset);
        }
        Ok(&self.loaded[path])
    }
}

/// Places a GLB asset in the item's slot: scaled to fit the slot's footprint (keeping its
/// proportions; assets that are not real-size are scaled to the slot height), standing on the
/// floor, its +Z front facing into the room.
pub(super) fn add_asset(
    b: &mut Builder,
    assets: &mut Assets,
    node: usize,
    path: &Path,
    item: &Placed,
) -> Result<(), SceneError> {
    let asset = assets.get(path)?;
    let bb = asset.bounds();
    let ext = bb.extents();
    // real-size assets keep their scale; toy-scale ones (height far from the slot's) are
    // scaled to the slot height
    let ratio = item.h / ext.y.max(1e-3);
    let real_size = ext.y > 0.2 && ext.y < 3.0 && (0.6..1.7).contains(&ratio);
    let mut s = if real_size { 1.0 } else { ratio };
    // never wider or deeper than the slot (avoids blocking doors and neighbours)
    let fit = (item.w / (ext.x * s).max(1e-3))
        .min(item.d.max(0.3) / (ext.z * s).max(1e-3))
        .min(1.0);
    if fit < 1.0 && ext.x * s > item.w * 1.3 {
        s *= fit.max(0.5);
    }
    let c = bb.center();
    let m = item.m
        * Matrix4::new_scaling(s)
        * Matrix4::new_translation(&Vector3::new(-c.x, -bb.min.y, -c.z));
    let mat_base = b.scene.materials.len();
    let tex_base = b.scene.textures.len();
    b.scene.textures.extend(asset.textures.iter().cloned());
    b.scene.materials.extend(asset.materials.iter().map(|mt| {
        let mut mt = mt.clone();
        mt.base_color_texture = mt.base_color_texture.map(|t| t + tex_base);
        mt
    }));
    let nm = m.fixed_view::<3, 3>(0, 0).into_owned();
    for p in &asset.primitives {
        let mut q = p.clone();
        q.node = node;
        q.material = p.material.map(|i| i + mat_base);
        for v in q.positions.iter_mut() {
            *v = m.transform_point(v);
        }
        for n in q.normals.iter_mut() {
            *n = (nm * *n).try_normalize(1e-12).unwrap_or(Vector3::y());
        }
        b.scene.primitives.push(q);
    }
    Ok(())
}
