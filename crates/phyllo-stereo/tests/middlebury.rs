//! Middlebury scenes scored with `score()` of `scripts/peers/stereo_peers.py` (bad-2 over
//! all ground-truth pixels, an invalid output counting as bad; bad-2 over valid outputs).
//! The seed's settings: C2, 17 × 7, parabola, left-right check (1 px).
//!
//! Bars of the issue: Jadeplant-Q bad-2 ≤ 0.53 and valid ≤ 0.20; Aloe (third size) bad-2 ≤
//! 0.29 and valid ≤ 0.07. OpenCV StereoBM on Jadeplant-Q: 0.67 and 0.16 (same script).

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

use std::path::PathBuf;
use std::process::Command;

use phyllo_image::io::{self, DynImage};
use phyllo_stereo::matcher::{DisparitySpan, MatchParams, match_pair};
use phyllo_testutil::{data, peer_python, peer_script};

/// (bad2, bad2_valid, density) of the seed's matcher on a pair.
fn score(left: &str, right: &str, max_d: i32, gt: &str, gt_scale: f64) -> (f64, f64, f64) {
    let l = io::read_gray_f32(data(left)).unwrap();
    let r = io::read_gray_f32(data(right)).unwrap();
    let p = MatchParams {
        disparities: DisparitySpan::new(0, max_d),
        ..MatchParams::default()
    };
    let d = match_pair(&l, &r, &p).unwrap();
    let out =
        PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("{}.pfm", left.replace('/', "_")));
    io::write(&out, &DynImage::GrayF32(d.disparity)).unwrap();
    let o = Command::new(peer_python())
        .arg(peer_script("stereo_score.py"))
        .arg(data("../bench"))
        .arg(&out)
        .arg(data(gt))
        .arg(gt_scale.to_string())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    (
        v["bad2"].as_f64().unwrap(),
        v["bad2_valid"].as_f64().unwrap(),
        v["density"].as_f64().unwrap(),
    )
}

#[test]
fn jadeplant_quarter() {
    let (bad2, valid, _) = score(
        "middlebury2014_Q_Jadeplant/im0.png",
        "middlebury2014_Q_Jadeplant/im1.png",
        159,
        "middlebury2014_Q_Jadeplant/disp0GT.pfm",
        1.0,
    );
    assert!(
        bad2 <= 0.53 && valid <= 0.20,
        "Jadeplant-Q: bad-2 {bad2:.4}, over valid {valid:.4}"
    );
}

#[test]
fn aloe_third() {
    let (bad2, valid, _) = score(
        "middlebury2006_third_Aloe_Flowerpots/Aloe/view1.png",
        "middlebury2006_third_Aloe_Flowerpots/Aloe/view5.png",
        95,
        "middlebury2006_third_Aloe_Flowerpots/Aloe/disp1.png",
        3.0,
    );
    assert!(
        bad2 <= 0.29 && valid <= 0.07,
        "Aloe: bad-2 {bad2:.4}, over valid {valid:.4}"
    );
}

#[test]
fn tsukuba_teddy_cones_are_sane() {
    let base = "middlebury2001_2003_Tsukuba_Teddy_Cones";
    for (scene, l, r, gt, scale, max_d) in [
        ("Tsukuba", "imL.png", "imR.png", "truedisp.pgm", 16.0, 15),
        ("Teddy", "imL.png", "imR.png", "disp2.png", 4.0, 63),
        ("Cones", "imL.png", "imR.png", "disp2.png", 4.0, 63),
    ] {
        let f = |n: &str| format!("{base}/{scene}/{n}");
        let (bad2, valid, density) = score(&f(l), &f(r), max_d, &f(gt), scale);
        assert!(
            valid < 0.2 && density > 0.4,
            "{scene}: bad-2 {bad2:.3}, valid {valid:.3}, density {density:.3}"
        );
    }
}
