// PanoNav headless renderer: glTF base colour (factor x texture x vertex colour), alpha mask,
// KHR_materials_unlit, and a fixed, stable lighting (ambient + headlight + one directional).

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
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) color: vec4<f32>,
    @location(4) @interpolate(flat) id: u32,
};

@vertex
fn vs_main(v: VIn) -> VOut {
    var o: VOut;
    o.clip = cam.view_proj * vec4<f32>(v.pos, 1.0);
    o.world = v.pos;
    o.normal = v.normal;
    o.uv = v.uv;
    o.color = v.color;
    o.id = v.id;
    return o;
}

fn shade(i: VOut) -> vec4<f32> {
    var base = mat.color * i.color;
    if (mat.params.z > 0.5) {
        base = base * textureSample(tex, samp, i.uv);
    }
    if (mat.params.y >= 0.0 && base.a < mat.params.y) {
        discard;
    }
    if (mat.params.x > 0.5) {
        return vec4<f32>(base.rgb, 1.0);
    }
    let to_eye = normalize(cam.eye.xyz - i.world);
    var n = normalize(i.normal);
    if (dot(n, to_eye) < 0.0) {
        n = -n; // light both faces: real meshes have inconsistent winding
    }
    let head = max(dot(n, to_eye), 0.0);
    let sun = max(dot(n, -cam.light_dir.xyz), 0.0);
    let light = 0.42 + 0.38 * head + 0.25 * sun;
    return vec4<f32>(base.rgb * min(light, 1.15), 1.0);
}

@fragment
fn fs_color(i: VOut) -> @location(0) vec4<f32> {
    return shade(i);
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
    o.color = shade(i);
    o.id = i.id;
    o.depth = bitcast<u32>(dot(i.world - cam.eye.xyz, cam.forward.xyz));
    return o;
}
