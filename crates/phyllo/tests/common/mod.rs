//! Shared by the synthetic leaf tests: render a shot, rectify, match, and fit the planes of the
//! reference plate and the leaflet (their pixels from the renderer's labels, as manual regions).

#![allow(clippy::unwrap_used, dead_code, reason = "test helpers")]

use nalgebra::Vector3;
use phyllo::camera::rectify::{Keep, rectify};
use phyllo::formats::rois::Region;
use phyllo::geometry::plane::{RansacParams, dihedral_deg};
use phyllo::image::{GrayF32, Image};
use phyllo::leaf_angles::{LeafAngleConfig, North, Reference, analyze_pair};
use phyllo::orientation::Orientation;
use phyllo::stereo_match::matcher::{DisparitySpan, MatchParams, match_pair};
use phyllo::stereo_match::triangulate::Rectified;
use phyllo::synth::output::Shot;
use phyllo::synth::render::{Render, RenderSettings, render};
use phyllo::synth::scene::Kind;

/// (measured, true) dihedral angle between the shot's reference plate and its leaflet (°).
pub fn plate_leaf_dihedral(shot: &Shot, settings: &RenderSettings) -> (f64, f64) {
    let (l, r) = render_pair(shot, settings);
    plate_leaf_dihedral_of(shot, &l, &r)
}

/// The shot's left and right views rendered.
pub fn render_pair(shot: &Shot, settings: &RenderSettings) -> (Render, Render) {
    let mut views = shot
        .views
        .iter()
        .map(|(_, v)| render(&shot.scene, v, settings));
    (views.next().unwrap(), views.next().unwrap())
}

/// [`plate_leaf_dihedral`] of rendered views.
pub fn plate_leaf_dihedral_of(shot: &Shot, l: &Render, r: &Render) -> (f64, f64) {
    let rig = shot.stereo.unwrap();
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
    let p = MatchParams {
        disparities: DisparitySpan::new(
            ((rc.f_px * rc.baseline_mm / f64::from(z1) * 0.85) as i32 - 8).max(0),
            (rc.f_px * rc.baseline_mm / f64::from(z0) * 1.15) as i32 + 8,
        ),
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
    let measured = dihedral_deg(&normal(plate.id), &normal(leaf.id));
    let truth = dihedral_deg(
        &(leaf.world_from_object.rotation * nalgebra::Vector3::z()),
        &(plate.world_from_object.rotation * nalgebra::Vector3::z()),
    );
    (measured, truth)
}

/// The orientation that `phyllo leaf-angles` gives `region` (its base and tip set) in the
/// shot's rendered pair, with the reference plane and north taken from the truth (world up
/// and north in the left camera's frame).
pub fn region_orientation(shot: &Shot, l: &Render, r: &Render, region: Region) -> Orientation {
    let cam_from_world = shot.views[0].1.world_from_camera.inverse();
    let to_cam = |v: Vector3<f64>| {
        let c = cam_from_world.rotation * v;
        [c.x, c.y, c.z]
    };
    let config = LeafAngleConfig {
        reference: Some(Reference::Normal(to_cam(Vector3::z()))),
        north: Some(North::Vector(to_cam(Vector3::y()))),
        ..LeafAngleConfig::default()
    };
    let res = analyze_pair(
        &l.rgb,
        &r.rgb,
        shot.stereo.as_ref().unwrap(),
        Some(&[region]),
        &config,
    )
    .unwrap();
    assert_eq!(res.orientations.len(), 1);
    res.orientations[0].1.unwrap()
}
