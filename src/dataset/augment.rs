//! Image augmentation applied to rendered frames: a separable Gaussian blur (defocus, motion)
//! and seeded per-channel sensor noise. Pure functions on RGB8 buffers, no IO.

/// Separable Gaussian blur of an sRGB8 image in place, in linear light: a lens spreads light,
/// not the encoded values. Blurring the encoded values instead darkens a bright edge's rim and
/// moves its half-way point towards the bright side; a path tracer's pixel filter (and a
/// camera's optics, before its tone curve) move it towards the dark side. A net taught on the
/// former drew a bright part's outline on a path tracer's white floor about half a pixel too
/// wide, which puts a part seen from above ~2 % too near (BENCHMARKS.md).
pub fn gaussian_blur(rgb: &mut [u8], width: usize, height: usize, sigma: f64) {
    let r = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
        .collect();
    let norm: f32 = kernel.iter().sum();
    let kernel: Vec<f32> = kernel.iter().map(|w| w / norm).collect();
    let (decode, encode) = srgb_tables();
    let src: Vec<f32> = rgb.iter().map(|&v| decode[v as usize]).collect();
    let mut tmp = vec![0f32; rgb.len()];
    let mut out = vec![0f32; rgb.len()];
    blur_pass(&src, &mut tmp, width, height, &kernel, true);
    blur_pass(&tmp, &mut out, width, height, &kernel, false);
    let top = (encode.len() - 1) as f32;
    for (d, v) in rgb.iter_mut().zip(&out) {
        *d = encode[(v.clamp(0.0, 1.0) * top).round() as usize];
    }
}

/// Entries of the linear → sRGB8 table: fine enough that every byte decodes and encodes back
/// to itself (the darkest steps are 1/3295 apart in linear light).
const ENCODE_STEPS: usize = 1 << 14;

/// The sRGB transfer function's tables (IEC 61966-2-1): each byte's linear value, and the
/// nearest byte of each of [`ENCODE_STEPS`] even steps of linear light over [0, 1].
fn srgb_tables() -> &'static ([f32; 256], Vec<u8>) {
    static TABLES: std::sync::OnceLock<([f32; 256], Vec<u8>)> = std::sync::OnceLock::new();
    TABLES.get_or_init(|| {
        let to_linear = |e: f64| {
            if e <= 0.04045 {
                e / 12.92
            } else {
                ((e + 0.055) / 1.055).powf(2.4)
            }
        };
        let to_encoded = |l: f64| {
            if l <= 0.003_130_8 {
                12.92 * l
            } else {
                1.055 * l.powf(1.0 / 2.4) - 0.055
            }
        };
        let decode = std::array::from_fn(|v| to_linear(v as f64 / 255.0) as f32);
        let encode = (0..ENCODE_STEPS)
            .map(|i| {
                let l = i as f64 / (ENCODE_STEPS - 1) as f64;
                (to_encoded(l) * 255.0).round().clamp(0.0, 255.0) as u8
            })
            .collect();
        (decode, encode)
    })
}

/// One 1-D pass of a normalised kernel along x (`horizontal`) or y, clamping at the edges.
fn blur_pass(
    src: &[f32],
    dst: &mut [f32],
    width: usize,
    height: usize,
    kernel: &[f32],
    horizontal: bool,
) {
    let r = (kernel.len() / 2) as isize;
    for y in 0..height {
        for x in 0..width {
            for c in 0..3 {
                let mut acc = 0.0;
                for (k, w) in kernel.iter().enumerate() {
                    let o = k as isize - r;
                    let (xx, yy) = if horizontal {
                        ((x as isize + o).clamp(0, width as isize - 1) as usize, y)
                    } else {
                        (x, (y as isize + o).clamp(0, height as isize - 1) as usize)
                    };
                    acc += w * src[(yy * width + xx) * 3 + c];
                }
                dst[(y * width + x) * 3 + c] = acc;
            }
        }
    }
}

/// Standard normal quantiles at the centres of 256 equal-probability bins: a byte of a
/// uniform random stream indexes one, so each sample is a (discretised) Gaussian variate with
/// tails cut at ±2.9 σ. Built once, by bisection on Φ (erf per Abramowitz & Stegun 7.1.26,
/// |error| < 1.5e-7).
pub fn normal_quantiles() -> &'static [f64; 256] {
    static TABLE: std::sync::OnceLock<[f64; 256]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let erf = |x: f64| {
            let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
            let y = 1.0
                - t * (0.254_829_592
                    + t * (-0.284_496_736
                        + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))))
                    * (-x * x).exp();
            y.copysign(x)
        };
        let phi = |x: f64| 0.5 * (1.0 + erf(x / std::f64::consts::SQRT_2));
        let mut q = std::array::from_fn(|i| {
            let p = (i as f64 + 0.5) / 256.0;
            let (mut lo, mut hi) = (-8.0, 8.0);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if phi(mid) < p { lo = mid } else { hi = mid }
            }
            0.5 * (lo + hi)
        });
        // Rescale to unit variance (the binning shrinks it by 0.5 %).
        let var = q.iter().map(|z| z * z).sum::<f64>() / 256.0;
        q.iter_mut().for_each(|z| *z /= var.sqrt());
        q
    })
}

/// Adds zero-mean sensor noise of standard deviation `sigma` (in 8-bit levels), independent
/// per pixel channel: a seeded xorshift's bytes index a 256-entry table of Gaussian quantiles
/// scaled to `sigma` — one random word per 8 channels, cheap enough to leave on, and
/// reproducible.
pub fn add_sensor_noise(rgb: &mut [u8], sigma: f64, seed: u64) {
    let mut state = seed | 1;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let table: [i8; 256] =
        normal_quantiles().map(|z| (z * sigma).round().clamp(-127.0, 127.0) as i8);
    let mut chunks = rgb.chunks_exact_mut(8);
    for chunk in &mut chunks {
        let r = next().to_le_bytes();
        let noise: [i16; 8] = std::array::from_fn(|k| table[r[k] as usize] as i16);
        // Branch-free, so the compiler adds the eight channels in one vector.
        for (v, n) in chunk.iter_mut().zip(noise) {
            *v = (*v as i16 + n).clamp(0, 255) as u8;
        }
    }
    let r = next().to_le_bytes();
    for (v, b) in chunks.into_remainder().iter_mut().zip(r) {
        *v = v.saturating_add_signed(table[b as usize]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensor_noise_has_the_requested_spread_and_follows_its_seed() {
        let grey = vec![128u8; 640 * 480 * 3];
        for sigma in [0.7, 2.0, 3.0] {
            let mut img = grey.clone();
            add_sensor_noise(&mut img, sigma, 42);
            let d: Vec<f64> = img.iter().map(|&v| v as f64 - 128.0).collect();
            let mean = d.iter().sum::<f64>() / d.len() as f64;
            let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt();
            // Rounding to whole levels adds 1/12 of a level² of variance.
            let want = (sigma * sigma + 1.0 / 12.0).sqrt();
            assert!(mean.abs() < 0.02, "σ {sigma}: mean {mean}");
            assert!(
                (sd - want).abs() < 0.08 * want,
                "σ {sigma}: spread {sd}, want {want}"
            );
            // Neighbouring channels are independent.
            let lag: f64 = d
                .windows(2)
                .map(|w| (w[0] - mean) * (w[1] - mean))
                .sum::<f64>()
                / (d.len() - 1) as f64;
            assert!(
                lag.abs() < 0.02 * sd * sd,
                "σ {sigma}: lag-1 covariance {lag}"
            );
        }
        let (mut a, mut b, mut c) = (grey.clone(), grey.clone(), grey.clone());
        add_sensor_noise(&mut a, 2.0, 7);
        add_sensor_noise(&mut b, 2.0, 7);
        add_sensor_noise(&mut c, 2.0, 8);
        assert_eq!(a, b, "same seed, same noise");
        assert_ne!(a, c, "another seed, other noise");
    }

    #[test]
    fn the_blur_keeps_flat_colours_and_spreads_light_so_a_bright_edge_grows() {
        // Every byte survives the trip into linear light and back: a flat image is unchanged.
        let (w, h) = (16usize, 16usize);
        for v in 0..=255u8 {
            let mut flat = vec![v; w * h * 3];
            gaussian_blur(&mut flat, w, h, 0.8);
            assert!(flat.iter().all(|&x| x == v), "{v}");
        }
        // A white half-plane on black, blurred: the pixels either side of the edge share its
        // light, and in sRGB encoding both are brighter than a blur of the bytes makes them
        // (whose two values add up to 255): the bright side grows. Half the light encodes as
        // 188, not 128.
        let mut img = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                if 2 * x + 1 > w {
                    img[(y * w + x) * 3..(y * w + x) * 3 + 3].fill(255);
                }
            }
        }
        gaussian_blur(&mut img, w, h, 1.0);
        let at = |x: usize| img[(8 * w + x) * 3] as i32;
        let (dark_side, bright_side) = (at(w / 2 - 1), at(w / 2));
        // Linear light is symmetric about the edge: l(dark side) + l(bright side) = 1.
        let lin = |b: i32| srgb_tables().0[b as usize];
        assert!(
            (lin(dark_side) + lin(bright_side) - 1.0).abs() < 0.01,
            "{dark_side} {bright_side}"
        );
        assert!(
            dark_side > 128 - 40 && dark_side + bright_side > 255 + 40,
            "{dark_side} {bright_side}"
        );
        let encode = &srgb_tables().1;
        assert_eq!(encode[encode.len() / 2], 188);
    }

    #[test]
    fn quantile_table_is_a_unit_gaussian() {
        let q = normal_quantiles();
        assert!(q.windows(2).all(|w| w[0] < w[1]), "increasing");
        assert!((q[128] + q[127]).abs() < 1e-9, "symmetric");
        // Φ⁻¹(128.5 / 256) and Φ⁻¹(255.5 / 256), over the table's σ before rescaling
        // (√0.99498; Python's statistics.NormalDist gives the same to 1e-6).
        assert!((q[128] - 0.004_908_1).abs() < 1e-5, "{}", q[128]);
        assert!((q[255] - 2.892_90).abs() < 1e-3, "tail {}", q[255]);
    }
}
