// The robot: lit triangles with per-vertex colour (Lambert + ambient, z-up
// world), each vertex placed by its visual's pose.
//
// Lit per vertex: with a directional light a flat face shades the same either
// way and the smooth sides are finely cut, while a CPU rasteriser (SwiftShader:
// headless Chromium, machines without a GPU) pays for every instruction per pixel.
// Back faces are culled by the pipeline, so no two-sided lighting is needed.

struct Globals {
    view_proj: mat4x4<f32>,
    // xyz: unit direction towards the key light; w unused.
    light_dir: vec4<f32>,
    // xyz: camera position; w: 1.0 when the target is sRGB (convert the
    // display-referred colours to linear so the output looks the same).
    eye: vec4<f32>,
    // rgb: background colour; a: grid fade distance (used by grid.wgsl).
    background: vec4<f32>,
};

@group(0) @binding(0) var<uniform> globals: Globals;

// The world poses of one draw's visuals (VISUALS_PER_DRAW in scene.rs: 256
// rigid poses fill the 16 KiB uniform block WebGL2 guarantees).
struct Poses {
    m: array<mat4x4<f32>, 256>,
};

@group(1) @binding(0) var<uniform> poses: Poses;

struct VertexIn {
    // In the visual's frame.
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
    // Index of the visual's pose in `poses`.
    @location(3) visual: u32,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec4<f32>,
};

fn to_target(c: vec3<f32>) -> vec3<f32> {
    if (globals.eye.w > 0.5) {
        return pow(c, vec3<f32>(2.2));
    }
    return c;
}

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    let m = poses.m[min(v.visual, 255u)];
    out.clip = globals.view_proj * (m * vec4<f32>(v.position, 1.0));
    // Rigid poses: the rotation turns normals as it turns positions.
    let n = normalize((m * vec4<f32>(v.normal, 0.0)).xyz);
    let key = max(dot(n, globals.light_dir.xyz), 0.0);
    // Soft fill from the sky, a little bounce from below.
    let sky = 0.5 + 0.5 * n.z;
    let shade = 0.28 + 0.62 * key + 0.18 * sky;
    out.color = vec4<f32>(to_target(v.color.rgb * shade), v.color.a);
    return out;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    return in.color;
}
