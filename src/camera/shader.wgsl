// simrig camera: metallic-roughness PBR (GGX / Smith / Schlick) with image-based reflections of
// a procedural studio environment, plus an instance-id target for masks.

const PI: f32 = 3.14159265;

// Specialisations, set per pipeline from the object's material: a plain material skips the
// procedural albedo, a pure metal (metallic = 1) the diffuse terms, which are then exactly zero.
// The pictures are the same; a software rasteriser runs a fifth less code per fragment.
override PATTERNED: bool = true;
override METAL: bool = false;

struct FrameU {
    proj: mat4x4<f32>,
    env_from_camera: mat4x4<f32>,     // the environment map's frame (world turned by its yaw)
    light_dir: array<vec4<f32>, 4>,   // towards the light, camera frame
    light_col: array<vec4<f32>, 4>,   // colour * intensity
    params: vec4<f32>,                // light count, environment intensity, exposure, key light's shadow on
    sh: array<vec4<f32>, 9>,          // irradiance / π in real spherical harmonics to l = 2
    shadow_from_camera: mat4x4<f32>,  // the key light's shadow-map clip space
    occluder: vec4<f32>,              // the part's sphere (camera frame, radius; 0: none)
};

struct ObjectU {
    camera_from_object: mat4x4<f32>,
    normal_mat: mat4x4<f32>,
    base_color: vec4<f32>,
    mat: vec4<f32>,                   // metallic, roughness, pattern, pattern scale
    id: vec4<u32>,                    // instance id, is the occluder (1)
    env: vec4<f32>,                   // the two specular layers bracketing the roughness, blend
};

@group(0) @binding(0) var<uniform> frame: FrameU;
@group(1) @binding(0) var<uniform> obj: ObjectU;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) p_cam: vec3<f32>,
    @location(1) n_cam: vec3<f32>,
    @location(2) p_obj: vec3<f32>,
};

@vertex
fn vs_main(@location(0) pos: vec3<f32>, @location(1) nrm: vec3<f32>) -> VsOut {
    var out: VsOut;
    let pc = obj.camera_from_object * vec4<f32>(pos, 1.0);
    out.clip = frame.proj * pc;
    out.p_cam = pc.xyz;
    out.n_cam = (obj.normal_mat * vec4<f32>(nrm, 0.0)).xyz;
    out.p_obj = pos;
    return out;
}

// Pre-filtered studio environment (see environment.rs): equirectangular layers, one per
// roughness level (the irradiance is in `frame.sh`).
@group(0) @binding(1) var env_tex: texture_2d_array<f32>;
@group(0) @binding(2) var env_smp: sampler;
// The key light's shadow map (renderer/shadow.rs), compared with a 3×3 percentage-closer filter.
@group(0) @binding(3) var shadow_tex: texture_depth_2d;
@group(0) @binding(4) var shadow_smp: sampler_comparison;

// How much of the environment's light reaches `p` with normal `n` past the part's sphere:
// 1 − cos θ · (r / d)², the analytic ambient occlusion of a sphere seen from outside it (a
// point inside it, under the part, as on its surface); 1 on the part itself and without one.
fn environment_visibility(p: vec3<f32>, n: vec3<f32>) -> f32 {
    let r = frame.occluder.w;
    if (r <= 0.0 || obj.id.y == 1u) {
        return 1.0;
    }
    let to = frame.occluder.xyz - p;
    let d = max(length(to), r);
    let cos_t = clamp(dot(n, to / max(length(to), 1e-6)), 0.0, 1.0);
    return 1.0 - cos_t * (r * r) / (d * d);
}

// How much of the key light reaches the point `p` (camera frame) with normal `n`: 1 lit, 0 in
// shadow; 1 without a shadow map or outside it.
fn key_light_visibility(p: vec3<f32>, n: vec3<f32>) -> f32 {
    if (frame.params.w < 0.5) {
        return 1.0;
    }
    let s = frame.shadow_from_camera * vec4<f32>(p + n * 0.0003, 1.0);
    let uv = vec2<f32>(s.x * 0.5 + 0.5, 0.5 - s.y * 0.5);
    if (uv.x < 0.0 || uv.y < 0.0 || uv.x > 1.0 || uv.y > 1.0 || s.z > 1.0) {
        return 1.0;
    }
    let texel = 1.0 / f32(textureDimensions(shadow_tex).x);
    var lit = 0.0;
    for (var dy = -1; dy <= 1; dy = dy + 1) {
        for (var dx = -1; dx <= 1; dx = dx + 1) {
            let at = uv + vec2<f32>(f32(dx), f32(dy)) * texel;
            lit = lit + textureSampleCompareLevel(shadow_tex, shadow_smp, at, s.z);
        }
    }
    return lit / 9.0;
}

// `d` is a unit direction (a rotated reflection or normal).
fn env_uv(d: vec3<f32>) -> vec2<f32> {
    return vec2<f32>(atan2(d.y, d.x) / (2.0 * PI) + 0.5, 0.5 - asin(clamp(d.z, -1.0, 1.0)) / PI);
}

// The object's roughness lies between layers `obj.env.x` and `obj.env.y` (chosen on the CPU).
fn env_specular(r: vec3<f32>) -> vec3<f32> {
    let uv = env_uv(r);
    let a = textureSampleLevel(env_tex, env_smp, uv, i32(obj.env.x), 0.0).rgb;
    let b = textureSampleLevel(env_tex, env_smp, uv, i32(obj.env.y), 0.0).rgb;
    return mix(a, b, obj.env.z) * frame.params.y;
}

// Irradiance from its order-2 spherical-harmonic expansion (Ramamoorthi & Hanrahan 2001).
fn env_diffuse(n: vec3<f32>) -> vec3<f32> {
    let e = frame.sh[0].rgb
        + frame.sh[1].rgb * n.y + frame.sh[2].rgb * n.z + frame.sh[3].rgb * n.x
        + frame.sh[4].rgb * (n.x * n.y) + frame.sh[5].rgb * (n.y * n.z) + frame.sh[6].rgb * (3.0 * n.z * n.z - 1.0)
        + frame.sh[7].rgb * (n.x * n.z) + frame.sh[8].rgb * (n.x * n.x - n.y * n.y);
    return max(e, vec3<f32>(0.0)) * frame.params.y;
}

fn d_ggx(nh: f32, a: f32) -> f32 {
    let a2 = a * a;
    let d = nh * nh * (a2 - 1.0) + 1.0;
    return a2 / (PI * d * d);
}

fn g_smith(nv: f32, nl: f32, roughness: f32) -> f32 {
    let k = (roughness + 1.0) * (roughness + 1.0) / 8.0;
    return (nv / (nv * (1.0 - k) + k)) * (nl / (nl * (1.0 - k) + k));
}

fn fresnel(cos_t: f32, f0: vec3<f32>) -> vec3<f32> {
    // (1 − cos)⁵ by multiplication: a software rasteriser's pow is an exp2(log2) per pixel.
    let m = 1.0 - cos_t;
    let m2 = m * m;
    return f0 + (vec3<f32>(1.0) - f0) * (m2 * m2 * m);
}

// Karis' analytic fit of the split-sum environment BRDF.
fn env_brdf(f0: vec3<f32>, roughness: f32, nv: f32) -> vec3<f32> {
    let c0 = vec4<f32>(-1.0, -0.0275, -0.572, 0.022);
    let c1 = vec4<f32>(1.0, 0.0425, 1.04, -0.04);
    let r = roughness * c0 + c1;
    let a004 = min(r.x * r.x, exp2(-9.28 * nv)) * r.x + r.y;
    let ab = vec2<f32>(-1.04, 1.04) * a004 + r.zw;
    return f0 * ab.x + ab.y;
}

fn hash(p: vec2<f32>) -> f32 {
    return fract(sin(dot(p, vec2<f32>(127.1, 311.7))) * 43758.5453);
}

fn value_noise(p: vec2<f32>) -> f32 {
    let i = floor(p);
    let f = fract(p);
    let u = f * f * (3.0 - 2.0 * f);
    return mix(mix(hash(i), hash(i + vec2<f32>(1.0, 0.0)), u.x), mix(hash(i + vec2<f32>(0.0, 1.0)), hash(i + vec2<f32>(1.0, 1.0)), u.x), u.y);
}

// Procedural albedo patterns for backgrounds: 0 plain, 1 checker, 2 noise, 3 wood.
fn pattern(p: vec3<f32>, kind: f32, scale: f32) -> f32 {
    let q = p.xy * scale;
    if (kind < 0.5) {
        return 1.0;
    } else if (kind < 1.5) {
        return 0.55 + 0.45 * f32((i32(floor(q.x)) + i32(floor(q.y))) & 1);
    } else if (kind < 2.5) {
        return 0.5 + 0.5 * (0.6 * value_noise(q) + 0.3 * value_noise(q * 2.7) + 0.1 * value_noise(q * 7.3));
    }
    let rings = fract(length(q + vec2<f32>(7.0, 3.0)) * 2.0 + 0.3 * value_noise(q * 3.0));
    return 0.6 + 0.4 * smoothstep(0.0, 0.6, rings) * smoothstep(1.0, 0.6, rings);
}

struct FsOut {
    @location(0) color: vec4<f32>,
    @location(1) id: u32,
};

@fragment
fn fs_main(in: VsOut, @builtin(front_facing) front: bool) -> FsOut {
    var n = normalize(in.n_cam);
    if (!front) {
        n = -n;
    }
    let v = normalize(-in.p_cam);
    let metallic = obj.mat.x;
    let roughness = clamp(obj.mat.y, 0.04, 1.0);
    var albedo = obj.base_color.rgb;
    if (PATTERNED) {
        albedo = albedo * pattern(in.p_obj, obj.mat.z, obj.mat.w);
    }
    let f0 = mix(vec3<f32>(0.04), albedo, metallic);
    let nv = max(dot(n, v), 1e-3);
    var color = vec3<f32>(0.0);
    let count = u32(frame.params.x);
    let key = key_light_visibility(in.p_cam, n);
    for (var i = 0u; i < count; i = i + 1u) {
        let l = frame.light_dir[i].xyz; // unit, from the CPU
        let visible = select(1.0, key, i == 0u);
        let h = normalize(l + v);
        let nl = max(dot(n, l), 0.0);
        let nh = max(dot(n, h), 0.0);
        let f = fresnel(max(dot(h, v), 0.0), f0);
        let spec = d_ggx(nh, roughness * roughness) * g_smith(nv, nl, roughness) * f / max(4.0 * nv * nl, 1e-3);
        if (METAL) {
            color += spec * frame.light_col[i].rgb * (nl * visible);
        } else {
            let kd = (vec3<f32>(1.0) - f) * (1.0 - metallic);
            color += (kd * albedo / PI + spec) * frame.light_col[i].rgb * (nl * visible);
        }
    }
    // Image-based lighting in the environment's frame.
    let rot = mat3x3<f32>(frame.env_from_camera[0].xyz, frame.env_from_camera[1].xyz, frame.env_from_camera[2].xyz);
    let spec_ibl = env_specular(rot * reflect(-v, n)) * env_brdf(f0, roughness, nv);
    let ambient = environment_visibility(in.p_cam, n);
    if (METAL) {
        color += spec_ibl * ambient;
    } else {
        color += (spec_ibl + env_diffuse(rot * n) * albedo * (1.0 - metallic)) * ambient;
    }
    // Exposure and a filmic (ACES) tone curve; the target applies the sRGB transfer.
    let x = color * frame.params.z;
    let mapped = clamp((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), vec3<f32>(0.0), vec3<f32>(1.0));
    var out: FsOut;
    out.color = vec4<f32>(mapped, 1.0);
    out.id = obj.id.x;
    return out;
}
