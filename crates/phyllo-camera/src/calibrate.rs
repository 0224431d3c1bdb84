//! Camera and stereo calibration from chessboard views (Zhang 2000; the seed's §5.1 and
//! Appendix S1).
//!
//! [`calibrate_camera`]: a closed-form start — focal lengths from the homographies with the
//! principal point at the image centre (Zhang's orthogonality constraints with `cx, cy`
//! known, the start OpenCV's `calibrateCamera` uses), each view's pose from its homography —
//! then Levenberg–Marquardt over fx, fy, cx, cy, k1, k2, p1, p2, k3 (the pinhole model) or
//! fx, fy, cx, cy, k1..k4 (the fisheye model, as OpenCV's `fisheye::calibrate`) and every
//! view's pose.
//! Reported: the RMS reprojection error (px, over points: √(Σ|e|²/N), OpenCV's definition),
//! per view RMS, the standard deviation of every parameter from the Jacobian at the optimum,
//! views whose error is an outlier, and warnings about weak geometry.
//!
//! [`calibrate_stereo`]: the left camera's pose per pair and the rig's `right_from_left`,
//! with the intrinsics fixed (OpenCV's `CALIB_FIX_INTRINSIC`) or refined jointly; stereo
//! RMS over the points of both cameras and the epipolar error.

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::board::{Board, BoardCorners};
use crate::error::{CameraError, Result};
use crate::lm::{self, Problem};
use crate::model::{Camera, Distortion, Intrinsics, LensModel};
use crate::stereo::StereoRig;
use crate::{residuals, zhang};

/// Which parameters the calibration refines.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrateOptions {
    /// Keep k3 at 0 (useful with few views or a narrow field of view).
    pub fix_k3: bool,
    /// Keep p1, p2 at 0.
    pub fix_tangential: bool,
    /// Refine the intrinsics of both cameras in [`calibrate_stereo`] (otherwise they stay
    /// as given).
    pub refine_intrinsics: bool,
    /// Most Levenberg–Marquardt iterations.
    pub max_iterations: usize,
    /// A view is an outlier when its RMS exceeds the median view RMS by this many robust
    /// standard deviations (1.4826 × MAD) and is above 1.5 × the median.
    pub outlier_sigmas: f64,
    /// Estimate the skew coefficient (u = fx x + skew y + cx) as the dissertation does;
    /// otherwise it stays at 0 (OpenCV's default: modern sensors have square pixel grids).
    pub estimate_skew: bool,
    /// [`calibrate_camera_robust`] leaves outlier views out (the worst first, one at a time,
    /// recalibrating after each), keeping at least 3 views and at least half of them.
    pub drop_outliers: bool,
    /// The lens model fitted by [`calibrate_camera`] (pinhole Brown–Conrady by default;
    /// [`LensModel::Fisheye`] for wide-angle and fisheye lenses). [`calibrate_stereo`] keeps
    /// each camera's own model.
    pub model: LensModel,
}

impl Default for CalibrateOptions {
    fn default() -> Self {
        Self {
            fix_k3: false,
            fix_tangential: false,
            refine_intrinsics: false,
            max_iterations: 100,
            outlier_sigmas: 3.0,
            estimate_skew: false,
            drop_outliers: true,
            model: LensModel::Pinhole,
        }
    }
}

/// Standard deviations of a camera's parameters (same units as the parameters).
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize)]
pub struct CameraSd {
    /// SD of fx (px).
    pub fx_px: f64,
    /// SD of fy (px).
    pub fy_px: f64,
    /// SD of cx (px).
    pub cx_px: f64,
    /// SD of cy (px).
    pub cy_px: f64,
    /// SD of k1.
    pub k1: f64,
    /// SD of k2.
    pub k2: f64,
    /// SD of p1.
    pub p1: f64,
    /// SD of p2.
    pub p2: f64,
    /// SD of k3.
    pub k3: f64,
    /// SD of k4 (fisheye; 0 for the pinhole model).
    pub k4: f64,
    /// SD of the skew (px); 0 when the skew is not estimated.
    pub skew_px: f64,
}

impl CameraSd {
    fn from_slice(s: &[f64]) -> Self {
        Self {
            fx_px: s[0],
            fy_px: s[1],
            cx_px: s[2],
            cy_px: s[3],
            k1: s[4],
            k2: s[5],
            p1: s[6],
            p2: s[7],
            k3: s[8],
            skew_px: s[9],
            k4: s[10],
        }
    }
}

/// One view's fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewFit {
    /// Pose of the board in the camera frame (`camera_from_board`, mm).
    pub camera_from_board: Isometry3<f64>,
    /// RMS reprojection error of the view (px).
    pub rms_px: f64,
    /// True if the view's error is an outlier among the views.
    pub outlier: bool,
    /// The smooth part of its residuals over the board ([`residuals::board_pattern`]): a
    /// large share says the board is bent or its corners biased.
    pub pattern: Option<residuals::BoardPattern>,
}

/// The result of [`calibrate_camera`].
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// The calibrated camera.
    pub camera: Camera,
    /// Standard deviations of its parameters.
    pub sd: CameraSd,
    /// Per view, in the order given.
    pub views: Vec<ViewFit>,
    /// RMS reprojection error over all points (px).
    pub rms_px: f64,
    /// Levenberg–Marquardt iterations.
    pub iterations: usize,
    /// Weak-geometry warnings (e.g. all boards parallel).
    pub warnings: Vec<String>,
}

/// Intrinsic parameters in the solver: fx, fy, cx, cy, k1, k2, p1, p2, k3, skew, k4.
const N_INTR: usize = 11;

fn intrinsics_vec(c: &Camera) -> [f64; N_INTR] {
    let (i, d) = (&c.intrinsics, &c.distortion);
    [
        i.fx_px, i.fy_px, i.cx_px, i.cy_px, d.k1, d.k2, d.p1, d.p2, d.k3, i.skew_px, d.k4,
    ]
}

fn distortion_from_vec(p: &[f64], model: LensModel) -> Distortion {
    Distortion {
        k1: p[4],
        k2: p[5],
        p1: p[6],
        p2: p[7],
        k3: p[8],
        k4: p[10],
        model,
    }
}

fn camera_from_vec(w: u32, h: u32, p: &[f64], model: LensModel) -> Camera {
    let mut intrinsics = Intrinsics::new(p[0], p[1], p[2], p[3]);
    intrinsics.skew_px = p[9];
    Camera {
        width_px: w,
        height_px: h,
        intrinsics,
        distortion: distortion_from_vec(p, model),
    }
}

/// Which intrinsic parameters stay fixed for a model and options (true = free).
fn free_intrinsics(model: LensModel, options: &CalibrateOptions, free: &mut [bool]) {
    free[9] = options.estimate_skew;
    match model {
        LensModel::Pinhole => {
            free[10] = false;
            if options.fix_tangential {
                free[6] = false;
                free[7] = false;
            }
            if options.fix_k3 {
                free[8] = false;
            }
        }
        LensModel::Fisheye => {
            free[6] = false;
            free[7] = false;
            if options.fix_k3 {
                free[8] = false;
                free[10] = false;
            }
        }
    }
}

fn pose_vec(pose: &Isometry3<f64>) -> [f64; 6] {
    let r = pose.rotation.scaled_axis();
    let t = pose.translation.vector;
    [r.x, r.y, r.z, t.x, t.y, t.z]
}

fn pose_from_vec(p: &[f64]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[3], p[4], p[5]),
        UnitQuaternion::from_scaled_axis(Vector3::new(p[0], p[1], p[2])),
    )
}

/// Writes the reprojection residuals (px, x then y per point) of board points seen by a
/// camera with intrinsics `intr` at `pose`; false if a point is behind the camera.
fn reproject_into(
    intr: &[f64],
    model: LensModel,
    pose: &Isometry3<f64>,
    object: &[[f64; 3]],
    image: &[[f64; 2]],
    out: &mut [f64],
) -> bool {
    let rot = pose.rotation.to_rotation_matrix();
    let t = pose.translation.vector;
    let d = distortion_from_vec(intr, model);
    for (k, (o, q)) in object.iter().zip(image).enumerate() {
        let p = rot * Vector3::new(o[0], o[1], o[2]) + t;
        if p.z <= 1e-9 {
            return false;
        }
        let (xd, yd) = d.apply(p.x / p.z, p.y / p.z);
        out[2 * k] = intr[0] * xd + intr[9] * yd + intr[2] - q[0];
        out[2 * k + 1] = intr[1] * yd + intr[3] - q[1];
    }
    true
}

struct MonoProblem<'a> {
    object: &'a [[f64; 3]],
    views: &'a [BoardCorners],
    model: LensModel,
}

impl Problem for MonoProblem<'_> {
    fn n_shared(&self) -> usize {
        N_INTR
    }
    fn n_blocks(&self) -> usize {
        self.views.len()
    }
    fn n_local(&self) -> usize {
        6
    }
    fn n_residuals(&self, b: usize) -> usize {
        2 * self.views[b].image_px.len()
    }
    fn residuals(&self, b: usize, shared: &[f64], local: &[f64], out: &mut [f64]) -> bool {
        reproject_into(
            shared,
            self.model,
            &pose_from_vec(local),
            self.object,
            &self.views[b].image_px,
            out,
        )
    }
}

fn rms_of(res: &[f64]) -> f64 {
    (res.iter().map(|v| v * v).sum::<f64>() / (res.len() / 2).max(1) as f64).sqrt()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Focal lengths from homographies with the principal point known (Zhang's two constraints
/// per view, linear in 1/fx², 1/fy²).
fn initial_intrinsics(hs: &[Matrix3<f64>], cx: f64, cy: f64) -> Option<Intrinsics> {
    let shift = Matrix3::new(1.0, 0.0, -cx, 0.0, 1.0, -cy, 0.0, 0.0, 1.0);
    let mut ata = nalgebra::Matrix2::<f64>::zeros();
    let mut atb = nalgebra::Vector2::<f64>::zeros();
    for h in hs {
        let h = shift * h;
        let (h1, h2) = (h.column(0), h.column(1));
        let rows = [
            ([h1.x * h2.x, h1.y * h2.y], -h1.z * h2.z),
            (
                [h1.x * h1.x - h2.x * h2.x, h1.y * h1.y - h2.y * h2.y],
                -(h1.z * h1.z - h2.z * h2.z),
            ),
        ];
        for (a, b) in rows {
            // Normalise each equation so that views weigh alike.
            let n = (a[0] * a[0] + a[1] * a[1]).sqrt().max(1e-300);
            let a = nalgebra::Vector2::new(a[0] / n, a[1] / n);
            ata += a * a.transpose();
            atb += a * (b / n);
        }
    }
    let x = ata.try_inverse()? * atb;
    // Strong distortion can make a component negative; as OpenCV's initIntrinsicParams2D,
    // take its magnitude (Levenberg–Marquardt refines the start).
    let (a, b) = (x.x.abs(), x.y.abs());
    if !(a > 0.0 && b > 0.0 && a.is_finite() && b.is_finite()) {
        return None;
    }
    Some(Intrinsics::new(1.0 / a.sqrt(), 1.0 / b.sqrt(), cx, cy))
}

/// The start of a fisheye calibration: the focal length of the equidistant model (no
/// distortion coefficients, the principal point at the image centre) under which the
/// undistorted corners of every view lie best on a homography of the board, i.e. are the
/// perspective image of a plane. A log-spaced search over 0.25–4 × `size / π` (OpenCV's
/// start for `fisheye::calibrate`), refined by golden-section search.
fn fisheye_start(
    plane: &[[f64; 2]],
    views: &[BoardCorners],
    cx: f64,
    cy: f64,
    size_px: u32,
) -> Option<Intrinsics> {
    // The homography misfit of the views (radians, RMS over the corners) at focal length f.
    let misfit = |f: f64| -> f64 {
        let cam = Camera {
            width_px: size_px,
            height_px: size_px,
            intrinsics: Intrinsics::new(f, f, cx, cy),
            distortion: Distortion::fisheye(0.0, 0.0, 0.0, 0.0),
        };
        let (mut sum, mut n) = (0.0, 0usize);
        for v in views {
            let norm: Option<Vec<[f64; 2]>> = v
                .image_px
                .iter()
                .map(|p| cam.pixel_to_normalized(p[0], p[1]).map(|(x, y)| [x, y]))
                .collect();
            let Some(norm) = norm else {
                return f64::INFINITY;
            };
            let Some(h) = zhang::homography(plane, &norm) else {
                return f64::INFINITY;
            };
            for (o, q) in plane.iter().zip(&norm) {
                let p = h * Vector3::new(o[0], o[1], 1.0);
                if p.z.abs() < 1e-12 {
                    return f64::INFINITY;
                }
                // Normalized-coordinate error scaled to an angle (dθ = dr / (1 + r²)).
                let e = ((p.x / p.z - q[0]).powi(2) + (p.y / p.z - q[1]).powi(2)).sqrt();
                sum += (e / (1.0 + q[0] * q[0] + q[1] * q[1])).powi(2);
                n += 1;
            }
        }
        (sum / n.max(1) as f64).sqrt()
    };
    let base = f64::from(size_px) / std::f64::consts::PI;
    let steps = 40;
    let grid: Vec<f64> = (0..=steps)
        .map(|k| base * 0.25 * 16f64.powf(f64::from(k) / f64::from(steps)))
        .collect();
    let (best, _) = grid
        .iter()
        .enumerate()
        .map(|(k, &f)| (k, misfit(f)))
        .filter(|(_, m)| m.is_finite())
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    let (mut lo, mut hi) = (
        grid[best.saturating_sub(1)],
        grid[(best + 1).min(steps as usize)],
    );
    let g = (5f64.sqrt() - 1.0) / 2.0;
    // Golden section: each step keeps one inner point and its misfit.
    let (mut a, mut b) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut ma, mut mb) = (misfit(a), misfit(b));
    for _ in 0..40 {
        if ma < mb {
            (hi, b, mb) = (b, a, ma);
            a = hi - g * (hi - lo);
            ma = misfit(a);
        } else {
            (lo, a, ma) = (a, b, mb);
            b = lo + g * (hi - lo);
            mb = misfit(b);
        }
    }
    let f = 0.5 * (lo + hi);
    f.is_finite().then(|| Intrinsics::new(f, f, cx, cy))
}

fn check_views(board: &Board, views: &[BoardCorners], what: &str) -> Result<()> {
    if views.len() < 3 {
        return Err(CameraError::Calibration {
            reason: format!(
                "{what}: {} usable views; calibration needs at least 3 (20 or more recommended)",
                views.len()
            ),
        });
    }
    for (k, v) in views.iter().enumerate() {
        if v.image_px.len() != board.corner_count() {
            return Err(CameraError::Calibration {
                reason: format!(
                    "{what}: view {k} has {} corners, the board {}",
                    v.image_px.len(),
                    board.corner_count()
                ),
            });
        }
        if v.image_px.iter().flatten().any(|x| !x.is_finite()) {
            return Err(CameraError::Calibration {
                reason: format!("{what}: view {k} has a non-finite corner position"),
            });
        }
    }
    Ok(())
}

/// The board pose in a calibrated camera's frame from one view (homography of the
/// undistorted corners).
pub fn board_pose(
    camera: &Camera,
    board: &Board,
    corners: &BoardCorners,
) -> Option<Isometry3<f64>> {
    let object = board.object_points_mm();
    let plane: Vec<[f64; 2]> = object.iter().map(|o| [o[0], o[1]]).collect();
    let norm: Option<Vec<[f64; 2]>> = corners
        .image_px
        .iter()
        .map(|p| camera.pixel_to_normalized(p[0], p[1]).map(|(x, y)| [x, y]))
        .collect();
    let h = zhang::homography(&plane, &norm?)?;
    zhang::pose_from_homography(&h, &Intrinsics::new(1.0, 1.0, 0.0, 0.0))
}

/// Calibrates one camera from views of `board` in images of `width × height` px.
pub fn calibrate_camera(
    board: &Board,
    views: &[BoardCorners],
    width_px: u32,
    height_px: u32,
    options: &CalibrateOptions,
) -> Result<Calibration> {
    check_views(board, views, "calibration")?;
    let object = board.object_points_mm();
    let plane: Vec<[f64; 2]> = object.iter().map(|o| [o[0], o[1]]).collect();
    let hs: Vec<Matrix3<f64>> = views
        .iter()
        .enumerate()
        .map(|(k, v)| {
            zhang::homography(&plane, &v.image_px).ok_or_else(|| CameraError::Calibration {
                reason: format!("view {k}: the corners do not define a homography (degenerate)"),
            })
        })
        .collect::<Result<_>>()?;
    let (cx0, cy0) = (
        (f64::from(width_px) - 1.0) / 2.0,
        (f64::from(height_px) - 1.0) / 2.0,
    );
    let k0 = match options.model {
        LensModel::Pinhole => initial_intrinsics(&hs, cx0, cy0),
        LensModel::Fisheye => fisheye_start(&plane, views, cx0, cy0, width_px.max(height_px)),
    }
    .ok_or_else(|| CameraError::Calibration {
        reason: "the closed-form start failed: the boards' orientations do not constrain the \
                 focal length (are all views parallel to the image plane?)"
            .into(),
    })?;
    let start = Camera {
        width_px,
        height_px,
        intrinsics: k0,
        distortion: Distortion {
            model: options.model,
            ..Distortion::NONE
        },
    };
    let mut params: Vec<f64> = vec![
        k0.fx_px, k0.fy_px, k0.cx_px, k0.cy_px, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    ];
    for (k, (h, view)) in hs.iter().zip(views).enumerate() {
        // Pinhole: the pose from the pixel homography; fisheye: from the homography of the
        // corners undistorted by the equidistant start.
        let pose = match options.model {
            LensModel::Pinhole => zhang::pose_from_homography(h, &k0),
            LensModel::Fisheye => board_pose(&start, board, view),
        }
        .ok_or_else(|| CameraError::Calibration {
            reason: format!("view {k}: no pose from its homography"),
        })?;
        params.extend(pose_vec(&pose));
    }
    let mut free = vec![true; params.len()];
    free_intrinsics(options.model, options, &mut free);
    let problem = MonoProblem {
        object: &object,
        views,
        model: options.model,
    };
    // Distortion is refined only once the linear parameters have settled: a first pass
    // without k3 (and k4) keeps the high-order terms from absorbing a poor start.
    let mut first_free = free.clone();
    first_free[8] = false;
    first_free[10] = false;
    let first = lm::solve(&problem, params, &first_free, options.max_iterations);
    let sol = lm::solve(&problem, first.params, &free, options.max_iterations);
    let camera = camera_from_vec(width_px, height_px, &sol.params[..N_INTR], options.model);
    if !sol.residuals.iter().flatten().all(|r| r.is_finite()) || camera.validate().is_err() {
        return Err(CameraError::Calibration {
            reason: "the optimisation diverged (check the board size and the views)".into(),
        });
    }
    let sd = sol
        .covariance
        .as_ref()
        .map(|c| {
            CameraSd::from_slice(
                &(0..N_INTR)
                    .map(|k| c[(k, k)].max(0.0).sqrt())
                    .collect::<Vec<_>>(),
            )
        })
        .unwrap_or_default();
    let all: Vec<f64> = sol.residuals.iter().flatten().copied().collect();
    let rms_px = rms_of(&all);
    let view_rms: Vec<f64> = sol.residuals.iter().map(|r| rms_of(r)).collect();
    let outliers = flag_outliers(&view_rms, options.outlier_sigmas);
    let views_out: Vec<ViewFit> = (0..views.len())
        .map(|b| ViewFit {
            camera_from_board: pose_from_vec(&sol.params[N_INTR + 6 * b..N_INTR + 6 * b + 6]),
            rms_px: view_rms[b],
            outlier: outliers[b],
            pattern: residuals::board_pattern(&object, &sol.residuals[b]),
        })
        .collect();
    let warnings = geometry_warnings(&views_out);
    Ok(Calibration {
        camera,
        sd,
        views: views_out,
        rms_px,
        iterations: first.iterations + sol.iterations,
        warnings,
    })
}

/// [`calibrate_camera`], then with `options.drop_outliers` the worst outlier view left out
/// and the camera recalibrated, repeatedly, while an outlier remains and at least 3 views and
/// half of them would be left (a bent or mis-detected board spoils every view's fit). Returns the
/// calibration of the views kept and the indices (into `views`) of those left out, in the
/// order they were dropped, with the calibration of all views. A recalibration that fails
/// keeps the last good one.
pub fn calibrate_camera_robust(
    board: &Board,
    views: &[BoardCorners],
    width_px: u32,
    height_px: u32,
    options: &CalibrateOptions,
) -> Result<RobustCalibration> {
    let mut kept: Vec<usize> = (0..views.len()).collect();
    let all = calibrate_camera(board, views, width_px, height_px, options)?;
    let mut cal = all.clone();
    let mut dropped = Vec::new();
    let keep_at_least = 3.max(views.len().div_ceil(2));
    while options.drop_outliers && kept.len() > keep_at_least {
        let Some(worst) = (0..kept.len())
            .filter(|&i| cal.views[i].outlier)
            .max_by(|&a, &b| cal.views[a].rms_px.total_cmp(&cal.views[b].rms_px))
        else {
            break;
        };
        let mut trial = kept.clone();
        trial.remove(worst);
        let subset: Vec<BoardCorners> = trial.iter().map(|&k| views[k].clone()).collect();
        match calibrate_camera(board, &subset, width_px, height_px, options) {
            Ok(c) => {
                dropped.push(kept[worst]);
                kept = trial;
                cal = c;
            }
            Err(_) => break,
        }
    }
    Ok(RobustCalibration {
        kept: cal,
        all,
        dropped,
    })
}

/// What [`calibrate_camera_robust`] gives.
#[derive(Clone, Debug)]
pub struct RobustCalibration {
    /// The calibration of the views kept.
    pub kept: Calibration,
    /// The calibration of all views (the views' RMS there says why one was left out).
    pub all: Calibration,
    /// The views left out (indices into the views given), in the order dropped.
    pub dropped: Vec<usize>,
}

fn flag_outliers(rms: &[f64], sigmas: f64) -> Vec<bool> {
    let med = median(&mut rms.to_vec());
    let mad = median(&mut rms.iter().map(|r| (r - med).abs()).collect::<Vec<_>>());
    rms.iter()
        .map(|&r| r > med + sigmas * 1.4826 * mad && r > 1.5 * med)
        .collect()
}

fn geometry_warnings(views: &[ViewFit]) -> Vec<String> {
    let normals: Vec<Vector3<f64>> = views
        .iter()
        .map(|v| v.camera_from_board.rotation * Vector3::z())
        .collect();
    let spread = normals
        .iter()
        .flat_map(|a| normals.iter().map(move |b| a.angle(b).to_degrees()))
        .fold(0.0, f64::max);
    let mut w = Vec::new();
    if spread < 5.0 {
        w.push(format!(
            "all boards are within {spread:.1}° of parallel: the focal length and distortion are \
             poorly constrained; tilt the board between views"
        ));
    }
    let outliers = views.iter().filter(|v| v.outlier).count();
    if outliers > 0 {
        w.push(format!(
            "{outliers} view(s) have outlying reprojection errors"
        ));
    }
    w
}

/// The result of [`calibrate_stereo`].
#[derive(Clone, Debug, PartialEq)]
pub struct StereoCalibration {
    /// The calibrated rig.
    pub rig: StereoRig,
    /// SD of the rotation `right_from_left` as a rotation vector (degrees, per axis).
    pub sd_rotation_deg: [f64; 3],
    /// SD of the translation `right_from_left` (mm, per axis).
    pub sd_translation_mm: [f64; 3],
    /// SDs of the intrinsics when they were refined.
    pub sd_left: Option<CameraSd>,
    /// SDs of the right camera's intrinsics when they were refined.
    pub sd_right: Option<CameraSd>,
    /// Stereo RMS over the points of both cameras (px).
    pub rms_px: f64,
    /// Per pair RMS (px).
    pub pair_rms_px: Vec<f64>,
    /// True for pairs with an outlying RMS.
    pub pair_outlier: Vec<bool>,
    /// RMS distance of the right corners from the epipolar lines of the left ones (px).
    pub epipolar_rms_px: f64,
    /// Levenberg–Marquardt iterations.
    pub iterations: usize,
}

struct StereoProblem<'a> {
    object: &'a [[f64; 3]],
    pairs: &'a [(BoardCorners, BoardCorners)],
    left: [f64; N_INTR],
    right: [f64; N_INTR],
    models: [LensModel; 2],
    refine: bool,
}

impl Problem for StereoProblem<'_> {
    fn n_shared(&self) -> usize {
        if self.refine { 6 + 2 * N_INTR } else { 6 }
    }
    fn n_blocks(&self) -> usize {
        self.pairs.len()
    }
    fn n_local(&self) -> usize {
        6
    }
    fn n_residuals(&self, b: usize) -> usize {
        2 * (self.pairs[b].0.image_px.len() + self.pairs[b].1.image_px.len())
    }
    fn residuals(&self, b: usize, shared: &[f64], local: &[f64], out: &mut [f64]) -> bool {
        let (li, ri) = if self.refine {
            (&shared[6..6 + N_INTR], &shared[6 + N_INTR..6 + 2 * N_INTR])
        } else {
            (&self.left[..], &self.right[..])
        };
        let left_pose = pose_from_vec(local);
        let right_pose = pose_from_vec(&shared[..6]) * left_pose;
        let (l, r) = &self.pairs[b];
        let (ol, or) = out.split_at_mut(2 * l.image_px.len());
        reproject_into(li, self.models[0], &left_pose, self.object, &l.image_px, ol)
            && reproject_into(
                ri,
                self.models[1],
                &right_pose,
                self.object,
                &r.image_px,
                or,
            )
    }
}

fn rotation_between_deg(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    a.rotation.angle_to(&b.rotation).to_degrees()
}

/// A relative pose `right_from_left`, the left pose and the right corners relabelled.
type Candidate = (Isometry3<f64>, Isometry3<f64>, BoardCorners);

/// Calibrates the pose of the right camera relative to the left from pairs of views of the
/// same board. The right views' corner numbering is made consistent with the left's (a
/// board may be labelled turned by 180° in one image of a pair).
pub fn calibrate_stereo(
    board: &Board,
    left: &Camera,
    right: &Camera,
    pairs: &[(BoardCorners, BoardCorners)],
    options: &CalibrateOptions,
) -> Result<StereoCalibration> {
    let lefts: Vec<BoardCorners> = pairs.iter().map(|p| p.0.clone()).collect();
    let rights: Vec<BoardCorners> = pairs.iter().map(|p| p.1.clone()).collect();
    check_views(board, &lefts, "stereo calibration (left)")?;
    check_views(board, &rights, "stereo calibration (right)")?;
    if (left.width_px, left.height_px) != (right.width_px, right.height_px) {
        return Err(CameraError::Calibration {
            reason: format!(
                "the left images are {}×{} px and the right {}×{} px",
                left.width_px, left.height_px, right.width_px, right.height_px
            ),
        });
    }
    // Candidate relative poses per pair, one per relabelling of the right board.
    let syms = board.symmetries();
    let mut candidates: Vec<Vec<Candidate>> = Vec::new();
    for (k, (l, r)) in pairs.iter().enumerate() {
        let lp = board_pose(left, board, l).ok_or_else(|| CameraError::Calibration {
            reason: format!("pair {k}: no board pose in the left view"),
        })?;
        let mut c = Vec::new();
        for s in &syms {
            let relabelled = BoardCorners {
                image_px: s.iter().map(|&i| r.image_px[i]).collect(),
            };
            if let Some(rp) = board_pose(right, board, &relabelled) {
                c.push((rp * lp.inverse(), lp, relabelled));
            }
        }
        if c.is_empty() {
            return Err(CameraError::Calibration {
                reason: format!("pair {k}: no board pose in the right view"),
            });
        }
        candidates.push(c);
    }
    // The relative pose most pairs agree with (within 5° and 10 % of the baseline).
    let agrees = |a: &Isometry3<f64>, b: &Isometry3<f64>| {
        let (ta, tb) = (a.translation.vector, b.translation.vector);
        rotation_between_deg(a, b) < 5.0 && (ta - tb).norm() < 0.1 * ta.norm().max(tb.norm())
    };
    let mut best = (0, 0, 0usize);
    for (k, ck) in candidates.iter().enumerate() {
        for (s, (rel, _, _)) in ck.iter().enumerate() {
            let support = candidates
                .iter()
                .filter(|cj| cj.iter().any(|(r2, _, _)| agrees(rel, r2)))
                .count();
            if support > best.2 {
                best = (k, s, support);
            }
        }
    }
    let reference = candidates[best.0][best.1].0;
    let mut chosen_pairs = Vec::with_capacity(pairs.len());
    let mut init_local = Vec::new();
    let mut rels = Vec::new();
    for (k, ck) in candidates.iter().enumerate() {
        let (rel, lp, relabelled) = ck
            .iter()
            .min_by(|a, b| {
                rotation_between_deg(&a.0, &reference)
                    .total_cmp(&rotation_between_deg(&b.0, &reference))
            })
            .ok_or_else(|| CameraError::Calibration {
                reason: format!("pair {k}: no consistent labelling"),
            })?;
        chosen_pairs.push((pairs[k].0.clone(), relabelled.clone()));
        init_local.extend(pose_vec(lp));
        rels.push(pose_vec(rel));
    }
    // Start: the component-wise median of the pairs' relative poses.
    let rel0: Vec<f64> = (0..6)
        .map(|i| median(&mut rels.iter().map(|r| r[i]).collect::<Vec<_>>()))
        .collect();
    let object = board.object_points_mm();
    let problem = StereoProblem {
        object: &object,
        pairs: &chosen_pairs,
        left: intrinsics_vec(left),
        right: intrinsics_vec(right),
        models: [left.distortion.model, right.distortion.model],
        refine: options.refine_intrinsics,
    };
    let mut params = rel0.clone();
    if options.refine_intrinsics {
        params.extend(intrinsics_vec(left));
        params.extend(intrinsics_vec(right));
    }
    let n_shared = params.len();
    params.extend(init_local);
    let mut free = vec![true; params.len()];
    if options.refine_intrinsics {
        for (base, model) in [
            (6, left.distortion.model),
            (6 + N_INTR, right.distortion.model),
        ] {
            free_intrinsics(model, options, &mut free[base..base + N_INTR]);
        }
    }
    let sol = lm::solve(&problem, params, &free, options.max_iterations);
    let (li, ri) = if options.refine_intrinsics {
        (
            camera_from_vec(
                left.width_px,
                left.height_px,
                &sol.params[6..6 + N_INTR],
                left.distortion.model,
            ),
            camera_from_vec(
                right.width_px,
                right.height_px,
                &sol.params[6 + N_INTR..n_shared],
                right.distortion.model,
            ),
        )
    } else {
        (*left, *right)
    };
    let rig = StereoRig::new(li, ri, pose_from_vec(&sol.params[..6]))?;
    let sd = |k: usize| {
        sol.covariance
            .as_ref()
            .map_or(f64::NAN, |c| c[(k, k)].max(0.0).sqrt())
    };
    let sd_cam =
        |base: usize| CameraSd::from_slice(&(base..base + N_INTR).map(sd).collect::<Vec<_>>());
    let all: Vec<f64> = sol.residuals.iter().flatten().copied().collect();
    let pair_rms_px: Vec<f64> = sol.residuals.iter().map(|r| rms_of(r)).collect();
    let pair_outlier = flag_outliers(&pair_rms_px, options.outlier_sigmas);
    let epipolar_rms_px = epipolar_rms(&rig, &chosen_pairs);
    Ok(StereoCalibration {
        rig,
        sd_rotation_deg: [sd(0).to_degrees(), sd(1).to_degrees(), sd(2).to_degrees()],
        sd_translation_mm: [sd(3), sd(4), sd(5)],
        sd_left: options.refine_intrinsics.then(|| sd_cam(6)),
        sd_right: options.refine_intrinsics.then(|| sd_cam(6 + N_INTR)),
        rms_px: rms_of(&all),
        pair_rms_px,
        pair_outlier,
        epipolar_rms_px,
        iterations: sol.iterations,
    })
}

/// RMS distance (px, in the right image's undistorted pixel frame) of right corners from
/// the epipolar lines of their left corners.
pub fn epipolar_rms(rig: &StereoRig, pairs: &[(BoardCorners, BoardCorners)]) -> f64 {
    let r = rig
        .right_from_left
        .rotation
        .to_rotation_matrix()
        .into_inner();
    let t = rig.right_from_left.translation.vector;
    let e = t.cross_matrix() * r;
    let f_r = rig.right.intrinsics.fx_px;
    let (mut sum, mut n) = (0.0, 0usize);
    for (l, rr) in pairs {
        for (pl, pr) in l.image_px.iter().zip(&rr.image_px) {
            let (Some(a), Some(b)) = (
                rig.left.pixel_to_normalized(pl[0], pl[1]),
                rig.right.pixel_to_normalized(pr[0], pr[1]),
            ) else {
                continue;
            };
            let line = e * Vector3::new(a.0, a.1, 1.0);
            let d = (line.dot(&Vector3::new(b.0, b.1, 1.0))) / line.xy().norm();
            sum += (d * f_r).powi(2);
            n += 1;
        }
    }
    (sum / n.max(1) as f64).sqrt()
}

/// Reprojects the board's corners through a camera at a pose (px).
pub fn project_board(
    camera: &Camera,
    board: &Board,
    camera_from_board: &Isometry3<f64>,
) -> Vec<Option<(f64, f64)>> {
    board
        .object_points_mm()
        .iter()
        .map(|o| camera.project(&(camera_from_board * Point3::new(o[0], o[1], o[2])).coords))
        .collect()
}
