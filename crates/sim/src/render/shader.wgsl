// PanoNav headless renderer: glTF base colour (factor x texture x vertex colour), alpha mask,
// KHR_materials_unlit, and a fixed, stable lighting: ambient + a headlight along the camera's
// optical axis + one directional light, both faces of a double-sided material lit alike
// (single-sided materials lose their back faces to the pipeline's culling).
//
// What a software rasteriser (llvmpipe) would pay for per pixel is done per vertex or on the
// CPU, which made the bundled house's panorama about 4x faster on llvmpipe:
// - Lighting is per vertex. It depends on the normal only (both lights are directional), so it
//   is exact on every face whose vertices share a normal (walls, floors, boxes) whatever its
//   size or tessellation, and Gouraud-interpolated on smooth meshes.
// - The colour target is plain Rgba8Unorm and holds sRGB bytes: the vertex stage encodes the lit
//   colour, and textures are uploaded as their sRGB bytes (Rgba8Unorm, mipmapped on the CPU in
//   that space) and multiplied in sRGB space. With a colour factor of 1 and full light a texel
//   comes out as its own bytes. Otherwise the product is exact for a power-law curve and for
//   sRGB is brighter than the linear-light result by at most 4/255 (dark texels in dim light),
//   7/255 under dark colour factors. An Rgba8UnormSrgb target (encoded per pixel) rendered
//   2.5x slower.
// - Untextured, textured and alpha-masked materials are separate entry points: untextured draws
//   never sample, and only masked ones can discard (a shader that may discard loses the early
//   depth test).
// - No branch depends on uniforms alone: lavapipe (Mesa 22) inlines the uniforms such a branch
//   reads and recompiles the shader whenever their values change (every material, every
//   frame). Unlit is blended in with `mix` instead.

struct Camera {
    view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    forward: vec4<f32>,
    light_dir: vec4<f32>,
};
@group(0) @binding(0) var<uniform> cam: Camera;

struct Mat {
    color: vec4<f32>,
    // x: unlit (1/0), y: alpha cutoff (-1 without a mask: alpha is never below it)
    params: vec4<f32>,
};
@group(1) @binding(0) var<uniform> mat: Mat;
@group(1) @binding(1) var tex: texture_2d<f32>;
@group(1) @binding(2) var samp: sampler;

struct VIn {
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) color: vec4<f32>,
    @location(4) id: u32,
};

struct VOut {
    @builtin(position) clip: vec4<f32>,
    // lit base colour (material factor x vertex colour x light), sRGB-encoded; alpha linear
    @location(0) color: vec4<f32>,
    @location(1) uv: vec2<f32>,
    // distance along the optical axis, metres (linear in the world position: exact when
    // interpolated)
    @location(2) axial: f32,
    @location(3) @interpolate(flat) id: u32,
};

// linear -> sRGB (IEC 61966-2-1); above 1 the curve goes on (the target clamps), so that a
// texel under a light above 1 still brightens
fn srgb(c: vec3<f32>) -> vec3<f32> {
    let x = max(c, vec3<f32>(0.0));
    return select(1.055 * pow(x, vec3<f32>(1.0 / 2.4)) - 0.055, 12.92 * x, x <= vec3<f32>(0.0031308));
}

@vertex
fn vs_main(v: VIn) -> VOut {
    var o: VOut;
    o.clip = cam.view_proj * vec4<f32>(v.pos, 1.0);
    let base = mat.color * v.color;
    var n = vec3<f32>(0.0, 1.0, 0.0);
    if (dot(v.normal, v.normal) > 1e-12) {
        n = normalize(v.normal);
    }
    if (dot(n, cam.eye.xyz - v.pos) < 0.0) {
        n = -n; // light both faces: real meshes have inconsistent winding
    }
    let head = max(dot(n, -cam.forward.xyz), 0.0);
    let sun = max(dot(n, -cam.light_dir.xyz), 0.0);
    let lit = 0.42 + 0.38 * head + 0.25 * sun;
    let light = mix(lit, 1.0, mat.params.x);
    o.color = vec4<f32>(srgb(base.rgb * light), base.a);
    o.uv = v.uv;
    o.axial = dot(v.pos - cam.eye.xyz, cam.forward.xyz);
    o.id = v.id;
    return o;
}

fn opaque(c: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(c.rgb, 1.0);
}

fn masked(c: vec4<f32>) -> vec4<f32> {
    if (c.a < mat.params.y) {
        discard;
    }
    return vec4<f32>(c.rgb, 1.0);
}

fn textured(i: VOut) -> vec4<f32> {
    return i.color * textureSample(tex, samp, i.uv);
}

@fragment
fn fs_color(i: VOut) -> @location(0) vec4<f32> {
    return opaque(i.color);
}

@fragment
fn fs_color_textured(i: VOut) -> @location(0) vec4<f32> {
    return opaque(textured(i));
}

// alpha mask (with the material's texture, or a white one)
@fragment
fn fs_color_masked(i: VOut) -> @location(0) vec4<f32> {
    return masked(textured(i));
}

// The ground-truth target (Rg32Uint): the instance id and the bits of the f32 depth, one
// texel of two u32. One 8-byte target instead of two 4-byte ones: a software rasteriser writes
// and reads back one target less per view, and both backends copy it out as plain bytes. It is
// never cleared: the colour's alpha (0 where nothing was drawn) masks it (`readback.rs`).
struct GtOut {
    @location(0) color: vec4<f32>,
    @location(1) gt: vec2<u32>,
};

fn ground_truth(i: VOut, color: vec4<f32>) -> GtOut {
    var o: GtOut;
    o.color = color;
    o.gt = vec2<u32>(i.id, bitcast<u32>(i.axial));
    return o;
}

@fragment
fn fs_ground_truth(i: VOut) -> GtOut {
    return ground_truth(i, opaque(i.color));
}

@fragment
fn fs_ground_truth_textured(i: VOut) -> GtOut {
    return ground_truth(i, opaque(textured(i)));
}

@fragment
fn fs_ground_truth_masked(i: VOut) -> GtOut {
    return ground_truth(i, masked(textured(i)));
}

// Occlusion-test boxes (`occlusion.rs`): a unit-cube corner stretched over a chunk's world box
// (one instance per box), drawn with every write masked off under an occlusion query.
struct TestBoxIn {
    @location(0) corner: vec3<f32>,
    @location(1) lo: vec3<f32>,
    @location(2) hi: vec3<f32>,
};

@vertex
fn vs_test_box(b: TestBoxIn) -> @builtin(position) vec4<f32> {
    return cam.view_proj * vec4<f32>(mix(b.lo, b.hi, b.corner), 1.0);
}

@fragment
fn fs_test_box() -> @location(0) vec4<f32> {
    return vec4<f32>(0.0);
}
