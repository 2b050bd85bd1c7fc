// Ground grid lines at z = 0, fading into the background with distance; also
// the flat-coloured overlays. The fade is computed per vertex (the pieces are
// short, so it looks the same) to keep the pixel work of CPU rasterisers small.

struct Globals {
    view_proj: mat4x4<f32>,
    light_dir: vec4<f32>,
    // xyz: camera position; w: 1.0 when the target is sRGB.
    eye: vec4<f32>,
    // rgb: background colour (display-referred), a: fade distance in metres.
    background: vec4<f32>,
};

@group(0) @binding(0) var<uniform> globals: Globals;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) color: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec4<f32>,
};

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    out.clip = globals.view_proj * vec4<f32>(v.position, 1.0);
    let d = distance(v.position, globals.eye.xyz);
    let fade = clamp(d / max(globals.background.a, 1e-3), 0.0, 1.0);
    var c = mix(v.color.rgb, globals.background.rgb, fade * fade);
    if (globals.eye.w > 0.5) {
        c = pow(c, vec3<f32>(2.2));
    }
    out.color = vec4<f32>(c, 1.0);
    return out;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    return in.color;
}
