//! Disparity → depth and 3D points.
//!
//! Rectified rigs: `Z = f·b / (d + doffs)`, `X = (x − cx)·Z/f`, `Y = (y − cy)·Z/f` in the left
//! (rectified) camera's frame, mm; `doffs = cx_right − cx_left` (Middlebury's convention; 0
//! for rigs rectified by phyllo or OpenCV with zero disparity).
//!
//! General rigs (the seed's §1.2.4): the rays of two corresponding pixels, `p_L = λ·r_L` in the
//! left frame and `p_R = μ·R⁻¹r_R − R⁻¹T` (the right camera's ray in the left frame), seldom
//! meet; the point is the midpoint of their shortest connecting segment, from the 2×2 linear
//! system of λ and μ.

use nalgebra::{Matrix2, Point3, Vector2, Vector3};
use phyllo_camera::StereoRig;
use phyllo_image::{GrayF32, Image};

use crate::error::{Result, StereoError};

/// Point map: per pixel (X, Y, Z) in mm in the left camera's frame, NaN where unknown.
pub type PointMap = Image<[f32; 3]>;

/// A rectified rig's triangulation constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rectified {
    /// Focal length (px).
    pub f_px: f64,
    /// Principal point of the left camera (px).
    pub cx_px: f64,
    /// Principal point row (px).
    pub cy_px: f64,
    /// Baseline (mm).
    pub baseline_mm: f64,
    /// `cx_right − cx_left` (px).
    pub doffs_px: f64,
}

impl Rectified {
    /// The constants of a rectified rig (equal focal lengths and rows, parallel cameras).
    pub fn from_rig(rig: &StereoRig) -> Result<Self> {
        let (l, r) = (rig.left.intrinsics, rig.right.intrinsics);
        let rot = rig.right_from_left.rotation.angle().to_degrees();
        let t = rig.right_from_left.translation.vector;
        let bad = |what: &'static str, value: f64| {
            Err(StereoError::InvalidParameter {
                name: format!("rectified rig: {what}"),
                value,
                reason: "the rig is not rectified; rectify the pair first (or drop --rectified)",
            })
        };
        if (l.fx_px - r.fx_px).abs() > 1e-6 * l.fx_px || (l.fy_px - l.fx_px).abs() > 1e-6 * l.fx_px
        {
            return bad("focal lengths differ", r.fx_px - l.fx_px);
        }
        if (l.cy_px - r.cy_px).abs() > 1e-6 {
            return bad("cy differs", r.cy_px - l.cy_px);
        }
        if rot > 1e-6 || t.y.abs() > 1e-9 * t.norm() || t.z.abs() > 1e-9 * t.norm() {
            return bad(
                "cameras not parallel or baseline not along x (degrees)",
                rot,
            );
        }
        if !rig.left.distortion.is_none() || !rig.right.distortion.is_none() {
            return bad("lens distortion present (k1)", rig.left.distortion.k1);
        }
        Ok(Self {
            f_px: l.fx_px,
            cx_px: l.cx_px,
            cy_px: l.cy_px,
            baseline_mm: t.norm(),
            doffs_px: r.cx_px - l.cx_px,
        })
    }

    /// Depth (mm) of disparity `d`; NaN for unknown or non-positive `d + doffs`.
    pub fn depth_mm(&self, d: f32) -> f32 {
        let den = f64::from(d) + self.doffs_px;
        if d.is_finite() && den > 0.0 {
            (self.f_px * self.baseline_mm / den) as f32
        } else {
            f32::NAN
        }
    }

    /// Depth map from a disparity map.
    pub fn depth_map(&self, disparity: &GrayF32) -> GrayF32 {
        disparity.map(|d| self.depth_mm(d))
    }

    /// Point map from a disparity map.
    pub fn point_map(&self, disparity: &GrayF32) -> PointMap {
        let (w, h) = disparity.size();
        Image::from_fn(w, h, |x, y| {
            let z = f64::from(self.depth_mm(disparity[(x, y)]));
            if !z.is_finite() {
                return [f32::NAN; 3];
            }
            [
                ((x as f64 - self.cx_px) * z / self.f_px) as f32,
                ((y as f64 - self.cy_px) * z / self.f_px) as f32,
                z as f32,
            ]
        })
    }
}

/// The point (left camera frame, mm) seen at pixel `left_px` of the left camera and
/// `right_px` of the right camera of a general rig, and the length of the shortest segment
/// between the two rays (mm; 0 for exactly corresponding pixels). `None` for parallel rays
/// or a point behind a camera.
pub fn triangulate_rays(
    rig: &StereoRig,
    left_px: (f64, f64),
    right_px: (f64, f64),
) -> Option<(Point3<f64>, f64)> {
    let rl = rig.left.ray(left_px.0, left_px.1)?;
    let rr_cam = rig.right.ray(right_px.0, right_px.1)?;
    let inv = rig.right_from_left.inverse();
    let cr = inv.translation.vector; // right camera centre in the left frame
    let rr: Vector3<f64> = inv.rotation * rr_cam;
    // Minimise |λ·rl − (cr + μ·rr)|²: normal equations of λ, μ.
    let a = Matrix2::new(rl.dot(&rl), -rl.dot(&rr), -rl.dot(&rr), rr.dot(&rr));
    let b = Vector2::new(rl.dot(&cr), -rr.dot(&cr));
    let sol = a.try_inverse()? * b;
    let (lambda, mu) = (sol.x, sol.y);
    if lambda <= 0.0 || mu <= 0.0 {
        return None;
    }
    let pl = rl * lambda;
    let pr = cr + rr * mu;
    Some((Point3::from((pl + pr) / 2.0), (pl - pr).norm()))
}
