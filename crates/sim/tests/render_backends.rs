//! Both software backends a CPU-only machine has (Vulkan lavapipe, GL llvmpipe) render the
//! ground truth: depth in metres and instance ids, the same on both. (The GL backend once
//! panicked here: its ground-truth depth target used a format GLES cannot render to.)
//!
//! One test in its own binary: it switches `WGPU_BACKEND`, which no other thread reads.

use nalgebra::{Isometry3, Point3, Vector3};
use panonav_sim::render::{CameraIntrinsics, Renderer};
use panonav_sim::scene::{Material, Primitive, Scene, SceneNode};
use panonav_sim::{Aabb, ObjectInstance};

/// A wall (object 1, "picture") 3 m in front of a camera at the origin looking along -z.
fn wall_scene() -> Scene {
    let mut s = Scene::default();
    s.materials.push(Material {
        base_color: [0.8, 0.2, 0.2, 1.0],
        ..Default::default()
    });
    s.nodes.push(SceneNode {
        name: "picture".into(),
        parent: None,
        world_from_node: nalgebra::Matrix4::identity(),
    });
    let z = -3.0;
    s.primitives.push(Primitive {
        positions: vec![
            Point3::new(-5.0, -5.0, z),
            Point3::new(5.0, -5.0, z),
            Point3::new(5.0, 5.0, z),
            Point3::new(-5.0, 5.0, z),
        ],
        normals: vec![Vector3::z(); 4],
        indices: vec![0, 1, 2, 0, 2, 3],
        material: Some(0),
        node: 0,
        ..Default::default()
    });
    s.primitive_object = vec![1];
    s.objects.push(ObjectInstance {
        id: 1,
        category: "picture".into(),
        name: "picture".into(),
        node: Some(0),
        bounds: Aabb::new(Point3::new(-5.0, -5.0, z), Point3::new(5.0, 5.0, z)),
        room: None,
        raw_category: None,
        source_id: None,
    });
    s
}

#[test]
fn vulkan_and_gl_both_render_depth_in_metres_and_instance_ids() {
    panonav_sim::render::ensure_runtime_dir();
    let scene = wall_scene();
    let k = CameraIntrinsics {
        width: 160,
        height: 120,
        hfov_deg: 79.0,
    };
    // straight ahead, and turned 30° to the left: depth along the optical axis stays 3 m at
    // the centre only for the first; for the second it is 3 / cos 30°
    let cams = [
        Isometry3::identity(),
        Isometry3::rotation(Vector3::y() * 30f32.to_radians()),
    ];
    let mut centre_rgb = Vec::new();
    for backend in ["vulkan", "gl"] {
        std::env::set_var("WGPU_BACKEND", backend);
        let mut r = Renderer::new(&scene, k).unwrap_or_else(|e| {
            panic!("no {backend} renderer (install mesa-vulkan-drivers and libegl1; CI must not skip rendering): {e}")
        });
        assert_eq!(r.backend(), backend, "{}", r.adapter_description());
        let views = r.render(&cams, true).unwrap();
        let (w, h) = (k.width as usize, k.height as usize);
        for (v, want) in views.iter().zip([3.0f32, 3.0 / 30f32.to_radians().cos()]) {
            let d = v.depth.as_ref().unwrap();
            let ids = v.instance.as_ref().unwrap();
            let c = d[(h / 2) * w + w / 2];
            assert!(
                (c - want).abs() < 0.02, // the centre pixel is half a pixel off the axis: 0.01 m on the turned view
                "{backend}: centre depth {c}, want {want}"
            );
            // depth along the optical axis is the same across a fronto-parallel wall
            if want == 3.0 {
                for &x in &d[..w] {
                    assert!((x - 3.0).abs() < 0.01, "{backend}: top row depth {x}");
                }
                assert!(
                    ids.iter().all(|&i| i == 1),
                    "{backend}: the wall fills the view and is object 1 everywhere"
                );
            } else {
                // turned left, the view's left edge looks past the wall's end: nothing there
                assert_eq!(ids[(h / 2) * w], 0, "{backend}: no object beyond the wall");
                assert_eq!(d[(h / 2) * w], 0.0, "{backend}: no depth beyond the wall");
                assert_eq!(ids[(h / 2) * w + w - 1], 1);
            }
        }
        // and without ground truth there is none
        let plain = r.render(&cams[..1], false).unwrap().remove(0);
        assert!(plain.depth.is_none() && plain.instance.is_none());
        centre_rgb.push(*plain.rgb.get_pixel(k.width / 2, k.height / 2));
    }
    // the same shading on both backends (rasteriser rounding only)
    let (a, b) = (centre_rgb[0].0, centre_rgb[1].0);
    for ch in 0..3 {
        assert!(
            (a[ch] as i32 - b[ch] as i32).abs() <= 2,
            "vulkan {a:?} vs gl {b:?}"
        );
    }
    assert!(a[0] > a[1] && a[0] > a[2], "the wall is red: {a:?}");
}
