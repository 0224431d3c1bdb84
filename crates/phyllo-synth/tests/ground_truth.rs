//! The ground truth is exact where it can be computed by hand.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use phyllo_camera::corners::refine_corner;
use phyllo_camera::{Camera, Distortion, Intrinsics};
use phyllo_image::filter::{Border, gaussian::gaussian_blur};
use phyllo_image::{GrayF32, Image};
use phyllo_synth::output::zenith_azimuth_deg;
use phyllo_synth::presets::{chessboard, orient, small_baseline};
use phyllo_synth::render::{RenderSettings, View, render};
use phyllo_synth::scene::{Kind, Light, Object, Scene};
use phyllo_synth::shape::Shape;
use phyllo_synth::texture::{Albedo, Texture};
use proptest::prelude::*;

const GRAY: Albedo = Albedo {
    rgb: [0.5, 0.5, 0.5],
    nir: 0.5,
};

fn facing_camera(z_mm: f64) -> Isometry3<f64> {
    // Local +z toward the camera at the origin (world = camera frame).
    Isometry3::from_parts(
        Translation3::new(0.0, 0.0, z_mm),
        UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
    )
}

fn settings(samples: u32) -> RenderSettings {
    RenderSettings {
        samples_per_axis: samples,
        ..RenderSettings::default()
    }
}

fn flat_light() -> Light {
    Light {
        toward_light: [0.0, 0.0, -1.0],
        ambient: 0.3,
        shadows: false,
    }
}

#[test]
fn fronto_parallel_plane_gives_f_b_over_z_and_views_agree() {
    let (f, b, z) = (400.0, 50.0, 2500.0); // disparity exactly 8 px
    let cam = Camera::new(
        320,
        240,
        Intrinsics::new(f, f, 159.5, 119.5),
        Distortion::NONE,
    )
    .expect("camera");
    let plane = Object {
        id: 1,
        name: "plane".into(),
        kind: Kind::Background,
        shape: Shape::Rect {
            width_mm: 20_000.0,
            height_mm: 20_000.0,
        },
        texture: Texture::Noise {
            rgb: [0.6, 0.5, 0.4],
            variation: 0.6,
            feature_mm: 30.0,
            nir: 0.4,
            seed: 3,
        },
        world_from_object: facing_camera(z),
    };
    let scene = Scene::new(vec![plane], flat_light(), GRAY);
    let left = render(
        &scene,
        &View {
            camera: cam,
            world_from_camera: Isometry3::identity(),
        },
        &settings(4),
    );
    let right = render(
        &scene,
        &View {
            camera: cam,
            world_from_camera: Isometry3::translation(b, 0.0, 0.0),
        },
        &settings(4),
    );
    let want = f * b / z;
    for &d in left.depth_mm.as_slice() {
        let disparity = f * b / f64::from(d);
        assert!(
            (disparity - want).abs() <= 1e-6 * want,
            "disparity {disparity} vs {want}"
        );
    }
    // The texture is bound to the surface: the right view is the left one shifted by 8 px.
    let (mut worst, mut sum, mut n) = (0u8, 0u64, 0u64);
    for y in 0..240 {
        for x in 8..320 {
            let (a, c) = (left.gray[(x, y)], right.gray[(x - 8, y)]);
            worst = worst.max(a.abs_diff(c));
            sum += u64::from(a.abs_diff(c));
            n += 1;
        }
    }
    assert!(
        worst <= 1 && (sum as f64 / n as f64) < 0.01,
        "views disagree: worst {worst}, mean {}",
        sum as f64 / n as f64
    );
    assert!(left.labels.as_slice().iter().all(|&l| l == 1));
}

#[test]
fn disc_label_area_converges_to_its_projection() {
    let mut errors = Vec::new();
    for f in [1000.0, 4000.0] {
        let size = (f / 10.0) as u32;
        let c = (f64::from(size) - 1.0) / 2.0 + 0.3;
        let cam = Camera::new(
            size,
            size,
            Intrinsics::new(f, f, c, c - 0.17),
            Distortion::NONE,
        )
        .expect("camera");
        let disc = Object {
            id: 7,
            name: "disc".into(),
            kind: Kind::Disc,
            shape: Shape::Disc { radius_mm: 10.0 },
            texture: Texture::Solid {
                rgb: [0.2, 0.6, 0.2],
                nir: 0.6,
            },
            world_from_object: facing_camera(500.0),
        };
        let scene = Scene::new(vec![disc], flat_light(), GRAY);
        let r = render(
            &scene,
            &View {
                camera: cam,
                world_from_camera: Isometry3::identity(),
            },
            &settings(1),
        );
        let count = r.labels.as_slice().iter().filter(|&&l| l == 7).count() as f64;
        let radius_px = f * 10.0 / 500.0;
        let analytic = std::f64::consts::PI * radius_px * radius_px;
        errors.push((count / analytic - 1.0).abs());
    }
    assert!(
        errors[0] < 0.01,
        "r = 20 px: relative area error {}",
        errors[0]
    );
    assert!(
        errors[1] < 0.002,
        "r = 80 px: relative area error {}",
        errors[1]
    );
}

#[test]
fn chessboard_corners_land_where_the_camera_model_projects_them() {
    let shots = chessboard(11, 9, 6, 25.0, 3).expect("preset");
    let mut errors = Vec::new();
    for shot in &shots {
        for (_, view) in &shot.views {
            let r = render(&shot.scene, view, &settings(6));
            let gray: GrayF32 = r.gray.to_f32();
            let smooth = gaussian_blur(&gray, 0.8, Border::Reflect101).expect("blur");
            let inv = view.world_from_camera.inverse();
            for c in &shot.board_corners_world {
                let (u, v) = view
                    .camera
                    .project(&(inv * Point3::new(c[0], c[1], c[2])).coords)
                    .expect("in front");
                let (lu, lv) = refine_corner(&smooth, (u, v), 5).expect("corner");
                errors.push((lu - u).hypot(lv - v));
            }
        }
    }
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    let worst = errors.iter().copied().fold(0.0, f64::max);
    assert!(errors.len() == 3 * 2 * 54, "{} corners", errors.len());
    assert!(
        rms < 0.06 && worst < 0.2,
        "corner error RMS {rms:.3} px, worst {worst:.3} px"
    );
}

#[test]
fn same_seed_renders_bit_identically() {
    let shot = small_baseline(5, 2, 2.0).expect("preset");
    let s = RenderSettings {
        samples_per_axis: 2,
        noise_sigma: 2.0,
        shot_noise_gain: 0.5,
        vignetting: 0.3,
        ..RenderSettings::default()
    };
    let a = render(&shot.scene, &shot.views[1].1, &s);
    let b = render(
        &small_baseline(5, 2, 2.0).expect("preset").scene,
        &shot.views[1].1,
        &s,
    );
    assert_eq!(a.rgb, b.rgb);
    assert_eq!(a.labels, b.labels);
    assert!(
        a.depth_mm
            .as_slice()
            .iter()
            .zip(b.depth_mm.as_slice())
            .all(|(x, y)| x.to_bits() == y.to_bits())
    );
    let c = render(
        &shot.scene,
        &shot.views[1].1,
        &RenderSettings { seed: 99, ..s },
    );
    assert_ne!(a.rgb, c.rgb, "another noise seed gives other noise");
    let other = small_baseline(6, 2, 2.0).expect("preset");
    assert_ne!(
        render(&other.scene, &other.views[0].1, &s).labels,
        a.labels,
        "another scene seed places objects elsewhere"
    );
    let _: &Image<u16> = &a.labels;
}

proptest! {
    #[test]
    fn orientation_round_trips_through_zenith_and_azimuth(zenith in 0.5f64..89.5, azimuth in 0.0f64..360.0, spin in 0.0f64..360.0) {
        let n = orient(zenith, azimuth, spin) * Vector3::z();
        let (z, a) = zenith_azimuth_deg(&n);
        prop_assert!((z - zenith).abs() < 1e-9);
        let da = (a - azimuth).rem_euclid(360.0);
        prop_assert!(da.min(360.0 - da) < 1e-7, "{a} vs {azimuth}");
        // The downward normal gives the same angles (no adaxial/abaxial distinction).
        let (z2, a2) = zenith_azimuth_deg(&-n);
        prop_assert!((z2 - z).abs() < 1e-12 && (a2 - a).abs() < 1e-9);
    }
}

#[test]
fn look_at_keeps_north_up_in_the_image() {
    // A camera south of the origin looking north and down: east is image right, the far
    // (north) side is image up.
    let cam = Camera::new(
        200,
        200,
        Intrinsics::new(200.0, 200.0, 99.5, 99.5),
        Distortion::NONE,
    )
    .expect("camera");
    let v = View::look_at(
        cam,
        Point3::new(0.0, -1000.0, 1000.0),
        Point3::origin(),
        Vector3::z(),
    );
    let inv = v.world_from_camera.inverse();
    let (ue, _) = cam
        .project(&(inv * Point3::new(100.0, 0.0, 0.0)).coords)
        .expect("east point");
    let (_, vn) = cam
        .project(&(inv * Point3::new(0.0, 100.0, 0.0)).coords)
        .expect("north point");
    assert!(
        ue > 99.5 && vn < 99.5,
        "east at u = {ue}, north at v = {vn}"
    );
}

#[test]
fn plate_discs_grow_at_the_stated_diel_rgr() {
    use phyllo_synth::presets::{plate, plate_area_factor, plate_rgr_percent_per_h};
    let shots = plate(4, 72.0, 1.5).expect("preset");
    assert_eq!(shots.len(), 49);
    let area = |shot: &phyllo_synth::output::Shot| -> f64 {
        shot.scene
            .objects
            .iter()
            .filter(|o| o.name == "disc_12")
            .map(|o| o.shape.area_mm2())
            .sum()
    };
    // RGR from the true areas, 100/Δt · ln(A2/A1) in %/h, over a day step and a night step.
    let rgr = |k: usize| 100.0 / 1.5 * (area(&shots[k + 1]) / area(&shots[k])).ln();
    assert!((rgr(8) - 2.0).abs() < 0.01, "day RGR {}", rgr(8)); // 12:00–13:30
    assert!((rgr(16) - 0.8).abs() < 0.01, "night RGR {}", rgr(16)); // 24:00–25:30
    assert!((area(&shots[48]) / area(&shots[0]) - plate_area_factor(72.0)).abs() < 1e-9);
    assert_eq!(plate_rgr_percent_per_h(5.9), 0.8);
    assert_eq!(plate_rgr_percent_per_h(6.1), 2.0);
}

#[test]
fn leaf_movement_period_shortens_at_sunrise() {
    use phyllo_synth::presets::leaf_movement_zenith_deg as z;
    // Continuous at sunrise, 4 h period before, 70 min after.
    assert!((z(6.0 - 1e-9) - z(6.0 + 1e-9)).abs() < 1e-6);
    assert!((z(1.0) - z(5.0)).abs() < 1e-9);
    assert!((z(7.0) - z(7.0 + 70.0 / 60.0)).abs() < 1e-9);
    assert!((z(7.0) - z(7.5)).abs() > 1.0);
}

#[test]
fn rendered_leaves_pass_the_seed_foliage_bounds_and_cylinder_discs_keep_their_area() {
    use phyllo_image::color::rgb_to_hsv;
    use phyllo_synth::presets::{canopy, cylinder_target};
    let shot = canopy(2, 45.0, 15.0).expect("preset");
    let r = render(&shot.scene, &shot.views[0].1, &settings(1));
    let hsv = rgb_to_hsv(&r.rgb);
    let leaf_ids: std::collections::HashSet<u16> = shot
        .scene
        .objects
        .iter()
        .filter(|o| o.kind == Kind::Leaf)
        .map(|o| o.id)
        .collect();
    let (mut leaf, mut pass) = (0usize, 0usize);
    for (l, [h, s, v]) in r.labels.as_slice().iter().zip(hsv.as_slice()) {
        if leaf_ids.contains(l) {
            leaf += 1;
            // §5.1: H 49°–169°, S 19.6 %–100 %, V 13.7 %–100 %.
            if (49.0..=169.0).contains(h) && *s >= 0.196 && *v >= 0.137 {
                pass += 1;
            }
        }
    }
    assert!(
        leaf > 10_000 && pass as f64 / leaf as f64 > 0.97,
        "{pass} of {leaf} leaf pixels inside the HSV bounds"
    );
    let target = cylinder_target(1).expect("preset");
    for o in target.scene.objects.iter().filter(|o| o.kind == Kind::Disc) {
        assert!(
            (o.shape.area_mm2() / (std::f64::consts::PI * 9.0) - 1.0).abs() < 0.002,
            "{}",
            o.name
        );
    }
    let r = render(&target.scene, &target.views[0].1, &settings(1));
    for o in target.scene.objects.iter().filter(|o| o.kind == Kind::Disc) {
        assert!(r.labels.as_slice().contains(&o.id), "{} is visible", o.name);
    }
}
