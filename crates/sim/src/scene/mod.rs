//! Mesh scenes: what a loaded glTF/GLB file becomes.
//!
//! A [`Scene`] holds world-space triangle primitives (positions, normals, UVs, vertex colours)
//! with their materials and decoded textures for the renderer, the node tree with names for
//! object detection, and the object instances with world bounding boxes.

pub mod basisu;
pub(crate) mod categories;
mod frame;
mod gltf;
pub mod hm3d;
mod objects;
mod write;

pub use categories::{canonical_category, categories_in_name, CATEGORY_VOCABULARY};
pub use frame::UpAxis;
pub use gltf::{load_scene, parse_scene_bytes, LoadLimits, LoadOptions, SUPPORTED_EXTENSIONS};
pub use objects::{sidecar_path, ObjectInstance, ObjectsSidecar, SidecarObject, SidecarRoom};
pub use write::{write_glb, write_glb_with, TextureEncoding, WriteOptions};

use nalgebra::{Matrix4, Point3, Vector3};
use std::path::PathBuf;
use std::sync::Arc;

/// An axis-aligned box in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Aabb {
    pub min: Point3<f32>,
    pub max: Point3<f32>,
}

impl Aabb {
    /// The empty box (min > max), the identity of [`Aabb::union`].
    pub fn empty() -> Self {
        Self {
            min: Point3::new(f32::INFINITY, f32::INFINITY, f32::INFINITY),
            max: Point3::new(f32::NEG_INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY),
        }
    }
    pub fn new(min: Point3<f32>, max: Point3<f32>) -> Self {
        Self { min, max }
    }
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x || self.min.y > self.max.y || self.min.z > self.max.z
    }
    pub fn grow(&mut self, p: &Point3<f32>) {
        self.min = self.min.inf(p);
        self.max = self.max.sup(p);
    }
    pub fn union(&self, other: &Aabb) -> Aabb {
        Aabb {
            min: self.min.inf(&other.min),
            max: self.max.sup(&other.max),
        }
    }
    pub fn center(&self) -> Point3<f32> {
        nalgebra::center(&self.min, &self.max)
    }
    pub fn extents(&self) -> Vector3<f32> {
        self.max - self.min
    }
    /// Distance in the horizontal (x, z) plane from `p` to the box (0 inside its footprint).
    pub fn horizontal_distance(&self, p: &Point3<f32>) -> f32 {
        let dx = (self.min.x - p.x).max(0.0).max(p.x - self.max.x);
        let dz = (self.min.z - p.z).max(0.0).max(p.z - self.max.z);
        (dx * dx + dz * dz).sqrt()
    }
    /// Euclidean distance from `p` to the box (0 inside).
    pub fn distance(&self, p: &Point3<f32>) -> f32 {
        let dx = (self.min.x - p.x).max(0.0).max(p.x - self.max.x);
        let dy = (self.min.y - p.y).max(0.0).max(p.y - self.max.y);
        let dz = (self.min.z - p.z).max(0.0).max(p.z - self.max.z);
        (dx * dx + dy * dy + dz * dz).sqrt()
    }
    /// The box of the eight corners of `self` transformed by `m`.
    pub fn transformed(&self, m: &Matrix4<f32>) -> Aabb {
        let mut out = Aabb::empty();
        for i in 0..8 {
            let c = Point3::new(
                if i & 1 == 0 { self.min.x } else { self.max.x },
                if i & 2 == 0 { self.min.y } else { self.max.y },
                if i & 4 == 0 { self.min.z } else { self.max.z },
            );
            out.grow(&m.transform_point(&c));
        }
        out
    }
}

/// How a material treats alpha, as glTF defines it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum AlphaMode {
    Opaque,
    /// Fragments with alpha below the cutoff are discarded.
    Mask(f32),
    /// Rendered as opaque by the headless renderer (order-independent transparency is not
    /// implemented): alpha is ignored.
    Blend,
}

/// A glTF material reduced to what the renderer uses.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    pub name: String,
    /// Linear RGBA base colour factor.
    pub base_color: [f32; 4],
    /// Index into [`Scene::textures`] of the sRGB base-colour texture.
    pub base_color_texture: Option<usize>,
    pub alpha_mode: AlphaMode,
    pub double_sided: bool,
    /// `KHR_materials_unlit`: the base colour is shown as it is, without lighting.
    pub unlit: bool,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            name: "default".into(),
            base_color: [1.0, 1.0, 1.0, 1.0],
            base_color_texture: None,
            alpha_mode: AlphaMode::Opaque,
            double_sided: false,
            unlit: false,
        }
    }
}

/// How a texture repeats outside [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WrapMode {
    Repeat,
    MirroredRepeat,
    ClampToEdge,
}

/// A decoded texture (sRGB RGBA8) with its sampler's wrap modes.
#[derive(Debug, Clone)]
pub struct Texture {
    pub image: Arc<image::RgbaImage>,
    /// The file's own smaller mip levels (Basis Universal and KTX2 textures carry them), each
    /// half the one before; empty when the renderer builds the chain from `image`.
    pub mips: Vec<Arc<image::RgbaImage>>,
    pub wrap_u: WrapMode,
    pub wrap_v: WrapMode,
}

impl Texture {
    /// Whether `other` shows the same image with the same mip chain (the same decoded image,
    /// or equal pixels: a generated house places each furniture asset's textures once per copy).
    pub fn same_image(&self, other: &Texture) -> bool {
        let same = |a: &Arc<image::RgbaImage>, b: &Arc<image::RgbaImage>| {
            Arc::ptr_eq(a, b) || (a.dimensions() == b.dimensions() && a.as_raw() == b.as_raw())
        };
        same(&self.image, &other.image)
            && self.mips.len() == other.mips.len()
            && self.mips.iter().zip(&other.mips).all(|(a, b)| same(a, b))
    }
}

/// One triangle list in the world frame, with one material.
#[derive(Debug, Clone, Default)]
pub struct Primitive {
    pub positions: Vec<Point3<f32>>,
    pub normals: Vec<Vector3<f32>>,
    /// Base-colour texture coordinates (texture transform already applied).
    pub uvs: Option<Vec<[f32; 2]>>,
    /// Linear RGBA vertex colours (`COLOR_0`).
    pub colors: Option<Vec<[f32; 4]>>,
    /// Triangle list indices into the vertex arrays.
    pub indices: Vec<u32>,
    pub material: Option<usize>,
    /// Index into [`Scene::nodes`] of the node that draws this primitive.
    pub node: usize,
}

impl Primitive {
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }
    pub fn bounds(&self) -> Aabb {
        let mut b = Aabb::empty();
        for p in &self.positions {
            b.grow(p);
        }
        b
    }
}

/// A node of the scene graph, kept for names and object membership.
#[derive(Debug, Clone)]
pub struct SceneNode {
    pub name: String,
    pub parent: Option<usize>,
    pub world_from_node: Matrix4<f32>,
}

/// A loaded scene: everything the renderer, the collision world and the object index need.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    pub source: PathBuf,
    pub primitives: Vec<Primitive>,
    pub materials: Vec<Material>,
    pub textures: Vec<Texture>,
    pub nodes: Vec<SceneNode>,
    /// Object instances; instance id `i + 1` is `objects[i]` (id 0 means "no object").
    pub objects: Vec<ObjectInstance>,
    /// For each primitive, the instance id of the object it belongs to (0 = none).
    pub primitive_object: Vec<u32>,
    /// Annotated rooms (from the sidecar or the house generator), for ground truth.
    pub rooms: Vec<Room>,
    /// What the loader repaired or dropped (non-finite vertices, ...): shown to the user.
    pub warnings: Vec<String>,
    /// The HM3D semantic annotation the objects and rooms came from, when one did.
    pub semantics: Option<hm3d::SemanticsInfo>,
}

/// An annotated room: a name ("kitchen") and its floor-plan box.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Room {
    pub name: String,
    pub bounds: Aabb,
}

impl Scene {
    pub fn triangle_count(&self) -> usize {
        self.primitives.iter().map(Primitive::triangle_count).sum()
    }
    pub fn bounds(&self) -> Aabb {
        self.primitives
            .iter()
            .fold(Aabb::empty(), |b, p| b.union(&p.bounds()))
    }
    /// Sorted, de-duplicated categories of the scene's objects.
    pub fn categories(&self) -> Vec<String> {
        let mut c: Vec<String> = self.objects.iter().map(|o| o.category.clone()).collect();
        c.sort();
        c.dedup();
        c
    }
    /// The instances a target word names: its canonical category, or (open vocabulary) any
    /// object whose node name contains the word. An unknown target is an error listing what
    /// the scene has.
    pub fn find_target(&self, target: &str) -> Result<Vec<&ObjectInstance>, crate::SceneError> {
        let canonical = canonical_category(target);
        let by_category: Vec<&ObjectInstance> = self
            .objects
            .iter()
            .filter(|o| o.category == canonical)
            .collect();
        if !by_category.is_empty() {
            return Ok(by_category);
        }
        let word = canonical.replace(' ', "");
        let by_name: Vec<&ObjectInstance> = if word.is_empty() {
            vec![]
        } else {
            self.objects
                .iter()
                .filter(|o| {
                    o.name
                        .to_lowercase()
                        .chars()
                        .filter(|c| c.is_alphanumeric())
                        .collect::<String>()
                        .contains(&word)
                })
                .collect()
        };
        if !by_name.is_empty() {
            return Ok(by_name);
        }
        let cats = self.categories();
        Err(crate::SceneError::UnknownTarget {
            target: target.to_string(),
            available: if cats.is_empty() {
                "no recognised objects (name nodes after their category, e.g. 'sofa_1', or add a scene.objects.json sidecar)".into()
            } else {
                cats.join(", ")
            },
        })
    }
    /// The annotated room whose footprint holds `p`, if any; where footprints of several
    /// storeys hold it, the one whose height span holds it (0.5 m of slack below).
    pub fn room_at(&self, p: &Point3<f32>) -> Option<&Room> {
        let mut holding = self.rooms.iter().filter(|r| {
            p.x >= r.bounds.min.x
                && p.x <= r.bounds.max.x
                && p.z >= r.bounds.min.z
                && p.z <= r.bounds.max.z
        });
        let first = holding.next()?;
        let storey = |r: &&Room| p.y >= r.bounds.min.y - 0.5 && p.y <= r.bounds.max.y;
        if storey(&first) {
            return Some(first);
        }
        holding.find(storey).or(Some(first))
    }
    /// Instance id (1-based) of an object.
    pub fn instance_id(&self, object_index: usize) -> u32 {
        object_index as u32 + 1
    }
}
