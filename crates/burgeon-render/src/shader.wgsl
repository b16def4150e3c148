// Burgeon mesh shader: two-sided soft shading (wrapped-Lambert key, half-Lambert fill, both fixed to the camera), a
// hemisphere ambient on the world's +Y, and an optional colour map of a per-vertex scalar.

struct Uniforms {
    view_proj: mat4x4<f32>,
    // World to camera (rotation part used for normals: the lights move with the camera).
    view: mat4x4<f32>,
    // sRGB base colours of front and back faces.
    base_front: vec4<f32>,
    base_back: vec4<f32>,
    // x: range minimum, y: 1 / (max - min), z: colour map on (1) / off (0), w: encode sRGB in the shader (1).
    params: vec4<f32>,
    // x: wireframe (1), y: number of palette keys, z: specular strength.
    params2: vec4<f32>,
    // sRGB palette keys, evenly spaced over t in [0, 1].
    palette: array<vec4<f32>, 16>,
};

@group(0) @binding(0) var<uniform> u: Uniforms;

struct VsIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) scalar: f32,
};

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) scalar: f32,
    @location(2) bary: vec3<f32>,
};

@vertex
fn vs_main(v: VsIn, @builtin(vertex_index) index: u32) -> VsOut {
    var out: VsOut;
    out.clip = u.view_proj * vec4<f32>(v.position, 1.0);
    out.normal = v.normal;
    out.scalar = v.scalar;
    // Vertices are drawn unindexed, three per triangle: barycentric coordinates for the wireframe.
    let k = index % 3u;
    out.bary = vec3<f32>(f32(k == 0u), f32(k == 1u), f32(k == 2u));
    return out;
}

fn srgb_to_linear(c: vec3<f32>) -> vec3<f32> {
    let lo = c / 12.92;
    let hi = pow((c + vec3<f32>(0.055)) / 1.055, vec3<f32>(2.4));
    return select(hi, lo, c <= vec3<f32>(0.04045));
}

fn linear_to_srgb(c: vec3<f32>) -> vec3<f32> {
    let lo = c * 12.92;
    let hi = 1.055 * pow(c, vec3<f32>(1.0 / 2.4)) - vec3<f32>(0.055);
    return select(hi, lo, c <= vec3<f32>(0.0031308));
}

fn palette(t: f32) -> vec3<f32> {
    let n = max(u32(u.params2.y), 2u);
    let x = clamp(t, 0.0, 1.0) * f32(n - 1u);
    let i = min(u32(floor(x)), n - 2u);
    let f = x - f32(i);
    return mix(u.palette[i].rgb, u.palette[i + 1u].rgb, f);
}

// ((n.l)/2 + 1/2)^2: soft, never black on the side turned away.
fn half_lambert(n: vec3<f32>, l: vec3<f32>) -> f32 {
    let h = dot(n, l) * 0.5 + 0.5;
    return h * h;
}

// max(0, (n.l + w) / (1 + w)) with wrap w = 1/4: the key's terminator falls a little past the silhouette.
fn wrap_lambert(n: vec3<f32>, l: vec3<f32>) -> f32 {
    return max((dot(n, l) + 0.25) / 1.25, 0.0);
}

@fragment
fn fs_main(v: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    // Derivatives first, in uniform control flow.
    let d = min(min(v.bary.x, v.bary.y), v.bary.z);
    let w = fwidth(d);

    var n = normalize(v.normal);
    if (!front) {
        n = -n;
    }
    let nv = normalize((u.view * vec4<f32>(n, 0.0)).xyz);
    // Key from the upper left, fill from the lower right, both in camera space.
    let key_dir = normalize(vec3<f32>(-0.45, 0.75, 0.5));
    let fill_dir = normalize(vec3<f32>(0.7, -0.2, 0.6));
    let key = wrap_lambert(nv, key_dir);
    let fill = half_lambert(nv, fill_dir);
    let sky = mix(0.6, 1.0, n.y * 0.5 + 0.5);
    let light = 0.85 * key + 0.22 * fill + 0.16 * sky;

    var base: vec3<f32>;
    if (u.params.z > 0.5) {
        base = palette((v.scalar - u.params.x) * u.params.y);
        if (!front) {
            base = base * 0.85;
        }
    } else {
        base = select(u.base_back.rgb, u.base_front.rgb, front);
    }
    var c = srgb_to_linear(base) * light;
    if (u.params.z < 0.5) {
        let h = normalize(key_dir + vec3<f32>(0.0, 0.0, 1.0));
        c = c + vec3<f32>(u.params2.z * pow(max(dot(nv, h), 0.0), 40.0));
    }
    if (u.params2.x > 0.5) {
        let line = 1.0 - smoothstep(0.0, 1.5 * w, d);
        c = mix(c, c * 0.25, 0.8 * line);
    }
    c = clamp(c, vec3<f32>(0.0), vec3<f32>(1.0));
    if (u.params.w > 0.5) {
        c = linear_to_srgb(c);
    }
    return vec4<f32>(c, 1.0);
}
