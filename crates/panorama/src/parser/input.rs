//! What a scene parser gets: the views of one panorama (RGB, dot matrix, and optionally
//! simulator ground truth) and the target.

use crate::answer::Dot;
use crate::direction::Direction;
use image::RgbImage;
use std::sync::Arc;

/// One object visible in a view, from the simulator's instance and depth images.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VisibleObject {
    pub instance_id: u32,
    /// Category name in any spelling ("couch", "tv_monitor"); canonicalised by the parser.
    pub category: String,
    pub pixel_count: u32,
    /// Mean pixel position (x, y).
    pub centroid_px: (f32, f32),
    /// Bounding box (x0, y0, x1, y1), pixels.
    pub bbox_px: [u32; 4],
    pub min_depth_m: f32,
    pub median_depth_m: f32,
    /// The image point of the floor under the object: the first pixel below its image box,
    /// in the box's centre column, that sees free floor (under a wall-mounted tv, in front of
    /// whatever stands before it); `y` = the image height when that floor is below the image.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor_px: Option<(f32, f32)>,
}

/// A dot of the view's dot matrix whose pixel sees free floor (no object), from the depth pass.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FloorDot {
    pub dot: Dot,
    /// Horizontal distance from the camera to the floor point the dot sees (m).
    pub distance_m: f32,
}

/// Ground truth of one view, filled by the simulator.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GroundTruthView {
    pub objects: Vec<VisibleObject>,
    pub image_width: u32,
    pub image_height: u32,
    /// Annotated room of the camera position, if the scene has room annotations.
    pub room: Option<String>,
    /// Median depth of the central band of the view: how open the direction is.
    pub open_depth_m: f32,
    /// The dots that see free floor, with their distances.
    #[serde(default)]
    pub free_floor: Vec<FloorDot>,
}

/// One view of the panorama.
#[derive(Debug, Clone)]
pub struct ViewInput {
    /// Direction number 1..=6.
    pub direction: u8,
    /// Clockwise angle from the heading, degrees ((direction - 1) * 60).
    pub angle_deg: f32,
    pub rgb: Arc<RgbImage>,
    /// The SCAFFOLD dot-matrix image of `rgb`.
    pub dots: Arc<RgbImage>,
    pub ground_truth: Option<GroundTruthView>,
}

impl ViewInput {
    /// How the view is named in prompts: "direction 2 (60° right)".
    pub fn label(&self) -> String {
        match Direction::new(self.direction) {
            Ok(d) if (d.angle_deg_clockwise() - self.angle_deg.rem_euclid(360.0)).abs() < 0.5 => {
                d.label()
            }
            _ => {
                let a = self.angle_deg.rem_euclid(360.0);
                if a > 180.0 {
                    format!("direction {} ({:.0}° left)", self.direction, 360.0 - a)
                } else if a == 0.0 {
                    format!("direction {} (ahead)", self.direction)
                } else {
                    format!("direction {} ({a:.0}° right)", self.direction)
                }
            }
        }
    }
}

/// The panorama observation of one step.
#[derive(Debug, Clone)]
pub struct PanoramaInput {
    pub views: Vec<ViewInput>,
    /// Target object category, as the episode names it.
    pub target: String,
}
