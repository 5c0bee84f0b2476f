//! What the render examples share: the renderer of the speed goals (six 640x480 views at 79°
//! per panorama) and the walk an episode's panoramas follow.

use panonav_sim::render::{CameraIntrinsics, Renderer};
use panonav_sim::scene::Scene;
use panonav_sim::{Action, AgentState, Simulator};

/// A renderer of 640x480 views with a 79° horizontal field of view; `PANONAV_OCCLUSION=off`
/// turns its occlusion culling of large scenes off (to compare).
pub fn renderer(scene: &Scene) -> Renderer {
    let mut r = Renderer::new(
        scene,
        CameraIntrinsics {
            width: 640,
            height: 480,
            hfov_deg: 79.0,
        },
    )
    .expect("renderer");
    r.set_occlusion_culling(std::env::var("PANONAV_OCCLUSION").map_or(true, |v| v != "off"));
    r
}

/// A collision-checked random walk, a panorama pose every 4 steps (60 % forward, 20 % each
/// turn), as an episode's panoramas follow each other; seeded, so every run walks the same way.
pub struct Walk {
    rng: u64,
}

impl Walk {
    pub fn new() -> Self {
        Self {
            rng: 0x9E37_79B9_7F4A_7C15,
        }
    }

    /// Takes the next 4 steps of `sim` and returns where they end.
    pub fn next(&mut self, sim: &mut Simulator) -> AgentState {
        for _ in 0..4 {
            // xorshift
            self.rng ^= self.rng << 13;
            self.rng ^= self.rng >> 7;
            self.rng ^= self.rng << 17;
            sim.step(match self.rng % 10 {
                0..=5 => Action::MoveAhead,
                6 | 7 => Action::TurnLeft,
                _ => Action::TurnRight,
            });
        }
        *sim.state()
    }
}
