//! The seed's Fig. 3 accuracy experiment (§5.1) on phyllo-synth's `leaflet-pairs`: a
//! horizontal reference plate and a leaflet inclined 0°–80°, seen by a converging stereo rig
//! (b = 130 mm, 7.6°) from 20°–70° below the horizontal. Rendered, rectified, matched with C2
//! (17 × 7, parabola, left-right check), triangulated; the plate and the leaflet (their
//! pixels from the renderer's labels, as the seed's manual regions) each get a RANSAC + PCA
//! plane; the dihedral angle between the two is regressed on the true inclination.
//!
//! Bar of the issue: slope 1 ± 0.02, mean absolute deviation < 1.0° (the seed: 1.02 and
//! 1.9 ± 0.3°).

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

mod common;

use phyllo::synth::render::RenderSettings;

#[test]
fn dihedral_angles_follow_the_inclination() {
    let shots = phyllo::synth::presets::leaflet_pairs(1).unwrap();
    let settings = RenderSettings {
        samples_per_axis: 3,
        ..RenderSettings::default()
    };
    let (mut truth, mut measured) = (Vec::new(), Vec::new());
    // Every inclination at 45° elevation, plus two at 20° and 70°, keeps the test short.
    let chosen = shots.iter().filter(|s| {
        s.name.ends_with("elevation_45")
            || s.name == "zenith_40_elevation_20"
            || s.name == "zenith_60_elevation_70"
    });
    for shot in chosen {
        let (m, t) = common::plate_leaf_dihedral(shot, &settings);
        measured.push(m);
        truth.push(t);
    }
    // Least-squares slope, and the mean absolute deviation.
    let n = truth.len() as f64;
    let (mx, my) = (
        truth.iter().sum::<f64>() / n,
        measured.iter().sum::<f64>() / n,
    );
    let sxy: f64 = truth
        .iter()
        .zip(&measured)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum();
    let sxx: f64 = truth.iter().map(|x| (x - mx).powi(2)).sum();
    let slope = sxy / sxx;
    let mad = truth
        .iter()
        .zip(&measured)
        .map(|(x, y)| (x - y).abs())
        .sum::<f64>()
        / n;
    assert!(
        (slope - 1.0).abs() <= 0.02 && mad < 1.0,
        "slope {slope:.4}, MAD {mad:.3}°: truth {truth:?}, measured {measured:?}"
    );
}
