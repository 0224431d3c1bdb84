//! Calibration on the real image sets of `data/`, against OpenCV on the same images.
//!
//! Figures of OpenCV 4.14 (`scripts/peers/calib_peers.py`): left RMS 0.409 px, right
//! 0.459 px, stereo 0.448 px; left fx 536.07, fy 536.02, cx 342.37, cy 235.54; right fx
//! 542.35, fy 541.62, cx 328.32, cy 246.95.
//!
//! phyllo's corners have half OpenCV's RMS (0.20 vs 0.41 px). OpenCV's `cornerSubPix` leaves
//! a few gross errors on this set (reprojection residuals up to 4.8 px; phyllo's largest is
//! 0.52 px), which pull its focal length: OpenCV on only its 11 left views without such
//! corners gives fx 533.5, within 0.15 % of phyllo's 532.7, where its full-set figure is
//! 0.63 % away. So the focal lengths are held to 1 % of OpenCV's full-set figures, and the
//! calibration itself is checked exactly by feeding OpenCV's own corners into phyllo's
//! optimiser (`opencv_corners_give_opencv_intrinsics`).

#![allow(
    clippy::unwrap_used,
    clippy::print_stderr,
    reason = "test code: a failed unwrap is a failed test; the figures go to the log"
)]

use std::path::Path;
use std::process::Command;

use phyllo_camera::board::{self, Board, BoardCorners, DetectOptions};
use phyllo_camera::calibrate::{self, CalibrateOptions, Calibration};
use phyllo_testutil::{data_dir, peer_python, peer_script};

mod peers;

fn gray(path: &Path) -> phyllo_image::GrayU8 {
    match phyllo_image::io::read(path).expect("readable image") {
        phyllo_image::io::DynImage::GrayU8(g) => g,
        phyllo_image::io::DynImage::RgbU8(c) => phyllo_image::color::rgb_to_gray(&c),
        other => panic!("{}: unexpected {}", path.display(), other.pixel_type()),
    }
}

fn names(dir: &str, prefix: &str) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(data_dir().join(dir))
        .expect("data directory")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(prefix) && (n.ends_with(".jpg") || n.ends_with(".png")))
        .collect();
    names.sort();
    names
}

/// Detected boards (file name, corners) and the image size.
fn detect_set(dir: &str, prefix: &str, board: &Board) -> (Vec<(String, BoardCorners)>, (u32, u32)) {
    let mut size = (0, 0);
    let mut out = Vec::new();
    for n in names(dir, prefix) {
        let g = gray(&data_dir().join(dir).join(&n));
        size = (g.width() as u32, g.height() as u32);
        match board::detect(&g, board, &DetectOptions::default()) {
            Ok(c) => out.push((n, c)),
            Err(e) => assert!(!e.reason.is_empty(), "{n}: not found without a reason"),
        }
    }
    (out, size)
}

fn calibrate(board: &Board, views: &[(String, BoardCorners)], size: (u32, u32)) -> Calibration {
    let v: Vec<BoardCorners> = views.iter().map(|x| x.1.clone()).collect();
    calibrate::calibrate_camera(board, &v, size.0, size.1, &CalibrateOptions::default())
        .expect("calibration")
}

fn within(a: f64, b: f64, rel: f64) -> bool {
    ((a - b) / b).abs() <= rel
}

#[test]
fn opencv_stereo_set() {
    let board = Board::new(9, 6, 1.0).unwrap();
    let (l, size) = detect_set("opencv_stereo_chessboard_9x6", "left", &board);
    let (r, _) = detect_set("opencv_stereo_chessboard_9x6", "right", &board);
    assert_eq!((l.len(), r.len()), (13, 13), "boards found");
    let (cl, cr) = (calibrate(&board, &l, size), calibrate(&board, &r, size));
    assert!(cl.rms_px <= 0.409 * 1.02, "left RMS {}", cl.rms_px);
    assert!(cr.rms_px <= 0.459 * 1.02, "right RMS {}", cr.rms_px);
    assert!(cl.views.iter().all(|v| !v.outlier), "no outlier views");
    let i = cl.camera.intrinsics;
    assert!(
        within(i.fx_px, 536.073, 0.01) && within(i.fy_px, 536.016, 0.01),
        "{i:?}"
    );
    assert!(
        within(i.cx_px, 342.370, 0.005) && within(i.cy_px, 235.537, 0.01),
        "{i:?}"
    );
    let i = cr.camera.intrinsics;
    assert!(
        within(i.fx_px, 542.355, 0.01) && within(i.fy_px, 541.615, 0.01),
        "{i:?}"
    );
    assert!(
        within(i.cx_px, 328.324, 0.005) && within(i.cy_px, 246.947, 0.01),
        "{i:?}"
    );
    // Standard deviations are small but not zero.
    assert!(cl.sd.fx_px > 0.05 && cl.sd.fx_px < 2.0, "{:?}", cl.sd);

    let pairs: Vec<(BoardCorners, BoardCorners)> = l
        .iter()
        .map(|x| x.1.clone())
        .zip(r.iter().map(|x| x.1.clone()))
        .collect();
    let st = calibrate::calibrate_stereo(
        &board,
        &cl.camera,
        &cr.camera,
        &pairs,
        &CalibrateOptions::default(),
    )
    .expect("stereo calibration");
    assert!(st.rms_px <= 0.448 * 1.02, "stereo RMS {}", st.rms_px);
    // OpenCV: T = (-3.344, 0.042, 0.053) squares.
    let t = st.rig.right_from_left.translation.vector;
    assert!(
        within(t.x, -3.344, 0.01) && t.y.abs() < 0.1 && t.z.abs() < 0.2,
        "{t:?}"
    );
    assert!(st.epipolar_rms_px < 0.3, "epipolar {}", st.epipolar_rms_px);
    assert!(
        st.sd_translation_mm[0] > 0.0 && st.sd_translation_mm[0] < 0.05,
        "{:?}",
        st.sd_translation_mm
    );

    // After rectification the vertical disparity of matched corners is below 0.2 px RMS.
    for keep in [
        phyllo_camera::rectify::Keep::AllPixels,
        phyllo_camera::rectify::Keep::ValidOnly,
    ] {
        let rect = phyllo_camera::rectify::rectify(&st.rig, keep).expect("rectification");
        let (mut sum, mut n) = (0.0, 0);
        for (a, b) in &pairs {
            for (p, q) in a.image_px.iter().zip(&b.image_px) {
                let pl = rect.left_point(p[0], p[1]).unwrap();
                let pr = rect.right_point(q[0], q[1]).unwrap();
                sum += (pl.1 - pr.1).powi(2);
                n += 1;
            }
        }
        let rms = (sum / f64::from(n)).sqrt();
        assert!(rms < 0.2, "{keep:?}: vertical disparity RMS {rms}");
    }
}

#[test]
fn opencv_corners_give_opencv_intrinsics() {
    let glob = data_dir().join("opencv_stereo_chessboard_9x6/left*.jpg");
    let (views, v) = opencv_calibration("9x6", &glob);
    let board = Board::new(9, 6, 1.0).unwrap();
    let c = calibrate::calibrate_camera(&board, &views, 640, 480, &CalibrateOptions::default())
        .unwrap();
    let k = |r: usize, col: usize| v["K"][r][col].as_f64().unwrap();
    let i = c.camera.intrinsics;
    for (ours, theirs) in [
        (i.fx_px, k(0, 0)),
        (i.fy_px, k(1, 1)),
        (i.cx_px, k(0, 2)),
        (i.cy_px, k(1, 2)),
    ] {
        assert!(within(ours, theirs, 1e-4), "{ours} vs OpenCV {theirs}");
    }
    let rms = v["rms"].as_f64().unwrap();
    assert!(
        within(c.rms_px, rms, 1e-3),
        "RMS {} vs OpenCV {rms}",
        c.rms_px
    );
    let k1 = v["dist"][0].as_f64().unwrap();
    assert!(
        (c.camera.distortion.k1 - k1).abs() < 1e-3,
        "k1 {} vs {k1}",
        c.camera.distortion.k1
    );
}

#[test]
fn plantcv_fisheye_boards_are_found() {
    let board = Board::new(19, 13, 1.0).unwrap();
    let (found, _) = detect_set("plantcv_checkerboard_19x13_fisheye", "checkerboard", &board);
    assert_eq!(found.len(), 5);
}

/// OpenCV's corners and calibration of a set of images (scripts/peers/opencv_calibration.py).
fn opencv_calibration(board: &str, glob: &Path) -> (Vec<BoardCorners>, serde_json::Value) {
    let out = std::env::temp_dir().join(format!(
        "phyllo-cv-calib-{}-{board}.json",
        std::process::id()
    ));
    let status = Command::new(peer_python())
        .arg(peer_script("opencv_calibration.py"))
        .arg(board)
        .arg(glob)
        .arg(&out)
        .status()
        .expect("run OpenCV");
    assert!(status.success());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let _ = std::fs::remove_file(&out);
    let views = v["corners"]
        .as_object()
        .unwrap()
        .values()
        .map(|c| BoardCorners {
            image_px: c
                .as_array()
                .unwrap()
                .iter()
                .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
                .collect(),
        })
        .collect();
    (views, v)
}

/// The PlantCV set holds one bent or mis-detected board (checkerboard1.png: 36 px RMS against
/// 3–6 px for the others) that spoils the fit of every view (16.7 px over all five). The
/// robust calibration leaves it out, and on the four views it keeps reaches OpenCV's RMS on
/// the same four views when given OpenCV's corners.
#[test]
fn plantcv_bad_board_is_left_out() {
    let board = Board::new(19, 13, 1.0).unwrap();
    let (found, size) = detect_set("plantcv_checkerboard_19x13_fisheye", "checkerboard", &board);
    let views: Vec<BoardCorners> = found.iter().map(|x| x.1.clone()).collect();
    let calibrate::RobustCalibration {
        kept: c, dropped, ..
    } = calibrate::calibrate_camera_robust(
        &board,
        &views,
        size.0,
        size.1,
        &CalibrateOptions::default(),
    )
    .unwrap();
    let left_out: Vec<&str> = dropped.iter().map(|&k| found[k].0.as_str()).collect();
    assert_eq!(left_out, ["checkerboard1.png"], "left out: {left_out:?}");
    let glob = data_dir().join("plantcv_checkerboard_19x13_fisheye/checkerboard[3579].png");
    let (cv_views, cv) = opencv_calibration("19x13", &glob);
    let cv_rms = cv["rms"].as_f64().unwrap();
    let with_cv_corners = calibrate::calibrate_camera(
        &board,
        &cv_views,
        size.0,
        size.1,
        &CalibrateOptions::default(),
    )
    .unwrap();
    // phyllo's own corners refined over 7 × 7 (radius 3) instead of the default 11 × 11.
    let opts = DetectOptions {
        refine_radius_px: Some(3),
        ..DetectOptions::default()
    };
    let small: Vec<BoardCorners> = names("plantcv_checkerboard_19x13_fisheye", "checkerboard")
        .iter()
        .filter(|n| n.as_str() != "checkerboard1.png")
        .map(|n| {
            let g = gray(
                &data_dir()
                    .join("plantcv_checkerboard_19x13_fisheye")
                    .join(n),
            );
            board::detect(&g, &board, &opts).unwrap()
        })
        .collect();
    let r3 =
        calibrate::calibrate_camera(&board, &small, size.0, size.1, &CalibrateOptions::default())
            .unwrap();
    eprintln!(
        "PlantCV set: phyllo keeps 4 of 5 views; RMS {:.3} px with its corners (refine radius 5), {:.3} px (radius 3), \
         {:.3} px with OpenCV's corners; OpenCV {cv_rms:.3} px",
        c.rms_px, r3.rms_px, with_cv_corners.rms_px
    );
    assert!(
        with_cv_corners.rms_px <= cv_rms * (1.0 + 1e-6),
        "{} vs OpenCV {cv_rms}",
        with_cv_corners.rms_px
    );
    assert!(r3.rms_px <= cv_rms, "{} vs OpenCV {cv_rms}", r3.rms_px);
    // The fisheye model on OpenCV's corners of the four boards: OpenCV's fisheye::calibrate's
    // optimum, and phyllo's own corners and radius choice do no worse than that.
    let fisheye = CalibrateOptions {
        model: phyllo_camera::LensModel::Fisheye,
        ..CalibrateOptions::default()
    };
    let cv_fish = peers::opencv_fisheye(&board, &cv_views, size)["rms"]
        .as_f64()
        .unwrap();
    let fish_cv_corners =
        calibrate::calibrate_camera(&board, &cv_views, size.0, size.1, &fisheye).unwrap();
    let fish_kept: Vec<BoardCorners> = views
        .iter()
        .enumerate()
        .filter(|(k, _)| !dropped.contains(k))
        .map(|(_, v)| v.clone())
        .collect();
    let fish_own =
        calibrate::calibrate_camera(&board, &fish_kept, size.0, size.1, &fisheye).unwrap();
    eprintln!(
        "PlantCV set, fisheye model: {:.3} px with OpenCV's corners (OpenCV fisheye {cv_fish:.3} px), \
         {:.3} px with phyllo's (radius 5)",
        fish_cv_corners.rms_px, fish_own.rms_px
    );
    assert!(
        fish_cv_corners.rms_px <= cv_fish * 1.001,
        "{} vs OpenCV {cv_fish}",
        fish_cv_corners.rms_px
    );
    assert!(c.rms_px < 3.5, "{}", c.rms_px);
}

#[test]
fn wrong_board_size_says_so() {
    let img = gray(&data_dir().join("opencv_stereo_chessboard_9x6/left01.jpg"));
    for (cols, rows) in [(8, 6), (10, 7)] {
        let b = Board::new(cols, rows, 1.0).unwrap();
        let e = board::detect(&img, &b, &DetectOptions::default()).unwrap_err();
        assert!(
            e.reason.contains("board size") || e.reason.contains("found"),
            "{cols}x{rows}: {e}"
        );
    }
}
