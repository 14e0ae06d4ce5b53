//! Lens distortion, OpenCV's plumb-bob model (ROS `CameraInfo` `D = [k1, k2, p1, p2, k3]`):
//! radial and tangential distortion of normalised image coordinates, its inverse by fixed-point
//! iteration (as `cv::undistortPoints`), and pixel maps between a distorted image and a pinhole
//! one — to make a camera's image from a pinhole render, and to rectify a camera's image for the
//! pose net, as ROS's `image_proc` does.

use super::Intrinsics;
use nalgebra::Point3;

/// Plumb-bob distortion coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Distortion {
    /// Radial, r².
    pub k1: f64,
    /// Radial, r⁴.
    pub k2: f64,
    /// Tangential.
    pub p1: f64,
    /// Tangential.
    pub p2: f64,
    /// Radial, r⁶.
    pub k3: f64,
}

/// Fixed-point iterations of the inverse (OpenCV uses 5 by default; more costs nothing here).
const UNDISTORT_ITERATIONS: usize = 50;

impl Distortion {
    /// From `D` in OpenCV / ROS order.
    pub fn from_coefficients(d: [f64; 5]) -> Self {
        Self {
            k1: d[0],
            k2: d[1],
            p1: d[2],
            p2: d[3],
            k3: d[4],
        }
    }

    /// `D` in OpenCV / ROS order.
    pub fn coefficients(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// No distortion at all.
    pub fn is_none(&self) -> bool {
        self.coefficients() == [0.0; 5]
    }

    /// Distorted normalised coordinates of the undistorted ones `(x, y)` (= X/Z, Y/Z).
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        (
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// The undistorted normalised coordinates that distort to `(xd, yd)`; None where the
    /// iteration does not converge to 1e-10 (beyond where the model is invertible).
    pub fn undistort(&self, xd: f64, yd: f64) -> Option<(f64, f64)> {
        let (mut x, mut y) = (xd, yd);
        for _ in 0..UNDISTORT_ITERATIONS {
            let r2 = x * x + y * y;
            let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
            let dx = 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
            let dy = self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
            (x, y) = ((xd - dx) / radial, (yd - dy) / radial);
            if !(x.is_finite() && y.is_finite()) {
                return None;
            }
        }
        let (cx, cy) = self.distort(x, y);
        ((cx - xd).hypot(cy - yd) < 1e-10).then_some((x, y))
    }

    /// Pixel coordinates of a point in the camera frame through the lens (`cv::projectPoints`).
    pub fn project(&self, k: &Intrinsics, p: &Point3<f64>) -> Option<(f64, f64)> {
        (p.z > 1e-9).then(|| {
            let (x, y) = self.distort(p.x / p.z, p.y / p.z);
            (k.fx * x + k.cx, k.fy * y + k.cy)
        })
    }

    /// The pinhole pixel of a distorted one (`cv::undistortPoints` with `P = K`).
    pub fn undistort_pixel(&self, k: &Intrinsics, u: f64, v: f64) -> Option<(f64, f64)> {
        let (x, y) = self.undistort((u - k.cx) / k.fx, (v - k.cy) / k.fy)?;
        Some((k.fx * x + k.cx, k.fy * y + k.cy))
    }

    /// Checks the model is invertible over the whole image of `k` (every border pixel
    /// undistorts, and the image's edges stay in order), so that the maps below exist.
    pub fn check(&self, k: &Intrinsics) -> Result<(), String> {
        let (w, h) = (k.width as f64 - 1.0, k.height as f64 - 1.0);
        let steps = 64;
        // Along the top and bottom edges x must keep increasing, down the sides y.
        let edges = [
            ((0.0, 0.0), (w, 0.0), true),
            ((0.0, h), (w, h), true),
            ((0.0, 0.0), (0.0, h), false),
            ((w, 0.0), (w, h), false),
        ];
        for (a, b, along_x) in edges {
            let mut previous: Option<(f64, f64)> = None;
            for i in 0..=steps {
                let s = i as f64 / steps as f64;
                let (u, v) = (a.0 + s * (b.0 - a.0), a.1 + s * (b.1 - a.1));
                let p = self.undistort_pixel(k, u, v).ok_or_else(|| {
                    format!(
                        "not invertible at pixel ({u:.0}, {v:.0}): the coefficients fold the image"
                    )
                })?;
                if let Some(q) = previous
                    && ((along_x && p.0 <= q.0) || (!along_x && p.1 <= q.1))
                {
                    return Err(format!(
                        "the image folds over near pixel ({u:.0}, {v:.0}): the coefficients are outside the lens model's invertible range"
                    ));
                }
                previous = Some(p);
            }
        }
        Ok(())
    }

    /// The pinhole render (same focal lengths) that covers the whole distorted image of `k`: its
    /// size and principal point grown to the undistorted extent of the image's border, at most
    /// twice the image in each direction.
    pub fn covering_pinhole(&self, k: &Intrinsics) -> Intrinsics {
        let (w, h) = (k.width as f64, k.height as f64);
        let (mut lo, mut hi) = ([0.0f64, 0.0], [w - 1.0, h - 1.0]);
        let n = 128;
        for i in 0..=n {
            let s = i as f64 / n as f64;
            for (u, v) in [
                (s * (w - 1.0), 0.0),
                (s * (w - 1.0), h - 1.0),
                (0.0, s * (h - 1.0)),
                (w - 1.0, s * (h - 1.0)),
            ] {
                if let Some((x, y)) = self.undistort_pixel(k, u, v) {
                    lo = [lo[0].min(x), lo[1].min(y)];
                    hi = [hi[0].max(x), hi[1].max(y)];
                }
            }
        }
        let grow = |lo: f64, hi: f64, size: f64| {
            let before = (-lo).clamp(0.0, size / 2.0).ceil() + 1.0;
            let after = (hi - (size - 1.0)).clamp(0.0, size / 2.0).ceil() + 1.0;
            (before, size + before + after)
        };
        let (bx, width) = grow(lo[0], hi[0], w);
        let (by, height) = grow(lo[1], hi[1], h);
        Intrinsics {
            cx: k.cx + bx,
            cy: k.cy + by,
            width: width as u32,
            height: height as u32,
            ..*k
        }
    }
}

/// For every pixel of a target image, where to read it in a source image (pixel coordinates;
/// NaN where there is nothing to read).
#[derive(Debug, Clone)]
pub struct PixelMap {
    /// Target size.
    pub width: u32,
    /// See `width`.
    pub height: u32,
    /// Source size.
    pub src_width: u32,
    /// See `src_width`.
    pub src_height: u32,
    map: Vec<[f32; 2]>,
}

impl PixelMap {
    /// The camera's (distorted) image of `k` read from the pinhole render `src`.
    pub fn distorting(d: &Distortion, k: &Intrinsics, src: &Intrinsics) -> Self {
        Self::build(k, src, |u, v| {
            let (x, y) = d.undistort((u - k.cx) / k.fx, (v - k.cy) / k.fy)?;
            Some((src.fx * x + src.cx, src.fy * y + src.cy))
        })
    }

    /// The rectified (pinhole, same K) image read from the camera's distorted image of `k`.
    pub fn rectifying(d: &Distortion, k: &Intrinsics) -> Self {
        Self::build(k, k, |u, v| {
            let (x, y) = d.distort((u - k.cx) / k.fx, (v - k.cy) / k.fy);
            Some((k.fx * x + k.cx, k.fy * y + k.cy))
        })
    }

    fn build(k: &Intrinsics, src: &Intrinsics, f: impl Fn(f64, f64) -> Option<(f64, f64)>) -> Self {
        let mut map = Vec::with_capacity((k.width * k.height) as usize);
        for v in 0..k.height {
            for u in 0..k.width {
                let at = f(u as f64, v as f64).map_or([f32::NAN; 2], |(x, y)| [x as f32, y as f32]);
                map.push(at);
            }
        }
        Self {
            width: k.width,
            height: k.height,
            src_width: src.width,
            src_height: src.height,
            map,
        }
    }

    /// Where target pixel `(u, v)` reads the source (NaN: nowhere).
    pub fn at(&self, u: u32, v: u32) -> [f32; 2] {
        self.map[(v * self.width + u) as usize]
    }

    /// RGB8 remapped with bilinear interpolation (black outside the source).
    pub fn rgb(&self, src: &[u8]) -> Vec<u8> {
        let (sw, sh) = (self.src_width as i64, self.src_height as i64);
        let mut out = vec![0u8; self.map.len() * 3];
        for (i, &[x, y]) in self.map.iter().enumerate() {
            if !(x >= 0.0 && y >= 0.0 && x <= (sw - 1) as f32 && y <= (sh - 1) as f32) {
                continue;
            }
            let (x0, y0) = (x.floor() as i64, y.floor() as i64);
            let (x1, y1) = ((x0 + 1).min(sw - 1), (y0 + 1).min(sh - 1));
            let (fx, fy) = (x - x0 as f32, y - y0 as f32);
            let at = |xx: i64, yy: i64, c: usize| src[((yy * sw + xx) * 3) as usize + c] as f32;
            for c in 0..3 {
                let top = at(x0, y0, c) * (1.0 - fx) + at(x1, y0, c) * fx;
                let bottom = at(x0, y1, c) * (1.0 - fx) + at(x1, y1, c) * fx;
                out[i * 3 + c] = (top * (1.0 - fy) + bottom * fy).round().clamp(0.0, 255.0) as u8;
            }
        }
        out
    }

    /// Per-pixel labels (instance ids) remapped by nearest neighbour (0 outside the source).
    pub fn labels(&self, src: &[u32]) -> Vec<u32> {
        let (sw, sh) = (self.src_width as i64, self.src_height as i64);
        (self.map.iter())
            .map(|&[x, y]| {
                let (xi, yi) = (x.round() as i64, y.round() as i64);
                match x.is_finite() && (0..sw).contains(&xi) && (0..sh).contains(&yi) {
                    true => src[(yi * sw + xi) as usize],
                    false => 0,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn k() -> Intrinsics {
        Intrinsics::new(900.0, 900.0, 319.5, 239.5, 640, 480).unwrap()
    }

    #[test]
    fn undistort_inverts_distort_and_the_maps_cover_the_image() {
        let d = Distortion::from_coefficients([-0.28, 0.09, 0.001, -0.0005, -0.01]);
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.35, 0.26), (0.1, 0.25)] {
            let (xd, yd) = d.distort(x, y);
            let (xu, yu) = d.undistort(xd, yd).unwrap();
            assert!((xu - x).abs() < 1e-9 && (yu - y).abs() < 1e-9);
        }
        d.check(&k()).unwrap();
        let src = d.covering_pinhole(&k());
        assert!(src.width > 640 && src.height > 480 && src.width <= 1282);
        // Every pixel of the camera's image reads from inside the covering render.
        let map = PixelMap::distorting(&d, &k(), &src);
        assert!(map.map.iter().all(|&[x, y]| x >= 0.0
            && y >= 0.0
            && x <= (src.width - 1) as f32
            && y <= (src.height - 1) as f32));
        // Distorting then rectifying gives the pinhole image back (inside the rectified view).
        let mut img = vec![0u8; (src.width * src.height * 3) as usize];
        for (i, px) in img.chunks_mut(3).enumerate() {
            let (u, v) = ((i as u32 % src.width) as f64, (i as u32 / src.width) as f64);
            px.copy_from_slice(&[(u * 0.2) as u8, (v * 0.4) as u8, 128]);
        }
        let camera = map.rgb(&img);
        let rect = PixelMap::rectifying(&d, &k()).rgb(&camera);
        let (u, v) = (400usize, 300usize);
        let (su, sv) = (u as f64 + src.cx - 319.5, v as f64 + src.cy - 239.5);
        let want = [(su * 0.2) as u8, (sv * 0.4) as u8];
        let got = &rect[(v * 640 + u) * 3..][..2];
        assert!(
            (got[0] as i32 - want[0] as i32).abs() <= 1
                && (got[1] as i32 - want[1] as i32).abs() <= 1
        );
        // A folding lens is refused.
        let bad = Distortion::from_coefficients([-3.0, 0.0, 0.0, 0.0, 0.0]);
        assert!(bad.check(&k()).is_err());
    }
}
