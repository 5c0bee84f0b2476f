//! Panoramic capture: N views at equal yaw steps from the agent's heading (direction 1 ahead,
//! the next ones stepping clockwise), and the forward-facing 3-view set (-60°, 0°, +60°).

use super::renderer::{RenderError, RenderedView, Renderer};
use crate::motion::AgentState;
use crate::Embodiment;

/// One view of a panorama.
#[derive(Debug, Clone)]
pub struct PanoramaView {
    /// 1-based direction number (1 = ahead).
    pub direction: u8,
    /// Clockwise angle from the heading in degrees (0, 60, ... 300).
    pub angle_deg: f32,
    pub view: RenderedView,
}

/// The views of one step.
#[derive(Debug, Clone)]
pub struct Panorama {
    pub views: Vec<PanoramaView>,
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
            .zip(views)
            .map(|((direction, angle_deg), view)| PanoramaView {
                direction,
                angle_deg,
                view,
            })
            .collect(),
    })
}
