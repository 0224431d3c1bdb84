//! Pinhole camera with Brown–Conrady distortion, as OpenCV defines it.
//!
//! A point `(X, Y, Z)` in the camera frame (mm, Z > 0) projects as
//! `x = X/Z, y = Y/Z, r² = x² + y²`,
//! `x' = x·(1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2x²)`,
//! `y' = y·(1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2y²) + 2 p2 x y`,
//! `u = fx x' + skew y' + cx, v = fy y' + cy` (Brown 1966; Bradski & Kaehler, OpenCV).

use nalgebra::{Matrix2, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{CameraError, Result, check_finite};

/// Pinhole intrinsics in pixels.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length along x (px).
    pub fx_px: f64,
    /// Focal length along y (px).
    pub fy_px: f64,
    /// Principal point x (px).
    pub cx_px: f64,
    /// Principal point y (px).
    pub cy_px: f64,
    /// Skew (px); 0 for every modern sensor.
    #[serde(default)]
    pub skew_px: f64,
}

impl Intrinsics {
    /// Intrinsics without skew.
    pub const fn new(fx_px: f64, fy_px: f64, cx_px: f64, cy_px: f64) -> Self {
        Self {
            fx_px,
            fy_px,
            cx_px,
            cy_px,
            skew_px: 0.0,
        }
    }
}

/// Brown–Conrady distortion coefficients (OpenCV's order k1, k2, p1, p2, k3; unitless).
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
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
    #[serde(default)]
    pub k3: f64,
}

impl Distortion {
    /// No distortion.
    pub const NONE: Self = Self {
        k1: 0.0,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        k3: 0.0,
    };

    /// True if every coefficient is zero.
    pub fn is_none(&self) -> bool {
        *self == Self::NONE
    }

    /// Coefficients in OpenCV's order.
    pub fn to_array(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// Distorts normalized coordinates.
    pub fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        (
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// Jacobian of [`Distortion::apply`] with respect to `(x, y)`.
    fn jacobian(&self, x: f64, y: f64) -> Matrix2<f64> {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        // d(radial)/d(r²)
        let dr = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        let dxdx = radial + x * dr * 2.0 * x + 2.0 * self.p1 * y + self.p2 * 6.0 * x;
        let dxdy = x * dr * 2.0 * y + 2.0 * self.p1 * x + self.p2 * 2.0 * y;
        let dydx = y * dr * 2.0 * x + self.p1 * 2.0 * x + 2.0 * self.p2 * y;
        let dydy = radial + y * dr * 2.0 * y + self.p1 * 6.0 * y + 2.0 * self.p2 * x;
        Matrix2::new(dxdx, dxdy, dydx, dydy)
    }

    /// Inverts [`Distortion::apply`] by Gauss–Newton from the distorted point (at most 30
    /// steps, stopping below 1e-14). Returns `None` where it does not converge, which happens
    /// only far outside the field of view that a calibration covers.
    pub fn remove(&self, xd: f64, yd: f64) -> Option<(f64, f64)> {
        self.remove_from(xd, yd, (xd, yd))
    }

    /// [`Distortion::remove`] starting from `guess` (e.g. the undistorted neighbour of a
    /// nearby point), which saves most iterations.
    pub fn remove_from(&self, xd: f64, yd: f64, guess: (f64, f64)) -> Option<(f64, f64)> {
        if self.is_none() {
            return Some((xd, yd));
        }
        let target = Vector2::new(xd, yd);
        let mut p = Vector2::new(guess.0, guess.1);
        for _ in 0..30 {
            let (fx, fy) = self.apply(p.x, p.y);
            let residual = Vector2::new(fx, fy) - target;
            if residual.norm() < 1e-14 {
                return Some((p.x, p.y));
            }
            let step = self.jacobian(p.x, p.y).try_inverse()? * residual;
            p -= step;
            if !p.x.is_finite() || !p.y.is_finite() {
                return None;
            }
        }
        let (fx, fy) = self.apply(p.x, p.y);
        ((Vector2::new(fx, fy) - target).norm() < 1e-9).then_some((p.x, p.y))
    }
}

/// A calibrated camera: image size, intrinsics and distortion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Image width (px).
    pub width_px: u32,
    /// Image height (px).
    pub height_px: u32,
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// Lens distortion.
    pub distortion: Distortion,
}

impl Camera {
    /// A camera, with every parameter checked (finite, positive focal lengths and size).
    pub fn new(
        width_px: u32,
        height_px: u32,
        intrinsics: Intrinsics,
        distortion: Distortion,
    ) -> Result<Self> {
        let cam = Self {
            width_px,
            height_px,
            intrinsics,
            distortion,
        };
        cam.validate()?;
        Ok(cam)
    }

    /// Checks every parameter; names the first bad one.
    pub fn validate(&self) -> Result<()> {
        let i = &self.intrinsics;
        let d = &self.distortion;
        for (name, v) in [
            ("fx_px", i.fx_px),
            ("fy_px", i.fy_px),
            ("cx_px", i.cx_px),
            ("cy_px", i.cy_px),
            ("skew_px", i.skew_px),
            ("k1", d.k1),
            ("k2", d.k2),
            ("p1", d.p1),
            ("p2", d.p2),
            ("k3", d.k3),
        ] {
            check_finite(name, v)?;
        }
        for (name, v) in [("fx_px", i.fx_px), ("fy_px", i.fy_px)] {
            if v <= 0.0 {
                return Err(CameraError::InvalidParameter {
                    name: name.into(),
                    value: v,
                    reason: "must be > 0",
                });
            }
        }
        for (name, v) in [("width_px", self.width_px), ("height_px", self.height_px)] {
            if v == 0 {
                return Err(CameraError::InvalidParameter {
                    name: name.into(),
                    value: 0.0,
                    reason: "must be > 0",
                });
            }
        }
        Ok(())
    }

    /// Normalized (undistorted) coordinates → pixel coordinates, with distortion.
    pub fn normalized_to_pixel(&self, x: f64, y: f64) -> (f64, f64) {
        let (xd, yd) = self.distortion.apply(x, y);
        let i = &self.intrinsics;
        (
            i.fx_px * xd + i.skew_px * yd + i.cx_px,
            i.fy_px * yd + i.cy_px,
        )
    }

    /// Pixel coordinates → normalized (undistorted) coordinates; `None` where the
    /// undistortion does not converge.
    pub fn pixel_to_normalized(&self, u: f64, v: f64) -> Option<(f64, f64)> {
        let i = &self.intrinsics;
        let yd = (v - i.cy_px) / i.fy_px;
        let xd = (u - i.cx_px - i.skew_px * yd) / i.fx_px;
        self.distortion.remove(xd, yd)
    }

    /// [`Camera::pixel_to_normalized`] starting the undistortion from `guess`.
    pub fn pixel_to_normalized_near(
        &self,
        u: f64,
        v: f64,
        guess: (f64, f64),
    ) -> Option<(f64, f64)> {
        let i = &self.intrinsics;
        let yd = (v - i.cy_px) / i.fy_px;
        let xd = (u - i.cx_px - i.skew_px * yd) / i.fx_px;
        self.distortion.remove_from(xd, yd, guess)
    }

    /// Projects a point of the camera frame (mm) to pixel coordinates; `None` behind the
    /// camera (Z ≤ 0).
    pub fn project(&self, p_cam: &Vector3<f64>) -> Option<(f64, f64)> {
        (p_cam.z > 0.0).then(|| self.normalized_to_pixel(p_cam.x / p_cam.z, p_cam.y / p_cam.z))
    }

    /// The ray through pixel coordinates `(u, v)`: a direction in the camera frame with
    /// z = 1 (so a point at depth Z is `Z · ray`).
    pub fn ray(&self, u: f64, v: f64) -> Option<Vector3<f64>> {
        self.pixel_to_normalized(u, v)
            .map(|(x, y)| Vector3::new(x, y, 1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn strong() -> Camera {
        Camera::new(
            2880,
            1920,
            Intrinsics {
                fx_px: 1800.0,
                fy_px: 1795.0,
                cx_px: 1450.0,
                cy_px: 950.0,
                skew_px: 0.0,
            },
            Distortion {
                k1: -0.32,
                k2: 0.12,
                p1: 0.001,
                p2: -0.0007,
                k3: -0.02,
            },
        )
        .expect("valid")
    }

    proptest! {
        #[test]
        fn undistortion_inverts_distortion(u in 0.0f64..2880.0, v in 0.0f64..1920.0) {
            let cam = strong();
            let (x, y) = cam.pixel_to_normalized(u, v).expect("converges inside the image");
            let (u2, v2) = cam.normalized_to_pixel(x, y);
            prop_assert!((u - u2).abs() < 1e-8 && (v - v2).abs() < 1e-8, "{u},{v} -> {u2},{v2}");
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let d = strong().distortion;
        let (x, y, h) = (0.31, -0.22, 1e-7);
        let j = d.jacobian(x, y);
        let (a, b) = (d.apply(x + h, y), d.apply(x - h, y));
        assert!(((a.0 - b.0) / (2.0 * h) - j[(0, 0)]).abs() < 1e-6);
        assert!(((a.1 - b.1) / (2.0 * h) - j[(1, 0)]).abs() < 1e-6);
        let (a, b) = (d.apply(x, y + h), d.apply(x, y - h));
        assert!(((a.0 - b.0) / (2.0 * h) - j[(0, 1)]).abs() < 1e-6);
        assert!(((a.1 - b.1) / (2.0 * h) - j[(1, 1)]).abs() < 1e-6);
    }

    #[test]
    fn bad_parameters_are_named() {
        let e = Camera::new(
            640,
            480,
            Intrinsics::new(f64::NAN, 500.0, 320.0, 240.0),
            Distortion::NONE,
        )
        .expect_err("NaN");
        assert!(e.to_string().contains("fx_px"), "{e}");
        let e = Camera::new(
            640,
            480,
            Intrinsics::new(500.0, -1.0, 320.0, 240.0),
            Distortion::NONE,
        )
        .expect_err("negative");
        assert!(e.to_string().contains("fy_px"), "{e}");
        assert!(
            Camera::new(
                0,
                480,
                Intrinsics::new(500.0, 500.0, 320.0, 240.0),
                Distortion::NONE
            )
            .is_err()
        );
    }
}
