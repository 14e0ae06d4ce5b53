// simrig camera: metallic-roughness PBR (GGX / Smith / Schlick) with image-based reflections of
// a procedural studio environment, plus an instance-id target for masks.

const PI: f32 = 3.14159265;

// Specialisations, set per pipeline from the object's material: a plain material skips the
// procedural albedo, a pure metal (metallic = 1) the diffuse terms, which are then exactly zero.
// The pictures are the same; a software rasteriser runs a fifth less code per fragment.
override PATTERNED: bool = true;
override METAL: bool = false;
// The object reads the part's occlusion volume (the part itself), and the frame's tone curve
// (0 ACES, 1 AgX, 2 clip): what other objects and other curves skip.
override OCCLUDED: bool = false;
override TONE: u32 = 0u;

struct FrameU {
    proj: mat4x4<f32>,
    env_from_camera: mat4x4<f32>,     // the environment map's frame (world turned by its yaw)
    light_dir: array<vec4<f32>, 4>,   // towards the light, camera frame
    light_col: array<vec4<f32>, 4>,   // colour * intensity
    params: vec4<f32>,                // light count, environment intensity, exposure, key light's shadow on
    sh: array<vec4<f32>, 9>,          // irradiance / π in real spherical harmonics to l = 2:
                                      // the studio above the horizon (rgb), the floor's share (w)
    shadow_from_camera: mat4x4<f32>,  // the key light's shadow-map clip space
    occluder: vec4<f32>,              // the part's sphere (camera frame, radius; 0: none)
    sky: vec4<f32>,                   // uniform radiance above the horizon
    ground: vec4<f32>,                // the floor's radiance below the horizon; penumbra (w, texels)
    ao_origin: vec4<f32>,             // the part's occlusion volume: corner (object frame), read offset (w)
    ao_inv_extent: vec4<f32>,         // 1 / its size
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
    @location(3) n_obj: vec3<f32>,
};

@vertex
fn vs_main(@location(0) pos: vec3<f32>, @location(1) nrm: vec3<f32>) -> VsOut {
    var out: VsOut;
    let pc = obj.camera_from_object * vec4<f32>(pos, 1.0);
    out.clip = frame.proj * pc;
    out.p_cam = pc.xyz;
    out.n_cam = (obj.normal_mat * vec4<f32>(nrm, 0.0)).xyz;
    out.p_obj = pos;
    out.n_obj = nrm;
    return out;
}

// Pre-filtered studio environment (see environment.rs): equirectangular layers, one per
// roughness level, the studio above the horizon in rgb and the floor's share of the lobe in a
// (the irradiance is in `frame.sh`).
@group(0) @binding(1) var env_tex: texture_2d_array<f32>;
@group(0) @binding(2) var env_smp: sampler;
// The key light's shadow map (renderer/shadow.rs), compared with a percentage-closer filter.
@group(0) @binding(3) var shadow_tex: texture_depth_2d;
@group(0) @binding(4) var shadow_smp: sampler_comparison;
// The part's ambient occlusion (renderer/occlusion.rs): the share of directions that escape it.
@group(0) @binding(5) var ao_tex: texture_3d<f32>;
@group(0) @binding(6) var ao_smp: sampler;

// The part's own occlusion at `p` (object frame) with normal `n`, read a cell out along the
// normal; 1 for everything else.
fn part_occlusion(p: vec3<f32>, n: vec3<f32>) -> f32 {
    if (!OCCLUDED) {
        return 1.0;
    }
    let q = p + normalize(n) * frame.ao_origin.w;
    let uvw = (q - frame.ao_origin.xyz) * frame.ao_inv_extent.xyz;
    return textureSampleLevel(ao_tex, ao_smp, uvw, 0.0).r;
}

// Whether the reflection from `p` (object frame, normal `n`) along `r` (object frame) leaves
// the part: marched two cells at a time through the volume for a dozen cells (a wall is
// thicker than two), 0 where it enters the solid (a bore wall mirrors the wall across from it,
// not the room).
fn reflection_visibility(p: vec3<f32>, n: vec3<f32>, r: vec3<f32>) -> f32 {
    if (!OCCLUDED) {
        return 1.0;
    }
    let cell = frame.ao_origin.w;
    var vis = 1.0;
    for (var i = 1; i <= 6; i = i + 1) {
        let q = p + normalize(n) * cell + r * (f32(2 * i) * cell);
        let uvw = (q - frame.ao_origin.xyz) * frame.ao_inv_extent.xyz;
        if (any(uvw < vec3<f32>(0.0)) || any(uvw > vec3<f32>(1.0))) {
            break;
        }
        vis = min(vis, smoothstep(0.05, 0.35, textureSampleLevel(ao_tex, ao_smp, uvw, 0.0).r));
    }
    return vis;
}

// Light that bounces inside a cavity before it leaves: occlusion brightened by the surface's
// colour (Jimenez et al. 2016, "Practical real-time strategies for accurate indirect occlusion").
fn multi_bounce(ao: f32, albedo: vec3<f32>) -> vec3<f32> {
    let a = 2.0404 * albedo - 0.3324;
    let b = -4.7951 * albedo + 0.6417;
    let c = 2.7552 * albedo + 0.6903;
    return max(vec3<f32>(ao), ((ao * a + b) * ao + c) * ao);
}

// How much of the environment's reflection a partly occluded point still sees (Lagarde &
// de Rousiers 2014): the glossier the surface, the more the occlusion bites near grazing.
fn specular_occlusion(nv: f32, ao: f32, roughness: f32) -> f32 {
    return clamp(pow(nv + ao, exp2(-16.0 * roughness - 1.0)) - 1.0 + ao, 0.0, 1.0);
}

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

// How much of the key light reaches the point at shadow-clip position `s` (its receiver plane's
// depth slope `slope`): 1 lit, 0 in shadow; 1 without a shadow map or outside it. Sixteen taps on a golden-angle spiral over the
// penumbra (`frame.ground.w` texels), turned per pixel by interleaved gradient noise (Jimenez
// 2014) so that a wide penumbra is a smooth ramp, not stacked copies of the edge.
fn key_light_visibility(s: vec4<f32>, slope: vec2<f32>, pixel: vec2<f32>) -> f32 {
    if (frame.params.w < 0.5) {
        return 1.0;
    }
    let uv = vec2<f32>(s.x * 0.5 + 0.5, 0.5 - s.y * 0.5);
    if (uv.x < 0.0 || uv.y < 0.0 || uv.x > 1.0 || uv.y > 1.0 || s.z > 1.0) {
        return 1.0;
    }
    let texel = 1.0 / f32(textureDimensions(shadow_tex).x);
    // The penumbra widens with the distance to what casts it: on the part, which casts its own,
    // one tap (the sampler's bilinear 2×2 comparison).
    if (OCCLUDED || obj.id.y == 1u) {
        return textureSampleCompareLevel(shadow_tex, shadow_smp, uv, s.z - abs(slope.x + slope.y) * texel);
    }
    let spread = max(frame.ground.w, 1.0) * texel;
    let turn = 6.2831853 * fract(52.9829189 * fract(dot(pixel, vec2<f32>(0.06711056, 0.00583715))));
    var lit = 0.0;
    for (var i = 0; i < 16; i = i + 1) {
        let r = sqrt((f32(i) + 0.5) / 16.0) * spread;
        let a = f32(i) * 2.3999632 + turn;
        let d = vec2<f32>(cos(a), sin(a)) * r;
        // Each tap compared at the receiver's own depth there (its plane), less a texel's worth.
        let z = s.z + dot(slope, d) - abs(slope.x + slope.y) * texel;
        lit = lit + textureSampleCompareLevel(shadow_tex, shadow_smp, uv + d, z);
    }
    return lit / 16.0;
}

// The receiver plane's depth slope in shadow-map texture coordinates (dz/du, dz/dv), from the
// screen derivatives of its shadow-clip position `s` (Isidoro 2006); bounded at silhouettes.
fn receiver_slope(s: vec4<f32>) -> vec2<f32> {
    let dx = dpdx(s.xyz);
    let dy = dpdy(s.xyz);
    // d(uv)/d(screen): u = x/2 + 1/2, v = 1/2 − y/2.
    let j = mat2x2<f32>(vec2<f32>(dx.x * 0.5, -dx.y * 0.5), vec2<f32>(dy.x * 0.5, -dy.y * 0.5));
    let det = determinant(j);
    if (abs(det) < 1e-12) {
        return vec2<f32>(0.0);
    }
    // [dz/dx, dz/dy] = [dz/du, dz/dv] · J, with J's columns the screen axes.
    let inv = mat2x2<f32>(vec2<f32>(j[1].y, -j[0].y), vec2<f32>(-j[1].x, j[0].x)) * (1.0 / det);
    let g = vec2<f32>(dx.z, dy.z) * inv;
    return clamp(g, vec2<f32>(-4.0), vec2<f32>(4.0));
}

// `d` is a unit direction (a rotated reflection or normal).
fn env_uv(d: vec3<f32>) -> vec2<f32> {
    return vec2<f32>(atan2(d.y, d.x) / (2.0 * PI) + 0.5, 0.5 - asin(clamp(d.z, -1.0, 1.0)) / PI);
}

// The object's roughness lies between layers `obj.env.x` and `obj.env.y` (chosen on the CPU).
// The studio × its intensity, the sky above the horizon and the floor below it.
fn env_specular(r: vec3<f32>) -> vec3<f32> {
    let uv = env_uv(r);
    let a = textureSampleLevel(env_tex, env_smp, uv, i32(obj.env.x), 0.0);
    let b = textureSampleLevel(env_tex, env_smp, uv, i32(obj.env.y), 0.0);
    let e = mix(a, b, obj.env.z);
    return e.rgb * frame.params.y + mix(frame.sky.rgb, frame.ground.rgb, e.a);
}

// Irradiance from its order-2 spherical-harmonic expansion (Ramamoorthi & Hanrahan 2001).
fn env_diffuse(n: vec3<f32>) -> vec3<f32> {
    let e = frame.sh[0]
        + frame.sh[1] * n.y + frame.sh[2] * n.z + frame.sh[3] * n.x
        + frame.sh[4] * (n.x * n.y) + frame.sh[5] * (n.y * n.z) + frame.sh[6] * (3.0 * n.z * n.z - 1.0)
        + frame.sh[7] * (n.x * n.z) + frame.sh[8] * (n.x * n.x - n.y * n.y);
    let g = clamp(e.a, 0.0, 1.0);
    return max(e.rgb * frame.params.y + mix(frame.sky.rgb, frame.ground.rgb, g), vec3<f32>(0.0));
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

// Procedural albedo patterns for backgrounds: 0 plain, 1 checker, 2 noise, 3 wood rings (a
// veneer's growth rings), 4 wood grain (a plank's bands, meandering).
fn pattern(p: vec3<f32>, kind: f32, scale: f32) -> f32 {
    let q = p.xy * scale;
    if (kind < 0.5) {
        return 1.0;
    } else if (kind < 1.5) {
        return 0.55 + 0.45 * f32((i32(floor(q.x)) + i32(floor(q.y))) & 1);
    } else if (kind < 2.5) {
        return 0.5 + 0.5 * (0.6 * value_noise(q) + 0.3 * value_noise(q * 2.7) + 0.1 * value_noise(q * 7.3));
    }
    if (kind < 3.5) {
        let rings = fract(length(q + vec2<f32>(7.0, 3.0)) * 2.0 + 0.3 * value_noise(q * 3.0));
        return 0.6 + 0.4 * smoothstep(0.0, 0.6, rings) * smoothstep(1.0, 0.6, rings);
    }
    let n = q.x + 1.6 * (value_noise(q * vec2<f32>(0.35, 0.12)) + 0.5 * value_noise(q * vec2<f32>(0.9, 0.3)));
    return 0.4 + 0.6 * (0.5 + 0.5 * sin(n * 6.2831853));
}

// AgX's base look, Wrensch's fit ("Minimal AgX", 2023) of Sobotka's curve: the inset matrix,
// log2 encoding over [−12.47, 4.03] EV, a sixth-order sigmoid and the outset; display-encoded.
fn agx(x: vec3<f32>) -> vec3<f32> {
    let inset = mat3x3<f32>(
        0.842479062253094, 0.0423282422610123, 0.0423756549057051,
        0.0784335999999992, 0.878468636469772, 0.0784336,
        0.0792237451477643, 0.0791661274605434, 0.879142973793104);
    let outset = mat3x3<f32>(
        1.19687900512017, -0.0528968517574562, -0.0529716355144438,
        -0.0980208811401368, 1.15190312990417, -0.0980434501171241,
        -0.0990297440797205, -0.0989611768448433, 1.15107367264116);
    let lo = -12.47393;
    let hi = 4.026069;
    let v = (clamp(log2(max(inset * x, vec3<f32>(1e-10))), vec3<f32>(lo), vec3<f32>(hi)) - lo) / (hi - lo);
    let v2 = v * v;
    let v4 = v2 * v2;
    let s = 15.5 * v4 * v2 - 40.14 * v4 * v + 31.96 * v4 - 6.868 * v2 * v + 0.4298 * v2 + 0.1191 * v - 0.00232;
    return outset * s;
}

// Exposed linear radiance to linear display values (the target applies the sRGB transfer):
// TONE picks ACES (0), AgX (1) or a plain clip (2).
fn tone_map(x: vec3<f32>) -> vec3<f32> {
    var y: vec3<f32>;
    if (TONE == 0u) {
        y = (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14);
    } else if (TONE == 1u) {
        // AgX's output is display-encoded with a 2.2 power: back to linear for the target.
        y = pow(clamp(agx(x), vec3<f32>(0.0), vec3<f32>(1.0)), vec3<f32>(2.2));
    } else {
        y = x;
    }
    return clamp(y, vec3<f32>(0.0), vec3<f32>(1.0));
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
    let s_key = frame.shadow_from_camera * vec4<f32>(in.p_cam + n * 0.0003, 1.0);
    let key = key_light_visibility(s_key, receiver_slope(s_key), in.clip.xy);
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
    let ao = part_occlusion(in.p_obj, in.n_obj);
    // The reflection in the object's frame (normal_mat is its rotation into the camera's).
    let to_obj = transpose(mat3x3<f32>(obj.normal_mat[0].xyz, obj.normal_mat[1].xyz, obj.normal_mat[2].xyz));
    let seen = reflection_visibility(in.p_obj, in.n_obj, to_obj * reflect(-v, n));
    // What a blocked reflection sees instead: the part's own surface, dimmed by its colour.
    let spec_ao = multi_bounce(specular_occlusion(nv, ao, roughness), f0) * (seen + (1.0 - seen) * 0.3 * f0);
    if (METAL) {
        color += spec_ibl * spec_ao * ambient;
    } else {
        let diffuse = env_diffuse(rot * n) * albedo * (1.0 - metallic) * multi_bounce(ao, albedo);
        color += (spec_ibl * spec_ao + diffuse) * ambient;
    }
    var out: FsOut;
    out.color = vec4<f32>(tone_map(color * frame.params.z), 1.0);
    out.id = obj.id.x;
    return out;
}
