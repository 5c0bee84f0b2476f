//! The agent's body and camera: HM3D ObjectNav defaults, or read from a URDF.

use crate::EmbodimentError;
use std::path::Path;

/// Size of the agent, its camera and its discrete action magnitudes.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Embodiment {
    /// Collision cylinder radius (m).
    pub radius: f32,
    /// Collision cylinder height (m).
    pub height: f32,
    /// Camera height above the floor (m).
    pub camera_height: f32,
    /// Image width and height (px).
    pub image_width: u32,
    pub image_height: u32,
    /// Horizontal field of view (degrees).
    pub hfov_deg: f32,
    /// MoveAhead distance (m).
    pub forward_step: f32,
    /// TurnLeft / TurnRight angle (degrees).
    pub turn_deg: f32,
    /// LookUp / LookDown angle (degrees).
    pub tilt_deg: f32,
    /// Camera pitch limits (degrees, up positive).
    pub max_pitch_deg: f32,
    /// Highest step the base climbs, and the highest ledge it steps down (m).
    pub max_step_height: f32,
    /// Slide along obstacles instead of stopping (Habitat's `allow_sliding`).
    pub allow_sliding: bool,
}

impl Default for Embodiment {
    /// The HM3D ObjectNav benchmark agent.
    fn default() -> Self {
        Self {
            radius: 0.18,
            height: 0.88,
            camera_height: 0.88,
            image_width: 640,
            image_height: 480,
            hfov_deg: 79.0,
            forward_step: 0.25,
            turn_deg: 30.0,
            tilt_deg: 30.0,
            max_pitch_deg: 60.0,
            max_step_height: 0.2,
            allow_sliding: false,
        }
    }
}

impl Embodiment {
    /// Reads the base footprint and camera height from a URDF.
    ///
    /// The footprint is the base link's collision geometry (cylinder: its radius and length; box:
    /// half its horizontal diagonal and its height; sphere: its radius); the camera height is the
    /// height of `camera_link` above the base link's origin, composed through the fixed joints
    /// between them, plus `base_height` (the base origin's height above the floor, often 0).
    pub fn from_urdf(
        path: &Path,
        camera_link: &str,
        base_link: Option<&str>,
    ) -> Result<Self, EmbodimentError> {
        let urdf_err = |source: crate::error::BoxError| EmbodimentError::Urdf {
            path: path.to_path_buf(),
            source,
        };
        let invalid = |detail: String| EmbodimentError::Invalid {
            path: path.to_path_buf(),
            detail,
        };
        let text = std::fs::read_to_string(path).map_err(|e| urdf_err(e.into()))?;
        let robot = urdf_rs::read_from_string(&text).map_err(|e| urdf_err(e.into()))?;
        let child_links: std::collections::HashSet<&str> =
            robot.joints.iter().map(|j| j.child.link.as_str()).collect();
        let base = match base_link {
            Some(b) => robot
                .links
                .iter()
                .find(|l| l.name == b)
                .ok_or_else(|| invalid(format!("no link named '{b}'")))?,
            None => robot
                .links
                .iter()
                .find(|l| !child_links.contains(l.name.as_str()))
                .ok_or_else(|| invalid("no root link (every link is a joint child)".into()))?,
        };
        let mut e = Embodiment::default();
        let coll = base.collision.first().ok_or_else(|| {
            invalid(format!(
                "the base link '{}' has no <collision> geometry to take the footprint from",
                base.name
            ))
        })?;
        let z0 = coll.origin.xyz[2] as f32;
        match &coll.geometry {
            urdf_rs::Geometry::Cylinder { radius, length } | urdf_rs::Geometry::Capsule { radius, length } => {
                e.radius = *radius as f32;
                e.height = z0 + *length as f32 / 2.0;
            }
            urdf_rs::Geometry::Box { size } => {
                e.radius = ((size[0] * size[0] + size[1] * size[1]).sqrt() / 2.0) as f32;
                e.height = z0 + size[2] as f32 / 2.0;
            }
            urdf_rs::Geometry::Sphere { radius } => {
                e.radius = *radius as f32;
                e.height = z0 + *radius as f32;
            }
            urdf_rs::Geometry::Mesh { filename, .. } => {
                return Err(invalid(format!(
                    "the base link's collision geometry is a mesh ({filename}); use a cylinder or box for the footprint"
                )))
            }
        }
        // walk from the camera link up to the base, summing joint origins (translations composed
        // with rotations)
        if !robot.links.iter().any(|l| l.name == camera_link) {
            let names: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
            return Err(invalid(format!(
                "no link named '{camera_link}' for the camera; the links are: {}",
                names.join(", ")
            )));
        }
        let mut chain = Vec::new();
        let mut cur = camera_link.to_string();
        while cur != base.name {
            let j = robot
                .joints
                .iter()
                .find(|j| j.child.link == cur)
                .ok_or_else(|| {
                    invalid(format!(
                        "the camera link '{camera_link}' is not connected to the base '{}'",
                        base.name
                    ))
                })?;
            chain.push(j);
            cur = j.parent.link.clone();
            if chain.len() > robot.joints.len() {
                return Err(invalid("the joint tree has a cycle".into()));
            }
        }
        let mut p = nalgebra::Vector3::<f64>::zeros();
        for j in chain.iter() {
            let [r, pi, y] = j.origin.rpy.0;
            let rot = nalgebra::Rotation3::from_euler_angles(r, pi, y);
            let t = nalgebra::Vector3::new(j.origin.xyz[0], j.origin.xyz[1], j.origin.xyz[2]);
            p = rot * p + t;
        }
        e.camera_height = p.z as f32;
        if e.radius <= 0.0 || e.height <= 0.0 || e.camera_height <= 0.0 {
            return Err(invalid(format!(
                "the footprint (radius {:.3} m, height {:.3} m) and camera height {:.3} m must be positive",
                e.radius, e.height, e.camera_height
            )));
        }
        e.height = e.height.max(e.camera_height);
        Ok(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROBOT: &str = r#"<?xml version="1.0"?>
<robot name="bot">
  <link name="base_link">
    <collision><origin xyz="0 0 0.25"/><geometry><cylinder radius="0.22" length="0.5"/></geometry></collision>
  </link>
  <link name="mast"/>
  <link name="camera"/>
  <joint name="m" type="fixed"><parent link="base_link"/><child link="mast"/><origin xyz="0 0 0.5"/></joint>
  <joint name="c" type="fixed"><parent link="mast"/><child link="camera"/><origin xyz="0.1 0 0.75"/></joint>
</robot>"#;

    #[test]
    fn defaults_are_hm3d_objectnav() {
        let e = Embodiment::default();
        assert_eq!((e.radius, e.height, e.camera_height), (0.18, 0.88, 0.88));
        assert_eq!(
            (e.image_width, e.image_height, e.hfov_deg),
            (640, 480, 79.0)
        );
    }

    #[test]
    fn reads_footprint_and_camera_height_from_urdf() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bot.urdf");
        std::fs::write(&p, ROBOT).unwrap();
        let e = Embodiment::from_urdf(&p, "camera", None).unwrap();
        assert!((e.radius - 0.22).abs() < 1e-6);
        assert!((e.camera_height - 1.25).abs() < 1e-6);
        assert!(e.height >= 1.25 - 1e-6);
    }

    #[test]
    fn bad_urdf_is_a_clear_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.urdf");
        std::fs::write(&p, "<robot name='x'><link name='a'>").unwrap();
        let err = Embodiment::from_urdf(&p, "camera", None)
            .unwrap_err()
            .to_string();
        assert!(err.contains("URDF"), "{err}");
        std::fs::write(&p, ROBOT).unwrap();
        let err = Embodiment::from_urdf(&p, "lidar", None)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("no link named 'lidar'") && err.contains("camera"),
            "{err}"
        );
        let missing =
            Embodiment::from_urdf(&dir.path().join("none.urdf"), "camera", None).unwrap_err();
        assert!(missing.to_string().contains("cannot read URDF"));
    }
}
