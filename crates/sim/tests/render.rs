//! The renderer shows what it should: objects where they are, walls without objects, the same
//! pixels twice, and six views that cover the full circle.

use nalgebra::{Point3, Vector3};
use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::render::{capture_panorama, CameraIntrinsics, Renderer, ViewLayout};
use panonav_sim::{AgentState, Embodiment, Scene, Simulator};
use std::sync::Arc;

fn setup() -> (Arc<Scene>, Renderer) {
    panonav_sim::render::ensure_runtime_dir();
    let scene = Arc::new(
        generate_house(&HouseSpec {
            seed: 4,
            rooms: 3,
            furniture_dir: None,
            relocate: None,
            storeys: 1,
        })
        .unwrap(),
    );
    let e = Embodiment::default();
    let r = Renderer::new(
        &scene,
        CameraIntrinsics {
            width: e.image_width,
            height: e.image_height,
            hfov_deg: e.hfov_deg,
        },
    )
    .expect("a renderer (install mesa-vulkan-drivers; CI must not skip rendering)");
    (scene, r)
}

/// A pose `dist` metres from the object's box centre, facing it, on a navigable cell.
fn facing(sim: &Simulator, id: u32, dist: f32) -> AgentState {
    let o = &sim.scene.objects[id as usize - 1];
    let c = o.bounds.center();
    for k in 0..36 {
        let a = k as f32 * 10f32.to_radians();
        let p = Point3::new(c.x + dist * a.cos(), 0.0, c.z + dist * a.sin());
        if let Some(cell) = sim.grid.cell_of(&p) {
            if sim.grid.free[cell] && sim.grid.ground[cell].abs() < 0.05 {
                let d: Vector3<f32> = c - p;
                let yaw = (-d.x).atan2(-d.z);
                return AgentState::new(Point3::new(p.x, 0.0, p.z), yaw);
            }
        }
    }
    panic!("no free pose around {}", o.name);
}

#[test]
fn a_view_facing_an_object_shows_its_instance_id_and_colour_at_the_centre() {
    let (scene, mut r) = setup();
    let e = Embodiment::default();
    let sim = Simulator::new(scene.clone(), e.clone(), 0.05, Some(0.0)).expect("simulator");
    let sofa = scene.objects.iter().find(|o| o.category == "sofa").unwrap();
    let mut s = facing(&sim, sofa.id, 1.6);
    s.pitch = -20f32.to_radians(); // the sofa is low: look down at it
    let cam = s.world_from_camera(e.camera_height, 0.0);
    let v = r.render(&[cam], true).unwrap().remove(0);
    let ids = v.instance.as_ref().unwrap();
    let (w, h) = (e.image_width as usize, e.image_height as usize);
    // the pixel where the box centre projects
    let c = cam.inverse_transform_point(&sofa.bounds.center());
    let (px, py) = r.intrinsics().project(&c).unwrap();
    let (px, py) = (px as usize, py as usize);
    let mut hits = 0;
    for dy in -3i32..=3 {
        for dx in -3i32..=3 {
            let (x, y) = ((px as i32 + dx) as usize, (py as i32 + dy) as usize);
            if ids[y * w + x] == sofa.id {
                hits += 1;
            }
        }
    }
    assert!(
        hits > 40,
        "sofa id at its projected centre: {hits}/49 (px {px},{py} of {w}x{h})"
    );
    // its colour: the procedural sofa is blue fabric
    let p = v.rgb.get_pixel(px as u32, py as u32);
    assert!(
        p[2] > p[0] + 30 && p[2] > p[1],
        "sofa pixel should be blue, got {p:?}"
    );
    let depth = v.depth.as_ref().unwrap()[py * w + px];
    assert!(depth > 0.5 && depth < 2.5, "depth at the sofa {depth}");
}

#[test]
fn a_view_facing_a_wall_is_not_blank_and_has_no_object_pixels() {
    let (scene, mut r) = setup();
    let e = Embodiment::default();
    // 0.4 m in front of the outer wall z = 0 of the first room, looking at it (-Z), in a spot
    // where no furniture stands
    let room = &scene.rooms[0];
    let sim = Simulator::new(scene.clone(), e.clone(), 0.05, Some(0.0)).expect("simulator");
    let mut pose = None;
    for k in 0..80 {
        let x = room.bounds.min.x + 0.4 + k as f32 * 0.05;
        let p = Point3::new(x, 0.0, 0.45);
        let clear = scene
            .objects
            .iter()
            .all(|o| o.bounds.horizontal_distance(&p) > 1.2);
        if clear && sim.grid.cell_of(&p).is_some_and(|c| sim.grid.free[c]) {
            pose = Some(AgentState::new(p, 0.0));
            break;
        }
    }
    let s = pose.expect("a free spot along the wall");
    let v = r
        .render(&[s.world_from_camera(e.camera_height, 0.0)], true)
        .unwrap()
        .remove(0);
    let ids = v.instance.unwrap();
    assert!(ids.iter().all(|&i| i == 0), "a bare wall shows no object");
    // the wall fills the view: every pixel hit it, about 0.45 m away (less the body-to-camera
    // offset), and none shows the background
    let depth = v.depth.unwrap();
    assert!(
        depth.iter().all(|&d| (0.2..0.6).contains(&d)),
        "depth range {:?}",
        depth
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &d| (a.min(d), b.max(d)))
    );
    let px: Vec<_> = v.rgb.pixels().collect();
    let background = image::Rgb([179u8, 188, 197]);
    assert!(
        px.iter().all(|p| p
            .0
            .iter()
            .zip(background.0)
            .any(|(&a, b)| a.abs_diff(b) > 8)),
        "background colour in the view"
    );
    assert!(
        px.iter()
            .map(|p| p[0] as u32 + p[1] as u32 + p[2] as u32)
            .sum::<u32>()
            > 100 * px.len() as u32,
        "not black"
    );
}

#[test]
fn views_are_deterministic_and_six_views_cover_the_circle() {
    let (scene, mut r) = setup();
    let e = Embodiment::default();
    let sim = Simulator::new(scene.clone(), e.clone(), 0.05, Some(0.0)).expect("simulator");
    let s = sim.sample_start(2, None, 0.0).unwrap();
    let a = capture_panorama(&mut r, &s, &e, ViewLayout::Full(6), false).unwrap();
    let b = capture_panorama(&mut r, &s, &e, ViewLayout::Full(6), false).unwrap();
    for (x, y) in a.views.iter().zip(&b.views) {
        assert_eq!(
            x.view.rgb, y.view.rgb,
            "direction {} differs between two runs",
            x.direction
        );
    }
    assert_eq!(a.views.len(), 6);
    assert_eq!(
        a.views.iter().map(|v| v.direction).collect::<Vec<_>>(),
        [1, 2, 3, 4, 5, 6]
    );
    // coverage: every horizontal bearing falls inside some view's HFOV (79° > 60° spacing), and
    // the right edge of view i shows what the left edge of view i+1 shows (overlap, no gap)
    let half = e.hfov_deg / 2.0;
    for deg in 0..360 {
        let inside = a.views.iter().any(|v| {
            let d = ((deg as f32 - v.angle_deg + 540.0) % 360.0) - 180.0;
            d.abs() <= half
        });
        assert!(inside, "bearing {deg}° is in no view");
    }
    // a point at bearing 30° clockwise (between directions 1 and 2) is seen by both
    let fwd = s.forward();
    let right = Vector3::new(-fwd.z, 0.0, fwd.x); // clockwise from above (+Y up)
    let dir = (fwd * 30f32.to_radians().cos() + right * 30f32.to_radians().sin()).normalize();
    let p = s.position + dir * 2.0 + Vector3::new(0.0, e.camera_height, 0.0);
    for v in &a.views[..2] {
        let cam = s.world_from_camera(e.camera_height, -v.angle_deg.to_radians());
        let (x, _) = r
            .intrinsics()
            .project(&cam.inverse_transform_point(&p))
            .unwrap();
        assert!(
            x >= 0.0 && x < e.image_width as f32,
            "direction {} misses the 30° bearing (x {x})",
            v.direction
        );
    }
    // and the second view's point is on its left half, the first's on its right half
    let cam1 = s.world_from_camera(e.camera_height, 0.0);
    let (x1, _) = r
        .intrinsics()
        .project(&cam1.inverse_transform_point(&p))
        .unwrap();
    assert!(
        x1 > e.image_width as f32 / 2.0,
        "30° clockwise is to the right in direction 1"
    );
}

#[test]
fn a_floor_pixel_projects_where_the_rendered_depth_puts_it() {
    use panonav_sim::render::floor_point;
    let (scene, mut r) = setup();
    let e = Embodiment::default();
    let sim = Simulator::new(scene.clone(), e.clone(), 0.05, Some(0.0)).unwrap();
    let k = CameraIntrinsics {
        width: e.image_width,
        height: e.image_height,
        hfov_deg: e.hfov_deg,
    };
    let start = sim.sample_start(3, None, 0.0).unwrap();
    let mut checked = 0;
    for pitch_deg in [0.0f32, -30.0] {
        for k_yaw in 0..6 {
            let mut s = start;
            s.yaw += k_yaw as f32 * std::f32::consts::FRAC_PI_3;
            s.pitch = pitch_deg.to_radians();
            let cam = s.world_from_camera(e.camera_height, 0.0);
            let v = r.render(&[cam], true).unwrap().remove(0);
            let depth = v.depth.unwrap();
            for row in (0..k.height).step_by(12) {
                for col in (0..k.width).step_by(12) {
                    let d = depth[(row * k.width + col) as usize];
                    if d <= 0.0 {
                        continue;
                    }
                    // where the renderer's depth puts the pixel's surface
                    let (x, y) = (col as f32 + 0.5, row as f32 + 0.5);
                    let surface = cam * Point3::from(k.ray_through(x, y) * d);
                    if surface.y.abs() > 0.005 {
                        continue; // not the floor
                    }
                    let p = floor_point(&cam, &k, (x, y), 0.0)
                        .expect("a floor pixel's ray meets the floor");
                    let err = (p - surface).norm();
                    assert!(
                        err < 0.01 * (1.0 + d),
                        "pixel ({col}, {row}) pitch {pitch_deg}: floor point {p:?}, rendered \
                         surface {surface:?} ({err:.3} m apart)"
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 200, "only {checked} floor pixels checked");
}
