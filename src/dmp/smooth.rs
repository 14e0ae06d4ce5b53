//! A smoothing differentiator: local cubic least squares (Savitzky–Golay on the actual time
//! stamps) gives position, velocity and acceleration with far less noise than finite differences.

use nalgebra::{Matrix4, Vector4};

/// y, ẏ and ÿ, each `[sample][dof]`.
pub type Derivatives = (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>);

/// Smoothed y, ẏ, ÿ for each column of `y` (`y[sample][dof]`) sampled at times `t`, using a
/// window of ±`half_window` seconds (at least ±3 samples).
pub fn smooth_derivatives(t: &[f64], y: &[Vec<f64>], half_window: f64) -> Derivatives {
    let n = t.len();
    let dofs = y.first().map(|r| r.len()).unwrap_or(0);
    let mut ys = vec![vec![0.0; dofs]; n];
    let mut yd = vec![vec![0.0; dofs]; n];
    let mut ydd = vec![vec![0.0; dofs]; n];
    // Uniform sampling (the usual case): the interior filter is the same at every sample, so
    // compute its three coefficient rows once and convolve; ends fall back to local fits.
    let uniform = uniform_step(t);
    let filter = uniform.and_then(|dt| {
        let m = ((half_window / dt).round() as usize).max(3);
        (n > 2 * m + 1).then(|| (m, savitzky_golay(m, dt)))
    });
    let mut lo = 0;
    let mut hi = 0;
    for i in 0..n {
        if let Some((m, (c0, c1, c2))) = &filter
            && i >= *m
            && i + m < n
        {
            for d in 0..dofs {
                let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
                for (k, row) in y[i - m..=i + m].iter().enumerate() {
                    a += c0[k] * row[d];
                    b += c1[k] * row[d];
                    c += c2[k] * row[d];
                }
                ys[i][d] = a;
                yd[i][d] = b;
                ydd[i][d] = c;
            }
            continue;
        }
        while lo < i && t[i] - t[lo] > half_window && i - lo > 3 {
            lo += 1;
        }
        while hi + 1 < n && (t[hi + 1] - t[i] <= half_window || hi < i + 3) {
            hi += 1;
        }
        // Widen at the ends so that there are always ≥ 7 points for the cubic.
        let (a, b) = widen(lo, hi, n, 7);
        // Normal equations in s = (t − tᵢ)/scale for conditioning.
        let scale = (t[b] - t[a]).max(1e-12);
        let mut m = Matrix4::<f64>::zeros();
        for k in a..=b {
            let s = (t[k] - t[i]) / scale;
            let p = Vector4::new(1.0, s, s * s, s * s * s);
            m += p * p.transpose();
        }
        let Some(minv) = m.try_inverse() else {
            ys[i].clone_from(&y[i]);
            continue;
        };
        for d in 0..dofs {
            let mut rhs = Vector4::zeros();
            for k in a..=b {
                let s = (t[k] - t[i]) / scale;
                rhs += Vector4::new(1.0, s, s * s, s * s * s) * y[k][d];
            }
            let c = minv * rhs;
            ys[i][d] = c[0];
            yd[i][d] = c[1] / scale;
            ydd[i][d] = 2.0 * c[2] / (scale * scale);
        }
    }
    (ys, yd, ydd)
}

/// The common step if `t` is uniformly sampled (to 1e-6 of the step).
fn uniform_step(t: &[f64]) -> Option<f64> {
    if t.len() < 3 {
        return None;
    }
    let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    (dt > 0.0
        && t.windows(2)
            .all(|w| ((w[1] - w[0]) - dt).abs() <= 1e-6 * dt))
    .then_some(dt)
}

/// Savitzky–Golay rows (value, first and second derivative) of a centred cubic fit over
/// 2m + 1 samples spaced `dt`.
fn savitzky_golay(m: usize, dt: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut a = Matrix4::<f64>::zeros();
    let s = |k: usize| (k as f64 - m as f64) / m as f64;
    for k in 0..=2 * m {
        let p = Vector4::new(1.0, s(k), s(k) * s(k), s(k) * s(k) * s(k));
        a += p * p.transpose();
    }
    let ainv = a.try_inverse().unwrap_or_else(Matrix4::zeros);
    let scale = m as f64 * dt;
    let (mut c0, mut c1, mut c2) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..=2 * m {
        let p = Vector4::new(1.0, s(k), s(k) * s(k), s(k) * s(k) * s(k));
        let c = ainv * p;
        c0.push(c[0]);
        c1.push(c[1] / scale);
        c2.push(2.0 * c[2] / (scale * scale));
    }
    (c0, c1, c2)
}

fn widen(lo: usize, hi: usize, n: usize, min_points: usize) -> (usize, usize) {
    let (mut a, mut b) = (lo, hi);
    while b - a + 1 < min_points.min(n) {
        a = a.saturating_sub(1);
        if b - a + 1 < min_points.min(n) && b + 1 < n {
            b += 1;
        }
    }
    (a, b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;

    #[test]
    fn recovers_derivatives_of_a_cubic_exactly() {
        let t: Vec<f64> = (0..200).map(|k| k as f64 * 0.01).collect();
        let y: Vec<Vec<f64>> = t
            .iter()
            .map(|&t| vec![1.0 + 2.0 * t - 0.5 * t * t + 0.3 * t * t * t])
            .collect();
        let (ys, yd, ydd) = smooth_derivatives(&t, &y, 0.05);
        for (k, &tk) in t.iter().enumerate() {
            assert!((ys[k][0] - y[k][0]).abs() < 1e-9);
            assert!((yd[k][0] - (2.0 - tk + 0.9 * tk * tk)).abs() < 1e-7);
            assert!((ydd[k][0] - (-1.0 + 1.8 * tk)).abs() < 1e-5);
        }
    }

    #[test]
    fn is_much_less_noisy_than_finite_differences() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let t: Vec<f64> = (0..500).map(|k| k as f64 * 0.01).collect();
        let y: Vec<Vec<f64>> = t
            .iter()
            .map(|&t| vec![t.sin() + 1e-4 * rng.sample::<f64, _>(StandardNormal)])
            .collect();
        let (_, yd, _) = smooth_derivatives(&t, &y, 0.08);
        let mut err_s = 0.0;
        let mut err_fd = 0.0;
        for k in 10..490 {
            err_s += (yd[k][0] - t[k].cos()).powi(2);
            err_fd += ((y[k + 1][0] - y[k - 1][0]) / 0.02 - t[k].cos()).powi(2);
        }
        assert!(
            err_s * 10.0 < err_fd,
            "smooth {err_s} vs finite differences {err_fd}"
        );
    }
}
