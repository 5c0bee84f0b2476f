//! The pinhole camera of every view: image size and horizontal field of view, the projection
//! the renderer draws with, and the ray through / projection of an image point (glTF camera
//! frame: x right, y up, looking along -z).

use nalgebra::{Matrix4, Perspective3, Point3, Vector3};

/// Image size and field of view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraIntrinsics {
    pub width: u32,
    pub height: u32,
    pub hfov_deg: f32,
}

impl CameraIntrinsics {
    /// Images of at least 1 px and a field of view strictly between 0° and 180°: wgpu panics
    /// on empty textures and the projection is NaN outside.
    pub(super) fn check(&self) -> Result<(), super::error::RenderError> {
        use super::error::RenderError;
        if self.width == 0 || self.height == 0 {
            return Err(RenderError::Limits(format!(
                "{}x{} images: width and height must be at least 1 px",
                self.width, self.height
            )));
        }
        let hfov = self.hfov_deg;
        if !(hfov.is_finite() && hfov > 0.0 && hfov < 180.0) {
            return Err(RenderError::Limits(format!(
                "horizontal field of view {hfov}°: must be above 0° and below 180°"
            )));
        }
        Ok(())
    }

    pub fn vfov_rad(&self) -> f32 {
        let t = (self.hfov_deg.to_radians() * 0.5).tan() * self.height as f32 / self.width as f32;
        2.0 * t.atan()
    }
    /// Projection matrix with wgpu's [0, 1] depth range.
    pub fn projection(&self, near: f32, far: f32) -> Matrix4<f32> {
        let gl = Perspective3::new(
            self.width as f32 / self.height as f32,
            self.vfov_rad(),
            near,
            far,
        )
        .to_homogeneous();
        #[rustfmt::skip]
        let to_wgpu = Matrix4::new(
            1.0, 0.0, 0.0, 0.0,
            0.0, 1.0, 0.0, 0.0,
            0.0, 0.0, 0.5, 0.5,
            0.0, 0.0, 0.0, 1.0,
        );
        to_wgpu * gl
    }
    /// The direction (camera frame: x right, y up, -z forward; z = -1) of the ray through an
    /// image point (x right, y down, in pixels; pixel (u, v)'s centre is (u + 0.5, v + 0.5)):
    /// the inverse of [`CameraIntrinsics::project`].
    pub fn ray_through(&self, x: f32, y: f32) -> Vector3<f32> {
        let fx = self.width as f32 * 0.5 / (self.hfov_deg.to_radians() * 0.5).tan();
        Vector3::new(
            (x - self.width as f32 * 0.5) / fx,
            -(y - self.height as f32 * 0.5) / fx,
            -1.0,
        )
    }

    /// Pixel of a camera-frame point (x right, y up, -z forward), if in front of the camera.
    pub fn project(&self, point_in_camera: &Point3<f32>) -> Option<(f32, f32)> {
        if point_in_camera.z >= -1e-6 {
            return None;
        }
        let fx = self.width as f32 * 0.5 / (self.hfov_deg.to_radians() * 0.5).tan();
        let x = self.width as f32 * 0.5 + fx * point_in_camera.x / -point_in_camera.z;
        let y = self.height as f32 * 0.5 - fx * point_in_camera.y / -point_in_camera.z;
        Some((x, y))
    }
}
