//! From a pixel to the floor: the ray through an image point of a view, intersected with the
//! floor plane. RGB-only geometry: the camera model (its pose from the agent's pose, height
//! and pitch; its intrinsics) and nothing else, no depth. For an object, the image point to
//! use is the bottom of its image box, where it stands on the floor.

use super::CameraIntrinsics;
use nalgebra::{Isometry3, Point3};

/// The point of the floor plane `y = floor_y` (world frame) seen at image point `(x, y)` of a
/// view (pixels, x right, y down; pixel (u, v)'s centre is (u + 0.5, v + 0.5)), or `None`
/// when that ray does not go down to the floor (at or above the horizon, or the camera is not
/// above the floor).
pub fn floor_point(
    world_from_camera: &Isometry3<f32>,
    intrinsics: &CameraIntrinsics,
    image_point: (f32, f32),
    floor_y: f32,
) -> Option<Point3<f32>> {
    let dir = world_from_camera * intrinsics.ray_through(image_point.0, image_point.1);
    let origin = Point3::from(world_from_camera.translation.vector);
    let drop = floor_y - origin.y;
    // the ray must go down, from above the floor
    if !(dir.y < -1e-6 && drop < 0.0) {
        return None;
    }
    let t = drop / dir.y;
    t.is_finite().then(|| origin + dir * t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AgentState;

    #[test]
    fn the_centre_row_below_the_horizon_meets_the_floor_where_trigonometry_says() {
        let k = CameraIntrinsics {
            width: 640,
            height: 480,
            hfov_deg: 90.0,
        };
        // camera 1 m above the floor at the origin, looking along -Z, level
        let pose = AgentState::new(Point3::new(0.0, 0.0, 0.0), 0.0);
        let cam = pose.world_from_camera(1.0, 0.0);
        // fx = 320: 320 px below the centre the ray drops 45°, meeting the floor 1 m ahead
        // (the image is only 480 high: use 160 px, which drops atan(0.5))
        let p = floor_point(&cam, &k, (320.0, 240.0 + 160.0), 0.0).unwrap();
        assert!(p.x.abs() < 1e-5 && p.y.abs() < 1e-6, "{p:?}");
        assert!((p.z + 2.0).abs() < 1e-4, "{p:?}");
        // the horizon and above it never meet the floor
        assert!(floor_point(&cam, &k, (320.0, 240.0), 0.0).is_none());
        assert!(floor_point(&cam, &k, (320.0, 10.0), 0.0).is_none());
        // a pixel to the right lands to the right (+X when facing -Z)
        let r = floor_point(&cam, &k, (480.0, 400.0), 0.0).unwrap();
        assert!(r.x > 0.9 && (r.z + 2.0).abs() < 1e-4, "{r:?}");
        // project() takes the floor point back to the same pixel
        let back = k
            .project(&(cam.inverse() * r))
            .expect("in front of the camera");
        assert!((back.0 - 480.0).abs() < 1e-3 && (back.1 - 400.0).abs() < 1e-3);
    }
}
