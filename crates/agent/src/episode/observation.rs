//! From the simulator's rendered panorama to the parser's input: dot-matrix images, and the
//! ground truth (visible objects, depths, room, the dots that see free floor) drawn from the
//! instance and depth passes.

use nalgebra::Isometry3;
use panonav_panorama::answer::Dot;
use panonav_panorama::parser::{
    FloorDot, GroundTruthView, PanoramaInput, ViewInput, VisibleObject,
};
use panonav_panorama::{dot_pixel, draw_dot_matrix, DotGrid};
use panonav_sim::render::{floor_point, Panorama};
use panonav_sim::{CameraIntrinsics, Scene};
use std::collections::HashMap;
use std::sync::Arc;

/// Depth reported where a pixel sees nothing (open space beyond the scene).
const FAR_M: f32 = 10.0;

/// Objects smaller than this many pixels are not reported (a sliver at the image edge).
pub const MIN_OBJECT_PIXELS: u32 = 60;

/// A floor point counts as seen when the depth pass agrees with the floor plane's depth along
/// the dot's ray within this share (and [`FLOOR_DEPTH_SLACK_M`]).
const FLOOR_DEPTH_TOLERANCE: f32 = 0.03;
const FLOOR_DEPTH_SLACK_M: f32 = 0.02;

/// The camera of one view and the floor under it: what [`free_floor_dots`] needs.
pub struct ViewGeometry<'a> {
    pub world_from_camera: &'a Isometry3<f32>,
    pub intrinsics: &'a CameraIntrinsics,
    pub floor_y: f32,
    pub grid: DotGrid,
}

/// Whether pixel `(x, y)` sees free floor: no object, and the depth of the floor plane along
/// its ray.
fn sees_floor(
    g: &ViewGeometry,
    camera_from_world: &Isometry3<f32>,
    ids: &[u32],
    depth: &[f32],
    (w, h): (u32, u32),
    (x, y): (u32, u32),
) -> Option<nalgebra::Point3<f32>> {
    let i = (y.min(h - 1) * w + x.min(w - 1)) as usize;
    if ids.get(i).copied().unwrap_or(1) != 0 {
        return None;
    }
    let seen = depth.get(i).copied().filter(|d| *d > 0.0)?;
    let p = floor_point(
        g.world_from_camera,
        g.intrinsics,
        (x as f32 + 0.5, y as f32 + 0.5),
        g.floor_y,
    )?;
    let expected = -(camera_from_world * p).z;
    ((seen - expected).abs() <= expected * FLOOR_DEPTH_TOLERANCE + FLOOR_DEPTH_SLACK_M).then_some(p)
}

/// The floor under each object: down its box's centre column from below the box to the first
/// pixel that sees free floor (the image height when none does).
pub fn object_floor_points(
    g: &ViewGeometry,
    objects: &mut [VisibleObject],
    ids: &[u32],
    depth: &[f32],
    w: u32,
    h: u32,
) {
    let camera_from_world = g.world_from_camera.inverse();
    for o in objects {
        let x = (o.bbox_px[0] + o.bbox_px[2]) / 2;
        let found = ((o.bbox_px[3] + 1)..h)
            .find(|&y| sees_floor(g, &camera_from_world, ids, depth, (w, h), (x, y)).is_some());
        o.floor_px = Some((x as f32 + 0.5, found.map_or(h as f32, |y| y as f32 + 0.5)));
    }
}

/// The dots whose pixel sees free floor: no object there (instance 0) and a depth equal to
/// the floor plane's along the dot's ray (a wall, a step or anything standing there is nearer).
pub fn free_floor_dots(
    g: &ViewGeometry,
    ids: &[u32],
    depth: &[f32],
    w: u32,
    h: u32,
) -> Vec<FloorDot> {
    let camera_from_world = g.world_from_camera.inverse();
    let eye = g.world_from_camera.translation.vector;
    g.grid
        .dots()
        .filter_map(|(row, col)| {
            let (x, y) = dot_pixel(g.grid, (row, col), w, h);
            let p = sees_floor(g, &camera_from_world, ids, depth, (w, h), (x, y))?;
            let distance_m = ((p.x - eye.x).powi(2) + (p.z - eye.z).powi(2)).sqrt();
            Some(FloorDot {
                dot: Dot { row, col },
                distance_m,
            })
        })
        .collect()
}

/// Builds the ground truth of one view from its instance and depth images.
pub fn ground_truth_view(
    scene: &Scene,
    ids: &[u32],
    depth: &[f32],
    w: u32,
    h: u32,
    room: Option<String>,
) -> GroundTruthView {
    struct Acc {
        n: u32,
        sx: f64,
        sy: f64,
        bbox: [u32; 4],
        depths: Vec<f32>,
    }
    let mut acc: HashMap<u32, Acc> = HashMap::new();
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let id = ids[i];
            if id == 0 {
                continue;
            }
            let a = acc.entry(id).or_insert(Acc {
                n: 0,
                sx: 0.0,
                sy: 0.0,
                bbox: [x, y, x, y],
                depths: Vec::new(),
            });
            a.n += 1;
            a.sx += x as f64;
            a.sy += y as f64;
            a.bbox = [
                a.bbox[0].min(x),
                a.bbox[1].min(y),
                a.bbox[2].max(x),
                a.bbox[3].max(y),
            ];
            a.depths.push(depth[i]);
        }
    }
    let mut objects: Vec<VisibleObject> = acc
        .into_iter()
        .filter(|(id, a)| a.n >= MIN_OBJECT_PIXELS && (*id as usize) <= scene.objects.len())
        .map(|(id, mut a)| {
            a.depths
                .sort_by(|x, y| x.partial_cmp(y).unwrap_or(std::cmp::Ordering::Equal));
            VisibleObject {
                instance_id: id,
                category: scene.objects[id as usize - 1].category.clone(),
                pixel_count: a.n,
                centroid_px: ((a.sx / a.n as f64) as f32, (a.sy / a.n as f64) as f32),
                bbox_px: a.bbox,
                min_depth_m: a.depths[0],
                median_depth_m: a.depths[a.depths.len() / 2],
                floor_px: None,
            }
        })
        .collect();
    objects.sort_by_key(|o| o.instance_id);
    // openness: median depth over the central band (middle third of columns, rows 40-60 %)
    let mut band = Vec::new();
    for y in (h * 2 / 5)..(h * 3 / 5).max(h * 2 / 5 + 1) {
        for x in (w / 3)..(w * 2 / 3).max(w / 3 + 1) {
            let d = depth[(y * w + x) as usize];
            band.push(if d <= 0.0 { FAR_M } else { d.min(FAR_M) });
        }
    }
    band.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    let open_depth_m = band.get(band.len() / 2).copied().unwrap_or(0.0);
    GroundTruthView {
        objects,
        image_width: w,
        image_height: h,
        room,
        open_depth_m,
        free_floor: Vec::new(),
    }
}

/// Dot-matrix images for every view, and ground truth where the panorama carries it.
pub fn panorama_input(
    scene: &Scene,
    pano: &Panorama,
    target: &str,
    grid: DotGrid,
    room: Option<String>,
) -> PanoramaInput {
    let views = pano
        .views
        .iter()
        .map(|v| {
            let rgb = Arc::new(v.view.rgb.clone());
            let dots = Arc::new(draw_dot_matrix(&rgb, grid));
            let (w, h) = (rgb.width(), rgb.height());
            let ground_truth = match (&v.view.instance, &v.view.depth) {
                (Some(ids), Some(d)) => {
                    let mut gt = ground_truth_view(scene, ids, d, w, h, room.clone());
                    let geometry = ViewGeometry {
                        world_from_camera: &v.world_from_camera,
                        intrinsics: &pano.intrinsics,
                        floor_y: pano.floor_y,
                        grid,
                    };
                    gt.free_floor = free_floor_dots(&geometry, ids, d, w, h);
                    object_floor_points(&geometry, &mut gt.objects, ids, d, w, h);
                    // the room a direction shows is the annotated room of its largest object
                    // (seen through a door it differs from the agent's own room)
                    if let Some(big) = gt.objects.iter().max_by_key(|o| o.pixel_count) {
                        if let Some(r) = scene.objects[big.instance_id as usize - 1].room.clone() {
                            gt.room = Some(r);
                        }
                    }
                    Some(gt)
                }
                _ => None,
            };
            ViewInput {
                direction: v.direction,
                angle_deg: v.angle_deg,
                rgb,
                dots,
                ground_truth,
            }
        })
        .collect();
    PanoramaInput {
        views,
        target: target.to_string(),
    }
}
