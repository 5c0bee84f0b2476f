//! The collision world: the scene's triangles in one `parry3d` mesh, queried with the agent's
//! cylinder and with vertical rays. The only module that touches parry's types.

use crate::scene::Scene;
use crate::Embodiment;
use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use parry3d::query::{Ray, RayCast};
use parry3d::shape::{Cylinder, FeatureId, TriMesh, TriMeshFlags};

/// Collision geometry of a scene.
pub struct CollisionWorld {
    mesh: TriMesh,
    /// The instance id (0 = none) of the object each triangle of `mesh` belongs to.
    triangle_object: Vec<u32>,
}

/// The first surface a ray meets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// Distance (m) along the ray.
    pub distance: f32,
    /// Instance id of the object whose triangle was hit (0: the building or an unnamed part).
    pub instance: u32,
}

impl std::fmt::Debug for CollisionWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CollisionWorld")
            .field("triangles", &self.mesh.indices().len())
            .finish()
    }
}

impl CollisionWorld {
    /// Builds the mesh from every primitive of the scene (degenerate triangles dropped).
    pub fn new(scene: &Scene) -> Self {
        let mut vertices: Vec<Point3<f32>> =
            Vec::with_capacity(scene.primitives.iter().map(|p| p.positions.len()).sum());
        let mut indices: Vec<[u32; 3]> = Vec::with_capacity(scene.triangle_count());
        let mut triangle_object = Vec::with_capacity(scene.triangle_count());
        for (k, p) in scene.primitives.iter().enumerate() {
            let object = scene.primitive_object.get(k).copied().unwrap_or(0);
            let base = vertices.len() as u32;
            vertices.extend_from_slice(&p.positions);
            for t in p.indices.chunks_exact(3) {
                let (a, b, c) = (
                    p.positions[t[0] as usize],
                    p.positions[t[1] as usize],
                    p.positions[t[2] as usize],
                );
                if (b - a).cross(&(c - a)).norm_squared() > 1e-14 {
                    indices.push([base + t[0], base + t[1], base + t[2]]);
                    triangle_object.push(object);
                }
            }
        }
        if indices.is_empty() {
            // a single degenerate-free triangle far away keeps parry's BVH valid
            let b = vertices.len() as u32;
            vertices.extend_from_slice(&[
                Point3::new(1e6, -1e6, 1e6),
                Point3::new(1e6 + 1.0, -1e6, 1e6),
                Point3::new(1e6, -1e6, 1e6 + 1.0),
            ]);
            indices.push([b, b + 1, b + 2]);
            triangle_object.push(0);
        }
        let mesh = TriMesh::with_flags(vertices, indices, TriMeshFlags::empty())
            .expect("a non-empty triangle list always builds a TriMesh");
        Self {
            mesh,
            triangle_object,
        }
    }

    pub fn triangle_count(&self) -> usize {
        self.mesh.indices().len()
    }

    /// Height of the first surface below `(x, from_y, z)` within `max_drop`.
    pub fn ground_below(&self, x: f32, z: f32, from_y: f32, max_drop: f32) -> Option<f32> {
        let ray = Ray::new(Point3::new(x, from_y, z), -Vector3::y());
        self.mesh
            .cast_local_ray(&ray, max_drop, true)
            .map(|toi| from_y - toi)
    }

    /// Height of the first surface above `(x, from_y, z)` within `max_rise`.
    pub fn surface_above(&self, x: f32, z: f32, from_y: f32, max_rise: f32) -> Option<f32> {
        let ray = Ray::new(Point3::new(x, from_y, z), Vector3::y());
        self.mesh
            .cast_local_ray(&ray, max_rise, true)
            .map(|toi| from_y + toi)
    }

    /// The first surface along a ray within `max` metres, with the object it belongs to.
    pub fn ray_hit(&self, origin: Point3<f32>, dir: Vector3<f32>, max: f32) -> Option<RayHit> {
        let d = dir.try_normalize(1e-12)?;
        let hit = self
            .mesh
            .cast_local_ray_and_get_normal(&Ray::new(origin, d), max, true)?;
        // parry numbers back faces after the front ones
        let instance = match hit.feature {
            FeatureId::Face(f) => {
                let n = self.triangle_object.len().max(1);
                self.triangle_object
                    .get(f as usize % n)
                    .copied()
                    .unwrap_or(0)
            }
            _ => 0,
        };
        Some(RayHit {
            distance: hit.time_of_impact,
            instance,
        })
    }

    /// Whether the agent's body, standing on the floor at `foot`, touches no geometry.
    ///
    /// The body is the embodiment's cylinder from `max_step_height` above the floor (so the
    /// floor and climbable steps do not count) to its full height.
    pub fn body_is_clear(&self, foot: &Point3<f32>, e: &Embodiment) -> bool {
        let bottom = e.max_step_height.min(e.height * 0.5);
        let half = ((e.height - bottom) * 0.5).max(0.01);
        let cyl = Cylinder::new(half, e.radius);
        let pos = Isometry3::from_parts(
            Translation3::new(foot.x, foot.y + bottom + half, foot.z),
            Default::default(),
        );
        !parry3d::query::intersection_test(&pos, &cyl, &Isometry3::identity(), &self.mesh)
            .unwrap_or(true)
    }
}
