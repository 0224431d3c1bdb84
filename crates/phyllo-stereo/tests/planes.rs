//! Sub-pixel accuracy on synthetic textured planes, fronto-parallel and slanted, and depth
//! through triangulation.
//!
//! The pair is rendered analytically: the left image samples a smooth texture T at (x, y);
//! a plane with disparity d(x) = d0 + g·x (left pixel coordinates) puts the left pixel x at
//! x_r = x − d(x) in the right image, so the right image is T((x_r + d0)/(1 − g), y) — exact
//! at every sub-pixel shift.

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

use nalgebra::Point3;
use phyllo_camera::{Camera, Distortion, Intrinsics, StereoRig};
use phyllo_image::GrayF32;
use phyllo_stereo::matcher::{Criterion, DisparitySpan, MatchParams, Window, match_pair};
use phyllo_stereo::triangulate::{Rectified, triangulate_rays};

fn texture(x: f64, y: f64) -> f64 {
    // Band-limited (periods ≥ 3 px) so that bilinear-free sampling is meaningful.
    let w = [
        (0.61, 0.23, 0.3, 22.0),
        (0.27, 0.71, 1.1, 18.0),
        (1.13, 0.37, 2.0, 12.0),
        (0.43, 1.29, 0.7, 10.0),
        (1.57, 0.91, 1.9, 8.0),
        (0.19, 0.11, 2.5, 25.0),
        (0.83, 1.61, 0.2, 9.0),
    ];
    120.0
        + w.iter()
            .map(|&(a, b, p, amp)| amp * (a * x + b * y + p).sin())
            .sum::<f64>()
}

fn plane_pair(w: usize, h: usize, d0: f64, g: f64) -> (GrayF32, GrayF32) {
    let l = GrayF32::from_fn(w, h, |x, y| texture(x as f64, y as f64) as f32);
    let r = GrayF32::from_fn(w, h, |x, y| {
        texture((x as f64 + d0) / (1.0 - g), y as f64) as f32
    });
    (l, r)
}

fn errors(d0: f64, g: f64, criterion: Criterion) -> (f64, usize) {
    let (w, h) = (240, 80);
    let (l, r) = plane_pair(w, h, d0, g);
    let p = MatchParams {
        disparities: DisparitySpan::new(0, 40),
        criterion,
        ..MatchParams::default()
    };
    let d = match_pair(&l, &r, &p).unwrap();
    let (mut sum, mut n) = (0.0, 0);
    for y in 10..h - 10 {
        for x in 60..w - 20 {
            let v = d.disparity[(x, y)];
            if v.is_finite() {
                sum += (f64::from(v) - (d0 + g * x as f64)).powi(2);
                n += 1;
            }
        }
    }
    ((sum / n as f64).sqrt(), n)
}

#[test]
fn subpixel_disparity_on_planes() {
    for criterion in [Criterion::C2, Criterion::Zncc] {
        for (d0, g) in [
            (12.3, 0.0),
            (17.75, 0.0),
            (20.5, 0.0),
            (8.2, 0.03),
            (25.4, -0.04),
        ] {
            let (rms, n) = errors(d0, g, criterion);
            assert!(
                n > 9_000,
                "{criterion:?} d0 {d0} g {g}: only {n} of 9600 pixels valid"
            );
            assert!(rms < 0.1, "{criterion:?} d0 {d0} g {g}: RMS {rms:.4} px");
        }
    }
}

#[test]
fn depth_within_two_tenths_of_a_percent() {
    let cam = Camera::new(
        240,
        80,
        Intrinsics::new(800.0, 800.0, 119.5, 39.5),
        Distortion::NONE,
    )
    .unwrap();
    let rig = StereoRig::parallel(cam, 60.0).unwrap();
    let rect = Rectified::from_rig(&rig).unwrap();
    for d0 in [16.0, 24.37] {
        // Fronto-parallel plane at Z = f·b/d0.
        let (l, r) = plane_pair(240, 80, d0, 0.0);
        let p = MatchParams {
            disparities: DisparitySpan::new(0, 40),
            ..MatchParams::default()
        };
        let d = match_pair(&l, &r, &p).unwrap();
        let z_true = 800.0 * 60.0 / d0;
        let points = rect.point_map(&d.disparity);
        let mut errs: Vec<f64> = points
            .as_slice()
            .iter()
            .filter(|p| p[2].is_finite())
            .map(|p| (f64::from(p[2]) - z_true).abs() / z_true)
            .collect();
        errs.sort_by(f64::total_cmp);
        let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
        assert!(
            errs.len() > 10_000 && rms < 2e-3,
            "d0 {d0}: depth RMS {:.4} % over {}",
            100.0 * rms,
            errs.len()
        );
        // X and Y follow the pixel rays.
        let (x, y) = (150, 50);
        let pt = points[(x, y)];
        let z = f64::from(pt[2]);
        assert!((f64::from(pt[0]) - (x as f64 - 119.5) * z / 800.0).abs() < 1e-3 * z);
        assert!((f64::from(pt[1]) - (y as f64 - 39.5) * z / 800.0).abs() < 1e-3 * z);
    }
}

#[test]
fn middlebury_doffs_and_general_rays() {
    // Middlebury Jadeplant's calibration: Z = f·b/(d + doffs).
    let calib = phyllo_camera::middlebury::read(
        &std::env::var_os("PHYLLO_DATA_DIR")
            .map_or_else(
                || std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data"),
                std::path::PathBuf::from,
            )
            .join("middlebury2014_Q_Jadeplant/calib.txt"),
    )
    .unwrap();
    let rect = Rectified::from_rig(&calib.rig).unwrap();
    assert!((rect.doffs_px - calib.doffs_px).abs() < 1e-9);
    let z = rect.depth_mm(100.0);
    assert!(
        (f64::from(z) - 1823.297 * 380.135 / (100.0 + 201.044)).abs() < 1e-2 * f64::from(z) * 1e-3
    );

    // A general rig: project known points, triangulate them back.
    let cam = |fx: f64, k1: f64| {
        Camera::new(
            640,
            480,
            Intrinsics::new(fx, fx * 1.002, 322.0, 241.0),
            Distortion::pinhole(k1, 0.05, 0.0005, -0.0003, 0.0),
        )
        .unwrap()
    };
    let rig = StereoRig::new(
        cam(540.0, -0.25),
        cam(530.0, -0.2),
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(-90.0, 2.0, 3.0),
            nalgebra::UnitQuaternion::from_euler_angles(0.01, -0.08, 0.004),
        ),
    )
    .unwrap();
    for p in [
        [0.0, 0.0, 800.0],
        [-120.0, 60.0, 1000.0],
        [80.0, -50.0, 650.0],
    ] {
        let pl = Point3::new(p[0], p[1], p[2]);
        let a = rig.left.project(&pl.coords).unwrap();
        let b = rig
            .right
            .project(&(rig.right_from_left * pl).coords)
            .unwrap();
        let (q, gap) = triangulate_rays(&rig, a, b).unwrap();
        assert!(
            (q - pl).norm() < 1e-6 * p[2] && gap < 1e-6,
            "{q} vs {pl}, gap {gap}"
        );
        // A 0.5 px error along y shows as a gap between the rays.
        let (_, gap) = triangulate_rays(&rig, a, (b.0, b.1 + 0.5)).unwrap();
        assert!(gap > 0.1, "gap {gap}");
    }
}

#[test]
fn bad_input_is_a_clear_error() {
    let img = GrayF32::from_fn(64, 32, |x, y| texture(x as f64, y as f64) as f32);
    let small = GrayF32::new(60, 32, 1.0);
    let p = MatchParams {
        disparities: DisparitySpan::new(0, 20),
        ..MatchParams::default()
    };
    let e = match_pair(&img, &small, &p).unwrap_err().to_string();
    assert!(e.contains("64×32") && e.contains("60×32"), "{e}");
    let e = match_pair(
        &img,
        &img,
        &MatchParams {
            disparities: DisparitySpan::new(0, 63),
            ..p
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("disparity range"), "{e}");
    let e = match_pair(
        &img,
        &img,
        &MatchParams {
            window: Window::new(71, 7),
            ..p
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("window"), "{e}");
    let e = match_pair(
        &img,
        &img,
        &MatchParams {
            window: Window::new(17, 4),
            ..p
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("odd"), "{e}");
    let e = match_pair(
        &img,
        &img,
        &MatchParams {
            disparities: DisparitySpan::new(5, 2),
            ..p
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("minimum"), "{e}");
    let mut nan = img.clone();
    nan[(3, 3)] = f32::NAN;
    let e = match_pair(&nan, &img, &p).unwrap_err().to_string();
    assert!(e.contains("NaN"), "{e}");
    // An unrectified rig is refused for Z = f·b/d.
    let cam = Camera::new(
        64,
        32,
        Intrinsics::new(100.0, 100.0, 32.0, 16.0),
        Distortion {
            k1: -0.1,
            ..Distortion::NONE
        },
    )
    .unwrap();
    let rig = StereoRig::parallel(cam, 10.0).unwrap();
    assert!(
        Rectified::from_rig(&rig)
            .unwrap_err()
            .to_string()
            .contains("rectif")
    );
}
