//! Occlusion culling of large scenes: a dense mesh half hidden behind a wall loses its hidden
//! half to the test, and the pictures (colour, instance ids, depth) are exactly the ones drawing
//! everything gives: on the first render (which has no history and draws everything, counting
//! what it shows), on the later ones that start from what the last one saw, and after the
//! camera jumps (history dropped, then rebuilt).

use nalgebra::{Isometry3, Point3, Vector3};
use panonav_sim::render::{CameraIntrinsics, RenderedView, Renderer};
use panonav_sim::scene::{Material, Primitive, Scene, SceneNode};

const K: CameraIntrinsics = CameraIntrinsics {
    width: 160,
    height: 120,
    hfov_deg: 79.0,
};

fn unlit(rgb: [f32; 3]) -> Material {
    Material {
        base_color: [rgb[0], rgb[1], rgb[2], 1.0],
        unlit: true,
        ..Default::default()
    }
}

/// A grid of `cols x rows` quads in the plane z = `z` over x in `[x0, x1]`, y in `[y0, y1]`,
/// facing +z, its triangles column by column (each culling chunk a vertical strip).
fn grid(z: f32, (x0, x1): (f32, f32), (y0, y1): (f32, f32), cols: u32, rows: u32) -> Primitive {
    let mut positions = Vec::new();
    for i in 0..=cols {
        for j in 0..=rows {
            let x = x0 + (x1 - x0) * i as f32 / cols as f32;
            let y = y0 + (y1 - y0) * j as f32 / rows as f32;
            positions.push(Point3::new(x, y, z));
        }
    }
    let at = |i: u32, j: u32| i * (rows + 1) + j;
    let mut indices = Vec::new();
    for i in 0..cols {
        for j in 0..rows {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            indices.extend_from_slice(&[a, b, c, a, c, d]);
        }
    }
    let n = positions.len();
    Primitive {
        positions,
        normals: vec![Vector3::z(); n],
        indices,
        node: 0,
        ..Default::default()
    }
}

/// A wall 1.5 m ahead covering the left half of the view (a near chunk: an occluder), and
/// 8 m ahead a 160k-triangle grid across the whole view.
fn scene() -> Scene {
    let mut s = Scene::default();
    s.nodes.push(SceneNode {
        name: "root".into(),
        parent: None,
        world_from_node: nalgebra::Matrix4::identity(),
    });
    s.materials.push(unlit([0.8, 0.2, 0.2]));
    s.materials.push(unlit([0.2, 0.3, 0.9]));
    let mut wall = grid(-1.5, (-5.0, 0.0), (-5.0, 5.0), 1, 1);
    wall.material = Some(0);
    let mut dense = grid(-8.0, (-7.0, 7.0), (-5.5, 5.5), 400, 200);
    dense.material = Some(1);
    s.primitives = vec![wall, dense];
    s.primitive_object = vec![1, 2];
    s
}

fn render_at(r: &mut Renderer, world_from_camera: Isometry3<f32>) -> RenderedView {
    r.render(&[world_from_camera], true)
        .expect("render")
        .remove(0)
}

fn render(r: &mut Renderer) -> RenderedView {
    render_at(r, Isometry3::identity())
}

fn same(a: &RenderedView, b: &RenderedView) -> bool {
    a.rgb == b.rgb && a.instance == b.instance && a.depth == b.depth
}

#[test]
fn the_hidden_half_of_a_dense_mesh_is_culled_and_the_picture_is_unchanged() {
    panonav_sim::render::ensure_runtime_dir();
    let s = scene();
    assert_eq!(s.triangle_count(), 160_002);
    let mut r = Renderer::new(&s, K).expect("a renderer (Mesa lavapipe/llvmpipe in CI)");
    r.set_occlusion_culling(false);
    let full = render(&mut r);
    assert_eq!(r.last_occlusion(), None, "culling off");
    // the wall on the left, the grid on the right
    let ids = full.instance.as_ref().expect("ids");
    assert_eq!(ids[60 * 160 + 20], 1, "wall at the left");
    assert_eq!(ids[60 * 160 + 140], 2, "grid at the right");

    r.set_occlusion_culling(true);
    let first = render(&mut r);
    assert_eq!(
        r.last_occlusion(),
        None,
        "the first render has no history: it draws everything and counts what it shows"
    );
    assert!(same(&first, &full), "the first culled render differs");
    for k in 0..3 {
        culls_the_hidden_half(&mut r, Isometry3::identity(), &full, &format!("render {k}"));
    }

    // 3.5 m back (more than the 3 m a history is kept for): the wall, far now, still hides the
    // mesh's left half; the history is dropped, the picture is still the full one
    let moved = Isometry3::translation(0.0, 0.0, 3.5);
    r.set_occlusion_culling(false);
    let full_moved = render_at(&mut r, moved);
    r.set_occlusion_culling(true);
    // the history is the last culled batch's: the full render above did not replace it
    let jumped = render_at(&mut r, moved);
    assert_eq!(r.last_occlusion(), None, "a jump drops the history");
    assert!(
        same(&jumped, &full_moved),
        "the picture after the jump differs"
    );
    // the history is rebuilt from what the jump's render saw
    culls_the_hidden_half(&mut r, moved, &full_moved, "after the jump");
}

/// Renders at `world_from_camera` and checks that the test culled a part of the far mesh, not
/// all of it (the wall hides half), and that the picture is `full`, the unculled one.
fn culls_the_hidden_half(
    r: &mut Renderer,
    world_from_camera: Isometry3<f32>,
    full: &RenderedView,
    what: &str,
) {
    let culled = render_at(r, world_from_camera);
    let stats = r
        .last_occlusion()
        .unwrap_or_else(|| panic!("{what}: the 160k-triangle far mesh is tested"));
    assert!(
        stats.culled_triangles > 40_000 && stats.culled_triangles < stats.far_triangles,
        "{what}: the hidden half culled, the visible half drawn: {stats:?}"
    );
    assert!(
        same(&culled, full),
        "{what}: the culled picture differs from the full one"
    );
}
