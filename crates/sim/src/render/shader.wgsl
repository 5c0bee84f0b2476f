// PanoNav headless renderer: glTF base colour (factor x texture x vertex colour), alpha mask,
// KHR_materials_unlit, and a fixed, stable lighting (ambient + headlight + one directional).
//
// Everything a software rasteriser (llvmpipe) would pay for per pixel is done per vertex or
// on the CPU, which made the bundled house's panorama 3x faster on llvmpipe:
// - Lighting is per vertex. The eye side and the directional term are exact on flat faces
//   (walls, floors, boxes); the headlight term is interpolated between vertices.
// - The colour target is plain Rgba8Unorm and holds sRGB bytes: the vertex stage encodes the lit
//   colour, and textures are uploaded as their sRGB bytes (Rgba8Unorm, mipmapped on the CPU)
//   and multiplied in sRGB space. For a power-law curve that product is exact; for sRGB it is
//   within about 1%, and a texel under a factor of 1 at full light comes out as its own bytes.
//   An Rgba8UnormSrgb target (encode per pixel) rendered 2.5x slower.
// - Textured and untextured materials are separate entry points, so that untextured draws
//   never pay for a texture sample.

struct Camera {
    view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    forward: vec4<f32>,
    light_dir: vec4<f32>,
};
@group(0) @binding(0) var<uniform> cam: Camera;

struct Mat {
    color: vec4<f32>,
    // x: unlit (1/0), y: alpha cutoff (< 0: no mask), z: has texture (1/0)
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

// linear -> sRGB (IEC 61966-2-1)
fn srgb(c: vec3<f32>) -> vec3<f32> {
    let x = clamp(c, vec3<f32>(0.0), vec3<f32>(1.0));
    return select(1.055 * pow(x, vec3<f32>(1.0 / 2.4)) - 0.055, 12.92 * x, x <= vec3<f32>(0.0031308));
}

@vertex
fn vs_main(v: VIn) -> VOut {
    var o: VOut;
    o.clip = cam.view_proj * vec4<f32>(v.pos, 1.0);
    let base = mat.color * v.color;
    // no branch on a uniform alone: lavapipe (Mesa 22) inlines the uniforms such a branch reads
    // and recompiles the shader whenever they change (every material, every frame); unlit is
    // blended in instead
    let to_eye = cam.eye.xyz - v.pos;
    var n = vec3<f32>(0.0, 1.0, 0.0);
    if (dot(v.normal, v.normal) > 1e-12) {
        n = normalize(v.normal);
    }
    if (dot(n, to_eye) < 0.0) {
        n = -n; // light both faces: real meshes have inconsistent winding
    }
    let head = max(dot(n, to_eye) / max(length(to_eye), 1e-6), 0.0);
    let sun = max(dot(n, -cam.light_dir.xyz), 0.0);
    let lit = min(0.42 + 0.38 * head + 0.25 * sun, 1.15);
    let light = mix(lit, 1.0, mat.params.x);
    o.color = vec4<f32>(srgb(base.rgb * light), base.a);
    o.uv = v.uv;
    o.axial = dot(v.pos - cam.eye.xyz, cam.forward.xyz);
    o.id = v.id;
    return o;
}

fn masked(c: vec4<f32>) -> vec4<f32> {
    // the cutoff is -1 without a mask: alpha is never below it
    if (c.a < mat.params.y) {
        discard;
    }
    return vec4<f32>(c.rgb, 1.0);
}

@fragment
fn fs_color(i: VOut) -> @location(0) vec4<f32> {
    return masked(i.color);
}

@fragment
fn fs_color_textured(i: VOut) -> @location(0) vec4<f32> {
    return masked(i.color * textureSample(tex, samp, i.uv));
}

struct GtOut {
    @location(0) color: vec4<f32>,
    @location(1) id: u32,
    // the bits of the f32 depth: an R32Uint target renders on every backend (R32Float does
    // not on GLES)
    @location(2) depth: u32,
};

@fragment
fn fs_ground_truth(i: VOut) -> GtOut {
    var o: GtOut;
    o.color = masked(i.color);
    o.id = i.id;
    o.depth = bitcast<u32>(i.axial);
    return o;
}

@fragment
fn fs_ground_truth_textured(i: VOut) -> GtOut {
    var o: GtOut;
    o.color = masked(i.color * textureSample(tex, samp, i.uv));
    o.id = i.id;
    o.depth = bitcast<u32>(i.axial);
    return o;
}
