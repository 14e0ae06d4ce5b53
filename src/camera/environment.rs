//! The studio environment for image-based lighting: a procedural HDR equirectangular map
//! (z up), pre-filtered once on the CPU into one layer per roughness (a GGX-lobe average, the
//! split-sum approximation's first factor), and its irradiance as order-2 spherical harmonics.
//!
//! What lies below the horizon is the floor the part stands on, whose colour changes with the
//! scene (a white floor, a wood table): each layer's RGB holds the studio above the horizon
//! only, its alpha how much of the lobe sees the floor ([`ground_share`]), so that the shader
//! adds the frame's floor radiance, and a uniform sky, to the pre-filtered studio — the metal
//! mirrors the floor it stands on. The harmonics carry the floor's share the same way.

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
    let mut c = [
        0.22 + (0.95 - 0.22) * t,
        0.20 + (0.95 - 0.20) * t,
        0.18 + (0.97 - 0.18) * t,
    ];
    let boxes = [
        (Vector3::new(0.3, 0.2, 1.0), [6.0, 6.0, 5.8], 0.88, 0.94),
        (Vector3::new(-0.8, 0.5, 0.35), [3.5, 3.2, 2.7], 0.90, 0.95),
    ];
    for (dir, col, a, b) in boxes {
        let w = smoothstep(a, b, d.dot(&dir.normalize()));
        for k in 0..3 {
            c[k] += col[k] * w;
        }
    }
    let az = (d.y.atan2(d.x) / std::f64::consts::TAU * 4.0 + 0.1).rem_euclid(1.0);
    let flag = smoothstep(0.02, 0.08, az)
        * (1.0 - smoothstep(0.24, 0.30, az))
        * (1.0 - smoothstep(0.35, 0.55, (d.z - 0.1).abs()));
    for v in &mut c {
        *v = *v * (1.0 - 0.9 * flag) + 0.02 * 0.9 * flag;
    }
    c
}

/// The studio's own floor (linear radiance): what is below the horizon when a frame names no
/// floor of its own.
pub const STUDIO_FLOOR: [f32; 3] = [0.22, 0.20, 0.18];

/// How much of direction `d` sees the floor rather than the room: 1 below the horizon, 0 above,
/// blended over ±2.3° (the part's height against the floor's extent).
pub fn ground_share(d: &Vector3<f64>) -> f64 {
    1.0 - smoothstep(-0.04, 0.04, d.normalize().z)
}

/// The studio above the horizon (black below it): the layers' RGB.
pub fn studio_sky(d: &Vector3<f64>) -> [f64; 3] {
    let g = ground_share(d);
    studio(d).map(|c| c * (1.0 - g))
}

/// The four pre-filtered quantities of a direction: the studio above the horizon (RGB) and the
/// floor's share (alpha).
fn env_terms(d: &Vector3<f64>) -> [f64; 4] {
    let [r, g, b] = studio_sky(d);
    [r, g, b, ground_share(d)]
}

fn direction(u: f64, v: f64) -> Vector3<f64> {
    let az = (u - 0.5) * std::f64::consts::TAU;
    let el = (0.5 - v) * std::f64::consts::PI;
    Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
}

/// Golden-spiral directions around `n` within a cone whose spread follows GGX's α = r².
fn lobe(n: &Vector3<f64>, spread: f64, count: usize) -> Vec<(Vector3<f64>, f64)> {
    let up = if n.z.abs() > 0.9 {
        Vector3::x()
    } else {
        Vector3::z()
    };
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

/// One specular layer: the GGX-lobe average of [`env_terms`] for `rough`, RGBA f32 texels.
fn specular_layer(rough: f32) -> Vec<[f32; 4]> {
    let (w, h) = (ENV_W, ENV_H);
    let a = (rough * rough) as f64;
    let samples = if rough < 0.1 { 1 } else { 48 };
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let n = direction((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64);
            let (mut acc, mut wsum) = ([0.0; 4], 0.0);
            let lobe = if samples == 1 {
                vec![(n, 1.0)]
            } else {
                lobe(&n, a.max(0.02), samples)
            };
            for (d, w) in lobe {
                let c = env_terms(&d);
                for k in 0..4 {
                    acc[k] += c[k] * w;
                }
                wsum += w;
            }
            out.push(acc.map(|a| (a / wsum) as f32));
        }
    }
    out
}

/// The two pre-filtered specular layers that bracket a roughness, and the blend between them.
pub fn specular_layers(roughness: f32) -> [f32; 4] {
    let levels = ROUGHNESS_LEVELS;
    let r = roughness.clamp(levels[0], 1.0);
    let lo = (0..levels.len() - 1)
        .rev()
        .find(|&i| r >= levels[i])
        .unwrap_or(0);
    let hi = (lo + 1).min(levels.len() - 1);
    let t = ((r - levels[lo]) / (levels[hi] - levels[lo]).max(1e-4)).clamp(0.0, 1.0);
    [lo as f32, hi as f32, t, 0.0]
}

/// The pre-filtered specular layers as RGBA f32 texels, layer-major in [`ROUGHNESS_LEVELS`]
/// order: computed once per process (on as many threads as there are cores: it is most of the
/// renderer's start-up), then shared.
pub fn prefiltered_layers() -> &'static [[f32; 4]] {
    static LAYERS: std::sync::OnceLock<Vec<[f32; 4]>> = std::sync::OnceLock::new();
    LAYERS.get_or_init(compute_layers)
}

/// Starts computing [`prefiltered_layers`] on a background thread, so that it overlaps with
/// the GPU device's creation; a later call waits for it.
pub fn prefetch() {
    std::thread::spawn(|| {
        prefiltered_layers();
    });
}

fn compute_layers() -> Vec<[f32; 4]> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(ROUGHNESS_LEVELS.len());
    let per_thread = ROUGHNESS_LEVELS.len().div_ceil(threads);
    let mut layers: Vec<Vec<[f32; 4]>> = vec![Vec::new(); ROUGHNESS_LEVELS.len()];
    std::thread::scope(|scope| {
        for (t, chunk) in layers.chunks_mut(per_thread).enumerate() {
            let first = t * per_thread;
            scope.spawn(move || {
                for (k, layer) in chunk.iter_mut().enumerate() {
                    *layer = specular_layer(ROUGHNESS_LEVELS[first + k]);
                }
            });
        }
    });
    layers.concat()
}

/// The real spherical harmonics to l = 2 at a unit direction, in the order the shader sums
/// them: Y00, Y1−1 (y), Y10 (z), Y11 (x), Y2−2 (xy), Y2−1 (yz), Y20 (3z² − 1), Y21 (xz),
/// Y22 (x² − y²) — here without their normalisation constants, which [`SH_NORM`] holds.
fn sh_terms(d: &Vector3<f64>) -> [f64; 9] {
    [
        1.0,
        d.y,
        d.z,
        d.x,
        d.x * d.y,
        d.y * d.z,
        3.0 * d.z * d.z - 1.0,
        d.x * d.z,
        d.x * d.x - d.y * d.y,
    ]
}

/// Normalisation constants of [`sh_terms`].
const SH_NORM: [f64; 9] = [
    0.282_095, 0.488_603, 0.488_603, 0.488_603, 1.092_548, 1.092_548, 0.315_392, 1.092_548,
    0.546_274,
];

/// Irradiance over π (what a Lambertian albedo multiplies) as coefficients of [`sh_terms`], of
/// the four [`env_terms`] (the studio above the horizon, the floor's share): their radiance projected on the order-2 harmonics by quadrature over a 256 × 128
/// latitude–longitude grid, convolved with the clamped cosine (Â0 = π, Â1 = 2π/3, Â2 = π/4;
/// Ramamoorthi & Hanrahan 2001), normalisation constants folded in. The cosine lobe leaves
/// under 1 % of the irradiance beyond l = 2. Computed once per process.
pub fn irradiance_sh() -> &'static [[f32; 4]; 9] {
    static SH: std::sync::OnceLock<[[f32; 4]; 9]> = std::sync::OnceLock::new();
    SH.get_or_init(project_irradiance)
}

fn project_irradiance() -> [[f32; 4]; 9] {
    let (w, h) = (256, 128);
    let mut radiance = [[0.0f64; 4]; 9];
    for y in 0..h {
        let v = (y as f64 + 0.5) / h as f64;
        let el = (0.5 - v) * std::f64::consts::PI;
        let d_omega =
            (std::f64::consts::TAU / w as f64) * (std::f64::consts::PI / h as f64) * el.cos();
        for x in 0..w {
            let d = direction((x as f64 + 0.5) / w as f64, v);
            let c = env_terms(&d);
            for (k, t) in sh_terms(&d).iter().enumerate() {
                for ch in 0..4 {
                    radiance[k][ch] += c[ch] * t * SH_NORM[k] * d_omega;
                }
            }
        }
    }
    let band_gain = [
        1.0,
        2.0 / 3.0,
        2.0 / 3.0,
        2.0 / 3.0,
        0.25,
        0.25,
        0.25,
        0.25,
        0.25,
    ]; // Â_l / π
    std::array::from_fn(|k| {
        std::array::from_fn(|ch| (radiance[k][ch] * band_gain[k] * SH_NORM[k]) as f32)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Evaluates [`irradiance_sh`] coefficients at a unit direction (the shader's sum).
    /// With the studio's own floor, as the shader combines them.
    fn eval_sh(sh: &[[f32; 4]; 9], d: &Vector3<f64>) -> [f64; 3] {
        let t = sh_terms(d);
        let e = |ch: usize| (0..9).map(|k| sh[k][ch] as f64 * t[k]).sum::<f64>();
        std::array::from_fn(|ch| (e(ch) + e(3) * STUDIO_FLOOR[ch] as f64).max(0.0))
    }

    /// The studio above the horizon and its own floor below.
    fn radiance(d: &Vector3<f64>) -> [f64; 3] {
        let t = env_terms(d);
        std::array::from_fn(|ch| t[ch] + t[3] * STUDIO_FLOOR[ch] as f64)
    }

    /// Irradiance / π by brute force: the cosine-weighted average of the hemisphere about `n`.
    fn irradiance_direct(n: &Vector3<f64>) -> [f64; 3] {
        let up = if n.z.abs() > 0.9 {
            Vector3::x()
        } else {
            Vector3::z()
        };
        let t = up.cross(n).normalize();
        let b = n.cross(&t);
        let count = 20_000;
        let mut acc = [0.0; 3];
        for i in 0..count {
            let f = i as f64;
            let r = ((f + 0.5) / count as f64).sqrt();
            let phi = f * 2.399_963;
            let c =
                radiance(&(t * (r * phi.cos()) + b * (r * phi.sin()) + n * (1.0 - r * r).sqrt()));
            for k in 0..3 {
                acc[k] += c[k] / count as f64;
            }
        }
        acc
    }

    #[test]
    fn spherical_harmonic_irradiance_matches_the_hemisphere_integral() {
        let sh = irradiance_sh();
        let normals = [
            Vector3::z(),
            -Vector3::z(),
            Vector3::x(),
            Vector3::new(-0.8, 0.5, 0.35),
            Vector3::new(0.3, -0.7, -0.2),
            Vector3::new(0.1, 0.9, 0.6),
        ];
        let pairs: Vec<_> = normals
            .iter()
            .map(|n| n.normalize())
            .map(|n| (n, irradiance_direct(&n), eval_sh(sh, &n)))
            .collect();
        // Within 3 % of the brightest irradiance (straight up, under the soft boxes): the
        // truncation's ringing is an absolute error, largest relative to the dark floor.
        let peak = pairs
            .iter()
            .flat_map(|(_, w, _)| w.iter().copied())
            .fold(0.0, f64::max);
        for (n, want, got) in &pairs {
            for ch in 0..3 {
                assert!(
                    (want[ch] - got[ch]).abs() < 0.03 * peak,
                    "n {n:?} channel {ch}: direct {want:?}, harmonics {got:?}"
                );
            }
        }
    }

    #[test]
    fn layers_are_computed_in_order_whatever_the_threads() {
        let all = prefiltered_layers();
        assert_eq!(all.len(), ENV_W * ENV_H * ROUGHNESS_LEVELS.len());
        let third = specular_layer(ROUGHNESS_LEVELS[2]);
        assert_eq!(&all[2 * ENV_W * ENV_H..3 * ENV_W * ENV_H], &third[..]);
    }
}
