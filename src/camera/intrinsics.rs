//! The pinhole camera, OpenCV convention (x right, y down, z forward; pixel centres at integer
//! coordinates), and the clip-space projection derived from K.

use nalgebra::{Matrix3, Matrix4, Point3};

/// Pinhole intrinsics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length x (px).
    pub fx: f64,
    /// Focal length y (px).
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
}

impl Intrinsics {
    /// Checked intrinsics: positive focal lengths and a non-empty image.
    pub fn new(
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        width: u32,
        height: u32,
    ) -> Result<Self, String> {
        if width == 0 || height == 0 {
            return Err(format!(
                "image size {width}x{height}: expected a non-zero width and height"
            ));
        }
        if !(fx > 0.0
            && fy > 0.0
            && fx.is_finite()
            && fy.is_finite()
            && cx.is_finite()
            && cy.is_finite())
        {
            return Err(format!(
                "fx {fx}, fy {fy}, cx {cx}, cy {cy}: expected finite values with fx, fy > 0"
            ));
        }
        Ok(Self {
            fx,
            fy,
            cx,
            cy,
            width,
            height,
        })
    }

    /// K.
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Pixel coordinates (OpenCV: the centre of pixel (i, j) is (i, j)) of a point in the camera
    /// frame, `None` behind the camera.
    pub fn project(&self, p_in_camera: &Point3<f64>) -> Option<(f64, f64)> {
        (p_in_camera.z > 1e-9).then(|| {
            (
                self.fx * p_in_camera.x / p_in_camera.z + self.cx,
                self.fy * p_in_camera.y / p_in_camera.z + self.cy,
            )
        })
    }

    /// The clip-space matrix for wgpu (NDC x right, y up, z in [0, 1]) such that the pixel the
    /// rasteriser lights for a point is the one K puts it on: NDC x = 2(u + ½)/W − 1,
    /// NDC y = 1 − 2(v + ½)/H, with (u, v) = K·p / z. Depth maps `near` → 0, `far` → 1.
    pub fn projection(&self, near: f64, far: f64) -> Matrix4<f64> {
        let (w, h) = (self.width as f64, self.height as f64);
        let a = far / (far - near);
        let b = -far * near / (far - near);
        Matrix4::new(
            2.0 * self.fx / w,
            0.0,
            2.0 * (self.cx + 0.5) / w - 1.0,
            0.0,
            0.0,
            -2.0 * self.fy / h,
            1.0 - 2.0 * (self.cy + 0.5) / h,
            0.0,
            0.0,
            0.0,
            a,
            b,
            0.0,
            0.0,
            1.0,
            0.0,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector4;

    #[test]
    fn projection_matches_k_pixel_for_pixel() {
        let k = Intrinsics::new(600.0, 610.0, 319.3, 241.7, 640, 480).unwrap();
        let p = k.projection(0.01, 10.0);
        for pt in [
            Point3::new(0.01, -0.02, 0.3),
            Point3::new(-0.1, 0.07, 0.8),
            Point3::new(0.0, 0.0, 2.0),
        ] {
            let (u, v) = k.project(&pt).unwrap();
            let c = p * Vector4::new(pt.x, pt.y, pt.z, 1.0);
            let (xn, yn, zn) = (c.x / c.w, c.y / c.w, c.z / c.w);
            // Framebuffer coordinates of the NDC point, minus the half-pixel of pixel centres.
            let fx = (xn + 1.0) / 2.0 * 640.0 - 0.5;
            let fy = (1.0 - yn) / 2.0 * 480.0 - 0.5;
            assert!(
                (fx - u).abs() < 1e-9 && (fy - v).abs() < 1e-9,
                "{fx},{fy} vs {u},{v}"
            );
            assert!((0.0..=1.0).contains(&zn));
        }
    }

    #[test]
    fn zero_area_intrinsics_are_rejected() {
        assert!(Intrinsics::new(600.0, 600.0, 320.0, 240.0, 0, 480).is_err());
        assert!(Intrinsics::new(0.0, 600.0, 320.0, 240.0, 640, 480).is_err());
    }
}
