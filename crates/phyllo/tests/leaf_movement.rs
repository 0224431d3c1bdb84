//! Leaf movement (the seed's §5.1): phyllo-synth's `leaf-movement` leaflet, filmed every
//! 15 min from 00:00 to 10:00, oscillates with a 4 h period that shortens to 70 min after
//! sunrise at 06:00. Its zenith is measured in every pair (plate and leaflet planes from
//! manual regions) and the dominant period before and after sunrise taken from the
//! Lomb–Scargle periodogram. Bar of the issue: both periods within 10 %.

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

mod common;

use phyllo::analysis::series::dominant_period;
use phyllo::synth::render::RenderSettings;

#[test]
fn oscillation_periods_before_and_after_sunrise() {
    let shots = phyllo::synth::presets::leaf_movement(1).unwrap();
    let settings = RenderSettings {
        samples_per_axis: 2,
        ..RenderSettings::default()
    };
    let (mut t, mut zen, mut err) = (Vec::new(), Vec::new(), 0.0f64);
    for (k, shot) in shots.iter().enumerate() {
        let (m, truth) = common::plate_leaf_dihedral(shot, &settings);
        t.push(k as f64 * 0.25);
        zen.push(m);
        err = err.max((m - truth).abs());
    }
    assert!(err < 2.0, "largest zenith error {err:.2}°");
    let split = |before: bool| -> (Vec<f64>, Vec<f64>) {
        t.iter()
            .zip(&zen)
            .filter(|(ti, _)| (**ti <= 6.0) == before)
            .map(|(a, b)| (*a, *b))
            .unzip()
    };
    let (tn, zn) = split(true);
    let (td, zd) = split(false);
    let night = dominant_period(&tn, &zn, 1.5, 8.0).unwrap();
    let day = dominant_period(&td, &zd, 0.5, 3.0).unwrap();
    assert!(
        (night - 4.0).abs() <= 0.4,
        "night period {night:.2} h (true 4 h)"
    );
    assert!(
        (day - 70.0 / 60.0).abs() <= 0.1 * 70.0 / 60.0,
        "day period {:.1} min (true 70 min)",
        day * 60.0
    );
}
