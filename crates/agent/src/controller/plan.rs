//! From a decision to a floor goal: the goal pixel of the chosen view and where it lies.
//!
//! - found, and the target in the view's parse: approach its floor point (the bottom of its
//!   image box projected onto the floor; a dot-only parse: its dot's bearing at the distance
//!   its class suggests);
//! - the target seen there but not found (far): walk to its floor point;
//! - else the view's walkable dot (free floor farthest away), projected onto the floor;
//! - else (no floor in view) `forward_steps` steps that way.

use super::approach::Sighting;
use super::camera::CameraModel;
use super::odometry::Pose2;
use super::ControllerConfig;
use panonav_panorama::{same_category, Decision, Distance, Dot, DotGrid, LocalDescription};
use serde::Serialize;

/// A distance class as metres, for a parse that gives no floor point (near: within 1.5 m, mid:
/// 1.5 to 3.5 m, far: farther, as the local prompt defines them).
fn class_distance(d: Option<Distance>) -> f32 {
    match d {
        Some(Distance::Near) => 1.0,
        Some(Distance::Mid) | None => 2.5,
        Some(Distance::Far) => 5.0,
    }
}

/// Every object of the target's category in `local` (a view turned `view_angle_cw_deg`), as
/// [`Sighting`]s, nearest first (an object whose floor point is below the image counts as
/// nearest).
pub fn sightings(
    local: &LocalDescription,
    target: &str,
    view_angle_cw_deg: f32,
    size: (u32, u32),
    camera: &CameraModel,
    grid: DotGrid,
) -> Vec<Sighting> {
    let mut out: Vec<Sighting> = local
        .objects
        .iter()
        .filter(|o| same_category(&o.name, target))
        .filter_map(|o| object_sighting(o, view_angle_cw_deg, size, camera, grid))
        .collect();
    let range = |s: &Sighting| s.offset.map_or(0.0, |o| o[0].hypot(o[1]));
    out.sort_by(|a, b| range(a).total_cmp(&range(b)));
    out
}

fn object_sighting(
    o: &panonav_panorama::LocalObject,
    view_angle_cw_deg: f32,
    size: (u32, u32),
    camera: &CameraModel,
    grid: DotGrid,
) -> Option<Sighting> {
    let near = o.distance == Some(Distance::Near);
    let px = o
        .floor_px
        .or_else(|| o.dot.map(|d| CameraModel::dot_pixel(grid, d, size)))?;
    let bearing_deg = camera.column_bearing(size, view_angle_cw_deg, px[0]);
    let offset = match o.floor_px {
        // where it stands, unless that is cut off by the bottom of the image
        Some(fp) if fp[1] < size.1 as f32 - 2.0 => camera.floor_offset(size, view_angle_cw_deg, fp),
        Some(_) => None,
        None => {
            let d = class_distance(o.distance);
            let b = bearing_deg.to_radians();
            Some([d * b.sin(), d * b.cos()])
        }
    };
    Some(Sighting {
        offset,
        bearing_deg,
        near,
        pixel: px,
    })
}

/// Which kind of goal a decision got.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum GoalKind {
    /// Found: approach the target, with looks, and stop there.
    Approach,
    /// The target is seen that way but not found: walk to it.
    Target,
    /// The view's walkable dot.
    Walkable,
    /// No floor goal in the view: straight that way.
    Ahead,
    /// A pixel goal given by the caller ([`super::Controller::goto_pixel`]).
    Pixel,
}

/// The goal of one decision.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GoalPlan {
    pub kind: GoalKind,
    pub direction: u8,
    /// The goal in the agent's frame at the decision (`[right, ahead]`, m).
    pub offset: [f32; 2],
    /// The goal in the odometry frame.
    pub goal: [f32; 2],
    /// The goal pixel in the view, when the goal came from one.
    pub pixel: Option<[f32; 2]>,
    /// The walkable dot, for a walkable goal.
    pub dot: Option<Dot>,
}

#[allow(clippy::too_many_arguments)]
pub(super) fn plan(
    decision: &Decision,
    local: Option<&LocalDescription>,
    target: &str,
    view_angle_cw_deg: f32,
    size: (u32, u32),
    camera: &CameraModel,
    grid: DotGrid,
    config: &ControllerConfig,
    step_m: f32,
    pose: &Pose2,
) -> GoalPlan {
    let polar = |d: f32, bearing_deg: f32| {
        let b = bearing_deg.to_radians();
        [d * b.sin(), d * b.cos()]
    };
    let ahead = polar(config.forward_steps as f32 * step_m, view_angle_cw_deg);
    // the nearest object of the target's category
    let seen = local.and_then(|l| {
        sightings(l, target, view_angle_cw_deg, size, camera, grid)
            .into_iter()
            .next()
    });
    let target_px = seen.map(|s| s.pixel);
    let walkable = local.and_then(|l| l.walkable).and_then(|d| {
        let px = CameraModel::dot_pixel(grid, d, size);
        camera
            .floor_offset(size, view_angle_cw_deg, px)
            .map(|o| (d, px, o))
    });
    // exploration goals are brought in to `max_goal_m`
    let walkable = walkable.map(|(d, px, o)| {
        let r = o[0].hypot(o[1]);
        let k = if r > config.max_goal_m {
            config.max_goal_m / r
        } else {
            1.0
        };
        (d, px, [o[0] * k, o[1] * k])
    });
    let (kind, offset, pixel, dot) = match (decision.found, seen, walkable) {
        (true, Some(s), _) => (
            GoalKind::Approach,
            s.offset.unwrap_or_else(|| polar(1.0, s.bearing_deg)),
            target_px,
            None,
        ),
        // "found" without the target in the parse: approach what is ahead; the looks decide
        (true, None, _) => (GoalKind::Approach, ahead, None, None),
        (false, Some(s), _) => (
            GoalKind::Target,
            s.offset.unwrap_or_else(|| polar(1.0, s.bearing_deg)),
            target_px,
            None,
        ),
        (false, None, Some((d, px, o))) => (GoalKind::Walkable, o, Some(px), Some(d)),
        (false, None, None) => (GoalKind::Ahead, ahead, None, None),
    };
    GoalPlan {
        kind,
        direction: decision.direction,
        offset,
        goal: pose.to_odometry(offset),
        pixel,
        dot,
    }
}
