//! RANSAC keypoint voting (clean-pvnet's `ransac_voting_layer`): every foreground pixel predicts
//! a unit vector towards each keypoint; pairs of pixels propose hypotheses (the intersection of
//! their two rays), every pixel votes for the hypotheses its vector agrees with, and the winner
//! is refined as the least-squares intersection of its inliers' rays. The mean and covariance of
//! all hypotheses weighted by their votes give the keypoint's uncertainty for PnP.

use nalgebra::{Matrix2, Vector2};
use rand::Rng;

/// Voting settings.
#[derive(Debug, Clone, Copy)]
pub struct VotingConfig {
    /// Hypotheses per keypoint.
    pub hypotheses: usize,
    /// Cosine of the largest angle between a pixel's vector and the direction to a hypothesis
    /// for the pixel to vote for it (clean-pvnet: 0.99).
    pub inlier_cos: f64,
    /// At most this many foreground pixels take part (a random subset beyond it).
    pub max_pixels: usize,
}

impl Default for VotingConfig {
    fn default() -> Self {
        Self {
            hypotheses: 64,
            inlier_cos: 0.99,
            max_pixels: 2500,
        }
    }
}

/// One keypoint found by voting.
#[derive(Debug, Clone, Copy)]
pub struct VotedKeypoint {
    /// Position in pixels (x right, y down).
    pub position: Vector2<f64>,
    /// Covariance of the position (px²), from the vote-weighted hypotheses.
    pub covariance: Matrix2<f64>,
    /// Fraction of pixels that voted for the winning hypothesis.
    pub inlier_ratio: f64,
}

/// Votes one keypoint from foreground pixels `pixels` (pixel centres) and their predicted unit
/// vectors `dirs`. None when there are fewer than two usable pixels or all rays are parallel.
pub fn vote<R: Rng>(
    pixels: &[Vector2<f64>],
    dirs: &[Vector2<f64>],
    cfg: &VotingConfig,
    rng: &mut R,
) -> Option<VotedKeypoint> {
    let mut idx: Vec<usize> = (0..pixels.len())
        .filter(|&i| dirs[i].norm_squared() > 1e-12 && dirs[i].iter().all(|v| v.is_finite()))
        .collect();
    if idx.len() < 2 {
        return None;
    }
    if idx.len() > cfg.max_pixels {
        // Partial Fisher–Yates: a uniform subset.
        for i in 0..cfg.max_pixels {
            let j = rng.random_range(i..idx.len());
            idx.swap(i, j);
        }
        idx.truncate(cfg.max_pixels);
    }
    let p: Vec<Vector2<f64>> = idx.iter().map(|&i| pixels[i]).collect();
    let d: Vec<Vector2<f64>> = idx.iter().map(|&i| dirs[i].normalize()).collect();
    let n = p.len();
    // Inlier counting, the inner loop (hypotheses × pixels per keypoint), reads columns.
    let rays = Rays {
        px: p.iter().map(|v| v.x).collect(),
        py: p.iter().map(|v| v.y).collect(),
        dx: d.iter().map(|v| v.x).collect(),
        dy: d.iter().map(|v| v.y).collect(),
    };
    let mut hyps: Vec<(Vector2<f64>, usize)> = Vec::with_capacity(cfg.hypotheses);
    let mut tries = 0;
    while hyps.len() < cfg.hypotheses && tries < cfg.hypotheses * 20 {
        tries += 1;
        let a = rng.random_range(0..n);
        let b = rng.random_range(0..n);
        if a == b {
            continue;
        }
        let Some(h) = intersect(p[a], d[a], p[b], d[b]) else {
            continue;
        };
        let votes = rays.count_inliers(h, cfg.inlier_cos);
        hyps.push((h, votes));
    }
    let (best, best_votes) = *hyps.iter().max_by_key(|(_, v)| *v)?;
    if best_votes == 0 {
        return None;
    }
    // Least-squares intersection of the winner's inlier rays: minimise Σ |(I − d dᵀ)(x − p)|².
    let mut a = Matrix2::zeros();
    let mut b = Vector2::zeros();
    for i in 0..n {
        if agrees(p[i], d[i], best, cfg.inlier_cos) {
            let m = Matrix2::identity() - d[i] * d[i].transpose();
            a += m;
            b += m * p[i];
        }
    }
    let position = a
        .try_inverse()
        .map(|inv| inv * b)
        .filter(|x| x.iter().all(|v| v.is_finite()))
        .unwrap_or(best);
    // Uncertainty: vote-weighted spread of the hypotheses around the refined position.
    let total: f64 = hyps.iter().map(|(_, v)| *v as f64).sum();
    let mut cov = Matrix2::zeros();
    for (h, v) in &hyps {
        let e = h - position;
        cov += e * e.transpose() * (*v as f64 / total);
    }
    // Keep it usable as a PnP weight: at least 0.25 px² per axis.
    cov += Matrix2::identity() * 0.25;
    Some(VotedKeypoint {
        position,
        covariance: cov,
        inlier_ratio: best_votes as f64 / n as f64,
    })
}

/// Whether the ray at `p` along the unit vector `d` points at `h` within the angle whose
/// cosine is `cos` (> 0): e·d ≥ cos·|e| for e = h − p, squared so that no root is taken.
#[inline]
fn agrees_xy(px: f64, py: f64, dx: f64, dy: f64, h: Vector2<f64>, cos2: f64) -> bool {
    let (ex, ey) = (h.x - px, h.y - py);
    let l2 = ex * ex + ey * ey;
    let dot = ex * dx + ey * dy;
    (l2 < 1e-18) | ((dot >= 0.0) & (dot * dot >= cos2 * l2))
}

fn agrees(p: Vector2<f64>, d: Vector2<f64>, h: Vector2<f64>, cos: f64) -> bool {
    agrees_xy(p.x, p.y, d.x, d.y, h, cos * cos)
}

/// The voting pixels and their unit vectors, by column.
struct Rays {
    px: Vec<f64>,
    py: Vec<f64>,
    dx: Vec<f64>,
    dy: Vec<f64>,
}

impl Rays {
    /// The pixels whose rays agree with `h` (a branch-free loop the compiler vectorises).
    fn count_inliers(&self, h: Vector2<f64>, cos: f64) -> usize {
        let cos2 = cos * cos;
        let mut count = 0usize;
        for (((&px, &py), &dx), &dy) in self.px.iter().zip(&self.py).zip(&self.dx).zip(&self.dy) {
            count += usize::from(agrees_xy(px, py, dx, dy, h, cos2));
        }
        count
    }
}

/// The intersection of rays p1 + s·d1 and p2 + t·d2 (as lines), None when nearly parallel.
fn intersect(
    p1: Vector2<f64>,
    d1: Vector2<f64>,
    p2: Vector2<f64>,
    d2: Vector2<f64>,
) -> Option<Vector2<f64>> {
    let den = d1.x * d2.y - d1.y * d2.x;
    if den.abs() < 1e-6 {
        return None;
    }
    let q = p2 - p1;
    let s = (q.x * d2.y - q.y * d2.x) / den;
    Some(p1 + d1 * s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn intersection_of_two_rays() {
        let h = intersect(
            Vector2::new(0.0, 0.0),
            Vector2::new(1.0, 0.0),
            Vector2::new(5.0, -3.0),
            Vector2::new(0.0, 1.0),
        )
        .unwrap();
        assert!((h - Vector2::new(5.0, 0.0)).norm() < 1e-12);
        assert!(intersect(Vector2::zeros(), Vector2::x(), Vector2::y(), Vector2::x()).is_none());
    }

    #[test]
    fn voting_finds_keypoint_among_outliers() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let key = Vector2::new(61.3, 47.8);
        let (mut px, mut dirs) = (Vec::new(), Vec::new());
        for y in 20..80 {
            for x in 30..90 {
                let p = Vector2::new(x as f64 + 0.5, y as f64 + 0.5);
                let d = if rng.random::<f64>() < 0.3 {
                    let a: f64 = rng.random::<f64>() * std::f64::consts::TAU;
                    Vector2::new(a.cos(), a.sin())
                } else {
                    // Small angular noise on the true direction.
                    let t = (key - p).normalize();
                    let a: f64 = (rng.random::<f64>() - 0.5) * 0.02;
                    Vector2::new(t.x * a.cos() - t.y * a.sin(), t.x * a.sin() + t.y * a.cos())
                };
                px.push(p);
                dirs.push(d);
            }
        }
        let k = vote(&px, &dirs, &VotingConfig::default(), &mut rng).unwrap();
        assert!((k.position - key).norm() < 0.5, "voted {:?}", k.position);
        assert!(
            k.inlier_ratio > 0.5 && k.inlier_ratio < 0.85,
            "inlier ratio {}",
            k.inlier_ratio
        );
        assert!(k.covariance.determinant() > 0.0);
    }
}
