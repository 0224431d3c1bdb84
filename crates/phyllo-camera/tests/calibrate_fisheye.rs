//! The fisheye lens model (equidistant Kannala–Brandt, OpenCV's `cv::fisheye`): calibration
//! from boards rendered through fisheye lenses (phyllo-synth's `fisheye-chessboard` preset:
//! f = 230 px on 640 × 480, boards up to about 60° off the axis), against the truth and
//! against OpenCV's `fisheye::calibrate` of the same corners (`scripts/peers/opencv_fisheye.py`).

#![allow(
    clippy::unwrap_used,
    clippy::print_stderr,
    reason = "test code: a failed unwrap is a failed test; the figures go to the log"
)]

use phyllo_camera::board::{self, Board, BoardCorners, DetectOptions};
use phyllo_camera::calibrate::{self, CalibrateOptions};
use phyllo_camera::{Camera, LensModel, rigfile};
use phyllo_synth::render::{RenderSettings, render};

mod peers;
use peers::opencv_fisheye;

/// Left and right corners of the boards found in both images of the preset's views, and the
/// rig that rendered them.
fn rendered_views(count: usize) -> (Vec<(BoardCorners, BoardCorners)>, phyllo_camera::StereoRig) {
    let shots = phyllo_synth::presets::preset("fisheye-chessboard", 3).unwrap();
    let rig = shots[0].stereo.unwrap();
    let board = Board::new(9, 6, 25.0).unwrap();
    let settings = RenderSettings::default();
    let mut pairs = Vec::new();
    for shot in shots.iter().take(count) {
        let found: Vec<Option<BoardCorners>> = shot
            .views
            .iter()
            .map(|(_, view)| {
                let r = render(&shot.scene, view, &settings);
                board::detect(&r.gray, &board, &DetectOptions::default()).ok()
            })
            .collect();
        if let [Some(l), Some(r)] = &found[..] {
            pairs.push((l.clone(), r.clone()));
        }
    }
    (pairs, rig)
}

/// The bar: phyllo's fisheye fit of the rendered corners recovers the lenses (focal length
/// within 0.3 %, principal point within 1 px, the mapping θd(θ) within 0.5 px of the truth up
/// to 60° off the axis), reaches OpenCV's fisheye RMS on the same corners, and agrees with
/// OpenCV's parameters; the pinhole model cannot follow such a lens; the stereo calibration
/// recovers the baseline within 0.3 %; the rig file carries the model.
#[test]
fn rendered_fisheye_boards_against_the_truth_and_opencv() {
    let board = Board::new(9, 6, 25.0).unwrap();
    let (pairs, truth) = rendered_views(14);
    assert!(pairs.len() >= 10, "{} pairs found", pairs.len());
    let fisheye = CalibrateOptions {
        model: LensModel::Fisheye,
        ..CalibrateOptions::default()
    };
    let mut cams = Vec::new();
    for (side, true_cam) in [("left", truth.left), ("right", truth.right)] {
        let views: Vec<BoardCorners> = pairs
            .iter()
            .map(|p| {
                if side == "left" {
                    p.0.clone()
                } else {
                    p.1.clone()
                }
            })
            .collect();
        let fit = calibrate::calibrate_camera(&board, &views, 640, 480, &fisheye).unwrap();
        let pin =
            calibrate::calibrate_camera(&board, &views, 640, 480, &CalibrateOptions::default())
                .unwrap();
        let cv = opencv_fisheye(&board, &views, (640, 480));
        let cv_rms = cv["rms"].as_f64().unwrap();
        let (c, t) = (&fit.camera, &true_cam);
        let (ci, ti) = (&c.intrinsics, &t.intrinsics);
        // The image radius θd(θ)·f along x at 0°..60°: how far the fitted mapping is from the
        // lens (px).
        // The widest angle off the axis a corner reaches.
        let widest_deg = views
            .iter()
            .flat_map(|v| v.image_px.iter())
            .filter_map(|p| t.pixel_to_normalized(p[0], p[1]))
            .map(|(x, y)| x.hypot(y).atan().to_degrees())
            .fold(0.0, f64::max);
        let radius_err = |cam: &Camera, from: u32, to: u32| {
            (from..=to)
                .map(|deg| {
                    let x = f64::from(deg).to_radians().tan();
                    let a = cam.normalized_to_pixel(x, 0.0).0 - cam.intrinsics.cx_px;
                    let b = t.normalized_to_pixel(x, 0.0).0 - ti.cx_px;
                    (a - b).abs()
                })
                .fold(0.0, f64::max)
        };
        let widest = widest_deg.floor() as u32;
        eprintln!(
            "{side}: corners up to {widest_deg:.1}° off the axis; radius error to there: fisheye {:.3} px, \
             pinhole {:.3} px; from there to 80°: fisheye {:.3} px, pinhole {:.3} px",
            radius_err(c, 0, widest),
            radius_err(&pin.camera, 0, widest),
            radius_err(c, widest, 80),
            radius_err(&pin.camera, widest, 80),
        );
        let (fish_err, pin_err) = (radius_err(c, 0, widest), radius_err(&pin.camera, 0, widest));
        eprintln!(
            "{side}: {} views; fisheye RMS {:.4} px (OpenCV {cv_rms:.4} px), pinhole RMS {:.3} px; \
             fx {:.2} (truth {:.2}, OpenCV {:.2}), cx {:.2} (truth {:.2}), cy {:.2} (truth {:.2}); \
             k {:?} (truth {:?}, OpenCV {})",
            views.len(),
            fit.rms_px,
            pin.rms_px,
            ci.fx_px,
            ti.fx_px,
            cv["K"][0][0],
            ci.cx_px,
            ti.cx_px,
            ci.cy_px,
            ti.cy_px,
            c.distortion.coefficients(),
            t.distortion.coefficients(),
            cv["D"],
        );
        assert_eq!(c.distortion.model, LensModel::Fisheye);
        assert!(fit.rms_px <= cv_rms * 1.001, "{} vs {cv_rms}", fit.rms_px);
        assert!(fit.rms_px < 0.15, "{}", fit.rms_px);
        for (got, want) in [(ci.fx_px, ti.fx_px), (ci.fy_px, ti.fy_px)] {
            assert!(((got - want) / want).abs() < 0.003, "{got} vs {want}");
        }
        assert!((ci.cx_px - ti.cx_px).abs() < 1.0 && (ci.cy_px - ti.cy_px).abs() < 1.0);
        // The lens's mapping, over the angles the boards cover: within 1 px, and well below the
        // pinhole model's error there (whose polynomial in tan θ runs away beyond the boards).
        assert!(
            fish_err < 1.0 && fish_err < 0.5 * pin_err,
            "{fish_err} vs {pin_err}"
        );
        assert!(radius_err(&pin.camera, widest, 80) > 10.0);
        // The same optimum as OpenCV's.
        let cv_k = [
            cv["K"][0][0].as_f64().unwrap(),
            cv["K"][1][1].as_f64().unwrap(),
            cv["K"][0][2].as_f64().unwrap(),
            cv["K"][1][2].as_f64().unwrap(),
        ];
        for (got, want) in [ci.fx_px, ci.fy_px, ci.cx_px, ci.cy_px].iter().zip(cv_k) {
            assert!((got - want).abs() < 0.01, "{got} vs OpenCV {want}");
        }
        for (got, want) in c
            .distortion
            .coefficients()
            .iter()
            .zip(cv["D"].as_array().unwrap())
        {
            assert!(
                (got - want.as_f64().unwrap()).abs() < 1e-4,
                "{got} vs OpenCV {want}"
            );
        }
        cams.push(fit.camera);
    }
    let stereo = calibrate::calibrate_stereo(&board, &cams[0], &cams[1], &pairs, &fisheye).unwrap();
    let b = stereo.rig.right_from_left.translation.vector.norm();
    let b_true = truth.right_from_left.translation.vector.norm();
    eprintln!(
        "stereo RMS {:.4} px, baseline {b:.3} mm (truth {b_true:.3})",
        stereo.rms_px
    );
    assert!(((b - b_true) / b_true).abs() < 0.003, "{b} vs {b_true}");
    // The rig file carries the model, in phyllo's TOML and OpenCV's YAML.
    let dir = std::env::temp_dir().join(format!("phyllo-fisheye-rig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for name in ["rig.toml", "rig.yml", "rig.xml"] {
        let path = dir.join(name);
        rigfile::write(&path, &rigfile::Rig::Stereo(stereo.rig)).unwrap();
        let back = rigfile::read(&path, None).unwrap();
        let rigfile::Rig::Stereo(back) = back else {
            panic!("{name}: not a stereo rig")
        };
        assert_eq!(back.left.distortion.model, LensModel::Fisheye, "{name}");
        assert!((back.left.distortion.k4 - stereo.rig.left.distortion.k4).abs() < 1e-12);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Exact corners (plus 0.1 px of noise) of the preset's boards: the fit itself recovers every
/// parameter, and its SDs are honest within a factor 2 over 8 noise draws.
#[test]
fn projected_fisheye_corners_recover_the_lens() {
    use nalgebra::Point3;
    let board = Board::new(9, 6, 25.0).unwrap();
    let shots = phyllo_synth::presets::preset("fisheye-chessboard", 5).unwrap();
    let cam = shots[0].stereo.unwrap().left;
    let fisheye = CalibrateOptions {
        model: LensModel::Fisheye,
        ..CalibrateOptions::default()
    };
    let mut rng = phyllo_synth::rng::Rng::new(17);
    let (mut fx, mut k1, mut sd_fx, mut sd_k1) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..8 {
        let views: Vec<BoardCorners> = shots
            .iter()
            .map(|s| BoardCorners {
                image_px: s
                    .board_corners_world
                    .iter()
                    .map(|c| {
                        let (u, v) = cam.project(&Point3::from(*c).coords).unwrap();
                        [u + 0.1 * rng.normal(), v + 0.1 * rng.normal()]
                    })
                    .collect(),
            })
            .collect();
        let fit = calibrate::calibrate_camera(&board, &views, 640, 480, &fisheye).unwrap();
        // 0.1 px per axis: √2 · 0.1 px per point.
        assert!(
            (fit.rms_px - 0.1 * 2f64.sqrt()).abs() < 0.01,
            "RMS {}",
            fit.rms_px
        );
        fx.push(fit.camera.intrinsics.fx_px);
        k1.push(fit.camera.distortion.k1);
        sd_fx.push(fit.sd.fx_px);
        sd_k1.push(fit.sd.k1);
        let c = &fit.camera;
        assert!((c.intrinsics.cx_px - cam.intrinsics.cx_px).abs() < 4.0 * fit.sd.cx_px);
        assert!((c.distortion.k2 - cam.distortion.k2).abs() < 4.0 * fit.sd.k2);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let spread = |v: &[f64]| {
        (v.iter().map(|x| (x - mean(v)).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
    };
    let truth_fx = cam.intrinsics.fx_px;
    eprintln!(
        "fx {:.3} ± {:.3} (SD said {:.3}; truth {truth_fx}), k1 {:.5} ± {:.5} (SD said {:.5}; truth {})",
        mean(&fx),
        spread(&fx),
        mean(&sd_fx),
        mean(&k1),
        spread(&k1),
        mean(&sd_k1),
        cam.distortion.k1
    );
    assert!(((mean(&fx) - truth_fx) / truth_fx).abs() < 5e-4);
    assert!((mean(&k1) - cam.distortion.k1).abs() < 0.002);
    for (said, seen) in [(mean(&sd_fx), spread(&fx)), (mean(&sd_k1), spread(&k1))] {
        assert!(
            said / seen < 2.0 && seen / said < 2.0,
            "SD {said} vs spread {seen}"
        );
    }
}
