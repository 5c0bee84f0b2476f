//! From the simulator's rendered panorama to the parser's input: dot-matrix images, and the
//! ground truth (visible objects, depths, room) drawn from the instance and depth passes.

use panonav_panorama::parser::{GroundTruthView, PanoramaInput, ViewInput, VisibleObject};
use panonav_panorama::{draw_dot_matrix, DotGrid};
use panonav_sim::render::Panorama;
use panonav_sim::Scene;
use std::collections::HashMap;
use std::sync::Arc;

/// Depth reported where a pixel sees nothing (open space beyond the scene).
const FAR_M: f32 = 10.0;

/// Objects smaller than this many pixels are not reported (a sliver at the image edge).
pub const MIN_OBJECT_PIXELS: u32 = 60;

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
