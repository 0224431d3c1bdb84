//! The calibration pipeline: image files → detected boards → camera or stereo calibration,
//! with a report of every image (found or why not, per view RMS, outliers), the parameters
//! with their standard deviations, the settings used and the SHA-256 of every input.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use phyllo_camera::board::{self, Board, BoardCorners, DetectOptions};
use phyllo_camera::calibrate::{self, CalibrateOptions, CameraSd};
use phyllo_camera::rigfile::Rig;
use phyllo_camera::{Camera, CameraError};
use phyllo_image::{GrayU8, ImageError, RgbU8};
use serde::Serialize;

/// What can go wrong in a pipeline of the `phyllo` facade.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An input image could not be read.
    #[error("{}: {source}", path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: ImageError,
    },
    /// Camera model, rig file or calibration error.
    #[error(transparent)]
    Camera(#[from] CameraError),
    /// The inputs do not fit together (sizes, counts, names).
    #[error("{0}")]
    Input(String),
}

/// Reads an image as 8-bit gray (RGB is converted with BT.601 weights; 16-bit and float
/// images are scaled to their range).
pub fn read_gray_u8(path: &Path) -> Result<GrayU8, Error> {
    read_dyn(path).map(|img| gray_u8_of(&img))
}

/// An image as 8-bit RGB (gray replicated into the three channels, converted as in
/// [`read_gray_u8`]).
pub fn read_rgb_u8(path: &Path) -> Result<RgbU8, Error> {
    read_dyn(path).map(|img| rgb_u8_of(&img))
}

fn read_dyn(path: &Path) -> Result<phyllo_image::io::DynImage, Error> {
    phyllo_image::io::read(path).map_err(|source| Error::Image {
        path: path.to_path_buf(),
        source,
    })
}

/// An image as 8-bit gray: RGB by BT.601 weights, 16-bit and float scaled to their range.
pub fn gray_u8_of(img: &phyllo_image::io::DynImage) -> GrayU8 {
    use phyllo_image::io::DynImage;
    match img {
        DynImage::GrayU8(g) => g.clone(),
        DynImage::RgbU8(c) => phyllo_image::color::rgb_to_gray(c),
        other => {
            let f = other.to_gray_f32();
            let (lo, hi) = f.finite_range().unwrap_or((0.0, 1.0));
            let scale = if hi > lo { 255.0 / (hi - lo) } else { 1.0 };
            f.to_u8_scaled(scale, -lo * scale)
        }
    }
}

/// An image as 8-bit RGB: RGB as it is, anything else through [`gray_u8_of`].
pub fn rgb_u8_of(img: &phyllo_image::io::DynImage) -> RgbU8 {
    match img {
        phyllo_image::io::DynImage::RgbU8(c) => c.clone(),
        other => gray_u8_of(other).map(|v| [v, v, v]),
    }
}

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
    corners: Result<BoardCorners, String>,
}

/// The SHA-256 of a file (hex), its errors as [`Error::Image`] naming the file: the input
/// hash every pipeline records.
pub(crate) fn file_hash(path: &Path) -> Result<String, Error> {
    crate::inspect::file_sha256(path).map_err(|source| Error::Image {
        path: path.to_path_buf(),
        source,
    })
}

fn detect_one(p: &Path, board: &Board, options: &DetectOptions) -> Result<Detected, Error> {
    let sha256 = file_hash(p)?;
    let img = read_gray_u8(p)?;
    let size = (img.width() as u32, img.height() as u32);
    Ok(Detected {
        path: p.to_path_buf(),
        size,
        sha256,
        corners: board::detect(&img, board, options).map_err(|e| e.reason),
    })
}

/// Detects boards in all images, a few at a time on plain threads: the detector itself
/// runs on rayon's pool, whose workers must not be the ones waiting for it.
fn detect_all(
    paths: &[PathBuf],
    board: &Board,
    options: &DetectOptions,
) -> Result<Vec<Detected>, Error> {
    let workers = std::thread::available_parallelism()
        .map_or(2, usize::from)
        .min(paths.len())
        .max(1);
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Detected, Error>>>> =
        Mutex::new((0..paths.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(p) = paths.get(k) else { break };
                    let r = detect_one(p, board, options);
                    if let Ok(mut all) = results.lock() {
                        all[k] = Some(r);
                    }
                }
            });
        }
    });
    results
        .into_inner()
        .map_err(|_| Error::Input("a detection thread failed".into()))?
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err(Error::Input("an image was not processed".into()))))
        .collect()
}

fn pair_key(path: &Path) -> String {
    path.file_name()
        .map(|n| {
            n.to_string_lossy()
                .to_lowercase()
                .replace("right", "")
                .replace("left", "")
        })
        .unwrap_or_default()
}

/// Runs detection and calibration; returns the rig, the report and the detections.
pub fn calibrate_images(
    input: &CalibrationInput,
) -> Result<(Rig, CalibrationReport, Detections), Error> {
    if input.left.is_empty() {
        return Err(Error::Input("no (left) images given".into()));
    }
    let t0 = Instant::now();
    let left = detect_all(&input.left, &input.board, &input.detect)?;
    let right = match &input.right {
        Some(r) if r.is_empty() => return Err(Error::Input("no right images given".into())),
        Some(r) => detect_all(r, &input.board, &input.detect)?,
        None => Vec::new(),
    };
    let detect_s = t0.elapsed().as_secs_f64();
    let size = left[0].size;
    for d in left.iter().chain(&right) {
        if d.size != size {
            return Err(Error::Input(format!(
                "{} is {}×{} px, but {} is {}×{} px: all images of a calibration must have one size",
                d.path.display(),
                d.size.0,
                d.size.1,
                left[0].path.display(),
                size.0,
                size.1
            )));
        }
    }
    let t1 = Instant::now();
    let mono = |set: &[Detected],
                what: &str|
     -> Result<(calibrate::Calibration, Vec<usize>), Error> {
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
            return Err(Error::Input(format!(
                "{what}: the board was found in {} of {} images; calibration needs at least 3{}{}",
                views.len(),
                set.len(),
                if reasons.is_empty() {
                    ""
                } else {
                    ". Not found: "
                },
                reasons.join("; ")
            )));
        }
        let c =
            calibrate::calibrate_camera(&input.board, &views, size.0, size.1, &input.calibrate)?;
        Ok((c, used))
    };
    let (cl, used_l) = mono(&left, "left camera")?;
    let mut warnings: Vec<String> = cl
        .warnings
        .iter()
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
                }
            })
            .collect()
    };
    let camera_report = |c: &calibrate::Calibration| CameraReport {
        camera: c.camera,
        sd: c.sd,
        rms_px: c.rms_px,
        views: c.views.len(),
        iterations: c.iterations,
    };
    let settings = format!(
        "detector: calib-targets {} ChESS grid, refine radius {:?} px, timeout {:.1} s; \
         fix_k3 {}, fix_tangential {}, refine_intrinsics {}, outlier sigmas {}",
        "0.16.1",
        input.detect.refine_radius_px,
        input.detect.timeout.as_secs_f64(),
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
            left: camera_report(&cl),
            right: None,
            stereo: None,
            warnings,
            detect_s,
            calibrate_s: t1.elapsed().as_secs_f64(),
            settings,
        };
        return Ok((Rig::Mono(cl.camera), report, detections));
    }
    let (cr, used_r) = mono(&right, "right camera")?;
    warnings.extend(cr.warnings.iter().map(|w| format!("right camera: {w}")));
    // Pairs: by name where the names pair up, else by order.
    let by_name: Vec<(usize, usize)> = (0..left.len())
        .filter_map(|i| {
            let key = pair_key(&left[i].path);
            right
                .iter()
                .position(|d| pair_key(&d.path) == key)
                .map(|j| (i, j))
        })
        .collect();
    let pairing: Vec<(usize, usize)> = if by_name.len() == left.len().min(right.len()) {
        by_name
    } else if left.len() == right.len() {
        (0..left.len()).map(|i| (i, i)).collect()
    } else {
        return Err(Error::Input(format!(
            "{} left and {} right images whose names do not pair up (leftNN ↔ rightNN)",
            left.len(),
            right.len()
        )));
    };
    let pairs: Vec<(BoardCorners, BoardCorners)> = pairing
        .iter()
        .filter_map(|&(i, j)| match (&left[i].corners, &right[j].corners) {
            (Ok(a), Ok(b)) => Some((a.clone(), b.clone())),
            _ => None,
        })
        .collect();
    if pairs.len() < 3 {
        return Err(Error::Input(format!(
            "the board was found in both images of {} pairs; stereo calibration needs at least 3",
            pairs.len()
        )));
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
    let mut left_report = camera_report(&cl);
    let mut right_report = camera_report(&cr);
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
