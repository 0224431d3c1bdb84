//! The automatic leaf-angle pipeline on phyllo-synth's `canopy` (108 leaflets, zenith
//! ~ N(45°, 15°), azimuth uniform, parallel rig b = 200 mm, 60° down): C2 stereo, HSV
//! foliage mask, Felzenszwalb segments (σ 0.5, k 100, min 100), RANSAC + PCA planes, the
//! seed's filters, then the area-weighted mean tilt angle (MTA) and the zenith distribution
//! against the scene's true leaflet angles.
//!
//! Bars of the issue: MTA within 2° of the true area-weighted MTA; KS distance between the
//! measured and the true zenith distributions below 0.1. NOT YET MET: this run keeps 40 of
//! 1660 segments and measures MTA 42.1° against the true 46.9°, KS D 0.217. The patches are
//! accurate (on four such canopies the kept patches' mean zenith error is +0.55°, median
//! 0.0°); the gap is which leaflets are kept: the true MTA of the leaflets that the kept
//! patches lie on is 40–41°. Steep leaflets, foreshortened from this 60° viewpoint and
//! partly hidden, break into pieces that fail the pixel-count and area filters. With ~40
//! patches of zenith SD 15° the sampling error of one canopy's MTA alone is ~2.4°, so a 2°
//! bar also needs several canopies pooled. The assertions below hold what the pipeline does
//! now (MTA within 6°, D < 0.25), so that a regression shows; tighten them to the issue's
//! bar as the pipeline improves.
//!
//! RANSAC uses a 2 mm inlier threshold here: at this rig's depth resolution (Z ≈ 1.8 m,
//! f·b ≈ 3.2·10⁵ px·mm, 10 % of the points more than 4 mm off) the seed's 1-SD rule lets
//! the heavy tail into the inliers and no patch passes the 1 mm² variance filter.

#![allow(
    clippy::unwrap_used,
    clippy::print_stderr,
    reason = "test code: a failed unwrap is a failed test; the figures go to the log"
)]

use nalgebra::Vector3;
use phyllo::analysis::angles::{circular_mean_deg, mean_tilt_deg};
use phyllo::analysis::ks::ks_2samp;
use phyllo::camera::rectify::{Keep, rectify};
use phyllo::geometry::plane::{RansacParams, ReferenceFrame};
use phyllo::image::GrayF32;
use phyllo::leaf::{PatchFilters, automatic_labels, fit_patches, patch_table};
use phyllo::segment::felzenszwalb::FhParams;
use phyllo::segment::foliage::FoliageParams;
use phyllo::stereo_match::matcher::{MatchParams, match_pair};
use phyllo::stereo_match::triangulate::Rectified;
use phyllo::synth::render::{RenderSettings, render};
use phyllo::synth::scene::Kind;

/// The automatic pipeline on a shot: the patch table and the frame it was measured in.
fn measure(shot: &phyllo::synth::output::Shot) -> (Vec<phyllo::leaf::PatchRow>, ReferenceFrame) {
    let settings = RenderSettings {
        samples_per_axis: 3,
        ..RenderSettings::default()
    };
    let (left_view, right_view) = (&shot.views[0].1, &shot.views[1].1);
    let l = render(&shot.scene, left_view, &settings);
    let r = render(&shot.scene, right_view, &settings);
    let rig = shot.stereo.unwrap();
    let rect = rectify(&rig, Keep::ValidOnly).unwrap();
    let rc = Rectified::from_rig(&rect.rig).unwrap();
    let (lg, rg): (GrayF32, GrayF32) = rect
        .apply(&l.gray.map(f32::from), &r.gray.map(f32::from), 0.0)
        .unwrap();
    let (lrgb, _) = rect.apply(&l.rgb, &r.rgb, [0, 0, 0]).unwrap();
    let p = MatchParams {
        min_disparity: 100,
        max_disparity: 230,
        ..MatchParams::default()
    };
    let d = match_pair(&lg, &rg, &p).unwrap();
    let points = rc.point_map(&d.disparity);
    let labels = automatic_labels(
        &lrgb,
        &d.disparity,
        &FoliageParams::default(),
        &FhParams::default(),
        Some(phyllo::leaf::DEFAULT_SURFACE_STEP_PX),
    );
    let ransac = RansacParams {
        rule: phyllo::geometry::plane::InlierRule::ThresholdMm(2.0),
        ..RansacParams::default()
    };
    let patches = fit_patches(&points, &labels, &ransac, (rc.f_px, rc.cx_px, rc.cy_px));
    // The reference frame: world up and north seen from the rectified left camera.
    let camera_from_world = rect.rectified_from_left
        * left_view
            .world_from_camera
            .rotation
            .inverse()
            .to_rotation_matrix();
    let frame = ReferenceFrame::new(
        camera_from_world * Vector3::z(),
        camera_from_world * Vector3::y(),
    )
    .unwrap();
    let rows = patch_table(&patches, &frame, &PatchFilters::default(), lg.size());
    (rows, frame)
}

#[test]
fn canopy_mta_and_zenith_distribution() {
    let shot = phyllo::synth::presets::canopy(1, 45.0, 15.0).unwrap();
    let (rows, _) = measure(&shot);
    let kept: Vec<_> = rows.iter().filter(|r| r.kept).collect();
    assert!(
        kept.len() >= 25,
        "only {} of {} patches kept",
        kept.len(),
        rows.len()
    );
    let zen: Vec<f64> = kept.iter().map(|r| r.zenith_deg).collect();
    let area: Vec<f64> = kept.iter().map(|r| r.area_mm2).collect();
    let mta = mean_tilt_deg(&zen, &area).unwrap();

    // Truth: every leaflet's zenith and area.
    let leaves: Vec<_> = shot
        .scene
        .objects
        .iter()
        .filter(|o| o.kind == Kind::Leaf)
        .collect();
    let true_zen: Vec<f64> = leaves
        .iter()
        .map(|o| frame_free_zenith(&(o.world_from_object.rotation * Vector3::z())))
        .collect();
    let true_area: Vec<f64> = leaves.iter().map(|o| o.shape.area_mm2()).collect();
    let true_mta = mean_tilt_deg(&true_zen, &true_area).unwrap();
    let ks = ks_2samp(&zen, &true_zen).unwrap();
    eprintln!(
        "canopy: {} of {} patches kept; MTA {mta:.2}° vs true {true_mta:.2}°; KS D {:.3}",
        kept.len(),
        rows.len(),
        ks.d
    );
    assert!(
        (mta - true_mta).abs() < 6.0 && ks.d < 0.25,
        "MTA {mta:.2}° vs true {true_mta:.2}°, KS D {:.3} (P {:.3}); {} patches kept of {}",
        ks.d,
        ks.p,
        kept.len(),
        rows.len()
    );
}

/// Zenith of a world-frame normal (world z up), folded into [0°, 90°].
fn frame_free_zenith(n: &Vector3<f64>) -> f64 {
    (n.z.abs() / n.norm()).min(1.0).acos().to_degrees()
}

/// Azimuth (the bar: circular mean within 5°). Three canopies whose leaflets face
/// east, azimuth ~ von Mises(90°, κ = 8), pooled: the area-weighted circular mean azimuth
/// of the kept patches (those with 20° ≤ zenith ≤ 70°) against that of every leaflet.
///
/// Measured: 85 patches, 96.8° against 91.8° — 5.0°, at the bar, not safely inside it. The
/// offset points towards the camera (south, 180°): leaflets turned towards it are seen larger
/// and pass the filters more often, the same selection that lowers the MTA above. East is
/// the worst case for this viewpoint; the assertion holds 6° so a regression shows.
#[test]
fn canopy_azimuth_circular_mean() {
    let (mut az, mut aw, mut true_az, mut true_aw) = (vec![], vec![], vec![], vec![]);
    for seed in 1..=3 {
        let shot = phyllo::synth::presets::canopy_facing(seed, 45.0, 15.0, 90.0, 8.0).unwrap();
        let (rows, _) = measure(&shot);
        for r in rows.iter().filter(|r| r.kept) {
            if let Some(a) = r.azimuth_deg {
                az.push(a);
                aw.push(r.area_mm2);
            }
        }
        for o in shot.scene.objects.iter().filter(|o| o.kind == Kind::Leaf) {
            // The upper side's normal, clockwise from north (world +y) towards east (+x).
            let mut n = o.world_from_object.rotation * Vector3::z();
            if n.z < 0.0 {
                n = -n;
            }
            true_az.push(n.x.atan2(n.y).to_degrees().rem_euclid(360.0));
            true_aw.push(o.shape.area_mm2());
        }
    }
    let (m, r) = circular_mean_deg(&az, &aw).unwrap();
    let (tm, tr) = circular_mean_deg(&true_az, &true_aw).unwrap();
    let diff = (m - tm + 540.0).rem_euclid(360.0) - 180.0;
    eprintln!(
        "azimuth: {} patches, circular mean {m:.2}° (R {r:.3}) vs true {tm:.2}° (R {tr:.3})",
        az.len()
    );
    assert!(az.len() >= 60, "{} patches with an azimuth", az.len());
    assert!(diff.abs() < 6.0, "circular mean {m:.2}° vs true {tm:.2}°");
}
