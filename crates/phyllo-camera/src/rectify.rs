//! Epipolar rectification of a stereo rig (Bouguet's method, as OpenCV's `stereoRectify`),
//! remap tables, and the seed's stage set-up (one camera on a translation stage).
//!
//! Bouguet: each camera turns by half of the rotation between them (`r = rot(−ω/2)` with
//! `ω` the rotation vector of `right_from_left`), then both turn by the rotation `w` that
//! brings the baseline onto the x axis. The rectified cameras share one focal length (the
//! smaller vertical focal length, shortened for barrel distortion as OpenCV does), one
//! principal point (zero disparity at infinity, OpenCV's `CALIB_ZERO_DISPARITY`, so
//! `doffs = 0`) and a scale chosen so that either all source pixels stay in view
//! ([`Keep::AllPixels`], OpenCV's α = 1) or only valid ones fill the image
//! ([`Keep::ValidOnly`], α = 0).
//!
//! Rectified frame: the left rectified camera's frame (x right along the baseline, y down,
//! z forward); the right rectified camera sits at `(b, 0, 0)` in it, so a point at depth Z
//! has disparity `d = x_left − x_right = f·b/Z`.

use nalgebra::{Isometry3, Rotation3, Vector3};
use phyllo_image::{GrayF32, Image, Rect};

use crate::error::{CameraError, Result};
use crate::model::{Camera, Distortion, Intrinsics};
use crate::stereo::StereoRig;

/// Which pixels the rectified images keep.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Keep {
    /// Every source pixel is inside the rectified image (black borders where no source
    /// pixel maps; OpenCV's α = 1).
    AllPixels,
    /// The rectified image holds only valid pixels (some source pixels are cut; α = 0).
    ValidOnly,
}

/// A rectification: rotations, rectified cameras and the valid regions.
#[derive(Clone, Debug, PartialEq)]
pub struct Rectification {
    /// The rig that was rectified.
    pub source: StereoRig,
    /// Rotation from the left camera's frame to the rectified frame (OpenCV's `R1`).
    pub rectified_from_left: Rotation3<f64>,
    /// Rotation from the right camera's frame to the right rectified frame (`R2`).
    pub rectified_from_right: Rotation3<f64>,
    /// The rectified rig: two distortion-free cameras with equal f and cy,
    /// `right_from_left = (R = I, t = (−b, 0, 0))`.
    pub rig: StereoRig,
    /// Baseline (mm).
    pub baseline_mm: f64,
    /// `cx_right − cx_left` of the rectified cameras (px; Middlebury's `doffs`): Z =
    /// f·b/(d + doffs).
    pub doffs_px: f64,
    /// The region of the rectified left image where every pixel has a source pixel.
    pub valid_left: Rect,
    /// The same for the right image.
    pub valid_right: Rect,
}

/// The widest angle off a fisheye camera's axis that its rectified (perspective) image holds
/// (degrees): a perspective image cannot show a fisheye's whole field (at 90° it would be
/// infinitely wide), so the rectangles are taken over the cone within this angle.
pub const FISHEYE_RECTIFY_MAX_DEG: f64 = 60.0;

/// A source pixel moved toward the principal point onto the cone of
/// [`FISHEYE_RECTIFY_MAX_DEG`] when a fisheye camera sees it from farther off the axis;
/// other pixels and cameras unchanged.
fn within_cone(cam: &Camera, u: f64, v: f64) -> (f64, f64) {
    if cam.distortion.model != crate::model::LensModel::Fisheye {
        return (u, v);
    }
    let (xd, yd) = cam.pixel_to_distorted(u, v);
    let rd = xd.hypot(yd);
    let rd_max = cam
        .distortion
        .apply(FISHEYE_RECTIFY_MAX_DEG.to_radians().tan(), 0.0)
        .0;
    if rd <= rd_max {
        return (u, v);
    }
    cam.distorted_to_pixel(xd * rd_max / rd, yd * rd_max / rd)
}

/// Source pixels of a 9 × 9 grid over the image (OpenCV samples the same grid), for a
/// fisheye camera within [`FISHEYE_RECTIFY_MAX_DEG`] of its axis.
fn grid_points(cam: &Camera) -> Vec<(usize, usize, f64, f64)> {
    let (w, h) = (
        f64::from(cam.width_px) - 1.0,
        f64::from(cam.height_px) - 1.0,
    );
    let mut pts = Vec::new();
    for j in 0..9 {
        for i in 0..9 {
            let (u, v) = within_cone(
                cam,
                w * f64::from(i as u8) / 8.0,
                h * f64::from(j as u8) / 8.0,
            );
            pts.push((i, j, u, v));
        }
    }
    pts
}

/// Source pixel → rectified normalized coordinates (x/z, y/z after the rotation).
fn to_rectified(cam: &Camera, rot: &Rotation3<f64>, u: f64, v: f64) -> Option<(f64, f64)> {
    let (x, y) = cam.pixel_to_normalized(u, v)?;
    let p = rot * Vector3::new(x, y, 1.0);
    (p.z > 1e-9).then(|| (p.x / p.z, p.y / p.z))
}

/// Inner and outer rectangles `[x0, y0, x1, y1]` of a camera's image in rectified
/// normalized coordinates.
fn rectangles(cam: &Camera, rot: &Rotation3<f64>) -> Result<([f64; 4], [f64; 4])> {
    let mut outer = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
    let mut inner = [f64::MIN, f64::MIN, f64::MAX, f64::MAX];
    for (i, j, u, v) in grid_points(cam) {
        let (x, y) = to_rectified(cam, rot, u, v).ok_or_else(|| CameraError::Calibration {
            reason: format!(
                "rectification: image point ({u:.0}, {v:.0}) cannot be undistorted (is the \
                 distortion model valid over the whole image?)"
            ),
        })?;
        outer = [
            outer[0].min(x),
            outer[1].min(y),
            outer[2].max(x),
            outer[3].max(y),
        ];
        if i == 0 {
            inner[0] = inner[0].max(x);
        }
        if i == 8 {
            inner[2] = inner[2].min(x);
        }
        if j == 0 {
            inner[1] = inner[1].max(y);
        }
        if j == 8 {
            inner[3] = inner[3].min(y);
        }
    }
    Ok((inner, outer))
}

/// Rectifies a rig, keeping the image size of the left camera.
pub fn rectify(rig: &StereoRig, keep: Keep) -> Result<Rectification> {
    let (l, r) = (&rig.left, &rig.right);
    if (l.width_px, l.height_px) != (r.width_px, r.height_px) {
        return Err(CameraError::Calibration {
            reason: format!(
                "rectification: the cameras' images differ in size ({}×{} and {}×{} px)",
                l.width_px, l.height_px, r.width_px, r.height_px
            ),
        });
    }
    let om = rig.right_from_left.rotation.scaled_axis();
    let half = Rotation3::new(-om * 0.5);
    let t = half * rig.right_from_left.translation.vector;
    // The baseline goes onto the axis it mostly lies along already (x for side by side).
    let idx = if t.x.abs() >= t.y.abs() { 0 } else { 1 };
    if idx == 1 {
        return Err(CameraError::Calibration {
            reason:
                "rectification: the baseline is mostly vertical; phyllo rectifies side-by-side \
                     rigs (turn the images by 90° first)"
                    .into(),
        });
    }
    let mut uu = Vector3::zeros();
    uu[idx] = if t[idx] > 0.0 { 1.0 } else { -1.0 };
    let ww = t.cross(&uu);
    let nw = ww.norm();
    let w_rot = if nw > 0.0 {
        Rotation3::new(ww / nw * (t[idx].abs() / t.norm()).clamp(-1.0, 1.0).acos())
    } else {
        Rotation3::identity()
    };
    let r1 = w_rot * half.inverse();
    let r2 = w_rot * half;
    let t_new = r2 * rig.right_from_left.translation.vector;

    let (wf, hf) = (f64::from(l.width_px), f64::from(l.height_px));
    // Focal length: the smaller fy, shortened for barrel distortion (OpenCV's rule).
    let mut f = f64::MAX;
    for cam in [l, r] {
        let mut fc = cam.intrinsics.fy_px;
        if cam.distortion.model == crate::model::LensModel::Pinhole && cam.distortion.k1 < 0.0 {
            fc *= 1.0 + cam.distortion.k1 * (wf * wf + hf * hf) / (4.0 * fc * fc);
        }
        f = f.min(fc);
    }
    // Principal point: the image centre maps to the centre of the corners' images,
    // averaged over both cameras (zero disparity at infinity).
    let mut cc = (0.0, 0.0);
    for (cam, rot) in [(l, &r1), (r, &r2)] {
        let mut m = (0.0, 0.0);
        for (u, v) in [
            (0.0, 0.0),
            (wf - 1.0, 0.0),
            (0.0, hf - 1.0),
            (wf - 1.0, hf - 1.0),
        ] {
            let (u, v) = within_cone(cam, u, v);
            let (x, y) = to_rectified(cam, rot, u, v).ok_or_else(|| CameraError::Calibration {
                reason: "rectification: an image corner cannot be undistorted".into(),
            })?;
            m.0 += x / 4.0;
            m.1 += y / 4.0;
        }
        cc.0 += ((wf - 1.0) / 2.0 - f * m.0) / 2.0;
        cc.1 += ((hf - 1.0) / 2.0 - f * m.1) / 2.0;
    }
    // Scale about the principal point: inner rectangles fill the image (valid only) or
    // outer rectangles fit in it (all pixels).
    let mut s_inner: f64 = 0.0;
    let mut s_outer = f64::MAX;
    let mut rects = Vec::new();
    for (cam, rot) in [(l, &r1), (r, &r2)] {
        let (inner, outer) = rectangles(cam, rot)?;
        let px = |x: f64| f * x + cc.0;
        let py = |y: f64| f * y + cc.1;
        s_inner = s_inner
            .max(cc.0 / (cc.0 - px(inner[0])))
            .max(cc.1 / (cc.1 - py(inner[1])))
            .max((wf - 1.0 - cc.0) / (px(inner[2]) - cc.0))
            .max((hf - 1.0 - cc.1) / (py(inner[3]) - cc.1));
        s_outer = s_outer
            .min(cc.0 / (cc.0 - px(outer[0])))
            .min(cc.1 / (cc.1 - py(outer[1])))
            .min((wf - 1.0 - cc.0) / (px(outer[2]) - cc.0))
            .min((hf - 1.0 - cc.1) / (py(outer[3]) - cc.1));
        rects.push(inner);
    }
    let s = match keep {
        Keep::AllPixels => s_outer,
        Keep::ValidOnly => s_inner,
    };
    if !(s.is_finite() && s > 0.0) {
        return Err(CameraError::Calibration {
            reason: "rectification: the rectified views do not overlap the images".into(),
        });
    }
    let f_new = f * s;
    let cam = Camera::new(
        l.width_px,
        l.height_px,
        Intrinsics::new(f_new, f_new, cc.0, cc.1),
        Distortion::NONE,
    )?;
    let valid = |inner: &[f64; 4]| {
        let x0 = (f_new * inner[0] + cc.0).ceil().max(0.0);
        let y0 = (f_new * inner[1] + cc.1).ceil().max(0.0);
        let x1 = (f_new * inner[2] + cc.0).floor().min(wf - 1.0);
        let y1 = (f_new * inner[3] + cc.1).floor().min(hf - 1.0);
        Rect {
            x: x0 as usize,
            y: y0 as usize,
            width: (x1 - x0 + 1.0).max(0.0) as usize,
            height: (y1 - y0 + 1.0).max(0.0) as usize,
        }
    };
    let baseline_mm = t_new.norm();
    let rect_rig = StereoRig::new(cam, cam, Isometry3::translation(t_new.x, 0.0, 0.0))?;
    Ok(Rectification {
        source: *rig,
        rectified_from_left: r1,
        rectified_from_right: r2,
        rig: rect_rig,
        baseline_mm,
        doffs_px: 0.0,
        valid_left: valid(&rects[0]),
        valid_right: valid(&rects[1]),
    })
}

impl Rectification {
    fn point(&self, cam: &Camera, rot: &Rotation3<f64>, u: f64, v: f64) -> Option<(f64, f64)> {
        let (x, y) = to_rectified(cam, rot, u, v)?;
        Some(self.rig.left.normalized_to_pixel(x, y))
    }

    /// A left source pixel's position in the rectified left image.
    pub fn left_point(&self, u: f64, v: f64) -> Option<(f64, f64)> {
        self.point(&self.source.left, &self.rectified_from_left, u, v)
    }

    /// A right source pixel's position in the rectified right image.
    pub fn right_point(&self, u: f64, v: f64) -> Option<(f64, f64)> {
        self.point(&self.source.right, &self.rectified_from_right, u, v)
    }

    /// Remap tables (source x, source y per rectified pixel; NaN where no source pixel) of
    /// the left (`right = false`) or right image, for [`phyllo_image::resample::remap`].
    pub fn maps(&self, right: bool) -> (GrayF32, GrayF32) {
        let (src, rot) = if right {
            (&self.source.right, &self.rectified_from_right)
        } else {
            (&self.source.left, &self.rectified_from_left)
        };
        remap_tables(src, &self.rig.left, &rot.inverse())
    }

    /// Rectifies an image pair (bilinear resampling; `fill` where there is no source pixel).
    pub fn apply<T: phyllo_image::resample::Interpolate>(
        &self,
        left: &Image<T>,
        right: &Image<T>,
        fill: T,
    ) -> Result<(Image<T>, Image<T>)> {
        let size = (
            self.source.left.width_px as usize,
            self.source.left.height_px as usize,
        );
        for (what, img) in [("left", left), ("right", right)] {
            if img.size() != size {
                return Err(CameraError::Calibration {
                    reason: format!(
                        "the {what} image is {}×{} px, the rig's cameras {}×{} px",
                        img.width(),
                        img.height(),
                        size.0,
                        size.1
                    ),
                });
            }
        }
        let image_err = |e: phyllo_image::ImageError| CameraError::Calibration {
            reason: format!("remap: {e}"),
        };
        let (lx, ly) = self.maps(false);
        let (rx, ry) = self.maps(true);
        Ok((
            phyllo_image::resample::remap(left, &lx, &ly, fill).map_err(image_err)?,
            phyllo_image::resample::remap(right, &rx, &ry, fill).map_err(image_err)?,
        ))
    }
}

/// Remap tables from a target camera without distortion, turned by `source_from_target`,
/// to a source camera: per target pixel the source pixel that sees the same ray.
pub fn remap_tables(
    source: &Camera,
    target: &Camera,
    source_from_target: &Rotation3<f64>,
) -> (GrayF32, GrayF32) {
    let (w, h) = (target.width_px as usize, target.height_px as usize);
    let t = target.intrinsics;
    let mut mx = GrayF32::new(w, h, f32::NAN);
    let mut my = GrayF32::new(w, h, f32::NAN);
    for y in 0..h {
        for x in 0..w {
            let n = Vector3::new(
                (x as f64 - t.cx_px) / t.fx_px,
                (y as f64 - t.cy_px) / t.fy_px,
                1.0,
            );
            if let Some((u, v)) = source.project(&(source_from_target * n)) {
                mx.row_mut(y)[x] = u as f32;
                my.row_mut(y)[x] = v as f32;
            }
        }
    }
    (mx, my)
}

/// Undistortion tables of one camera onto a distortion-free camera with the same
/// intrinsics (OpenCV's `initUndistortRectifyMap` with `R = I`, `P = K`).
pub fn undistort_maps(camera: &Camera) -> (GrayF32, GrayF32) {
    let target = Camera {
        distortion: Distortion::NONE,
        ..*camera
    };
    remap_tables(camera, &target, &Rotation3::identity())
}

/// The seed's stage set-up: one camera on a translation stage, images at two positions
/// `baseline_mm` apart along the camera's +x axis: R = I, t = (b, 0, 0) (as a rig,
/// `right_from_left` translates by −b).
pub fn stage_rig(camera: Camera, baseline_mm: f64) -> Result<StereoRig> {
    StereoRig::parallel(camera, baseline_mm)
}

/// The angle (degrees, in image coordinates: positive turns from +x towards +y, i.e.
/// clockwise on screen) of the stage's motion in the image, from the same chessboard corners
/// imaged at two stage positions: the direction of the sum of the corners' displacements.
/// Rotating both images by this angle with
/// [`phyllo_image::resample::rotate_about_centre`] (counter-clockwise positive) makes the
/// motion run along the scan lines. The seed measured −0.09°.
pub fn scanline_angle_deg(first: &[[f64; 2]], second: &[[f64; 2]]) -> Result<f64> {
    if first.len() != second.len() || first.is_empty() {
        return Err(CameraError::Calibration {
            reason: format!(
                "scan-line angle: {} corners in the first image and {} in the second",
                first.len(),
                second.len()
            ),
        });
    }
    let (mut dx, mut dy) = (0.0, 0.0);
    for (a, b) in first.iter().zip(second) {
        dx += b[0] - a[0];
        dy += b[1] - a[1];
    }
    if dx.hypot(dy) / (first.len() as f64) < 1.0 {
        return Err(CameraError::Calibration {
            reason: "scan-line angle: the board moved less than 1 px between the images".into(),
        });
    }
    // The motion of a stage step may be left or right; the angle is that of the line.
    let mut a = dy.atan2(dx).to_degrees();
    if a > 90.0 {
        a -= 180.0;
    } else if a < -90.0 {
        a += 180.0;
    }
    Ok(a)
}

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn cam(fx: f64, cx: f64, cy: f64, k1: f64) -> Camera {
        Camera::new(
            640,
            480,
            Intrinsics::new(fx, fx * 1.001, cx, cy),
            Distortion::pinhole(k1, 0.05, 0.001, -0.0005, 0.0),
        )
        .unwrap()
    }

    fn rig() -> StereoRig {
        let rot = UnitQuaternion::from_euler_angles(0.01, -0.03, 0.005);
        StereoRig::new(
            cam(530.0, 330.0, 240.0, -0.25),
            cam(540.0, 322.0, 246.0, -0.2),
            Isometry3::from_parts(Translation3::new(-60.0, 1.5, 2.0), rot),
        )
        .unwrap()
    }

    #[test]
    fn rectified_points_share_rows_and_give_depth() {
        let rig = rig();
        for keep in [Keep::AllPixels, Keep::ValidOnly] {
            let r = rectify(&rig, keep).unwrap();
            assert!((r.baseline_mm - rig.baseline_mm()).abs() < 1e-9);
            assert_rows_and_depth(
                &rig,
                &r,
                &[
                    [-50.0, -30.0, 800.0],
                    [40.0, 60.0, 1200.0],
                    [0.0, 0.0, 500.0],
                ],
            );
        }
    }

    /// Each point (mm, left camera frame), projected through the rig and rectified, lands on
    /// the same row in both images, and its disparity gives its rectified depth.
    fn assert_rows_and_depth(rig: &StereoRig, r: &Rectification, points: &[[f64; 3]]) {
        let f = r.rig.left.intrinsics.fx_px;
        for p in points {
            let pl = Vector3::new(p[0], p[1], p[2]);
            let pr = rig.right_from_left * nalgebra::Point3::from(pl);
            let (ul, vl) = rig.left.project(&pl).unwrap();
            let (ur, vr) = rig.right.project(&pr.coords).unwrap();
            let a = r.left_point(ul, vl).unwrap();
            let b = r.right_point(ur, vr).unwrap();
            assert!((a.1 - b.1).abs() < 1e-6, "{p:?}: rows {} vs {}", a.1, b.1);
            let z_rect = (r.rectified_from_left * pl).z;
            let z = f * r.baseline_mm / (a.0 - b.0 + r.doffs_px);
            assert!((z - z_rect).abs() < 1e-6 * z_rect, "{z} vs {z_rect}");
        }
    }

    /// A fisheye rig (about 150° across): rectified rows agree, depth follows the disparity,
    /// and the rectified images hold the cone of `FISHEYE_RECTIFY_MAX_DEG`.
    #[test]
    fn a_fisheye_rig_rectifies() {
        let fish = |fx: f64, cx: f64, cy: f64, k1: f64| {
            Camera::new(
                640,
                480,
                Intrinsics::new(fx, fx * 1.001, cx, cy),
                Distortion::fisheye(k1, -0.018, 0.0042, -0.0006),
            )
            .unwrap()
        };
        let rig = StereoRig::new(
            fish(230.0, 322.4, 238.1, 0.052),
            fish(227.5, 317.2, 243.6, 0.047),
            Isometry3::from_parts(
                Translation3::new(-120.0, 0.8, -0.5),
                UnitQuaternion::from_euler_angles(-0.003, (-3.0f64).to_radians(), 0.002),
            ),
        )
        .unwrap();
        for keep in [Keep::AllPixels, Keep::ValidOnly] {
            let r = rectify(&rig, keep).unwrap();
            let f = r.rig.left.intrinsics.fx_px;
            assert!(f > 50.0 && f < 400.0, "{keep:?}: f = {f}");
            assert_rows_and_depth(
                &rig,
                &r,
                &[
                    [-900.0, -300.0, 800.0],
                    [400.0, 600.0, 1200.0],
                    [0.0, 0.0, 500.0],
                ],
            );
        }
        // All pixels: a point 55° off the left axis lands inside the rectified image.
        let all = rectify(&rig, Keep::AllPixels).unwrap();
        let t = 55f64.to_radians();
        let (u, v) = rig
            .left
            .project(&Vector3::new(t.sin(), 0.0, t.cos()))
            .unwrap();
        let (x, _) = all.left_point(u, v).unwrap();
        assert!((0.0..640.0).contains(&x), "{x}");
    }

    #[test]
    fn keep_choices_bound_the_images() {
        let rig = rig();
        let all = rectify(&rig, Keep::AllPixels).unwrap();
        let valid = rectify(&rig, Keep::ValidOnly).unwrap();
        assert!(all.rig.left.intrinsics.fx_px < valid.rig.left.intrinsics.fx_px);
        // All pixels: every source corner lands inside the rectified image.
        for (u, v) in [(0.0, 0.0), (639.0, 0.0), (0.0, 479.0), (639.0, 479.0)] {
            let p = all.left_point(u, v).unwrap();
            assert!(
                p.0 > -0.5 && p.0 < 639.5 && p.1 > -0.5 && p.1 < 479.5,
                "{p:?}"
            );
        }
        // Valid only: every rectified pixel has a source pixel.
        let (mx, my) = valid.maps(false);
        let inside = mx
            .as_slice()
            .iter()
            .zip(my.as_slice())
            .all(|(x, y)| (-0.5..=639.5).contains(x) && (-0.5..=479.5).contains(y));
        assert!(inside);
        assert!(
            valid.valid_left.width >= 630 && valid.valid_left.height >= 470,
            "{:?}",
            valid.valid_left
        );
        assert!(all.valid_left.width < 640);
    }

    #[test]
    fn scanline_angle_recovers_a_rotation() {
        let a = 0.09_f64.to_radians();
        let first: Vec<[f64; 2]> = (0..20)
            .map(|k| [100.0 + 10.0 * f64::from(k), 200.0])
            .collect();
        let second: Vec<[f64; 2]> = first
            .iter()
            .map(|p| [p[0] - 650.0 * a.cos(), p[1] - 650.0 * a.sin()])
            .collect();
        let got = scanline_angle_deg(&first, &second).unwrap();
        assert!((got - 0.09).abs() < 1e-9, "{got}");
        assert!(scanline_angle_deg(&first, &first).is_err());
        assert!(scanline_angle_deg(&first, &second[..3]).is_err());
    }
}
