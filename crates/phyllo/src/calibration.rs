//! The calibration pipeline: image files → detected boards → camera or stereo calibration,
//! with a report of every image (found or why not, per view RMS, outliers), the parameters
//! with their standard deviations, the settings used and the SHA-256 of every input.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use phyllo_camera::board::{self, Board, BoardCorners, DetectOptions};
use phyllo_camera::calibrate::{self, CalibrateOptions, CameraSd};
use phyllo_camera::rigfile::{self, Rig};
use phyllo_camera::{Camera, LensModel};
use phyllo_image::{GrayU8, RgbU8};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::files::{file_hash, read_gray_u8};
use crate::progress::{Progress, checkpoint};
use crate::workflow::{Report, Settings, Workflow, json};

/// What to calibrate.
#[derive(Clone, Debug)]
pub struct CalibrationInput {
    /// The board.
    pub board: Board,
    /// Images of the (left) camera.
    pub left: Vec<PathBuf>,
    /// Images of the right camera, for a stereo rig; paired with the left ones by name
    /// (`left07.jpg` ↔ `right07.jpg`) or, failing that, by sorted order.
    pub right: Option<Vec<PathBuf>>,
    /// Detection settings.
    pub detect: DetectOptions,
    /// Corner refinement radii to try, in order (`None`: the detector's positions); per
    /// camera the one with the lowest RMS of the views kept is used. Empty: the detection
    /// options' radius.
    pub refine_radii_px: Vec<Option<usize>>,
    /// Calibration settings.
    pub calibrate: CalibrateOptions,
}

/// One input image in the report.
#[derive(Clone, Debug, Serialize)]
pub struct ImageRecord {
    /// The file.
    pub path: String,
    /// SHA-256 of the file's bytes.
    pub sha256: String,
    /// Why the board was not found; `None` if it was.
    pub not_found: Option<String>,
    /// RMS reprojection error of this view (px) if it was used.
    pub rms_px: Option<f64>,
    /// True if the view's error is an outlier.
    pub outlier: bool,
    /// True if the board was found but the view was left out of the camera's calibration
    /// as an outlier.
    pub left_out: bool,
    /// The share of the view's residuals that a smooth field over the board explains (0–1;
    /// about 6 / corners for corner noise).
    pub residual_pattern_share: Option<f64>,
    /// The RMS of that field (px).
    pub residual_pattern_rms_px: Option<f64>,
    /// The field reads as a bent board: a share of 0.5 or more and an RMS of 0.5 px or more.
    pub looks_bent: bool,
}

/// One calibrated camera in the report.
#[derive(Clone, Debug, Serialize)]
pub struct CameraReport {
    /// The camera.
    pub camera: Camera,
    /// Standard deviations of its parameters.
    pub sd: CameraSd,
    /// RMS reprojection error over all points (px).
    pub rms_px: f64,
    /// Views used.
    pub views: usize,
    /// Levenberg–Marquardt iterations.
    pub iterations: usize,
    /// The corner refinement radius used (px; `None`: the detector's positions).
    pub refine_radius_px: Option<usize>,
    /// With `refine_radius_px = "auto"`: each radius tried and the RMS of the views kept.
    pub refine_trials: Vec<RadiusTrial>,
}

/// One corner refinement radius tried.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct RadiusTrial {
    /// The radius (px; `None`: the detector's positions).
    pub radius_px: Option<usize>,
    /// The views the calibration kept.
    pub views_kept: Option<usize>,
    /// The RMS of the views kept (px), or `None` when the calibration failed.
    pub rms_px: Option<f64>,
}

/// The stereo part of the report.
#[derive(Clone, Debug, Serialize)]
pub struct StereoReport {
    /// Rotation `right_from_left` as a rotation vector (degrees).
    pub rotation_deg: [f64; 3],
    /// SD of the rotation vector (degrees).
    pub sd_rotation_deg: [f64; 3],
    /// Translation `right_from_left` (mm, or board units).
    pub translation_mm: [f64; 3],
    /// SD of the translation.
    pub sd_translation_mm: [f64; 3],
    /// Baseline (mm).
    pub baseline_mm: f64,
    /// Angle between the optical axes (degrees).
    pub convergence_deg: f64,
    /// Stereo RMS over both cameras' points (px).
    pub rms_px: f64,
    /// RMS distance from the epipolar lines (px).
    pub epipolar_rms_px: f64,
    /// Pairs used.
    pub pairs: usize,
    /// Per pair RMS (px), in the order of the pairs used.
    pub pair_rms_px: Vec<f64>,
}

/// Everything a calibration did, for the user and for the record.
#[derive(Clone, Debug, Serialize)]
pub struct CalibrationReport {
    /// Inner corners along the board's columns.
    pub board_cols: usize,
    /// Inner corners along its rows.
    pub board_rows: usize,
    /// Square size (mm).
    pub square_mm: f64,
    /// Image size (px).
    pub image_size_px: (u32, u32),
    /// Every left image.
    pub left_images: Vec<ImageRecord>,
    /// Every right image.
    pub right_images: Vec<ImageRecord>,
    /// The (left) camera.
    pub left: CameraReport,
    /// The right camera.
    pub right: Option<CameraReport>,
    /// The rig.
    pub stereo: Option<StereoReport>,
    /// Weak-geometry and outlier warnings.
    pub warnings: Vec<String>,
    /// Seconds spent detecting boards (all images, in parallel).
    pub detect_s: f64,
    /// Seconds spent calibrating.
    pub calibrate_s: f64,
    /// Settings: refinement radius, timeout, fixed parameters.
    pub settings: String,
}

/// Detected corners per image, for drawing.
#[derive(Clone, Debug)]
pub struct Detections {
    /// Per left image, the corners if found.
    pub left: Vec<Option<BoardCorners>>,
    /// Per right image.
    pub right: Vec<Option<BoardCorners>>,
}

struct Detected {
    path: PathBuf,
    size: (u32, u32),
    sha256: String,
    /// The corners refined at each radius tried.
    refined: Result<Vec<BoardCorners>, String>,
    /// Those of the radius chosen.
    corners: Result<BoardCorners, String>,
}

fn detect_one(
    p: &Path,
    board: &Board,
    options: &DetectOptions,
    radii: &[Option<usize>],
) -> Result<Detected> {
    let sha256 = file_hash(p)?;
    let img = read_gray_u8(p)?;
    let size = (img.width() as u32, img.height() as u32);
    let refined = board::detect_refined(&img, board, options, radii).map_err(|e| e.reason);
    Ok(Detected {
        path: p.to_path_buf(),
        size,
        sha256,
        corners: refined.as_ref().map(|r| r[0].clone()).map_err(Clone::clone),
        refined,
    })
}

/// Per radius tried: the views kept and their RMS, `None` where the calibration failed.
type Trials = Vec<(Option<usize>, Option<(usize, f64)>)>;

/// Picks the radius whose corners the camera model fits best and makes its corners the ones
/// used: of the radii with which [`calibrate::calibrate_camera_robust`] keeps the most views
/// (a radius that makes a further view an outlier does not win by leaving it out), the one
/// with the lowest RMS of the views kept. Returns the radius, the trials and the winner's
/// calibration (for the camera's own step not to run it again).
fn choose_radius(
    set: &mut [Detected],
    radii: &[Option<usize>],
    input: &CalibrationInput,
    size: (u32, u32),
) -> (Option<usize>, Trials, Option<calibrate::RobustCalibration>) {
    if radii.len() < 2 {
        return (radii.first().copied().flatten(), Vec::new(), None);
    }
    // One thread per radius: the trials are independent, each a few milliseconds to a few
    // tenths of a second.
    let set_ref = &*set;
    let trial = |c: usize| {
        let views: Vec<BoardCorners> = set_ref
            .iter()
            .filter_map(|d| d.refined.as_ref().ok().map(|r| r[c].clone()))
            .collect();
        (views.len() >= 3)
            .then(|| {
                calibrate::calibrate_camera_robust(
                    &input.board,
                    &views,
                    size.0,
                    size.1,
                    &input.calibrate,
                )
                .ok()
            })
            .flatten()
    };
    let mut fits: Vec<Option<calibrate::RobustCalibration>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..radii.len())
            .map(|c| scope.spawn(move || trial(c)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().ok().flatten())
            .collect()
    });
    let trials: Trials = radii
        .iter()
        .zip(&fits)
        .map(|(&r, f)| (r, f.as_ref().map(|c| (c.kept.views.len(), c.kept.rms_px))))
        .collect();
    let best = (0..trials.len())
        .filter_map(|c| trials[c].1.filter(|t| t.1.is_finite()).map(|t| (c, t)))
        .min_by(|(_, a), (_, b)| b.0.cmp(&a.0).then(a.1.total_cmp(&b.1)))
        .map_or(0, |(c, _)| c);
    for d in set.iter_mut() {
        if let Ok(r) = &d.refined {
            d.corners = Ok(r[best].clone());
        }
    }
    (radii[best], trials, fits[best].take())
}

/// Detects boards in all images, a few at a time on plain threads: the detector itself
/// runs on rayon's pool, whose workers must not be the ones waiting for it.
fn detect_all(
    paths: &[PathBuf],
    board: &Board,
    options: &DetectOptions,
    radii: &[Option<usize>],
) -> Result<Vec<Detected>> {
    let workers = std::thread::available_parallelism()
        .map_or(2, usize::from)
        .min(paths.len())
        .max(1);
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Detected>>>> =
        Mutex::new((0..paths.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(p) = paths.get(k) else { break };
                    let r = detect_one(p, board, options, radii);
                    if let Ok(mut all) = results.lock() {
                        all[k] = Some(r);
                    }
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .into_iter()
        .zip(paths)
        .map(|(r, p)| {
            r.unwrap_or_else(|| {
                Err(Error::Input(format!(
                    "{}: the board detection did not finish",
                    p.display()
                )))
            })
        })
        .collect()
}

/// The name a left and a right image share: the file name (`whole_path` false) or the whole
/// path (true), lowercased, without "left" and "right".
fn pair_key(path: &Path, whole_path: bool) -> String {
    let name = if whole_path {
        Some(path.as_os_str())
    } else {
        path.file_name()
    };
    name.map(|n| {
        n.to_string_lossy()
            .to_lowercase()
            .replace("right", "")
            .replace("left", "")
    })
    .unwrap_or_default()
}

/// Pairs left and right images by [`pair_key`]: `None` unless every key is unique on each
/// side and every image of the shorter side finds its partner.
fn pair_by_name(
    left: &[Detected],
    right: &[Detected],
    whole_path: bool,
) -> Option<Vec<(usize, usize)>> {
    let keys = |d: &[Detected]| -> Option<Vec<String>> {
        let k: Vec<String> = d.iter().map(|x| pair_key(&x.path, whole_path)).collect();
        let unique: std::collections::BTreeSet<&String> = k.iter().collect();
        (unique.len() == k.len()).then_some(k)
    };
    let (lk, rk) = (keys(left)?, keys(right)?);
    let pairs: Vec<(usize, usize)> = lk
        .iter()
        .enumerate()
        .filter_map(|(i, key)| rk.iter().position(|k| k == key).map(|j| (i, j)))
        .collect();
    (pairs.len() == left.len().min(right.len())).then_some(pairs)
}

/// Runs detection and calibration; returns the rig, the report and the detections.
pub fn calibrate_images(input: &CalibrationInput) -> Result<(Rig, CalibrationReport, Detections)> {
    if input.left.is_empty() {
        return Err(Error::config("left", "no (left) images given"));
    }
    let t0 = Instant::now();
    let radii = if input.refine_radii_px.is_empty() {
        vec![input.detect.refine_radius_px]
    } else {
        input.refine_radii_px.clone()
    };
    let mut left = detect_all(&input.left, &input.board, &input.detect, &radii)?;
    let mut right = match &input.right {
        Some(r) if r.is_empty() => return Err(Error::config("right", "no right images given")),
        Some(r) => detect_all(r, &input.board, &input.detect, &radii)?,
        None => Vec::new(),
    };
    let detect_s = t0.elapsed().as_secs_f64();
    let size = left[0].size;
    for d in left.iter().chain(&right) {
        if d.size != size {
            return Err(Error::SizeMismatch {
                a: d.path.display().to_string(),
                a_size: (d.size.0 as usize, d.size.1 as usize),
                b: left[0].path.display().to_string(),
                b_size: (size.0 as usize, size.1 as usize),
                rule: "all images of a calibration must have one size",
            });
        }
    }
    let t1 = Instant::now();
    let (radius_l, trials_l, fit_l) = choose_radius(&mut left, &radii, input, size);
    let (radius_r, trials_r, fit_r) = if right.is_empty() {
        (None, Vec::new(), None)
    } else {
        choose_radius(&mut right, &radii, input, size)
    };
    // `chosen`: the calibration of these views already made while choosing the radius.
    let mono = |set: &[Detected],
                what: &str,
                chosen: Option<calibrate::RobustCalibration>|
     -> Result<(calibrate::Calibration, Vec<usize>, Vec<String>)> {
        let used: Vec<usize> = (0..set.len()).filter(|&k| set[k].corners.is_ok()).collect();
        let views: Vec<BoardCorners> = used
            .iter()
            .filter_map(|&k| set[k].corners.as_ref().ok().cloned())
            .collect();
        if views.len() < 3 {
            let reasons: Vec<String> = set
                .iter()
                .filter_map(|d| {
                    d.corners
                        .as_ref()
                        .err()
                        .map(|r| format!("{}: {r}", d.path.display()))
                })
                .take(5)
                .collect();
            return Err(Error::config(
                what,
                format!(
                    "the board was found in {} of {} images; calibration needs at least 3{}{}",
                    views.len(),
                    set.len(),
                    if reasons.is_empty() {
                        ""
                    } else {
                        ". Not found: "
                    },
                    reasons.join("; ")
                ),
            ));
        }
        let calibrate::RobustCalibration {
            kept: c,
            all: first,
            dropped,
        } = match chosen {
            Some(c) => c,
            None => calibrate::calibrate_camera_robust(
                &input.board,
                &views,
                size.0,
                size.1,
                &input.calibrate,
            )?,
        };
        // Name each view left out, with its RMS in the calibration of all views.
        let mut notes = Vec::new();
        for &k in &dropped {
            let why = match first.views[k].pattern {
                Some(p) if looks_bent(p) => format!(
                    "{:.0} % of its residuals are a smooth field over the board (RMS {:.2} px): \
                     the board looks bent",
                    100.0 * p.share,
                    p.rms_px
                ),
                _ => "a bent or mis-detected board?".to_string(),
            };
            notes.push(format!(
                "{} left out: its RMS {:.3} px was an outlier among the views (RMS of all {} views \
                 {:.3} px); {why} (--keep-outliers keeps it)",
                set[used[k]].path.display(),
                first.views[k].rms_px,
                views.len(),
                first.rms_px
            ));
        }
        if !dropped.is_empty() {
            notes.push(format!(
                "recalibrated from {} views: RMS {:.3} px",
                views.len() - dropped.len(),
                c.rms_px
            ));
        }
        let used: Vec<usize> = (0..used.len())
            .filter(|k| !dropped.contains(k))
            .map(|k| used[k])
            .collect();
        notes.extend(residual_notes(&c, |i| {
            set[used[i]].path.display().to_string()
        }));
        Ok((c, used, notes))
    };
    let (cl, used_l, notes_l) = mono(&left, "left camera", fit_l)?;
    let mut warnings: Vec<String> = notes_l
        .iter()
        .chain(&cl.warnings)
        .map(|w| format!("left camera: {w}"))
        .collect();
    let records = |set: &[Detected],
                   cal: Option<(&calibrate::Calibration, &[usize])>|
     -> Vec<ImageRecord> {
        set.iter()
            .enumerate()
            .map(|(k, d)| {
                let fit =
                    cal.and_then(|(c, used)| used.iter().position(|&u| u == k).map(|i| c.views[i]));
                ImageRecord {
                    path: d.path.display().to_string(),
                    sha256: d.sha256.clone(),
                    not_found: d.corners.as_ref().err().cloned(),
                    rms_px: fit.map(|f| f.rms_px),
                    outlier: fit.is_some_and(|f| f.outlier),
                    left_out: cal.is_some() && d.corners.is_ok() && fit.is_none(),
                    residual_pattern_share: fit.and_then(|f| f.pattern).map(|p| p.share),
                    residual_pattern_rms_px: fit.and_then(|f| f.pattern).map(|p| p.rms_px),
                    looks_bent: fit.and_then(|f| f.pattern).is_some_and(looks_bent),
                }
            })
            .collect()
    };
    let camera_report =
        |c: &calibrate::Calibration, radius: Option<usize>, trials: &Trials| CameraReport {
            camera: c.camera,
            sd: c.sd,
            rms_px: c.rms_px,
            views: c.views.len(),
            iterations: c.iterations,
            refine_radius_px: radius,
            refine_trials: trials
                .iter()
                .map(|&(radius_px, fit)| RadiusTrial {
                    radius_px,
                    views_kept: fit.map(|f| f.0),
                    rms_px: fit.map(|f| f.1),
                })
                .collect(),
        };
    let settings = format!(
        "detector: calib-targets {} ChESS grid, refine radius {} px, timeout {:.1} s; \
         model {}, fix_k3 {}, fix_tangential {}, refine_intrinsics {}, outlier sigmas {}",
        "0.16.1",
        radii
            .iter()
            .map(|r| r.map_or("off".to_string(), |r| r.to_string()))
            .collect::<Vec<_>>()
            .join(" or "),
        input.detect.timeout.as_secs_f64(),
        input.calibrate.model.name(),
        input.calibrate.fix_k3,
        input.calibrate.fix_tangential,
        input.calibrate.refine_intrinsics,
        input.calibrate.outlier_sigmas
    );
    let detections = Detections {
        left: left
            .iter()
            .map(|d| d.corners.as_ref().ok().cloned())
            .collect(),
        right: right
            .iter()
            .map(|d| d.corners.as_ref().ok().cloned())
            .collect(),
    };
    if input.right.is_none() {
        let report = CalibrationReport {
            board_cols: input.board.cols,
            board_rows: input.board.rows,
            square_mm: input.board.square_mm,
            image_size_px: size,
            left_images: records(&left, Some((&cl, &used_l))),
            right_images: Vec::new(),
            left: camera_report(&cl, radius_l, &trials_l),
            right: None,
            stereo: None,
            warnings,
            detect_s,
            calibrate_s: t1.elapsed().as_secs_f64(),
            settings,
        };
        return Ok((Rig::Mono(cl.camera), report, detections));
    }
    let (cr, used_r, notes_r) = mono(&right, "right camera", fit_r)?;
    warnings.extend(
        notes_r
            .iter()
            .chain(&cr.warnings)
            .map(|w| format!("right camera: {w}")),
    );
    // Pairs: by file name where the names pair up (left03.jpg ↔ right03.jpg), else by path
    // (view_03/left.png ↔ view_03/right.png), else by order.
    let by_name = pair_by_name(&left, &right, false).or_else(|| pair_by_name(&left, &right, true));
    let pairing: Vec<(usize, usize)> = if let Some(by_name) = by_name {
        by_name
    } else if left.len() == right.len() {
        (0..left.len()).map(|i| (i, i)).collect()
    } else {
        return Err(Error::config(
            "right",
            format!(
                "{} left and {} right images whose names do not pair up (leftNN ↔ rightNN)",
                left.len(),
                right.len()
            ),
        ));
    };
    let pairs: Vec<(BoardCorners, BoardCorners)> = pairing
        .iter()
        .filter_map(|&(i, j)| match (&left[i].corners, &right[j].corners) {
            (Ok(a), Ok(b)) => Some((a.clone(), b.clone())),
            _ => None,
        })
        .collect();
    if pairs.len() < 3 {
        return Err(Error::config(
            "right",
            format!(
                "the board was found in both images of {} pairs; stereo calibration needs at least 3",
                pairs.len()
            ),
        ));
    }
    let st = calibrate::calibrate_stereo(
        &input.board,
        &cl.camera,
        &cr.camera,
        &pairs,
        &input.calibrate,
    )?;
    let outlier_pairs = st.pair_outlier.iter().filter(|o| **o).count();
    if outlier_pairs > 0 {
        warnings.push(format!(
            "stereo: {outlier_pairs} pair(s) have outlying reprojection errors"
        ));
    }
    let rv = st.rig.right_from_left.rotation.scaled_axis();
    let t = st.rig.right_from_left.translation.vector;
    let stereo = StereoReport {
        rotation_deg: [rv.x.to_degrees(), rv.y.to_degrees(), rv.z.to_degrees()],
        sd_rotation_deg: st.sd_rotation_deg,
        translation_mm: [t.x, t.y, t.z],
        sd_translation_mm: st.sd_translation_mm,
        baseline_mm: st.rig.baseline_mm(),
        convergence_deg: st.rig.convergence_deg(),
        rms_px: st.rms_px,
        epipolar_rms_px: st.epipolar_rms_px,
        pairs: pairs.len(),
        pair_rms_px: st.pair_rms_px.clone(),
    };
    let mut left_report = camera_report(&cl, radius_l, &trials_l);
    let mut right_report = camera_report(&cr, radius_r, &trials_r);
    if let (Some(sl), Some(sr)) = (st.sd_left, st.sd_right) {
        left_report.camera = st.rig.left;
        left_report.sd = sl;
        right_report.camera = st.rig.right;
        right_report.sd = sr;
    }
    let report = CalibrationReport {
        board_cols: input.board.cols,
        board_rows: input.board.rows,
        square_mm: input.board.square_mm,
        image_size_px: size,
        left_images: records(&left, Some((&cl, &used_l))),
        right_images: records(&right, Some((&cr, &used_r))),
        left: left_report,
        right: Some(right_report),
        stereo: Some(stereo),
        warnings,
        detect_s,
        calibrate_s: t1.elapsed().as_secs_f64(),
        settings,
    };
    Ok((Rig::Stereo(st.rig), report, detections))
}

/// Draws detected corners (green rings) and reprojections (red crosses) over a gray image.
pub fn draw_corners(image: &GrayU8, detected: &[[f64; 2]], reprojected: &[(f64, f64)]) -> RgbU8 {
    let mut out = image.map(|v| [v, v, v]);
    let (w, h) = (out.width() as i64, out.height() as i64);
    let mut put = |x: i64, y: i64, c: [u8; 3]| {
        if x >= 0 && y >= 0 && x < w && y < h {
            out.row_mut(y as usize)[x as usize] = c;
        }
    };
    for p in detected {
        let (cx, cy) = (p[0].round() as i64, p[1].round() as i64);
        for k in 0..24 {
            let a = f64::from(k) * std::f64::consts::TAU / 24.0;
            put(
                cx + (4.0 * a.cos()).round() as i64,
                cy + (4.0 * a.sin()).round() as i64,
                [0, 230, 0],
            );
        }
    }
    for &(x, y) in reprojected {
        let (cx, cy) = (x.round() as i64, y.round() as i64);
        for d in -2..=2 {
            put(cx + d, cy, [255, 0, 0]);
            put(cx, cy + d, [255, 0, 0]);
        }
    }
    out
}

/// The corner refinement radii that `refine_radius_px = "auto"` tries (px). Small windows
/// suit strongly distorted or soft images (PlantCV's fisheye set: 2–3 px), large ones sharp
/// small images (OpenCV's 9 × 6 sample: 6–8 px).
pub const AUTO_RADII_PX: [usize; 6] = [2, 3, 4, 5, 6, 8];

/// The corner refinement radius: a number of pixels (0: the detector's own positions) or
/// `"auto"`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RefineRadius {
    /// Try [`AUTO_RADII_PX`], keep the best fit per camera.
    #[default]
    Auto,
    /// This radius (px); 0 keeps the detector's positions.
    Px(usize),
}

impl RefineRadius {
    /// The radii to try, `None` for the detector's own positions.
    pub fn candidates(self) -> Vec<Option<usize>> {
        match self {
            Self::Auto => AUTO_RADII_PX.iter().map(|&r| Some(r)).collect(),
            Self::Px(0) => vec![None],
            Self::Px(r) => vec![Some(r)],
        }
    }
}

impl std::str::FromStr for RefineRadius {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim() {
            "auto" => Ok(Self::Auto),
            t => t
                .parse()
                .map(Self::Px)
                .map_err(|_| format!("'{t}': a radius in pixels (0: off) or \"auto\"")),
        }
    }
}

impl std::fmt::Display for RefineRadius {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Auto => f.write_str("auto"),
            Self::Px(r) => write!(f, "{r}"),
        }
    }
}

impl Serialize for RefineRadius {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            Self::Auto => s.serialize_str("auto"),
            Self::Px(r) => s.serialize_u64(*r as u64),
        }
    }
}

impl<'de> Deserialize<'de> for RefineRadius {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Value {
            Px(u64),
            Word(String),
        }
        match Value::deserialize(d)? {
            Value::Px(r) => usize::try_from(r)
                .map(Self::Px)
                .map_err(|_| serde::de::Error::custom(format!("{r}: too large a radius"))),
            Value::Word(w) => w.parse().map_err(serde::de::Error::custom),
        }
    }
}

/// The settings of a chessboard calibration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibrationConfig {
    /// Inner corners of the chessboard, `COLSxROWS` (e.g. `9x6`); required.
    pub board: String,
    /// Side of one square (mm); sets the unit of the rig's translation; required.
    pub square_mm: f64,
    /// Longest board detection per image (s). Default 10.
    pub timeout_s: f64,
    /// Förstner re-refinement radius of each corner (px); 0 keeps the detector's positions;
    /// `"auto"` (the default) tries [`AUTO_RADII_PX`] and keeps, per camera, the radius whose
    /// corners the camera model fits best (the lowest RMS of the views kept).
    pub refine_radius_px: RefineRadius,
    /// Keep k3 at 0. Default false.
    pub fix_k3: bool,
    /// Keep the tangential coefficients p1, p2 at 0. Default false.
    pub fix_tangential: bool,
    /// Refine both cameras' intrinsics in the stereo step (default: fixed from the
    /// single-camera calibrations, as OpenCV's `CALIB_FIX_INTRINSIC`).
    pub refine_intrinsics: bool,
    /// Keep outlier views in the single-camera calibrations. Default false: the worst
    /// outlier view is left out and the camera recalibrated while an outlier remains and at
    /// least 3 views would be left; the report names each view left out.
    pub keep_outliers: bool,
    /// Estimate the skew coefficient, as the dissertation does (Biskup 2009, §5.4 methods: Zhang 2000 via Bouguet's toolbox). Default
    /// false: it stays 0, as in OpenCV, for modern sensors' square pixel grids.
    pub estimate_skew: bool,
    /// The lens model: `"pinhole"` (the default: Brown–Conrady k1, k2, p1, p2, k3, as OpenCV's
    /// `calibrateCamera` and the dissertation) or `"fisheye"` (equidistant Kannala–Brandt k1..k4,
    /// as OpenCV's `fisheye::calibrate`, for wide-angle and fisheye lenses). The rig file
    /// carries it.
    pub model: LensModel,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        Self {
            board: String::new(),
            square_mm: f64::NAN,
            timeout_s: 10.0,
            refine_radius_px: RefineRadius::Auto,
            fix_k3: false,
            fix_tangential: false,
            refine_intrinsics: false,
            keep_outliers: false,
            estimate_skew: false,
            model: LensModel::Pinhole,
        }
    }
}

impl Settings for CalibrationConfig {
    const WHAT: &'static str = "calibration settings file";

    fn validate(&self) -> Result<()> {
        self.board_spec().map(|_| ())?;
        if !(self.timeout_s.is_finite() && self.timeout_s > 0.0) {
            return Err(Error::config(
                "timeout_s",
                format!("{}: must be a positive number of seconds", self.timeout_s),
            ));
        }
        Ok(())
    }
}

impl CalibrationConfig {
    /// The board.
    pub fn board_spec(&self) -> Result<Board> {
        Board::parse(&self.board, self.square_mm)
            .map_err(|e| Error::from(e).during("the board (board, square_mm)"))
    }
}

/// The calibration workflow (`phyllo calibrate`).
pub struct Calibrate;

/// The images to calibrate from.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct CalibrationImages {
    /// Images of the (left) camera.
    pub left: Vec<PathBuf>,
    /// Images of the right camera, for a stereo rig; paired with the left ones by name
    /// (`left07.jpg` ↔ `right07.jpg`) or, failing that, by sorted order.
    pub right: Option<Vec<PathBuf>>,
}

/// What a calibration gives.
#[derive(Clone, Debug)]
pub struct CalibrationRun {
    /// The calibrated camera or rig.
    pub rig: Rig,
    /// Everything it did.
    pub report: CalibrationReport,
    /// The corners found, for drawing.
    pub detections: Detections,
    /// The board.
    pub board: Board,
    /// The images.
    pub images: CalibrationImages,
}

/// Where a calibration writes.
#[derive(Clone, Debug, Default)]
pub struct CalibrationOutputs {
    /// The rig file; the extension picks the format: .toml (phyllo), .yml/.yaml/.xml
    /// (OpenCV FileStorage).
    pub rig: PathBuf,
    /// A folder for one image per view with the detected corners (green) and their
    /// reprojections (red).
    pub draw: Option<PathBuf>,
}

/// The views kept whose residuals follow their board (`phyllo_camera::residuals`): a bent
/// board, or biased corners, each named by `name(view)`.
fn residual_notes(c: &calibrate::Calibration, name: impl Fn(usize) -> String) -> Vec<String> {
    c.views
        .iter()
        .enumerate()
        .filter_map(|(i, v)| v.pattern.filter(|p| looks_bent(*p)).map(|p| (i, v, p)))
        .map(|(i, v, p)| {
            format!(
                "{}: its residuals follow the board ({:.0} % of them a smooth field over it, RMS \
                 {:.2} px of the view's {:.2} px): the board looks bent, or its corners are \
                 biased; use a flat, rigid board",
                name(i),
                100.0 * p.share,
                p.rms_px,
                v.rms_px
            )
        })
        .collect()
}

/// Whether a view's residual field reads as a bent board.
fn looks_bent(p: phyllo_camera::residuals::BoardPattern) -> bool {
    p.share >= phyllo_camera::residuals::BENT_SHARE
        && p.rms_px >= phyllo_camera::residuals::BENT_RMS_PX
}

/// Refuses a rig file name whose format phyllo cannot write (before any work is done).
pub fn check_rig_path(path: &Path) -> Result<()> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("toml" | "yml" | "yaml" | "xml") => Ok(()),
        _ => Err(Error::config(
            path.display().to_string(),
            "the rig file must end in .toml, .yml, .yaml or .xml",
        )),
    }
}

impl Workflow for Calibrate {
    const NAME: &'static str = "calibrate";
    type Input = CalibrationImages;
    type Config = CalibrationConfig;
    type Report = CalibrationRun;

    fn run(
        images: &CalibrationImages,
        config: &CalibrationConfig,
        progress: &dyn Progress,
    ) -> Result<CalibrationRun> {
        config.validate()?;
        let board = config.board_spec()?;
        let input = CalibrationInput {
            board,
            left: images.left.clone(),
            right: images.right.clone(),
            detect: DetectOptions {
                timeout: std::time::Duration::from_secs_f64(config.timeout_s),
                refine_radius_px: config.refine_radius_px.candidates()[0],
            },
            refine_radii_px: config.refine_radius_px.candidates(),
            calibrate: CalibrateOptions {
                fix_k3: config.fix_k3,
                fix_tangential: config.fix_tangential,
                refine_intrinsics: config.refine_intrinsics,
                drop_outliers: !config.keep_outliers,
                estimate_skew: config.estimate_skew,
                model: config.model,
                ..CalibrateOptions::default()
            },
        };
        progress.stage("calibrate", 1);
        checkpoint(progress)?;
        let (rig, report, detections) = calibrate_images(&input)?;
        progress.advance(1);
        Ok(CalibrationRun {
            rig,
            report,
            detections,
            board,
            images: images.clone(),
        })
    }
}

impl Report for CalibrationRun {
    type Outputs = CalibrationOutputs;

    fn write(&self, o: &CalibrationOutputs) -> Result<Vec<PathBuf>> {
        check_rig_path(&o.rig)?;
        crate::error::create_parent(&o.rig)?;
        rigfile::write(&o.rig, &self.rig)?;
        let mut written = vec![o.rig.clone()];
        let Some(dir) = &o.draw else {
            return Ok(written);
        };
        crate::error::create_dir(dir)?;
        let (left_cam, right_cam) = match &self.rig {
            Rig::Mono(c) => (*c, None),
            Rig::Stereo(s) => (s.left, Some(s.right)),
        };
        let sets = [
            (&self.images.left, &self.detections.left, Some(left_cam)),
            (
                self.images.right.as_ref().unwrap_or(&self.images.left),
                &self.detections.right,
                right_cam,
            ),
        ];
        for (paths, found, cam) in sets {
            let Some(cam) = cam else { continue };
            for (path, corners) in paths.iter().zip(found) {
                let Some(corners) = corners else { continue };
                let img = read_gray_u8(path)?;
                let reproj: Vec<(f64, f64)> = calibrate::board_pose(&cam, &self.board, corners)
                    .map(|pose| {
                        calibrate::project_board(&cam, &self.board, &pose)
                            .into_iter()
                            .flatten()
                            .collect()
                    })
                    .unwrap_or_default();
                let drawn = draw_corners(&img, &corners.image_px, &reproj);
                let name = path
                    .file_stem()
                    .map_or_else(|| "view".into(), |s| s.to_string_lossy().into_owned());
                let out = dir.join(format!("{name}_corners.png"));
                crate::files::write_rgb(&out, &drawn)?;
                written.push(out);
            }
        }
        Ok(written)
    }

    fn summary(&self, _: &CalibrationOutputs, _: &[PathBuf]) -> serde_json::Value {
        json(&self.report)
    }

    fn text(&self, o: &CalibrationOutputs, _: &[PathBuf]) -> String {
        report_text(&self.report, &o.rig)
    }
}

fn camera_text(out: &mut String, name: &str, c: &CameraReport, images: &[ImageRecord]) {
    use std::fmt::Write as _;
    let (i, d, sd) = (&c.camera.intrinsics, &c.camera.distortion, &c.sd);
    let _ = writeln!(
        out,
        "{name}: {} of {} views, RMS {:.3} px ({} iterations), corners refined {}",
        c.views,
        images.len(),
        c.rms_px,
        c.iterations,
        c.refine_radius_px
            .map_or("not at all".to_string(), |r| format!("over radius {r} px"))
    );
    if !c.refine_trials.is_empty() {
        let tried: Vec<String> = c
            .refine_trials
            .iter()
            .map(|t| {
                format!(
                    "{} px {}",
                    t.radius_px.map_or("off".to_string(), |r| r.to_string()),
                    match (t.rms_px, t.views_kept) {
                        (Some(v), Some(n)) => format!("{v:.3} ({n} views)"),
                        _ => "failed".to_string(),
                    }
                )
            })
            .collect();
        let _ = writeln!(
            out,
            "  refinement radii tried (RMS of the views kept): {}",
            tried.join(", ")
        );
    }
    let _ = writeln!(
        out,
        "  fx {:.3} ± {:.3}  fy {:.3} ± {:.3}  cx {:.3} ± {:.3}  cy {:.3} ± {:.3} px",
        i.fx_px, sd.fx_px, i.fy_px, sd.fy_px, i.cx_px, sd.cx_px, i.cy_px, sd.cy_px
    );
    match d.model {
        LensModel::Pinhole => {
            let _ = writeln!(
                out,
                "  k1 {:.5} ± {:.5}  k2 {:.5} ± {:.5}  p1 {:.6} ± {:.6}  p2 {:.6} ± {:.6}  k3 {:.5} ± {:.5}",
                d.k1, sd.k1, d.k2, sd.k2, d.p1, sd.p1, d.p2, sd.p2, d.k3, sd.k3
            );
        }
        LensModel::Fisheye => {
            let _ = writeln!(
                out,
                "  fisheye (equidistant Kannala–Brandt): k1 {:.5} ± {:.5}  k2 {:.5} ± {:.5}  k3 {:.5} ± {:.5}  k4 {:.5} ± {:.5}",
                d.k1, sd.k1, d.k2, sd.k2, d.k3, sd.k3, d.k4, sd.k4
            );
        }
    }
    if i.skew_px != 0.0 || sd.skew_px > 0.0 {
        let _ = writeln!(out, "  skew {:.4} ± {:.4} px", i.skew_px, sd.skew_px);
    }
    for im in images {
        match (&im.not_found, im.rms_px) {
            (Some(why), _) => {
                let _ = writeln!(out, "  {}  not found: {why}", im.path);
            }
            (None, Some(rms)) => {
                let flag = if im.outlier { "  OUTLIER" } else { "" };
                let bent = if im.looks_bent {
                    format!(
                        "  BENT? ({:.0} % of its residuals follow the board)",
                        100.0 * im.residual_pattern_share.unwrap_or(0.0)
                    )
                } else {
                    String::new()
                };
                let _ = writeln!(out, "  {}  RMS {rms:.3} px{flag}{bent}", im.path);
            }
            (None, None) if im.left_out => {
                let _ = writeln!(
                    out,
                    "  {}  left out: an outlier view (see the warning)",
                    im.path
                );
            }
            (None, None) => {}
        }
    }
}

/// The report as text: board and images, each camera's parameters ± SD and views, the rig.
pub fn report_text(r: &CalibrationReport, output: &Path) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "board {}x{} inner corners, {} mm squares; images {}×{} px; detection {:.2} s, calibration {:.2} s",
        r.board_cols,
        r.board_rows,
        r.square_mm,
        r.image_size_px.0,
        r.image_size_px.1,
        r.detect_s,
        r.calibrate_s
    );
    let name = if r.right.is_some() {
        "left camera"
    } else {
        "camera"
    };
    camera_text(&mut out, name, &r.left, &r.left_images);
    if let Some(rc) = &r.right {
        camera_text(&mut out, "right camera", rc, &r.right_images);
    }
    if let Some(s) = &r.stereo {
        let _ = writeln!(
            out,
            "stereo: {} pairs, RMS {:.3} px, epipolar RMS {:.3} px",
            s.pairs, s.rms_px, s.epipolar_rms_px
        );
        let (t, st) = (s.translation_mm, s.sd_translation_mm);
        let _ = writeln!(
            out,
            "  T = ({:.4} ± {:.4}, {:.4} ± {:.4}, {:.4} ± {:.4}) mm, baseline {:.4} mm",
            t[0], st[0], t[1], st[1], t[2], st[2], s.baseline_mm
        );
        let (a, sa) = (s.rotation_deg, s.sd_rotation_deg);
        let _ = writeln!(
            out,
            "  R = rotation vector ({:.4} ± {:.4}, {:.4} ± {:.4}, {:.4} ± {:.4})°, convergence {:.3}°",
            a[0], sa[0], a[1], sa[1], a[2], sa[2], s.convergence_deg
        );
    }
    for w in &r.warnings {
        let _ = writeln!(out, "warning: {w}");
    }
    let _ = write!(out, "wrote {}", output.display());
    out
}
