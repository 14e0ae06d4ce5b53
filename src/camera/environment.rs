//! The studio environment for image-based lighting: a procedural HDR equirectangular map
//! (z up), pre-filtered once on the CPU into one layer per roughness (a GGX-lobe average, the
//! split-sum approximation's first factor) plus a cosine-convolved irradiance layer.

use nalgebra::Vector3;

/// Width and height of each layer (equirectangular: u = azimuth, v = elevation).
pub const ENV_W: usize = 128;
/// Height of each layer.
pub const ENV_H: usize = 64;
/// Roughness of the specular layers (the last layer is diffuse irradiance).
pub const ROUGHNESS_LEVELS: [f32; 6] = [0.04, 0.15, 0.3, 0.5, 0.75, 1.0];

fn smoothstep(a: f64, b: f64, x: f64) -> f64 {
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A photographer's white studio: a bright cyclorama, a darker floor, two soft boxes and four
/// black flags (dark panels) — the structured reflections that make polished metal read as
/// metal rather than as yellow paint. Linear HDR radiance.
pub fn studio(d: &Vector3<f64>) -> [f64; 3] {
    let d = d.normalize();
    let t = smoothstep(-0.25, 0.25, d.z);
    let mut c = [0.22 + (0.95 - 0.22) * t, 0.20 + (0.95 - 0.20) * t, 0.18 + (0.97 - 0.18) * t];
    let boxes = [(Vector3::new(0.3, 0.2, 1.0), [6.0, 6.0, 5.8], 0.88, 0.94), (Vector3::new(-0.8, 0.5, 0.35), [3.5, 3.2, 2.7], 0.90, 0.95)];
    for (dir, col, a, b) in boxes {
        let w = smoothstep(a, b, d.dot(&dir.normalize()));
        for k in 0..3 {
            c[k] += col[k] * w;
        }
    }
    let az = (d.y.atan2(d.x) / std::f64::consts::TAU * 4.0 + 0.1).rem_euclid(1.0);
    let flag = smoothstep(0.02, 0.08, az) * (1.0 - smoothstep(0.24, 0.30, az)) * (1.0 - smoothstep(0.35, 0.55, (d.z - 0.1).abs()));
    for v in &mut c {
        *v = *v * (1.0 - 0.9 * flag) + 0.02 * 0.9 * flag;
    }
    c
}

fn direction(u: f64, v: f64) -> Vector3<f64> {
    let az = (u - 0.5) * std::f64::consts::TAU;
    let el = (0.5 - v) * std::f64::consts::PI;
    Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
}

/// Golden-spiral directions around `n` within a cone whose spread follows GGX's α = r².
fn lobe(n: &Vector3<f64>, spread: f64, count: usize) -> Vec<(Vector3<f64>, f64)> {
    let up = if n.z.abs() > 0.9 { Vector3::x() } else { Vector3::z() };
    let t = up.cross(n).normalize();
    let b = n.cross(&t);
    (0..count)
        .map(|i| {
            let f = i as f64;
            let r = spread * ((f + 0.5) / count as f64).sqrt() * 1.6;
            let phi = f * 2.399_963;
            let d = (n + t * (r * phi.cos()) + b * (r * phi.sin())).normalize();
            (d, (-(r * r) / (spread * spread).max(1e-6)).exp())
        })
        .collect()
}

/// The pre-filtered layers as RGBA f32 texels, layer-major: specular layers in
/// [`ROUGHNESS_LEVELS`] order, then irradiance.
pub fn prefiltered_layers() -> Vec<[f32; 4]> {
    let mut out = Vec::with_capacity(ENV_W * ENV_H * (ROUGHNESS_LEVELS.len() + 1));
    for &rough in &ROUGHNESS_LEVELS {
        let a = (rough * rough) as f64;
        let samples = if rough < 0.1 { 1 } else { 48 };
        for y in 0..ENV_H {
            for x in 0..ENV_W {
                let n = direction((x as f64 + 0.5) / ENV_W as f64, (y as f64 + 0.5) / ENV_H as f64);
                let (mut acc, mut wsum) = ([0.0; 3], 0.0);
                let lobe = if samples == 1 { vec![(n, 1.0)] } else { lobe(&n, a.max(0.02), samples) };
                for (d, w) in lobe {
                    let c = studio(&d);
                    for k in 0..3 {
                        acc[k] += c[k] * w;
                    }
                    wsum += w;
                }
                out.push([(acc[0] / wsum) as f32, (acc[1] / wsum) as f32, (acc[2] / wsum) as f32, 1.0]);
            }
        }
    }
    // Irradiance: cosine-weighted hemisphere average (divided by π, as albedo/π expects).
    for y in 0..ENV_H {
        for x in 0..ENV_W {
            let n = direction((x as f64 + 0.5) / ENV_W as f64, (y as f64 + 0.5) / ENV_H as f64);
            let up = if n.z.abs() > 0.9 { Vector3::x() } else { Vector3::z() };
            let t = up.cross(&n).normalize();
            let b = n.cross(&t);
            let mut acc = [0.0; 3];
            let count = 64;
            for i in 0..count {
                let f = i as f64;
                let r = ((f + 0.5) / count as f64).sqrt();
                let phi = f * 2.399_963;
                let d = t * (r * phi.cos()) + b * (r * phi.sin()) + n * (1.0 - r * r).sqrt();
                let c = studio(&d);
                for k in 0..3 {
                    acc[k] += c[k];
                }
            }
            out.push([(acc[0] / count as f64) as f32, (acc[1] / count as f64) as f32, (acc[2] / count as f64) as f32, 1.0]);
        }
    }
    out
}
