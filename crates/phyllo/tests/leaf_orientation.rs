//! A leaflet's orientation from its midvein (the seed's §5.1; issue 24): phyllo-synth's
//! leaflet scene (a reference plate, a converging rig 45° above the horizon) with the leaflet
//! posed as the dissertation's drooping leaflets are: midvein tipped down, rolled about the
//! midvein, and once folded along it. `phyllo leaf-angles`'s pipeline (rectify, C2, manual
//! region with a base and a tip) must give the signed midvein inclination within 1°, the
//! midvein's bearing within 2°, the roll within 1° (4° on a folded leaflet) and the dihedral
//! angle between the halves within 6°.

#![allow(
    clippy::unwrap_used,
    clippy::print_stderr,
    reason = "test code: a failed unwrap is a failed test; the figures go to the test log"
)]

mod common;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use phyllo::formats::rois::Region;
use phyllo::orientation::Orientation;
use phyllo::synth::output::Shot;
use phyllo::synth::render::{RenderSettings, render};
use phyllo::synth::scene::{Kind, Object, Scene};
use phyllo::synth::shape::{Shape, leaf_outline};

const LENGTH_MM: f64 = 80.0;

/// The leaflet's halves (left: +y of the outline, the leaflet's left seen from above with
/// the tip ahead) posed with the midvein along world bearing `bearing_deg`, tipped by
/// `pitch_deg` (negative: tip down), rolled by `roll_deg` and each half folded up by
/// `fold_deg`, pivoting at the midvein's middle at `centre`.
fn posed(
    centre: Point3<f64>,
    bearing_deg: f64,
    pitch_deg: f64,
    roll_deg: f64,
    fold_deg: f64,
) -> [Isometry3<f64>; 2] {
    // Object frame: midvein along +x from the base (x = 0) to the tip, left half at +y.
    // World: x east, y north, z up. Heading: +x to the bearing (clockwise from north).
    let heading =
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), (90.0 - bearing_deg).to_radians());
    let pitch = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -pitch_deg.to_radians());
    let roll = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll_deg.to_radians());
    let fold = |side: f64| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), side * fold_deg.to_radians())
    };
    let base = Isometry3::from_parts(Translation3::from(centre.coords), heading * pitch * roll)
        * Isometry3::translation(-LENGTH_MM / 2.0, 0.0, 0.0);
    // The left half (+y) turns about +x by +fold to rise, the right one by −fold.
    [
        base * Isometry3::from_parts(Translation3::identity(), fold(1.0)),
        base * Isometry3::from_parts(Translation3::identity(), fold(-1.0)),
    ]
}

fn measure(
    shot: &Shot,
    bearing_deg: f64,
    pitch_deg: f64,
    roll_deg: f64,
    fold_deg: f64,
) -> Orientation {
    let template = shot
        .scene
        .objects
        .iter()
        .find(|o| o.kind == Kind::Leaf)
        .unwrap()
        .clone();
    let centre = Point3::new(0.0, 0.0, 120.0);
    let poses = posed(centre, bearing_deg, pitch_deg, roll_deg, fold_deg);
    let outline = leaf_outline(LENGTH_MM, 42.0, false, 48);
    // Each half: from the base along its edge to the tip, closed along the midvein.
    let half = |left: bool| -> Vec<[f64; 2]> {
        let mut edge: Vec<[f64; 2]> = outline
            .iter()
            .filter(|p| if left { p[1] > 0.0 } else { p[1] < 0.0 })
            .copied()
            .collect();
        edge.sort_by(|a, b| a[0].total_cmp(&b[0]));
        let mut h = vec![[0.0, 0.0]];
        h.extend(edge);
        h.push([LENGTH_MM, 0.0]);
        h
    };
    let mut objects: Vec<Object> = shot
        .scene
        .objects
        .iter()
        .filter(|o| o.kind != Kind::Leaf)
        .cloned()
        .collect();
    for (k, left) in [true, false].into_iter().enumerate() {
        objects.push(Object {
            id: template.id + k as u16,
            name: format!("leaflet half {k}"),
            shape: Shape::Polygon {
                outline: half(left),
            },
            world_from_object: poses[k],
            ..template.clone()
        });
    }
    let scene = Scene::new(objects, shot.scene.light, shot.scene.background);
    let settings = RenderSettings {
        samples_per_axis: 2,
        ..RenderSettings::default()
    };
    let (lv, rv) = (&shot.views[0].1, &shot.views[1].1);
    let (l, r) = (render(&scene, lv, &settings), render(&scene, rv, &settings));
    // The manual region and the midvein's ends in the left image, as a user would click them.
    let cam_from_world = lv.world_from_camera.inverse();
    let px = |pose: &Isometry3<f64>, p: [f64; 2]| {
        let w = pose * Point3::new(p[0], p[1], 0.0);
        let (u, v) = lv.camera.project(&(cam_from_world * w).coords).unwrap();
        [u, v]
    };
    let mut polygon: Vec<[f64; 2]> = outline
        .iter()
        .map(|p| px(if p[1] >= 0.0 { &poses[0] } else { &poses[1] }, *p))
        .collect();
    polygon.dedup();
    let region = Region {
        id: "leaflet".into(),
        polygon,
        base: Some(px(&poses[0], [0.0, 0.0])),
        tip: Some(px(&poses[0], [LENGTH_MM, 0.0])),
    };
    common::region_orientation(shot, &l, &r, region)
}

#[test]
fn drooping_rolled_and_folded_leaflets() {
    let shots = phyllo::synth::presets::leaflet_pairs(1).unwrap();
    let shot = shots
        .iter()
        .find(|s| s.name == "zenith_40_elevation_45")
        .unwrap();
    // (bearing, pitch, roll, fold), the expected dihedral angle and the roll's tolerance: a
    // folded leaflet's roll comes from its halves' planes, which stereo tilts by 2.5–3.5° each
    // at their outer edges (a flat leaflet reads 181–185°), so it is looser there.
    for (bearing, pitch, roll, fold, dihedral, roll_tol) in [
        (180.0, -45.0, 0.0, 0.0, 180.0, 1.0),
        (200.0, -30.0, 15.0, 0.0, 180.0, 1.0),
        (160.0, -20.0, -10.0, 20.0, 140.0, 4.0),
    ] {
        let o = measure(shot, bearing, pitch, roll, fold);
        eprintln!("bearing {bearing}°, pitch {pitch}°, roll {roll}°, fold {fold}°: {o:?}");
        assert!(
            (o.midvein_inclination_deg - pitch).abs() < 1.0,
            "inclination {} for {pitch}",
            o.midvein_inclination_deg
        );
        assert!(
            (o.roll_deg.unwrap() - roll).abs() < roll_tol,
            "roll {:?} for {roll}",
            o.roll_deg
        );
        assert!(
            (o.midvein_azimuth_deg.unwrap() - bearing).abs() < 2.0,
            "bearing {:?} for {bearing}",
            o.midvein_azimuth_deg
        );
        assert!(
            (o.dihedral_deg.unwrap() - dihedral).abs() < 6.0,
            "dihedral {:?} for {dihedral}",
            o.dihedral_deg
        );
        assert!((o.midvein_length_mm - LENGTH_MM).abs() < 2.0, "{o:?}");
    }
}
