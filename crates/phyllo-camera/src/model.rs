//! Camera models, as OpenCV defines them.
//!
//! A point `(X, Y, Z)` in the camera frame (mm, Z > 0) has normalized coordinates
//! `x = X/Z, y = Y/Z`, distorted to `(x', y')` by one of two lens models
//! ([`LensModel`]), and then `u = fx x' + skew y' + cx, v = fy y' + cy`.
//!
//! - [`LensModel::Pinhole`], Brown–Conrady (Brown 1966; Bradski & Kaehler, OpenCV's
//!   `calibrateCamera`): `r² = x² + y²`,
//!   `x' = x·(1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2x²)`,
//!   `y' = y·(1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2y²) + 2 p2 x y`.
//! - [`LensModel::Fisheye`], the equidistant model of Kannala & Brandt (2006) as OpenCV's
//!   `cv::fisheye` module uses it: `r = √(x² + y²)`, `θ = atan r` (the angle from the optical
//!   axis), `θd = θ·(1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)`, `(x', y') = (θd / r)·(x, y)`. It has no
//!   tangential terms. Points at θ ≥ 90° (Z ≤ 0) are outside what `x = X/Z` can hold, so a
//!   lens is modelled over less than a hemisphere.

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

/// Which lens model a [`Distortion`] describes (see the module's documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LensModel {
    /// Perspective projection with Brown–Conrady distortion (k1, k2, p1, p2, k3), OpenCV's
    /// `calibrateCamera` model.
    #[default]
    Pinhole,
    /// Equidistant Kannala–Brandt fisheye (k1..k4 on the angle from the axis), OpenCV's
    /// `cv::fisheye` model, for wide-angle and fisheye lenses.
    Fisheye,
}

impl LensModel {
    /// The name used in rig files and settings (`pinhole`, `fisheye`).
    pub const fn name(self) -> &'static str {
        match self {
            Self::Pinhole => "pinhole",
            Self::Fisheye => "fisheye",
        }
    }
}

/// Lens distortion: a [`LensModel`] and its coefficients (unitless). Pinhole: OpenCV's order
/// k1, k2, p1, p2, k3 (k4 unused, 0); fisheye: k1..k4 on θ³..θ⁹ (p1, p2 unused, 0).
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct Distortion {
    /// Radial, r² (pinhole) or θ² (fisheye).
    pub k1: f64,
    /// Radial, r⁴ or θ⁴.
    pub k2: f64,
    /// Tangential (pinhole only).
    pub p1: f64,
    /// Tangential (pinhole only).
    pub p2: f64,
    /// Radial, r⁶ or θ⁶.
    #[serde(default)]
    pub k3: f64,
    /// Radial θ⁸ (fisheye only).
    #[serde(default)]
    pub k4: f64,
    /// The lens model.
    #[serde(default)]
    pub model: LensModel,
}

impl Distortion {
    /// No distortion (a pinhole camera).
    pub const NONE: Self = Self {
        k1: 0.0,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        k3: 0.0,
        k4: 0.0,
        model: LensModel::Pinhole,
    };

    /// Brown–Conrady coefficients in OpenCV's order.
    pub const fn pinhole(k1: f64, k2: f64, p1: f64, p2: f64, k3: f64) -> Self {
        Self {
            k1,
            k2,
            p1,
            p2,
            k3,
            k4: 0.0,
            model: LensModel::Pinhole,
        }
    }

    /// Equidistant Kannala–Brandt coefficients (OpenCV's fisheye order k1..k4).
    pub const fn fisheye(k1: f64, k2: f64, k3: f64, k4: f64) -> Self {
        Self {
            k1,
            k2,
            p1: 0.0,
            p2: 0.0,
            k3,
            k4,
            model: LensModel::Fisheye,
        }
    }

    /// True for a pinhole camera with every coefficient zero.
    pub fn is_none(&self) -> bool {
        *self == Self::NONE
    }

    /// Coefficients in OpenCV's order for `calibrateCamera` (pinhole: k1, k2, p1, p2, k3).
    /// For a fisheye lens use [`Distortion::coefficients`].
    pub fn to_array(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// The coefficients OpenCV stores for the model: pinhole k1, k2, p1, p2, k3; fisheye
    /// k1, k2, k3, k4.
    pub fn coefficients(&self) -> Vec<f64> {
        match self.model {
            LensModel::Pinhole => self.to_array().to_vec(),
            LensModel::Fisheye => vec![self.k1, self.k2, self.k3, self.k4],
        }
    }

    /// The fisheye angle polynomial `θd(θ)` and its derivative.
    fn theta_d(&self, theta: f64) -> (f64, f64) {
        let t2 = theta * theta;
        let poly = 1.0 + t2 * (self.k1 + t2 * (self.k2 + t2 * (self.k3 + t2 * self.k4)));
        let dpoly = 1.0
            + t2 * (3.0 * self.k1
                + t2 * (5.0 * self.k2 + t2 * (7.0 * self.k3 + t2 * 9.0 * self.k4)));
        (theta * poly, dpoly)
    }

    /// Fisheye: the scale `s = θd / r` and `s'(r) / r` at radius `r` (normalized).
    fn fisheye_scale(&self, r: f64) -> (f64, f64) {
        if r < 1e-8 {
            // s = 1 + (k1 − 1/3) r² + O(r⁴)
            return (1.0, 2.0 * (self.k1 - 1.0 / 3.0));
        }
        let theta = r.atan();
        let (td, dtd) = self.theta_d(theta);
        let s = td / r;
        let ds = (dtd / (1.0 + r * r) * r - td) / (r * r);
        (s, ds / r)
    }

    /// Distorts normalized coordinates.
    pub fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        if self.model == LensModel::Fisheye {
            let (s, _) = self.fisheye_scale(x.hypot(y));
            return (s * x, s * y);
        }
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        (
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// Jacobian of [`Distortion::apply`] with respect to `(x, y)`.
    fn jacobian(&self, x: f64, y: f64) -> Matrix2<f64> {
        if self.model == LensModel::Fisheye {
            let (s, ds_r) = self.fisheye_scale(x.hypot(y));
            return Matrix2::new(
                s + ds_r * x * x,
                ds_r * x * y,
                ds_r * x * y,
                s + ds_r * y * y,
            );
        }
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
        if self.model == LensModel::Fisheye {
            return self.remove_fisheye(xd, yd);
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

impl Distortion {
    /// The fisheye inverse: θ from θd by Newton's method on the angle polynomial (at most 30
    /// steps), then `r = tan θ`. `None` where θ would reach 90° or the polynomial stops
    /// increasing (outside the field of view the coefficients describe).
    fn remove_fisheye(&self, xd: f64, yd: f64) -> Option<(f64, f64)> {
        let rd = xd.hypot(yd);
        if rd < 1e-12 {
            return Some((xd, yd));
        }
        let mut theta = rd.min(1.5);
        for _ in 0..30 {
            let (td, dtd) = self.theta_d(theta);
            if dtd <= 0.0 || !td.is_finite() {
                return None;
            }
            let step = (td - rd) / dtd;
            theta -= step;
            if !(0.0..std::f64::consts::FRAC_PI_2).contains(&theta) {
                return None;
            }
            if step.abs() < 1e-15 {
                break;
            }
        }
        let (td, dtd) = self.theta_d(theta);
        if (td - rd).abs() > 1e-12 || dtd <= 0.0 {
            return None;
        }
        let s = theta.tan() / rd;
        Some((xd * s, yd * s))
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
            ("k4", d.k4),
        ] {
            check_finite(name, v)?;
        }
        let unused: &[(&str, f64)] = match d.model {
            LensModel::Pinhole => &[("k4", d.k4)],
            LensModel::Fisheye => &[("p1", d.p1), ("p2", d.p2)],
        };
        for &(name, v) in unused {
            if v != 0.0 {
                return Err(CameraError::InvalidParameter {
                    name: name.into(),
                    value: v,
                    reason: match d.model {
                        LensModel::Pinhole => "the pinhole model has no k4 (use fisheye)",
                        LensModel::Fisheye => "the fisheye model has no tangential terms",
                    },
                });
            }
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
        self.distorted_to_pixel(xd, yd)
    }

    /// Distorted normalized coordinates → pixel coordinates (the intrinsics only).
    pub fn distorted_to_pixel(&self, xd: f64, yd: f64) -> (f64, f64) {
        let i = &self.intrinsics;
        (
            i.fx_px * xd + i.skew_px * yd + i.cx_px,
            i.fy_px * yd + i.cy_px,
        )
    }

    /// Pixel coordinates → distorted normalized coordinates (the intrinsics only).
    pub fn pixel_to_distorted(&self, u: f64, v: f64) -> (f64, f64) {
        let i = &self.intrinsics;
        let yd = (v - i.cy_px) / i.fy_px;
        ((u - i.cx_px - i.skew_px * yd) / i.fx_px, yd)
    }

    /// Pixel coordinates → normalized (undistorted) coordinates; `None` where the
    /// undistortion does not converge.
    pub fn pixel_to_normalized(&self, u: f64, v: f64) -> Option<(f64, f64)> {
        let (xd, yd) = self.pixel_to_distorted(u, v);
        self.distortion.remove(xd, yd)
    }

    /// [`Camera::pixel_to_normalized`] starting the undistortion from `guess`.
    pub fn pixel_to_normalized_near(
        &self,
        u: f64,
        v: f64,
        guess: (f64, f64),
    ) -> Option<(f64, f64)> {
        let (xd, yd) = self.pixel_to_distorted(u, v);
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
            Distortion::pinhole(-0.32, 0.12, 0.001, -0.0007, -0.02),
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

    /// A fisheye camera of about 150° across its width (f = 230 px on 640 px).
    fn fisheye() -> Camera {
        Camera::new(
            640,
            480,
            Intrinsics::new(230.0, 230.2, 322.4, 238.1),
            Distortion::fisheye(0.052, -0.018, 0.0042, -0.0006),
        )
        .expect("valid")
    }

    proptest! {
        #[test]
        fn fisheye_undistortion_inverts_distortion(u in 0.0f64..640.0, v in 0.0f64..480.0) {
            let cam = fisheye();
            // Inside θ < 85° every pixel has a ray; beyond it the model is not used.
            let (x, y) = (u - 322.4, v - 238.1);
            prop_assume!(x.hypot(y) < 230.0 * 85f64.to_radians());
            let (xn, yn) = cam.pixel_to_normalized(u, v).expect("converges");
            let (u2, v2) = cam.normalized_to_pixel(xn, yn);
            prop_assert!((u - u2).abs() < 1e-8 && (v - v2).abs() < 1e-8, "{u},{v} -> {u2},{v2}");
        }
    }

    #[test]
    fn fisheye_is_equidistant_without_coefficients() {
        let cam = Camera::new(
            640,
            480,
            Intrinsics::new(200.0, 200.0, 320.0, 240.0),
            Distortion::fisheye(0.0, 0.0, 0.0, 0.0),
        )
        .expect("valid");
        for deg in [0.0f64, 10.0, 45.0, 80.0] {
            let t = deg.to_radians();
            let (u, _) = cam
                .project(&Vector3::new(t.sin(), 0.0, t.cos()))
                .expect("in front");
            assert!((u - 320.0 - 200.0 * t).abs() < 1e-9, "{deg}°: {u}");
        }
        // At 90° and beyond there is no ray.
        assert!(
            cam.pixel_to_normalized(320.0 + 200.0 * 1.6, 240.0)
                .is_none()
        );
        assert!(!cam.distortion.is_none());
    }

    #[test]
    fn fisheye_jacobian_matches_finite_differences() {
        let d = fisheye().distortion;
        for (x, y) in [
            (0.31f64, -0.22f64),
            (1.9, 0.7),
            (1e-10, 2e-10),
            (-0.002, 0.001),
        ] {
            assert_jacobian(&d, x, y, 1e-7 * (1.0 + x.hypot(y)));
        }
    }

    /// [`Distortion::jacobian`] at `(x, y)` agrees with central differences of step `h`.
    fn assert_jacobian(d: &Distortion, x: f64, y: f64, h: f64) {
        let j = d.jacobian(x, y);
        let (a, b) = (d.apply(x + h, y), d.apply(x - h, y));
        assert!(((a.0 - b.0) / (2.0 * h) - j[(0, 0)]).abs() < 1e-6);
        assert!(((a.1 - b.1) / (2.0 * h) - j[(1, 0)]).abs() < 1e-6);
        let (a, b) = (d.apply(x, y + h), d.apply(x, y - h));
        assert!(((a.0 - b.0) / (2.0 * h) - j[(0, 1)]).abs() < 1e-6);
        assert!(((a.1 - b.1) / (2.0 * h) - j[(1, 1)]).abs() < 1e-6);
    }

    #[test]
    fn a_model_refuses_the_other_models_coefficients() {
        let i = Intrinsics::new(500.0, 500.0, 320.0, 240.0);
        let mut d = Distortion::fisheye(0.1, 0.0, 0.0, 0.0);
        d.p1 = 0.001;
        let e = Camera::new(640, 480, i, d).expect_err("fisheye with p1");
        assert!(
            e.to_string().contains("p1") && e.to_string().contains("tangential"),
            "{e}"
        );
        let mut d = Distortion::pinhole(0.1, 0.0, 0.0, 0.0, 0.0);
        d.k4 = 0.01;
        let e = Camera::new(640, 480, i, d).expect_err("pinhole with k4");
        assert!(e.to_string().contains("k4"), "{e}");
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        assert_jacobian(&strong().distortion, 0.31, -0.22, 1e-7);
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
