//! Panoramic capture: N views at equal yaw steps from the agent's heading (direction 1 ahead,
//! the next ones stepping clockwise), and the forward-facing 3-view set (-60°, 0°, +60°).

use super::{CameraIntrinsics, RenderError, RenderedView, Renderer};
use crate::motion::AgentState;
use crate::Embodiment;
use nalgebra::Isometry3;

/// One view of a panorama.
#[derive(Debug, Clone)]
pub struct PanoramaView {
    /// 1-based direction number (1 = ahead).
    pub direction: u8,
    /// Clockwise angle from the heading in degrees (0, 60, ... 300).
    pub angle_deg: f32,
    /// The pose of the view's camera (camera frame: x right, y up, looking along -z).
    pub world_from_camera: Isometry3<f32>,
    pub view: RenderedView,
}

/// The views of one step.
#[derive(Debug, Clone)]
pub struct Panorama {
    pub views: Vec<PanoramaView>,
    /// The camera model every view was rendered with.
    pub intrinsics: CameraIntrinsics,
    /// The height of the floor under the agent (world y).
    pub floor_y: f32,
}

/// Which views a panorama has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ViewLayout {
    /// `n` views covering 360°.
    Full(u8),
    /// The forward 3-view set of the paper's ablation: directions 6 (-60°), 1 (0°), 2 (+60°).
    ForwardThree,
}

impl ViewLayout {
    /// (direction, clockwise angle in degrees) of each view, left to right for ForwardThree.
    pub fn directions(&self) -> Vec<(u8, f32)> {
        match *self {
            ViewLayout::Full(n) => {
                let n = n.max(1);
                (0..n)
                    .map(|i| (i + 1, i as f32 * 360.0 / n as f32))
                    .collect()
            }
            ViewLayout::ForwardThree => vec![(6, 300.0), (1, 0.0), (2, 60.0)],
        }
    }
}

/// Renders the panorama at the agent's pose.
pub fn capture_panorama(
    renderer: &mut Renderer,
    state: &AgentState,
    embodiment: &Embodiment,
    layout: ViewLayout,
    ground_truth: bool,
) -> Result<Panorama, RenderError> {
    let dirs = layout.directions();
    // clockwise = to the right = decreasing yaw
    let cams: Vec<_> = dirs
        .iter()
        .map(|&(_, a)| state.world_from_camera(embodiment.camera_height, -a.to_radians()))
        .collect();
    let views = renderer.render(&cams, ground_truth)?;
    Ok(Panorama {
        views: dirs
            .into_iter()
            .zip(cams)
            .zip(views)
            .map(
                |(((direction, angle_deg), world_from_camera), view)| PanoramaView {
                    direction,
                    angle_deg,
                    world_from_camera,
                    view,
                },
            )
            .collect(),
        intrinsics: renderer.intrinsics(),
        floor_y: state.position.y,
    })
}
