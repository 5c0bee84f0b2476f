//! Scenes made of axis-aligned boxes, built in memory: walls, floors and objects with exactly
//! the geometry a test reasons about.

#![allow(dead_code)]

use nalgebra::{Matrix4, Point3, Vector3};
use panonav_sim::scene::{canonical_category, Aabb, Material, Primitive, Scene, SceneNode};
use panonav_sim::ObjectInstance;

/// A scene under construction: `wall` adds building geometry, `object` a named object.
pub struct BoxScene {
    scene: Scene,
}

impl Default for BoxScene {
    fn default() -> Self {
        Self::new()
    }
}

impl BoxScene {
    pub fn new() -> Self {
        let mut scene = Scene::default();
        scene.materials.push(Material::default());
        scene.nodes.push(SceneNode {
            name: "building".into(),
            parent: None,
            world_from_node: Matrix4::identity(),
        });
        Self { scene }
    }

    fn add_box(&mut self, node: usize, min: [f32; 3], max: [f32; 3], object: u32) {
        let c = |i: usize| {
            Point3::new(
                if i & 1 == 0 { min[0] } else { max[0] },
                if i & 2 == 0 { min[1] } else { max[1] },
                if i & 4 == 0 { min[2] } else { max[2] },
            )
        };
        // each face wound counter-clockwise seen from outside, with its normal
        let faces: [([usize; 4], [f32; 3]); 6] = [
            ([1, 3, 7, 5], [1.0, 0.0, 0.0]),
            ([0, 4, 6, 2], [-1.0, 0.0, 0.0]),
            ([2, 6, 7, 3], [0.0, 1.0, 0.0]),
            ([0, 1, 5, 4], [0.0, -1.0, 0.0]),
            ([4, 5, 7, 6], [0.0, 0.0, 1.0]),
            ([0, 2, 3, 1], [0.0, 0.0, -1.0]),
        ];
        let mut p = Primitive {
            material: Some(0),
            node,
            ..Default::default()
        };
        for (q, n) in faces {
            let b = p.positions.len() as u32;
            for i in q {
                p.positions.push(c(i));
                p.normals.push(Vector3::from(n));
            }
            p.indices
                .extend_from_slice(&[b, b + 1, b + 2, b, b + 2, b + 3]);
        }
        self.scene.primitives.push(p);
        self.scene.primitive_object.push(object);
    }

    /// Building geometry (floors, walls, slabs): no object.
    pub fn wall(mut self, min: [f32; 3], max: [f32; 3]) -> Self {
        self.add_box(0, min, max, 0);
        self
    }

    /// An object of `category` (its node is named after it): one box.
    pub fn object(mut self, category: &str, min: [f32; 3], max: [f32; 3]) -> Self {
        let id = self.scene.objects.len() as u32 + 1;
        let node = self.scene.nodes.len();
        let name = format!("{category}_{id}");
        self.scene.nodes.push(SceneNode {
            name: name.clone(),
            parent: None,
            world_from_node: Matrix4::identity(),
        });
        self.add_box(node, min, max, id);
        self.scene.objects.push(ObjectInstance {
            id,
            category: canonical_category(category),
            name,
            node: Some(node),
            bounds: Aabb::new(Point3::from(min), Point3::from(max)),
            room: None,
            raw_category: None,
            source_id: None,
        });
        self
    }

    pub fn build(self) -> Scene {
        self.scene
    }
}
