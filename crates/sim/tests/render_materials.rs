//! Materials as glTF defines them, checked in rendered pixels: a base-colour texture shows its
//! own sRGB bytes, a colour factor scales it, vertex colours tint, an alpha mask cuts holes that
//! show what is behind, mipmaps turn a minified checkerboard into its mean instead of noise,
//! a face lit from behind looks the same as from the front, and a single-sided face is seen
//! from its front only; what one view drew never shows in the next one's ground truth.
//!
//! Every scene is quads in front of a camera at the origin looking along -z (glTF convention).

use nalgebra::{Isometry3, Point3, Vector3};
use panonav_sim::render::{CameraIntrinsics, RenderedView, Renderer};
use panonav_sim::scene::{AlphaMode, Material, Primitive, Scene, SceneNode, Texture, WrapMode};
use std::sync::Arc;

const K: CameraIntrinsics = CameraIntrinsics {
    width: 160,
    height: 120,
    hfov_deg: 79.0,
};

fn setup() {
    panonav_sim::render::ensure_runtime_dir();
}

/// Adds a `half`-sized square at depth `z` (normal +z or -z), uv (0,0) top-left to (1,1),
/// drawn with `material` and belonging to object `object`.
fn quad(s: &mut Scene, z: f32, half: f32, material: usize, object: u32, normal_z: f32) {
    if s.nodes.is_empty() {
        s.nodes.push(SceneNode {
            name: "root".into(),
            parent: None,
            world_from_node: nalgebra::Matrix4::identity(),
        });
    }
    s.primitives.push(Primitive {
        positions: vec![
            Point3::new(-half, -half, z),
            Point3::new(half, -half, z),
            Point3::new(half, half, z),
            Point3::new(-half, half, z),
        ],
        normals: vec![Vector3::new(0.0, 0.0, normal_z); 4],
        uvs: Some(vec![[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]]),
        indices: vec![0, 1, 2, 0, 2, 3],
        material: Some(material),
        node: 0,
        ..Default::default()
    });
    s.primitive_object.push(object);
}

fn texture(img: image::RgbaImage) -> Texture {
    Texture {
        image: Arc::new(img),
        mips: Vec::new(),
        wrap_u: WrapMode::ClampToEdge,
        wrap_v: WrapMode::ClampToEdge,
    }
}

fn unlit(base_color: [f32; 4], tex: Option<usize>) -> Material {
    Material {
        base_color,
        base_color_texture: tex,
        unlit: true,
        ..Default::default()
    }
}

fn render(scene: &Scene) -> RenderedView {
    setup();
    let mut r = Renderer::new(scene, K).expect("a renderer (Mesa lavapipe/llvmpipe in CI)");
    r.render(&[Isometry3::identity()], true)
        .expect("render")
        .remove(0)
}

fn px(v: &RenderedView, x: u32, y: u32) -> [u8; 3] {
    v.rgb.get_pixel(x, y).0
}

fn close(a: [u8; 3], b: [u8; 3], tol: i32) -> bool {
    a.iter()
        .zip(b)
        .all(|(&x, y)| (x as i32 - y as i32).abs() <= tol)
}

/// A 64x64 texture with four solid quadrants.
fn quadrants() -> image::RgbaImage {
    let q = [
        [200u8, 40, 30, 255],
        [30, 160, 60, 255],
        [40, 60, 210, 255],
        [230, 210, 50, 255],
    ];
    image::RgbaImage::from_fn(64, 64, |x, y| {
        image::Rgba(q[(x / 32 + 2 * (y / 32)) as usize])
    })
}

fn srgb_encode(l: f32) -> f32 {
    if l <= 0.003_130_8 {
        12.92 * l
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    }
}

fn srgb_decode(s: f32) -> f32 {
    if s <= 0.040_45 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

#[test]
fn a_base_colour_texture_shows_its_own_bytes_and_a_colour_factor_scales_it() {
    let mut s = Scene::default();
    s.textures.push(texture(quadrants()));
    s.materials.push(unlit([1.0; 4], Some(0)));
    s.materials.push(unlit([0.5, 1.0, 1.0, 1.0], Some(0)));
    // left: factor 1, right: red factor 0.5; each quad fills one half of the view
    quad(&mut s, -2.0, 1.0, 0, 1, 1.0);
    s.primitives[0]
        .positions
        .iter_mut()
        .for_each(|p| p.x -= 1.05);
    quad(&mut s, -2.0, 1.0, 1, 2, 1.0);
    s.primitives[1]
        .positions
        .iter_mut()
        .for_each(|p| p.x += 1.05);
    let v = render(&s);
    // the left quad spans x in [-2.05, -0.05] at 2 m: its quadrant centres in pixels
    let at = |x: f32, y: f32| {
        let (u, w) = K.project(&Point3::new(x, y, -2.0)).unwrap();
        px(&v, u as u32, w as u32)
    };
    let tex = quadrants();
    let texel = |x: u32, y: u32| {
        let p = tex.get_pixel(x, y).0;
        [p[0], p[1], p[2]]
    };
    // top-left quadrant of the texture is the quad's top-left (uv (0,0) at the top)
    for (x, y, tx, ty) in [
        (-1.55, 0.5, 16, 16),
        (-0.55, 0.5, 48, 16),
        (-1.55, -0.5, 16, 48),
        (-0.55, -0.5, 48, 48),
    ] {
        let got = at(x, y);
        let want = texel(tx, ty);
        assert!(
            close(got, want, 1),
            "texel {want:?} rendered as {got:?} at ({x}, {y})"
        );
    }
    // the right quad: red scaled by 0.5 (a linear factor: 200 -> 146 in linear light; the
    // renderer multiplies in sRGB space, 147), green and blue untouched
    let got = at(0.55, 0.5);
    let want_r = (srgb_encode(0.5 * srgb_decode(200.0 / 255.0)) * 255.0).round() as u8;
    assert!(
        close(got, [want_r, 40, 30], 3),
        "factor 0.5 on (200, 40, 30) rendered as {got:?}, expected about ({want_r}, 40, 30)"
    );
    assert_eq!(v.instance.as_ref().unwrap()[60 * 160 + 20], 1);
}

#[test]
fn vertex_colours_tint_the_base_colour() {
    let mut s = Scene::default();
    s.materials.push(unlit([1.0, 1.0, 1.0, 1.0], None));
    quad(&mut s, -2.0, 5.0, 0, 1, 1.0);
    s.primitives[0].colors = Some(vec![[0.0, 1.0, 0.0, 1.0]; 4]);
    let v = render(&s);
    assert_eq!(px(&v, 80, 60), [0, 255, 0]);
}

#[test]
fn an_alpha_mask_cuts_holes_that_show_what_is_behind() {
    let mut s = Scene::default();
    // left half of the texture transparent, right half opaque white
    let img = image::RgbaImage::from_fn(64, 64, |x, _| {
        image::Rgba([255, 255, 255, if x < 32 { 0 } else { 255 }])
    });
    s.textures.push(texture(img));
    s.materials.push(Material {
        alpha_mode: AlphaMode::Mask(0.5),
        ..unlit([1.0; 4], Some(0))
    });
    s.materials.push(unlit([0.0, 0.0, 1.0, 1.0], None));
    quad(&mut s, -2.0, 5.0, 0, 1, 1.0); // the masked one, in front
    quad(&mut s, -4.0, 10.0, 1, 2, 1.0); // blue, behind
    let v = render(&s);
    let ids = v.instance.as_ref().unwrap();
    let depth = v.depth.as_ref().unwrap();
    let (l, r) = (60 * 160 + 30, 60 * 160 + 130);
    assert_eq!(ids[l], 2, "the hole shows the blue quad behind");
    assert!(
        (depth[l] - 4.0).abs() < 0.01,
        "depth {} in the hole",
        depth[l]
    );
    assert_eq!(px(&v, 30, 60), [0, 0, 255]);
    assert_eq!(ids[r], 1, "the opaque half is the masked quad");
    assert!((depth[r] - 2.0).abs() < 0.01);
    assert_eq!(px(&v, 130, 60), [255, 255, 255]);
}

#[test]
fn mipmaps_turn_a_minified_checkerboard_into_its_mean() {
    let mut s = Scene::default();
    // 1-texel black/white checks, 256 texels across a quad that covers ~40 px: 6x minified
    let img = image::RgbaImage::from_fn(256, 256, |x, y| {
        let c = if (x + y) % 2 == 0 { 0 } else { 255 };
        image::Rgba([c, c, c, 255])
    });
    s.textures.push(texture(img));
    s.materials.push(unlit([1.0; 4], Some(0)));
    quad(&mut s, -4.0, 1.0, 0, 1, 1.0);
    let v = render(&s);
    let ids = v.instance.as_ref().unwrap();
    let mut values = Vec::new();
    let id = |x: u32, y: u32| ids[(y * K.width + x) as usize];
    for y in 1..K.height - 1 {
        for x in 1..K.width - 1 {
            // the quad's interior, one pixel in from its edges
            let inner = [(x, y), (x - 1, y), (x + 1, y), (x, y - 1), (x, y + 1)]
                .iter()
                .all(|&(a, b)| id(a, b) == 1);
            if inner {
                values.push(px(&v, x, y)[0] as f32);
            }
        }
    }
    assert!(
        values.len() > 600,
        "the quad covers {} pixels",
        values.len()
    );
    let mean = values.iter().sum::<f32>() / values.len() as f32;
    let (lo, hi) = values
        .iter()
        .fold((255f32, 0f32), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(
        (100.0..=160.0).contains(&mean) && hi - lo < 40.0,
        "a minified checkerboard should be an even grey: mean {mean}, range {lo}..{hi}"
    );
}

/// The documented lighting (shader.wgsl): 0.42 ambient, plus 0.38 headlight along the optical
/// axis, plus 0.25 directional light along (-0.35, -0.8, -0.45), on the side of the face that
/// the camera sees; the lit colour is encoded to sRGB.
fn expected_lit(grey: f32, normal: Vector3<f32>) -> u8 {
    let forward = -Vector3::z();
    let sun = -Vector3::new(-0.35f32, -0.8, -0.45).normalize();
    let light = 0.42 + 0.38 * normal.dot(&-forward).max(0.0) + 0.25 * normal.dot(&sun).max(0.0);
    (srgb_encode(grey * light) * 255.0).round() as u8
}

#[test]
fn a_face_seen_from_behind_is_lit_like_its_front_and_as_documented() {
    let lit = Material {
        base_color: [0.6, 0.6, 0.6, 1.0],
        ..Default::default()
    };
    let mut front = Scene::default();
    front.materials.push(lit.clone());
    quad(&mut front, -2.0, 5.0, 0, 1, 1.0); // normal towards the camera
    let mut back = Scene::default();
    back.materials.push(lit.clone());
    quad(&mut back, -2.0, 5.0, 0, 1, -1.0); // normal away from the camera
    let (f, b) = (render(&front), render(&back));
    let want = expected_lit(0.6, Vector3::z());
    let unlit = (srgb_encode(0.6) * 255.0).round() as u8;
    assert!(want.abs_diff(unlit) > 4, "the test needs lit != unlit");
    // the same everywhere on the face: corners, centre (lighting does not depend on the size
    // of the quad or where its vertices are)
    for (x, y) in [(80, 60), (5, 5), (154, 114), (20, 100)] {
        let (pf, pb) = (px(&f, x, y), px(&b, x, y));
        assert!(
            close(pf, [want; 3], 2),
            "front {pf:?} at ({x}, {y}), expected {want}"
        );
        assert_eq!(
            pf, pb,
            "back {pb:?} differs from front {pf:?} at ({x}, {y})"
        );
    }
    // a face turned 60 degrees away from the camera gets less of the headlight
    let mut oblique = Scene::default();
    oblique.materials.push(lit);
    quad(&mut oblique, 0.0, 5.0, 0, 1, 1.0);
    let turn = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), 60f32.to_radians());
    let p = &mut oblique.primitives[0];
    for q in p.positions.iter_mut() {
        *q = turn * *q + Vector3::new(0.0, 0.0, -3.0);
    }
    for n in p.normals.iter_mut() {
        *n = turn * *n;
    }
    let n = turn * Vector3::z();
    let o = render(&oblique);
    let want_oblique = expected_lit(0.6, n);
    let got = px(&o, 80, 60);
    assert!(
        close(got, [want_oblique; 3], 2) && got[0] < px(&f, 80, 60)[0],
        "oblique face {got:?}, expected {want_oblique} (face-on {want})"
    );
}

#[test]
fn a_single_sided_face_is_seen_from_its_front_only_and_a_double_sided_one_from_both_sides() {
    // glTF: counter-clockwise is the front; `doubleSided: false` (the default) culls the back
    let red = unlit([1.0, 0.0, 0.0, 1.0], None);
    let seen = |double_sided: bool, towards_camera: bool| {
        let mut s = Scene::default();
        s.materials.push(Material {
            double_sided,
            ..red.clone()
        });
        quad(&mut s, -2.0, 5.0, 0, 7, 1.0);
        if !towards_camera {
            // the same quad wound the other way: its back faces the camera
            s.primitives[0].indices = vec![0, 2, 1, 0, 3, 2];
        }
        let v = render(&s);
        let centre = (60 * K.width + 80) as usize;
        (px(&v, 80, 60), v.instance.expect("ids")[centre])
    };
    assert_eq!(seen(false, true), ([255, 0, 0], 7), "single-sided, front");
    assert_eq!(seen(true, true), ([255, 0, 0], 7), "double-sided, front");
    assert_eq!(seen(true, false), ([255, 0, 0], 7), "double-sided, back");
    let (rgb, id) = seen(false, false);
    assert_eq!(id, 0, "single-sided, back: culled, nothing hit");
    assert_ne!(rgb, [255, 0, 0], "single-sided, back: the background shows");
}

#[test]
fn pixels_nothing_hits_have_no_id_and_no_depth_after_a_view_that_hit_everywhere() {
    // the same renderer (and targets) for both views: what the first view drew must not leak
    // into the second one's ground truth
    let mut s = Scene::default();
    s.materials.push(unlit([0.2, 0.9, 0.2, 1.0], None));
    quad(&mut s, -2.0, 50.0, 0, 9, 1.0);
    setup();
    let mut r = Renderer::new(&s, K).expect("a renderer (Mesa lavapipe/llvmpipe in CI)");
    let facing = r.render(&[Isometry3::identity()], true).expect("render");
    let ids = facing[0].instance.as_ref().expect("ids");
    assert!(ids.iter().all(|&i| i == 9), "the quad fills the view");
    let away = Isometry3::rotation(Vector3::y() * std::f32::consts::PI);
    for views in [vec![away], vec![away, Isometry3::identity()]] {
        let v = r.render(&views, true).expect("render").remove(0);
        let (ids, depth) = (v.instance.as_ref(), v.depth.as_ref());
        assert!(ids.expect("ids").iter().all(|&i| i == 0), "no id behind");
        assert!(
            depth.expect("depth").iter().all(|&d| d == 0.0),
            "no depth behind"
        );
        let quad_colour = px(&facing[0], 80, 60);
        assert_ne!(px(&v, 80, 60), quad_colour, "the background, not the quad");
    }
}
