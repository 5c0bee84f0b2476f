//! View-frustum culling: the renderer skips the parts of the scene a view cannot see, so that
//! each of a panorama's views processes only the geometry in front of it (on a software
//! rasteriser, vertex work is a large share of a big scene's frame time).

use nalgebra::{Matrix4, Vector4};

/// The six planes of a clip-space frustum (wgpu's: x, y in [-1, 1], z in [0, 1]), each
/// `(a, b, c, d)` with `a·x + b·y + c·z + d >= 0` inside.
#[derive(Debug, Clone, Copy)]
pub struct Frustum {
    planes: [Vector4<f32>; 6],
}

impl Frustum {
    /// The frustum of a world-to-clip matrix (Gribb and Hartmann's plane extraction).
    pub fn from_clip_from_world(m: &Matrix4<f32>) -> Self {
        let r = |i: usize| m.row(i).transpose();
        let (r0, r1, r2, r3) = (r(0), r(1), r(2), r(3));
        Self {
            planes: [r3 + r0, r3 - r0, r3 + r1, r3 - r1, r2, r3 - r2],
        }
    }

    /// Whether any part of the box `[min, max]` may be inside (conservative: never false for a
    /// visible box).
    pub fn intersects_box(&self, min: &[f32; 3], max: &[f32; 3]) -> bool {
        self.planes.iter().all(|p| {
            // the box corner farthest along the plane's normal
            let x = if p.x >= 0.0 { max[0] } else { min[0] };
            let y = if p.y >= 0.0 { max[1] } else { min[1] };
            let z = if p.z >= 0.0 { max[2] } else { min[2] };
            p.x * x + p.y * y + p.z * z + p.w >= 0.0
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Point3, Vector3};

    #[test]
    fn boxes_in_front_are_kept_and_boxes_behind_or_aside_are_culled() {
        // a camera at the origin looking along -Z, 90° field of view, wgpu depth range
        let proj = nalgebra::Perspective3::new(1.0, std::f32::consts::FRAC_PI_2, 0.05, 100.0)
            .to_homogeneous();
        // map OpenGL's z in [-1, 1] to wgpu's [0, 1]
        let gl_to_wgpu = Matrix4::new(
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.0, 0.0, 0.0, 1.0,
        );
        let view = Isometry3::look_at_rh(
            &Point3::origin(),
            &Point3::new(0.0, 0.0, -1.0),
            &Vector3::y(),
        );
        let f = Frustum::from_clip_from_world(&(gl_to_wgpu * proj * view.to_homogeneous()));
        assert!(
            f.intersects_box(&[-0.5, -0.5, -5.5], &[0.5, 0.5, -4.5]),
            "ahead"
        );
        assert!(
            !f.intersects_box(&[-0.5, -0.5, 4.5], &[0.5, 0.5, 5.5]),
            "behind"
        );
        assert!(
            !f.intersects_box(&[20.0, -0.5, -5.5], &[21.0, 0.5, -4.5]),
            "far right"
        );
        assert!(
            !f.intersects_box(&[-0.5, -0.5, -205.0], &[0.5, 0.5, -201.0]),
            "beyond far"
        );
        // a wall that spans the view from behind to ahead is kept
        assert!(f.intersects_box(&[-10.0, -1.0, -10.0], &[10.0, 1.0, 10.0]));
    }
}
