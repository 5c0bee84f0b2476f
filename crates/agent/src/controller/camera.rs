//! RGB-only geometry: where on the floor an image point of a view lies, from the camera model
//! alone (height, pitch, field of view; no depth). The ray through the point is intersected
//! with the floor plane ([`panonav_sim::render::floor_point`]); for an object, the point to use
//! is the bottom of its image box, where it stands.

use nalgebra::Point3;
use panonav_panorama::{dot_center, Dot, DotGrid};
use panonav_sim::render::floor_point;
use panonav_sim::{AgentState, CameraIntrinsics, Embodiment};

/// The camera the controller reasons with.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CameraModel {
    /// Height of the optical centre above the floor (m).
    pub height_m: f32,
    /// Horizontal field of view (degrees).
    pub hfov_deg: f32,
    /// Pitch, up positive (degrees).
    pub pitch_deg: f32,
}

impl CameraModel {
    /// The simulator's camera (level, at the embodiment's camera height).
    pub fn of(e: &Embodiment) -> Self {
        Self {
            height_m: e.camera_height,
            hfov_deg: e.hfov_deg,
            pitch_deg: 0.0,
        }
    }

    fn camera(&self, view_angle_cw_deg: f32) -> nalgebra::Isometry3<f32> {
        let mut s = AgentState::new(Point3::origin(), 0.0);
        s.pitch = self.pitch_deg.to_radians();
        s.world_from_camera(self.height_m, -view_angle_cw_deg.to_radians())
    }

    fn intrinsics(&self, (width, height): (u32, u32)) -> CameraIntrinsics {
        CameraIntrinsics {
            width,
            height,
            hfov_deg: self.hfov_deg,
        }
    }

    /// The floor point seen at `pixel` (x right, y down) of a `size` view turned
    /// `view_angle_cw_deg` clockwise from the heading, in the agent's frame (`[right, ahead]`,
    /// metres); `None` at or above the horizon.
    pub fn floor_offset(
        &self,
        size: (u32, u32),
        view_angle_cw_deg: f32,
        pixel: [f32; 2],
    ) -> Option<[f32; 2]> {
        let p = floor_point(
            &self.camera(view_angle_cw_deg),
            &self.intrinsics(size),
            (pixel[0], pixel[1]),
            0.0,
        )?;
        // the agent at the origin facing -Z: right is +X, ahead is -Z
        Some([p.x, -p.z])
    }

    /// The clockwise bearing (degrees, from the heading) of image column `x` of a view turned
    /// `view_angle_cw_deg` from the heading.
    pub fn column_bearing(&self, size: (u32, u32), view_angle_cw_deg: f32, x: f32) -> f32 {
        let k = self.intrinsics(size);
        let r = k.ray_through(x, size.1 as f32 * 0.5);
        // camera frame: x right, -z ahead
        view_angle_cw_deg + r.x.atan2(-r.z).to_degrees()
    }

    /// The centre of dot `dot` in a `size` image.
    pub fn dot_pixel(grid: DotGrid, dot: Dot, size: (u32, u32)) -> [f32; 2] {
        let (x, y) = dot_center(grid, (dot.row, dot.col), size.0, size.1);
        [x, y]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_points_lie_where_the_camera_model_puts_them() {
        let cam = CameraModel {
            height_m: 0.88,
            hfov_deg: 90.0,
            pitch_deg: 0.0,
        };
        // fx = 320: 88 px below the centre the ray drops atan(88/320), meeting the floor
        // 0.88 * 320 / 88 = 3.2 m ahead
        let p = cam
            .floor_offset((640, 480), 0.0, [320.0, 240.0 + 88.0])
            .unwrap();
        assert!(p[0].abs() < 1e-4 && (p[1] - 3.2).abs() < 1e-3, "{p:?}");
        // the same pixel in the view 90° to the right lies 3.2 m to the right
        let r = cam.floor_offset((640, 480), 90.0, [320.0, 328.0]).unwrap();
        assert!((r[0] - 3.2).abs() < 1e-3 && r[1].abs() < 1e-3, "{r:?}");
        assert!(cam.floor_offset((640, 480), 0.0, [320.0, 200.0]).is_none());
        // the right edge of a 90° view is 45° clockwise
        assert!((cam.column_bearing((640, 480), 0.0, 640.0) - 45.0).abs() < 1e-3);
        assert!((cam.column_bearing((640, 480), 60.0, 0.0) - 15.0).abs() < 1e-3);
    }
}
