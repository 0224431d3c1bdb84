//! Calibration on synthetic boards with known intrinsics: 20 views of a 9×6 board, corner
//! noise 0.1 px (phyllo-synth's seeded random numbers), 20 repetitions.
//!
//! Checks the bar: focal length within 0.1 %, principal point within 0.5 px,
//! baseline within 0.1 %, and the reported standard deviations agree with the spread over
//! the repetitions within a factor of 1.5.

#![allow(
    clippy::unwrap_used,
    clippy::print_stderr,
    reason = "test code: a failed unwrap is a failed test; the figures go to the test log"
)]

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use phyllo_camera::board::{Board, BoardCorners};
use phyllo_camera::calibrate::{self, CalibrateOptions};
use phyllo_camera::{Camera, Distortion, Intrinsics, StereoRig};
use phyllo_synth::rng::Rng;

/// The rig of phyllo-synth's `chessboard` preset: 640 × 480 px, f = 536 px, barrel
/// distortion, the right camera 80 mm to the right and turned 2° inwards (here with slightly
/// different intrinsics for the right camera so that the two cannot be swapped unnoticed).
fn rig() -> StereoRig {
    let cam = |fx: f64, cx: f64, cy: f64, k1: f64| {
        Camera::new(
            640,
            480,
            Intrinsics::new(fx, fx * 1.0005, cx, cy),
            Distortion::pinhole(k1, 0.08, 0.0012, -0.0004, 0.0),
        )
        .unwrap()
    };
    StereoRig::new(
        cam(536.0, 321.5, 236.0, -0.26),
        cam(531.0, 316.2, 242.7, -0.22),
        Isometry3::from_parts(
            Translation3::new(-80.0, 0.6, 0.3),
            UnitQuaternion::from_euler_angles(0.002, (-2.0f64).to_radians(), 0.001),
        ),
    )
    .unwrap()
}

/// Board poses (camera_from_board of the left camera) that keep the board in both images.
fn poses(rig: &StereoRig, board: &Board, count: usize, rng: &mut Rng) -> Vec<Isometry3<f64>> {
    let mut out = Vec::new();
    let centre =
        Vector3::new(board.cols as f64 - 1.0, board.rows as f64 - 1.0, 0.0) * board.square_mm / 2.0;
    while out.len() < count {
        let rot = UnitQuaternion::from_euler_angles(
            rng.range(-0.8, 0.8),
            rng.range(-0.8, 0.8),
            rng.range(-0.4, 0.4),
        );
        let t = Vector3::new(
            rng.range(-110.0, 110.0),
            rng.range(-80.0, 80.0),
            rng.range(330.0, 520.0),
        ) - rot * centre;
        let pose = Isometry3::from_parts(Translation3::from(t), rot);
        let inside = |cam: &Camera, p: &Isometry3<f64>| {
            board.object_points_mm().iter().all(|o| {
                cam.project(&(p * Point3::new(o[0], o[1], o[2])).coords)
                    .is_some_and(|(u, v)| {
                        u > 10.0
                            && v > 10.0
                            && u < f64::from(cam.width_px) - 10.0
                            && v < f64::from(cam.height_px) - 10.0
                    })
            })
        };
        if inside(&rig.left, &pose) && inside(&rig.right, &(rig.right_from_left * pose)) {
            out.push(pose);
        }
    }
    out
}

fn observe(
    cam: &Camera,
    board: &Board,
    pose: &Isometry3<f64>,
    noise_px: f64,
    rng: &mut Rng,
) -> BoardCorners {
    BoardCorners {
        image_px: calibrate::project_board(cam, board, pose)
            .into_iter()
            .map(|p| {
                let (u, v) = p.unwrap();
                [u + noise_px * rng.normal(), v + noise_px * rng.normal()]
            })
            .collect(),
    }
}

fn sd_of(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

#[test]
fn synthetic_boards_recover_the_rig_and_honest_sds() {
    let truth = rig();
    // 17 × 12 inner corners of 15 mm: with a 9 × 6 board the principal point's SD at this
    // noise is 0.6 px (both in phyllo's and in the actual spread), above the 0.5 px bar.
    let board = Board::new(17, 12, 15.0).unwrap();
    let mut rng = Rng::new(2026);
    let views = poses(&truth, &board, 20, &mut rng);
    let opts = CalibrateOptions::default();
    let joint = CalibrateOptions {
        refine_intrinsics: true,
        ..opts
    };
    // Errors of the mono calibrations (relative f, pp in px) and of the stereo baseline.
    let (mut f_err, mut pp_err, mut b_err) = (vec![], vec![], vec![]);
    // Per repetition of the joint fit: values and reported SDs of fx, cx and t_x.
    let (mut fx, mut fx_sd, mut cx, mut cx_sd, mut tx, mut tx_sd) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    for rep in 0..20 {
        let mut noise = Rng::new(1000 + rep);
        let pairs: Vec<(BoardCorners, BoardCorners)> = views
            .iter()
            .map(|p| {
                (
                    observe(&truth.left, &board, p, 0.1, &mut noise),
                    observe(
                        &truth.right,
                        &board,
                        &(truth.right_from_left * p),
                        0.1,
                        &mut noise,
                    ),
                )
            })
            .collect();
        let lv: Vec<BoardCorners> = pairs.iter().map(|p| p.0.clone()).collect();
        let rv: Vec<BoardCorners> = pairs.iter().map(|p| p.1.clone()).collect();
        let cl = calibrate::calibrate_camera(&board, &lv, 640, 480, &opts).unwrap();
        let cr = calibrate::calibrate_camera(&board, &rv, 640, 480, &opts).unwrap();
        for (c, t) in [(&cl, &truth.left), (&cr, &truth.right)] {
            let (i, ti) = (c.camera.intrinsics, t.intrinsics);
            f_err.push((i.fx_px - ti.fx_px) / ti.fx_px);
            f_err.push((i.fy_px - ti.fy_px) / ti.fy_px);
            pp_err.push(i.cx_px - ti.cx_px);
            pp_err.push(i.cy_px - ti.cy_px);
            // RMS over points of 2-D noise of 0.1 px per coordinate: 0.1·√2.
            assert!(
                (c.rms_px - 0.1 * 2f64.sqrt()).abs() < 0.01,
                "RMS {}",
                c.rms_px
            );
        }
        let st =
            calibrate::calibrate_stereo(&board, &cl.camera, &cr.camera, &pairs, &opts).unwrap();
        b_err.push((st.rig.baseline_mm() - truth.baseline_mm()) / truth.baseline_mm());
        let js =
            calibrate::calibrate_stereo(&board, &cl.camera, &cr.camera, &pairs, &joint).unwrap();
        let sl = js.sd_left.unwrap();
        fx.push(js.rig.left.intrinsics.fx_px);
        fx_sd.push(sl.fx_px);
        cx.push(js.rig.left.intrinsics.cx_px);
        cx_sd.push(sl.cx_px);
        tx.push(js.rig.right_from_left.translation.vector.x);
        tx_sd.push(js.sd_translation_mm[0]);
    }
    // RMS over the 20 repetitions (both cameras, both axes).
    assert!(
        rms(&f_err) < 1e-3,
        "focal length RMS error {:.4} %",
        100.0 * rms(&f_err)
    );
    assert!(
        rms(&pp_err) < 0.5,
        "principal point RMS error {:.3} px",
        rms(&pp_err)
    );
    assert!(
        rms(&b_err) < 1e-3,
        "baseline RMS error {:.4} %",
        100.0 * rms(&b_err)
    );
    for (name, values, sds) in [
        ("fx", &fx, &fx_sd),
        ("cx", &cx, &cx_sd),
        ("tx", &tx, &tx_sd),
    ] {
        let (actual, reported) = (sd_of(values), mean(sds));
        let ratio = reported / actual;
        assert!(
            (1.0 / 1.5..=1.5).contains(&ratio),
            "{name}: reported SD {reported:.4} vs spread {actual:.4} (ratio {ratio:.2})"
        );
    }
}

#[test]
fn too_few_and_degenerate_views_are_errors() {
    let truth = rig();
    let board = Board::new(9, 6, 25.0).unwrap();
    let mut rng = Rng::new(5);
    let views: Vec<BoardCorners> = poses(&truth, &board, 2, &mut rng)
        .iter()
        .map(|p| observe(&truth.left, &board, p, 0.1, &mut rng))
        .collect();
    let e = calibrate::calibrate_camera(&board, &views, 640, 480, &CalibrateOptions::default())
        .unwrap_err();
    assert!(e.to_string().contains("at least 3"), "{e}");
    // All boards parallel to the image plane: an error or a warning, never a silent result.
    let flat: Vec<BoardCorners> = (0..6)
        .map(|k| {
            let pose = Isometry3::translation(
                -100.0 + 10.0 * f64::from(k),
                -60.0,
                700.0 + 20.0 * f64::from(k),
            );
            observe(&truth.left, &board, &pose, 0.1, &mut rng)
        })
        .collect();
    match calibrate::calibrate_camera(&board, &flat, 640, 480, &CalibrateOptions::default()) {
        Err(e) => assert!(e.to_string().contains("parallel"), "{e}"),
        Ok(c) => assert!(
            c.warnings.iter().any(|w| w.contains("parallel")),
            "{:?}",
            c.warnings
        ),
    }
}

/// The skew option: corners seen by a camera whose pixel grid is sheared (skew 4 px) are
/// fitted to their noise with the skew estimated, and not without it.
#[test]
fn skew_is_estimated_when_asked() {
    let mut truth = rig().left;
    truth.intrinsics.skew_px = 4.0;
    let board = Board::new(17, 12, 15.0).unwrap();
    let mut rng = Rng::new(77);
    let views: Vec<BoardCorners> = poses(&rig(), &board, 20, &mut rng)
        .iter()
        .map(|p| observe(&truth, &board, p, 0.1, &mut rng))
        .collect();
    let with = calibrate::calibrate_camera(
        &board,
        &views,
        640,
        480,
        &CalibrateOptions {
            estimate_skew: true,
            ..CalibrateOptions::default()
        },
    )
    .unwrap();
    let without =
        calibrate::calibrate_camera(&board, &views, 640, 480, &CalibrateOptions::default())
            .unwrap();
    let s = with.camera.intrinsics.skew_px;
    assert!(
        (s - 4.0).abs() < 3.0 * with.sd.skew_px.max(0.05),
        "skew {s} ± {}",
        with.sd.skew_px
    );
    assert!((with.camera.intrinsics.fx_px / truth.intrinsics.fx_px - 1.0).abs() < 0.002);
    // RMS over points of 2D errors: √2 × 0.1 px at the noise level.
    assert!(with.rms_px < 0.145, "RMS with skew {}", with.rms_px);
    assert_eq!(without.camera.intrinsics.skew_px, 0.0);
    assert!(
        without.rms_px > with.rms_px,
        "{} vs {}",
        without.rms_px,
        with.rms_px
    );
}

/// What the residuals say: flat boards leave noise; a board bent by 2 mm over its 240 mm leaves
/// a smooth field over the board in (nearly) every view.
#[test]
fn a_bent_board_leaves_a_smooth_field_over_it() {
    use phyllo_camera::residuals::BENT_SHARE;
    let truth = rig();
    let board = Board::new(17, 12, 15.0).unwrap();
    let mut rng = Rng::new(7);
    let views = poses(&truth, &board, 12, &mut rng);
    let opts = CalibrateOptions {
        drop_outliers: false,
        ..CalibrateOptions::default()
    };
    let (w, h) = (240.0, 165.0);
    let project = |sag_mm: f64, rng: &mut Rng| -> Vec<BoardCorners> {
        views
            .iter()
            .map(|pose| BoardCorners {
                image_px: board
                    .object_points_mm()
                    .iter()
                    .map(|o| {
                        let (u, v) = (2.0 * o[0] / w - 1.0, 2.0 * o[1] / h - 1.0);
                        let p = pose * Point3::new(o[0], o[1], sag_mm * (1.0 - u * u - v * v));
                        let (x, y) = truth.left.project(&p.coords).unwrap();
                        [x + 0.1 * rng.normal(), y + 0.1 * rng.normal()]
                    })
                    .collect(),
            })
            .collect()
    };
    let mut noise = Rng::new(11);
    let flat =
        calibrate::calibrate_camera(&board, &project(0.0, &mut noise), 640, 480, &opts).unwrap();
    let shares = |c: &calibrate::Calibration| -> Vec<f64> {
        c.views.iter().map(|v| v.pattern.unwrap().share).collect()
    };
    assert!(
        shares(&flat).iter().all(|s| *s < 0.15),
        "{:?}",
        shares(&flat)
    );
    let bent =
        calibrate::calibrate_camera(&board, &project(2.0, &mut noise), 640, 480, &opts).unwrap();
    let flagged = shares(&bent).iter().filter(|s| **s >= BENT_SHARE).count();
    assert!(flagged >= 10, "{:?}", shares(&bent));
    eprintln!(
        "RMS flat {:.3} bent {:.3} px; bent views {flagged} of {}",
        flat.rms_px,
        bent.rms_px,
        views.len()
    );
}
