//! Perspective-n-point: EPnP (Lepetit, Moreno-Noguer, Fua 2009) for the initial pose of
//! non-coplanar points, a plane homography for coplanar ones, then Levenberg–Marquardt on the
//! reprojection error weighted by each 2D point's covariance (clean-pvnet's uncertainty PnP).

use crate::camera::Intrinsics;
use nalgebra::{
    DMatrix, Isometry3, Matrix2, Matrix3, Matrix6, Point3, Rotation3, SymmetricEigen, Translation3,
    UnitQuaternion, Vector2, Vector3, Vector6,
};

/// Why a pose could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PnpError {
    /// Fewer than four correspondences.
    #[error("PnP needs at least 4 correspondences, got {0}")]
    TooFewPoints(usize),
    /// 2D and 3D lists of different lengths.
    #[error("PnP got {points_3d} model points but {points_2d} image points")]
    LengthMismatch {
        /// Model points.
        points_3d: usize,
        /// Image points.
        points_2d: usize,
    },
    /// The model points lie on one line (or coincide): the pose is not determined.
    #[error("PnP model points are collinear: the pose about their line is not determined")]
    Collinear,
    /// A non-finite input.
    #[error("PnP input contains a non-finite value")]
    NonFinite,
    /// No solution put the points in front of the camera.
    #[error("PnP found no pose with the points in front of the camera")]
    NoSolution,
}

/// One 2D–3D correspondence with an optional 2×2 pixel covariance (None: isotropic, 1 px²).
#[derive(Debug, Clone, Copy)]
pub struct Correspondence {
    /// The point in the model (part) frame.
    pub model: Point3<f64>,
    /// Its image position in pixels.
    pub pixel: Vector2<f64>,
    /// Covariance of the pixel position (px²).
    pub covariance: Option<Matrix2<f64>>,
}

/// A PnP result.
#[derive(Debug, Clone, Copy)]
pub struct PnpSolution {
    /// `camera_from_model`.
    pub pose: Isometry3<f64>,
    /// RMS reprojection error after refinement (px).
    pub rms_px: f64,
    /// RMS reprojection error of the closed-form initial pose (px).
    pub initial_rms_px: f64,
}

/// Solves PnP: closed-form initial pose, then weighted Levenberg–Marquardt refinement.
pub fn solve_pnp(corr: &[Correspondence], k: &Intrinsics) -> Result<PnpSolution, PnpError> {
    // Every closed-form candidate is refined; the refined pose with the lowest reprojection
    // error wins (with few points, EPnP's approximations can land in another basin).
    let mut best: Option<PnpSolution> = None;
    let mut starts = candidate_poses(corr, k)?;
    // With few points seen under weak perspective, a depth-reversed pose reprojects almost as
    // well: also start from the best candidate turned by π about the camera's x and y axes
    // through the points' centroid.
    if let Some(first) = starts.first().copied() {
        let c = corr
            .iter()
            .fold(Vector3::zeros(), |a, p| a + (first * p.model).coords)
            / corr.len() as f64;
        for axis in [Vector3::x_axis(), Vector3::y_axis()] {
            let flip = UnitQuaternion::from_axis_angle(&axis, std::f64::consts::PI);
            let about_c = Isometry3::from_parts(Translation3::from(c - flip * c), flip);
            starts.push(about_c * first);
        }
    }
    for initial in starts {
        let initial_rms_px = rms(corr, k, &initial);
        let pose = refine_lm(corr, k, &initial, 50);
        let rms_px = rms(corr, k, &pose);
        if best.as_ref().is_none_or(|b| rms_px < b.rms_px) {
            best = Some(PnpSolution {
                pose,
                rms_px,
                initial_rms_px,
            });
        }
    }
    best.ok_or(PnpError::NoSolution)
}

/// The best closed-form initial pose: EPnP for non-coplanar points, a homography for coplanar ones.
pub fn initial_pose(corr: &[Correspondence], k: &Intrinsics) -> Result<Isometry3<f64>, PnpError> {
    let c = candidate_poses(corr, k)?;
    c.into_iter()
        .min_by(|a, b| rms(corr, k, a).total_cmp(&rms(corr, k, b)))
        .ok_or(PnpError::NoSolution)
}

/// The closed-form candidates (EPnP's N = 1, 2, 3 solutions, or the homography's).
pub fn candidate_poses(
    corr: &[Correspondence],
    k: &Intrinsics,
) -> Result<Vec<Isometry3<f64>>, PnpError> {
    let n = corr.len();
    if n < 4 {
        return Err(PnpError::TooFewPoints(n));
    }
    if corr.iter().any(|c| {
        !(c.model.coords.iter().all(|v| v.is_finite()) && c.pixel.iter().all(|v| v.is_finite()))
    }) {
        return Err(PnpError::NonFinite);
    }
    let centroid = corr
        .iter()
        .fold(Vector3::zeros(), |a, c| a + c.model.coords)
        / n as f64;
    let mut cov = Matrix3::zeros();
    for c in corr {
        let d = c.model.coords - centroid;
        cov += d * d.transpose();
    }
    cov /= n as f64;
    let eig = SymmetricEigen::new(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let (l0, l1, l2) = (
        eig.eigenvalues[order[0]],
        eig.eigenvalues[order[1]],
        eig.eigenvalues[order[2]],
    );
    if l0 <= 1e-18 || l1 < 1e-10 * l0 {
        return Err(PnpError::Collinear);
    }
    let normalized: Vec<Vector2<f64>> = corr
        .iter()
        .map(|c| Vector2::new((c.pixel.x - k.cx) / k.fx, (c.pixel.y - k.cy) / k.fy))
        .collect();
    let poses = if l2 < 1e-8 * l0 {
        let axes = [
            eig.eigenvectors.column(order[0]).into_owned(),
            eig.eigenvectors.column(order[1]).into_owned(),
        ];
        vec![planar_pose(corr, &normalized, centroid, axes)?]
    } else {
        let controls = [
            centroid,
            centroid + eig.eigenvectors.column(order[0]) * l0.sqrt(),
            centroid + eig.eigenvectors.column(order[1]) * l1.sqrt(),
            centroid + eig.eigenvectors.column(order[2]) * l2.sqrt(),
        ];
        epnp(corr, &normalized, &controls)?
    };
    Ok(poses)
}

/// EPnP with the N = 1, 2, 3 approximations, each refined by Gauss–Newton on the four betas;
/// the one with the smallest reprojection error wins.
fn epnp(
    corr: &[Correspondence],
    uv: &[Vector2<f64>],
    c: &[Vector3<f64>; 4],
) -> Result<Vec<Isometry3<f64>>, PnpError> {
    let cm = Matrix3::from_columns(&[c[1] - c[0], c[2] - c[0], c[3] - c[0]]);
    let cinv = cm.try_inverse().ok_or(PnpError::Collinear)?;
    let alphas: Vec<[f64; 4]> = corr
        .iter()
        .map(|p| {
            let a = cinv * (p.model.coords - c[0]);
            [1.0 - a.x - a.y - a.z, a.x, a.y, a.z]
        })
        .collect();
    let v = null_space(&alphas, uv);
    let pairs = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
    let rho: Vec<f64> = pairs
        .iter()
        .map(|&(a, b)| (c[a] - c[b]).norm_squared())
        .collect();
    // d[k][p]: difference of control points of pair p in null vector k.
    let d: Vec<Vec<Vector3<f64>>> = v
        .iter()
        .map(|vk| pairs.iter().map(|&(a, b)| vk[a] - vk[b]).collect())
        .collect();
    let mut out: Vec<(f64, Isometry3<f64>)> = Vec::new();
    for mut beta in beta_candidates(&d, &rho) {
        gauss_newton_betas(&mut beta, &d, &rho);
        if let Some(scored) = pose_of_betas(corr, uv, &alphas, &v, &beta) {
            out.push(scored);
        }
    }
    if out.is_empty() {
        return Err(PnpError::NoSolution);
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(out.into_iter().map(|(_, p)| p).collect())
}

/// The four null-space vectors of EPnP's 2n × 12 system (the smallest eigenvalues of MᵀM),
/// each as four control points.
fn null_space(alphas: &[[f64; 4]], uv: &[Vector2<f64>]) -> Vec<[Vector3<f64>; 4]> {
    let n = alphas.len();
    let mut m = DMatrix::<f64>::zeros(2 * n, 12);
    for i in 0..n {
        for j in 0..4 {
            let a = alphas[i][j];
            m[(2 * i, 3 * j)] = a;
            m[(2 * i, 3 * j + 2)] = -a * uv[i].x;
            m[(2 * i + 1, 3 * j + 1)] = a;
            m[(2 * i + 1, 3 * j + 2)] = -a * uv[i].y;
        }
    }
    let mtm = m.transpose() * &m;
    let eig = SymmetricEigen::new(mtm);
    let mut idx: Vec<usize> = (0..12).collect();
    idx.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    idx[..4]
        .iter()
        .map(|&col| {
            let e = eig.eigenvectors.column(col);
            [0, 1, 2, 3].map(|j| Vector3::new(e[3 * j], e[3 * j + 1], e[3 * j + 2]))
        })
        .collect()
}

/// The betas of the N = 1 approximation, and of N = 2 and 3 linearised in the products βᵢβⱼ.
fn beta_candidates(d: &[Vec<Vector3<f64>>], rho: &[f64]) -> Vec<[f64; 4]> {
    let mut candidates: Vec<[f64; 4]> = Vec::new();
    let (mut num, mut den) = (0.0, 0.0);
    for p in 0..6 {
        num += d[0][p].norm() * rho[p].sqrt();
        den += d[0][p].norm_squared();
    }
    if den > 0.0 {
        candidates.push([num / den, 0.0, 0.0, 0.0]);
    }
    for nn in [2usize, 3] {
        let prods: Vec<(usize, usize)> =
            (0..nn).flat_map(|i| (i..nn).map(move |j| (i, j))).collect();
        let mut l = DMatrix::<f64>::zeros(6, prods.len());
        for p in 0..6 {
            for (q, &(i, j)) in prods.iter().enumerate() {
                let f = if i == j { 1.0 } else { 2.0 };
                l[(p, q)] = f * d[i][p].dot(&d[j][p]);
            }
        }
        let r = nalgebra::DVector::from_column_slice(rho);
        let Ok(b) = l.clone().svd(true, true).solve(&r, 1e-12) else {
            continue;
        };
        let mut beta = [0.0; 4];
        beta[0] = b[0].abs().sqrt();
        for (q, &(i, j)) in prods.iter().enumerate() {
            if i == 0 && j > 0 && beta[0] > 0.0 {
                beta[j] = b[q] / beta[0];
            }
        }
        candidates.push(beta);
    }
    candidates
}

/// The pose the betas give (the camera-frame points aligned to the model's) and its
/// reprojection error.
fn pose_of_betas(
    corr: &[Correspondence],
    uv: &[Vector2<f64>],
    alphas: &[[f64; 4]],
    v: &[[Vector3<f64>; 4]],
    beta: &[f64; 4],
) -> Option<(f64, Isometry3<f64>)> {
    let ctrl: [Vector3<f64>; 4] =
        [0, 1, 2, 3].map(|j| (0..4).fold(Vector3::zeros(), |acc, k| acc + v[k][j] * beta[k]));
    let mut pc: Vec<Vector3<f64>> = alphas
        .iter()
        .map(|a| (0..4).fold(Vector3::zeros(), |acc, j| acc + ctrl[j] * a[j]))
        .collect();
    // The null space fixes the solution up to sign: put the points in front of the camera.
    if pc.iter().map(|p| p.z).sum::<f64>() < 0.0 {
        pc.iter_mut().for_each(|p| *p = -*p);
    }
    let pose = absolute_orientation(
        &corr.iter().map(|c| c.model.coords).collect::<Vec<_>>(),
        &pc,
    )?;
    let e: f64 = corr
        .iter()
        .zip(uv)
        .map(|(c, q)| {
            let p = pose * c.model;
            if p.z <= 0.0 {
                f64::INFINITY
            } else {
                (Vector2::new(p.x / p.z, p.y / p.z) - q).norm_squared()
            }
        })
        .sum();
    Some((e, pose))
}

fn gauss_newton_betas(beta: &mut [f64; 4], d: &[Vec<Vector3<f64>>], rho: &[f64]) {
    for _ in 0..10 {
        let mut jtj = nalgebra::Matrix4::<f64>::zeros();
        let mut jtr = nalgebra::Vector4::<f64>::zeros();
        for p in 0..6 {
            let s: Vector3<f64> = (0..4).fold(Vector3::zeros(), |acc, k| acc + d[k][p] * beta[k]);
            let r = s.norm_squared() - rho[p];
            let j = nalgebra::Vector4::from_fn(|k, _| 2.0 * s.dot(&d[k][p]));
            jtj += j * j.transpose();
            jtr += j * r;
        }
        let Some(step) = (jtj + nalgebra::Matrix4::identity() * 1e-12)
            .try_inverse()
            .map(|inv| inv * jtr)
        else {
            return;
        };
        for k in 0..4 {
            beta[k] -= step[k];
        }
        if step.norm() < 1e-14 {
            return;
        }
    }
}

/// Coplanar model points: DLT homography from plane coordinates to normalised image points.
fn planar_pose(
    corr: &[Correspondence],
    uv: &[Vector2<f64>],
    centroid: Vector3<f64>,
    axes: [Vector3<f64>; 2],
) -> Result<Isometry3<f64>, PnpError> {
    let n = corr.len();
    let plane: Vec<Vector2<f64>> = corr
        .iter()
        .map(|c| {
            let d = c.model.coords - centroid;
            Vector2::new(d.dot(&axes[0]), d.dot(&axes[1]))
        })
        .collect();
    let mut a = DMatrix::<f64>::zeros(2 * n, 9);
    for i in 0..n {
        let (x, y) = (plane[i].x, plane[i].y);
        let (u, v) = (uv[i].x, uv[i].y);
        let row0 = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u];
        let row1 = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v];
        for j in 0..9 {
            a[(2 * i, j)] = row0[j];
            a[(2 * i + 1, j)] = row1[j];
        }
    }
    let eig = SymmetricEigen::new(a.transpose() * &a);
    let (col, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .ok_or(PnpError::NoSolution)?;
    let h = eig.eigenvectors.column(col);
    let hm = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let (h1, h2, h3) = (
        hm.column(0).into_owned(),
        hm.column(1).into_owned(),
        hm.column(2).into_owned(),
    );
    let mut lambda = 2.0 / (h1.norm() + h2.norm());
    if h3.z * lambda < 0.0 {
        lambda = -lambda;
    }
    let r1 = h1 * lambda;
    let r2 = h2 * lambda;
    let r3 = r1.cross(&r2);
    let r = nearest_rotation(&Matrix3::from_columns(&[r1, r2, r3]));
    let t_plane = h3 * lambda;
    // camera_from_plane ∘ plane_from_model: plane frame = (centroid, axes[0], axes[1], normal).
    let normal = axes[0].cross(&axes[1]);
    let model_from_plane_r = Matrix3::from_columns(&[axes[0], axes[1], normal]);
    let rot = r * model_from_plane_r.transpose();
    let t = t_plane - rot * centroid;
    let rq = UnitQuaternion::from_matrix(&rot);
    Ok(Isometry3::from_parts(Translation3::from(t), rq))
}

fn nearest_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    let (u, vt) = (
        svd.u.unwrap_or_else(Matrix3::identity),
        svd.v_t.unwrap_or_else(Matrix3::identity),
    );
    let mut d = Matrix3::identity();
    if (u * vt).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    u * d * vt
}

/// The rigid transform taking points `a` onto `b` in least squares (Kabsch, no scale).
pub fn absolute_orientation(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> Option<Isometry3<f64>> {
    let n = a.len() as f64;
    let ca = a.iter().sum::<Vector3<f64>>() / n;
    let cb = b.iter().sum::<Vector3<f64>>() / n;
    let mut h = Matrix3::zeros();
    for (p, q) in a.iter().zip(b) {
        h += (q - cb) * (p - ca).transpose();
    }
    if !h.iter().all(|v| v.is_finite()) {
        return None;
    }
    let r = nearest_rotation(&h);
    let t = cb - r * ca;
    Some(Isometry3::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_matrix(&r),
    ))
}

/// RMS reprojection error in pixels.
pub fn rms(corr: &[Correspondence], k: &Intrinsics, pose: &Isometry3<f64>) -> f64 {
    let mut s = 0.0;
    for c in corr {
        let p = pose * c.model;
        let u = Vector2::new(k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy);
        s += (u - c.pixel).norm_squared();
    }
    (s / corr.len().max(1) as f64).sqrt()
}

/// Whitening matrix W with Wᵀ W = Σ⁻¹ (identity when there is no usable covariance).
fn whitening(cov: Option<Matrix2<f64>>) -> Matrix2<f64> {
    cov.and_then(|c| c.try_inverse())
        .and_then(|inv| inv.cholesky())
        .map(|ch| ch.l().transpose())
        .unwrap_or_else(Matrix2::identity)
}

/// JᵀJ and Jᵀr of the whitened reprojection residuals at `pose`, for a left perturbation
/// (rotation vector, translation).
fn normal_equations(
    corr: &[Correspondence],
    w: &[Matrix2<f64>],
    k: &Intrinsics,
    pose: &Isometry3<f64>,
) -> (Matrix6<f64>, Vector6<f64>) {
    let mut jtj = Matrix6::<f64>::zeros();
    let mut jtr = Vector6::<f64>::zeros();
    for (c, w) in corr.iter().zip(w) {
        let p = pose * c.model;
        if p.z <= 1e-9 {
            continue;
        }
        let (x, y, z) = (p.x, p.y, p.z);
        let u = Vector2::new(k.fx * x / z + k.cx, k.fy * y / z + k.cy);
        let r = w * (u - c.pixel);
        let dproj = nalgebra::Matrix2x3::new(
            k.fx / z,
            0.0,
            -k.fx * x / (z * z),
            0.0,
            k.fy / z,
            -k.fy * y / (z * z),
        );
        // ∂p/∂ω = −[p]×, ∂p/∂t = I.
        let skew = Matrix3::new(0.0, -z, y, z, 0.0, -x, -y, x, 0.0);
        let mut dp = nalgebra::Matrix3x6::<f64>::zeros();
        dp.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew));
        dp.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&Matrix3::identity());
        let j = w * dproj * dp;
        jtj += j.transpose() * j;
        jtr += j.transpose() * r;
    }
    (jtj, jtr)
}

/// Levenberg–Marquardt on the covariance-weighted reprojection error, in the 6 parameters of a
/// left perturbation (rotation vector, translation).
pub fn refine_lm(
    corr: &[Correspondence],
    k: &Intrinsics,
    start: &Isometry3<f64>,
    iterations: usize,
) -> Isometry3<f64> {
    let w: Vec<Matrix2<f64>> = corr.iter().map(|c| whitening(c.covariance)).collect();
    let cost = |pose: &Isometry3<f64>| -> f64 {
        corr.iter()
            .zip(&w)
            .map(|(c, w)| {
                let p = pose * c.model;
                if p.z <= 1e-9 {
                    return 1e12;
                }
                let u = Vector2::new(k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy);
                (w * (u - c.pixel)).norm_squared()
            })
            .sum()
    };
    let mut pose = *start;
    let mut current = cost(&pose);
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        let (jtj, jtr) = normal_equations(corr, &w, k, &pose);
        let mut improved = false;
        for _ in 0..10 {
            let mut a = jtj;
            for i in 0..6 {
                a[(i, i)] += lambda * (1.0 + jtj[(i, i)]);
            }
            let Some(step) = a.try_inverse().map(|inv| -(inv * jtr)) else {
                break;
            };
            let dr = Rotation3::new(Vector3::new(step[0], step[1], step[2]));
            let dt = Vector3::new(step[3], step[4], step[5]);
            let rot = UnitQuaternion::from_rotation_matrix(&dr) * pose.rotation;
            let trans = dr * pose.translation.vector + dt;
            let candidate = Isometry3::from_parts(Translation3::from(trans), rot);
            let c = cost(&candidate);
            if c < current {
                let rel = (current - c) / current.max(1e-300);
                pose = candidate;
                current = c;
                lambda = (lambda * 0.3).max(1e-12);
                improved = rel > 1e-15;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    pose
}
