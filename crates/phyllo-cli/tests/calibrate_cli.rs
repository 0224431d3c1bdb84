//! `phyllo calibrate`, `phyllo rectify` and `phyllo stage-angle`, run as a user would, on the
//! OpenCV 9×6 stereo set of `data/`.

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

use std::path::PathBuf;

use phyllo::image::io::{self, DynImage};

mod common;
use common::{phyllo, s, scratch, stderr};

fn set_dir() -> PathBuf {
    phyllo_testutil::data("opencv_stereo_chessboard_9x6")
}

#[test]
fn stereo_calibration_then_rectification() {
    let dir = scratch("calibrate_stereo");
    let (left, right) = (
        s(&set_dir().join("left*.jpg")),
        s(&set_dir().join("right*.jpg")),
    );
    let draw = dir.join("draw");
    for ext in ["toml", "yml", "xml"] {
        let rig = dir.join(format!("rig.{ext}"));
        let out = phyllo(&[
            "--json",
            "calibrate",
            "--board",
            "9x6",
            "--square-mm",
            "1",
            "--left",
            &left,
            "--right",
            &right,
            "-o",
            &s(&rig),
            "--draw",
            &s(&draw),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON report");
        assert_eq!(v["left_images"].as_array().unwrap().len(), 13);
        assert!(
            v["left_images"]
                .as_array()
                .unwrap()
                .iter()
                .all(|im| im["not_found"].is_null())
        );
        assert_eq!(
            v["left_images"][0]["sha256"].as_str().map(str::len),
            Some(64)
        );
        assert!(v["left"]["rms_px"].as_f64().unwrap() < 0.409 * 1.02);
        assert!(v["stereo"]["rms_px"].as_f64().unwrap() < 0.448 * 1.02);
        assert!(v["left"]["sd"]["fx_px"].as_f64().unwrap() > 0.0);
        assert!(rig.is_file(), "{ext}");
    }
    assert!(
        draw.join("left01_corners.png").is_file() && draw.join("right14_corners.png").is_file()
    );

    // Text report: parameters ± SD and one line per view.
    let out = phyllo(&[
        "calibrate",
        "--board",
        "9x6",
        "--square-mm",
        "1",
        "--left",
        &left,
        "-o",
        &s(&dir.join("mono.toml")),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("fx ") && text.contains(" ± ") && text.contains("left07.jpg  RMS"),
        "{text}"
    );

    // Rectify with each rig format; the rectified pair and rig are written.
    for ext in ["toml", "yml", "xml"] {
        let rect = dir.join(format!("rect_{ext}"));
        let out = phyllo(&[
            "--json",
            "rectify",
            "--rig",
            &s(&dir.join(format!("rig.{ext}"))),
            &s(&set_dir().join("left03.jpg")),
            &s(&set_dir().join("right03.jpg")),
            "-o",
            &s(&rect),
        ]);
        assert!(out.status.success(), "{ext}: {}", stderr(&out));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(
            (v["baseline_mm"].as_f64().unwrap() - 3.33).abs() < 0.03,
            "{v}"
        );
        let img = io::read(rect.join("left.png")).unwrap();
        assert_eq!(img.size(), (640, 480));
        assert!(rect.join("rig.toml").is_file() && rect.join("rectify.json").is_file());
    }
    // The rectified images put the corners on the rows that the rectification maps them
    // to, and the two images' rows agree.
    let rect = dir.join("rect_toml");
    let board = phyllo::camera::board::Board::new(9, 6, 1.0).unwrap();
    let opts = phyllo::camera::board::DetectOptions::default();
    let gray = |p: PathBuf| match io::read(p).unwrap() {
        DynImage::GrayU8(g) => g,
        DynImage::RgbU8(c) => phyllo::image::color::rgb_to_gray(&c),
        _ => panic!("8-bit image expected"),
    };
    let detect = |p: PathBuf| {
        phyllo::camera::board::detect(&gray(p), &board, &opts)
            .unwrap()
            .image_px
    };
    let (a, b) = (
        detect(rect.join("left.png")),
        detect(rect.join("right.png")),
    );
    let (a0, b0) = (
        detect(set_dir().join("left03.jpg")),
        detect(set_dir().join("right03.jpg")),
    );
    let phyllo::camera::rigfile::Rig::Stereo(rig) =
        phyllo::camera::rigfile::read(&dir.join("rig.toml"), None).unwrap()
    else {
        panic!("stereo rig expected")
    };
    let r =
        phyllo::camera::rectify::rectify(&rig, phyllo::camera::rectify::Keep::ValidOnly).unwrap();
    let n = a.len() as f64;
    let (mut resample_err, mut dy2) = (0.0, 0.0);
    for k in 0..a.len() {
        let (ml, mr) = (
            r.left_point(a0[k][0], a0[k][1]).unwrap(),
            r.right_point(b0[k][0], b0[k][1]).unwrap(),
        );
        resample_err += ((a[k][1] - ml.1) + (b[k][1] - mr.1)) / (2.0 * n);
        dy2 += (a[k][1] - b[k][1]).powi(2) / n;
    }
    assert!(
        resample_err.abs() < 0.05,
        "rectified images are {resample_err} px off their mapping"
    );
    // This pair has the largest vertical offset of the set (0.13 px mean, from the
    // calibration's residuals); the issue's 0.2 px bar over all pairs is checked in
    // phyllo-camera's tests/calibrate_real.rs.
    assert!(dy2.sqrt() < 0.3, "vertical disparity RMS {} px", dy2.sqrt());
}

/// A fisheye rig, rendered (`synth --preset fisheye-chessboard`), calibrated with
/// `--model fisheye`, and its pair rectified: the rig file carries the model, the focal
/// lengths and baseline match the rendered rig, and the rectified images' rows agree.
#[test]
fn fisheye_calibration_then_rectification() {
    let dir = scratch("calibrate_fisheye");
    let set = dir.join("set");
    let out = phyllo(&[
        "synth",
        "--preset",
        "fisheye-chessboard",
        "--seed",
        "3",
        "--samples",
        "2",
        "-o",
        &s(&set),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let rig_path = dir.join("rig.toml");
    let out = phyllo(&[
        "--json",
        "calibrate",
        "--board",
        "9x6",
        "--square-mm",
        "25",
        "--model",
        "fisheye",
        "--left",
        &s(&set.join("view_*/left.png")),
        "--right",
        &s(&set.join("view_*/right.png")),
        "-o",
        &s(&rig_path),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON report");
    assert!(
        v["left"]["rms_px"].as_f64().unwrap() < 0.15,
        "{}",
        v["left"]
    );
    assert!(
        v["settings"].as_str().unwrap().contains("model fisheye"),
        "{v}"
    );
    let text = std::fs::read_to_string(&rig_path).unwrap();
    assert!(
        text.contains("model = \"fisheye\"") && text.contains("k4"),
        "{text}"
    );
    let read = |p: PathBuf| match phyllo::camera::rigfile::read(&p, None).unwrap() {
        phyllo::camera::rigfile::Rig::Stereo(r) => r,
        phyllo::camera::rigfile::Rig::Mono(_) => panic!("stereo rig expected"),
    };
    let (rig, truth) = (read(rig_path.clone()), read(set.join("view_00/rig.toml")));
    assert_eq!(
        truth.left.distortion.model,
        phyllo::camera::LensModel::Fisheye
    );
    for (got, want) in [
        (rig.left.intrinsics.fx_px, truth.left.intrinsics.fx_px),
        (rig.right.intrinsics.fx_px, truth.right.intrinsics.fx_px),
        (rig.baseline_mm(), truth.baseline_mm()),
    ] {
        assert!(((got - want) / want).abs() < 0.005, "{got} vs {want}");
    }
    // The text report names the model.
    let out = phyllo(&[
        "calibrate",
        "--board",
        "9x6",
        "--square-mm",
        "25",
        "--model",
        "fisheye",
        "--left",
        &s(&set.join("view_*/left.png")),
        "-o",
        &s(&dir.join("mono.yml")),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("fisheye (equidistant Kannala–Brandt)"));
    assert!(
        std::fs::read_to_string(dir.join("mono.yml"))
            .unwrap()
            .contains("fisheye: 1")
    );
    // Rectify a pair whose board is near the axis with the calibrated rig: the board's
    // corners share rows.
    let rect = dir.join("rect");
    let out = phyllo(&[
        "rectify",
        "--rig",
        &s(&rig_path),
        &s(&set.join("view_08/left.png")),
        &s(&set.join("view_08/right.png")),
        "-o",
        &s(&rect),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let board = phyllo::camera::board::Board::new(9, 6, 25.0).unwrap();
    let opts = phyllo::camera::board::DetectOptions::default();
    let detect = |p: PathBuf| match io::read(p).unwrap() {
        DynImage::RgbU8(c) => {
            phyllo::camera::board::detect(&phyllo::image::color::rgb_to_gray(&c), &board, &opts)
                .unwrap()
                .image_px
        }
        _ => panic!("RGB image expected"),
    };
    let (a, b) = (
        detect(rect.join("left.png")),
        detect(rect.join("right.png")),
    );
    // The corners' order may differ by the board's 180° symmetry between the two images.
    let same = (a[0][0] - b[0][0]).abs() + (a[0][1] - b[0][1]).abs()
        < (a[0][0] - b[b.len() - 1][0]).abs() + (a[0][1] - b[b.len() - 1][1]).abs();
    let n = a.len();
    let dy2: f64 = (0..n)
        .map(|k| (a[k][1] - b[if same { k } else { n - 1 - k }][1]).powi(2))
        .sum::<f64>()
        / n as f64;
    assert!(dy2.sqrt() < 0.3, "vertical disparity RMS {} px", dy2.sqrt());
}

#[test]
fn calibration_errors_name_the_problem() {
    let dir = scratch("calibrate_errors");
    let left = s(&set_dir().join("left*.jpg"));
    let run = |args: &[&str]| {
        let out = phyllo(args);
        assert!(!out.status.success(), "{args:?} should fail");
        stderr(&out)
    };
    let rig = s(&dir.join("rig.toml"));
    let none = s(&dir.join("none*.jpg"));
    let two = s(&set_dir().join("left0[12].jpg"));
    // (board, --left pattern, what the error must name): a wrong board size (every image
    // says why), no files, a bad board spec, fewer than 3 usable views.
    let cases: [(&str, &str, &[&str]); 4] = [
        ("8x5", &left, &["found in 0 of 13 images", "left01.jpg"]),
        ("9x6", &none, &["no files match"]),
        ("9by6", &left, &["COLSxROWS"]),
        ("9x6", &two, &["at least 3"]),
    ];
    for (board, pattern, want) in cases {
        let e = run(&[
            "calibrate",
            "--board",
            board,
            "--square-mm",
            "1",
            "--left",
            pattern,
            "-o",
            &rig,
        ]);
        for w in want {
            assert!(e.contains(w), "{board} {pattern}: no {w:?} in {e}");
        }
    }
    // Images of different sizes.
    let small = dir.join("left99.png");
    let img = io::read(set_dir().join("left01.jpg")).unwrap();
    let DynImage::GrayU8(g) = img else {
        panic!("gray JPEG expected")
    };
    let crop = g
        .view(phyllo::image::Rect {
            x: 0,
            y: 0,
            width: 600,
            height: 480,
        })
        .unwrap()
        .to_image();
    io::write(&small, &DynImage::GrayU8(crop)).unwrap();
    for k in ["01", "02", "03"] {
        std::fs::copy(
            set_dir().join(format!("left{k}.jpg")),
            dir.join(format!("left{k}.jpg")),
        )
        .unwrap();
    }
    let e = run(&[
        "calibrate",
        "--board",
        "9x6",
        "--square-mm",
        "1",
        "--left",
        &s(&dir.join("left*")),
        "-o",
        &rig,
    ]);
    assert!(e.contains("one size") && e.contains("left99.png"), "{e}");
    // An unreadable image names the file.
    std::fs::write(dir.join("left98.jpg"), b"\xFF\xD8\xFF not a jpeg").unwrap();
    let e = run(&[
        "calibrate",
        "--board",
        "9x6",
        "--square-mm",
        "1",
        "--left",
        &s(&dir.join("left9*")),
        "-o",
        &rig,
    ]);
    assert!(e.contains("left98.jpg"), "{e}");
    // A rig file with a NaN names the key.
    let bad = dir.join("bad.yml");
    std::fs::write(
        &bad,
        "%YAML:1.0\n---\nM1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ .nan, 0., 320., 0., 500., 240., 0., 0., 1. ]\n\
         D1: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n",
    )
    .unwrap();
    let e = run(&[
        "rectify",
        "--rig",
        &s(&bad),
        &s(&set_dir().join("left01.jpg")),
        &s(&set_dir().join("right01.jpg")),
        "-o",
        &s(&dir.join("r")),
    ]);
    assert!(e.contains("fx") && e.contains("bad.yml"), "{e}");
    // A pair of different sizes.
    let e = run(&[
        "rectify",
        "--rig",
        &s(&bad),
        &s(&set_dir().join("left01.jpg")),
        &s(&small),
        "-o",
        &s(&dir.join("r")),
    ]);
    assert!(e.contains("one size"), "{e}");
}

#[test]
fn stage_angle_measures_a_known_rotation() {
    let dir = scratch("stage_angle");
    let DynImage::GrayU8(g) = io::read(set_dir().join("left01.jpg")).unwrap() else {
        panic!("gray")
    };
    // The second stage position: the content moved 40 px along a line 0.5° below the x axis.
    let a = 0.5f64.to_radians();
    let (dx, dy) = (-40.0 * a.cos(), -40.0 * a.sin());
    let (w, h) = g.size();
    let mx = phyllo::image::GrayF32::from_fn(w, h, |x, _| (x as f64 - dx) as f32);
    let my = phyllo::image::GrayF32::from_fn(w, h, |_, y| (y as f64 - dy) as f32);
    let moved = phyllo::image::resample::remap(&g, &mx, &my, 128).unwrap();
    let second = dir.join("second.png");
    io::write(&second, &DynImage::GrayU8(moved)).unwrap();
    let out = phyllo(&[
        "--json",
        "stage-angle",
        "--board",
        "9x6",
        &s(&set_dir().join("left01.jpg")),
        &s(&second),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let got = v["scanline_angle_deg"].as_f64().unwrap();
    assert!((got - 0.5).abs() < 0.02, "measured {got}°, made 0.5°");
    assert!((v["mean_shift_px"].as_f64().unwrap() - 40.0).abs() < 0.2);
}
