//! Leaf movement (the seed's §5.1): phyllo-synth's `leaf-movement` leaflet, filmed every
//! 15 min from 00:00 to 10:00, droops from its base and rises again with a 4 h period that
//! shortens to 70 min after sunrise at 06:00. In every pair its zenith is measured (plate and
//! leaflet planes from the renderer's regions) and, as `phyllo leaf-angles` gives it from a
//! manual region with the midvein's base and tip, its signed midvein inclination. The dominant
//! period of both series before and after sunrise comes from the Lomb–Scargle periodogram.
//! Bars of the issue: both periods within 10 %; the signed inclination within 1.5°.

#![allow(
    clippy::unwrap_used,
    clippy::print_stderr,
    reason = "test code: a failed unwrap is a failed test; the figures go to the test log"
)]

mod common;

use nalgebra::Point3;
use phyllo::analysis::series::dominant_period;
use phyllo::formats::rois::Region;
use phyllo::synth::output::Shot;
use phyllo::synth::presets::{leaf_movement_pose, leaf_movement_zenith_deg};
use phyllo::synth::render::{Render, RenderSettings};
use phyllo::synth::shape::leaf_outline;

/// The signed midvein inclination of the shot's leaflet, from a manual region with the
/// midvein's base and tip where a user would click them.
fn signed_inclination(shot: &Shot, zenith: f64, l: &Render, r: &Render) -> f64 {
    let lv = &shot.views[0].1;
    let cam_from_world = lv.world_from_camera.inverse();
    let pose = leaf_movement_pose(zenith);
    let px = |p: [f64; 2]| {
        let w = pose * Point3::new(p[0], p[1], 0.0);
        let (u, v) = lv.camera.project(&(cam_from_world * w).coords).unwrap();
        [u, v]
    };
    let region = Region {
        id: "leaflet".into(),
        polygon: leaf_outline(80.0, 42.0, false, 48)
            .into_iter()
            .map(px)
            .collect(),
        base: Some(px([0.0, 0.0])),
        tip: Some(px([80.0, 0.0])),
    };
    common::region_orientation(shot, l, r, region).midvein_inclination_deg
}

#[test]
fn oscillation_periods_before_and_after_sunrise() {
    let shots = phyllo::synth::presets::leaf_movement(1).unwrap();
    let settings = RenderSettings {
        samples_per_axis: 2,
        ..RenderSettings::default()
    };
    let (mut t, mut zen, mut signed) = (Vec::new(), Vec::new(), Vec::new());
    let (mut err, mut signed_err) = (0.0f64, 0.0f64);
    for (k, shot) in shots.iter().enumerate() {
        let hours = k as f64 * 0.25;
        let zenith = leaf_movement_zenith_deg(hours);
        let (l, r) = common::render_pair(shot, &settings);
        let (m, truth) = common::plate_leaf_dihedral_of(shot, &l, &r);
        let s = signed_inclination(shot, zenith, &l, &r);
        t.push(hours);
        zen.push(m);
        signed.push(s);
        err = err.max((m - truth).abs());
        signed_err = signed_err.max((s + zenith).abs());
    }
    assert!(err < 2.0, "largest zenith error {err:.2}°");
    assert!(
        signed_err < 1.5,
        "largest signed inclination error {signed_err:.2}°"
    );
    assert!(
        signed.iter().all(|s| *s < -30.0),
        "the leaflet droops: {signed:?}"
    );
    for (what, series) in [("zenith", &zen), ("signed inclination", &signed)] {
        let split = |before: bool| -> (Vec<f64>, Vec<f64>) {
            t.iter()
                .zip(series.iter())
                .filter(|(ti, _)| (**ti <= 6.0) == before)
                .map(|(a, b)| (*a, *b))
                .unzip()
        };
        let (tn, zn) = split(true);
        let (td, zd) = split(false);
        let night = dominant_period(&tn, &zn, 1.5, 8.0).unwrap();
        let day = dominant_period(&td, &zd, 0.5, 3.0).unwrap();
        eprintln!(
            "{what}: period {night:.2} h before sunrise, {:.1} min after; largest errors: \
             zenith {err:.2}°, signed inclination {signed_err:.2}°",
            day * 60.0
        );
        assert!(
            (night - 4.0).abs() <= 0.4,
            "{what}: night period {night:.2} h (true 4 h)"
        );
        assert!(
            (day - 70.0 / 60.0).abs() <= 0.1 * 70.0 / 60.0,
            "{what}: day period {:.1} min (true 70 min)",
            day * 60.0
        );
    }
}
