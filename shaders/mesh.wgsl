// Lit triangles with per-vertex colour (Lambert + ambient, z-up world).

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

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) color: vec4<f32>,
    @location(2) world: vec3<f32>,
};

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    out.clip = globals.view_proj * vec4<f32>(v.position, 1.0);
    out.normal = v.normal;
    out.color = v.color;
    out.world = v.position;
    return out;
}

fn to_target(c: vec3<f32>) -> vec3<f32> {
    if (globals.eye.w > 0.5) {
        return pow(c, vec3<f32>(2.2));
    }
    return c;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    var n = normalize(in.normal);
    // Two-sided: flip normals of faces seen from behind.
    let to_eye = normalize(globals.eye.xyz - in.world);
    if (dot(n, to_eye) < 0.0) {
        n = -n;
    }
    let key = max(dot(n, globals.light_dir.xyz), 0.0);
    // Soft fill from the sky, a little bounce from below.
    let sky = 0.5 + 0.5 * n.z;
    let shade = 0.28 + 0.62 * key + 0.18 * sky;
    return vec4<f32>(to_target(in.color.rgb * shade), in.color.a);
}
