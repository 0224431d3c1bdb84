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

use phyllo::camera::rectify::{Keep, rectify};
use phyllo::geometry::plane::{RansacParams, dihedral_deg};
use phyllo::image::{GrayF32, Image};
use phyllo::stereo_match::matcher::{MatchParams, match_pair};
use phyllo::stereo_match::triangulate::Rectified;
use phyllo::synth::render::{RenderSettings, render};
use phyllo::synth::scene::Kind;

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
        let rig = shot.stereo.unwrap();
        let views: Vec<_> = shot
            .views
            .iter()
            .map(|(_, v)| render(&shot.scene, v, &settings))
            .collect();
        let (l, r) = (&views[0], &views[1]);
        let rect = rectify(&rig, Keep::ValidOnly).unwrap();
        let lg: GrayF32 = l.gray.map(f32::from);
        let rg: GrayF32 = r.gray.map(f32::from);
        let (lr, rr) = rect.apply(&lg, &rg, 0.0).unwrap();
        // Labels into the rectified left image, nearest neighbour.
        let (mx, my) = rect.maps(false);
        let labels = Image::from_fn(lr.width(), lr.height(), |x, y| {
            let (u, v) = (mx[(x, y)].round(), my[(x, y)].round());
            if u >= 0.0 && v >= 0.0 {
                l.labels.get(u as usize, v as usize).map_or(0, u32::from)
            } else {
                0
            }
        });
        // Disparity range from the scene depth (rectified f·b/Z), with a margin.
        let rc = Rectified::from_rig(&rect.rig).unwrap();
        let (z0, z1) = l
            .depth_mm
            .as_slice()
            .iter()
            .filter(|v| v.is_finite())
            .fold((f32::MAX, 0.0f32), |a, &v| (a.0.min(v), a.1.max(v)));
        let d_hi = (rc.f_px * rc.baseline_mm / f64::from(z0) * 1.15) as i32 + 8;
        let d_lo = ((rc.f_px * rc.baseline_mm / f64::from(z1) * 0.85) as i32 - 8).max(0);
        let p = MatchParams {
            min_disparity: d_lo,
            max_disparity: d_hi,
            ..MatchParams::default()
        };
        let d = match_pair(&lr, &rr, &p).unwrap();
        let points = rc.point_map(&d.disparity);
        let patches = phyllo::leaf::fit_patches(
            &points,
            &labels,
            &RansacParams::default(),
            (rc.f_px, rc.cx_px, rc.cy_px),
        );
        let object = |kind: Kind| shot.scene.objects.iter().find(|o| o.kind == kind).unwrap();
        let (plate, leaf) = (object(Kind::Reference), object(Kind::Leaf));
        let normal = |id: u16| {
            patches
                .iter()
                .find(|p| p.id == u32::from(id))
                .and_then(|p| p.plane.as_ref())
                .unwrap()
                .normal
        };
        measured.push(dihedral_deg(&normal(plate.id), &normal(leaf.id)));
        truth.push(dihedral_deg(
            &(leaf.world_from_object.rotation * nalgebra::Vector3::z()),
            &(plate.world_from_object.rotation * nalgebra::Vector3::z()),
        ));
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
