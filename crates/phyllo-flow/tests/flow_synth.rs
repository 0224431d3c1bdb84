//! Small-baseline flow on rendered scenes (phyllo-synth): depth accuracy against frames,
//! noise and u_x on textured planes, and the classification on untextured and occluding
//! regions. Bars of issue 7: systematic relative depth error (median over valid pixels)
//! < 0.03 % with 5 frames and < 0.85 % with 3 frames without noise, < 0.2 % (5) and < 1 % (3)
//! with Gaussian noise of 2.5 % of the intensity range; ≥ 95 % of the pixels with a depth
//! error > 5 % rejected.

#![allow(
    clippy::unwrap_used,
    clippy::print_stderr,
    reason = "test code: a failed unwrap is a failed test; the table goes to the test log"
)]

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use phyllo_camera::{Camera, Distortion, Intrinsics};
use phyllo_flow::{FlowClass, FlowParams, depth_map, estimate_flow};
use phyllo_image::GrayF32;
use phyllo_synth::render::{RenderSettings, View, render};
use phyllo_synth::rng::Rng;
use phyllo_synth::scene::{Kind, Light, Object, Scene};
use phyllo_synth::shape::Shape;
use phyllo_synth::texture::{Albedo, Texture};

const F_PX: f64 = 600.0;
const SKY: Albedo = Albedo {
    rgb: [0.55, 0.6, 0.65],
    nir: 0.3,
};

fn camera() -> Camera {
    Camera::new(
        320,
        240,
        Intrinsics::new(F_PX, F_PX, 159.5, 119.5),
        Distortion::NONE,
    )
    .unwrap()
}

fn plane(id: u16, z_mm: f64, tilt_rad: f64, size_mm: f64, texture: Texture) -> Object {
    Object {
        id,
        name: format!("plane_{id}"),
        kind: Kind::Background,
        shape: Shape::Rect {
            width_mm: size_mm,
            height_mm: size_mm,
        },
        texture,
        world_from_object: Isometry3::from_parts(
            Translation3::new(0.0, 0.0, z_mm),
            UnitQuaternion::from_euler_angles(0.0, tilt_rad, 0.0),
        ),
    }
}

fn noise_texture(seed: u64, feature_mm: f64) -> Texture {
    Texture::Noise {
        rgb: [0.5, 0.5, 0.5],
        variation: 0.6,
        feature_mm,
        nir: 0.5,
        seed,
    }
}

/// Five frames `step_mm` apart along x, and the central frame's true depth.
fn render_frames(scene: &Scene, step_mm: f64) -> (Vec<GrayF32>, GrayF32) {
    let settings = RenderSettings::default();
    let mut depth = None;
    let frames = (0..5)
        .map(|k| {
            let view = View {
                camera: camera(),
                world_from_camera: Isometry3::translation((k as f64 - 2.0) * step_mm, 0.0, 0.0),
            };
            let r = render(scene, &view, &settings);
            if k == 2 {
                depth = Some(r.depth_mm.clone());
            }
            r.gray_linear
        })
        .collect();
    (frames, depth.unwrap())
}

fn add_noise(frames: &[GrayF32], sigma: f64, seed: u64) -> Vec<GrayF32> {
    let mut rng = Rng::new(seed);
    frames
        .iter()
        .map(|f| f.map(|v| v + (sigma * rng.normal()) as f32))
        .collect()
}

/// (median signed, median |·|) relative depth error over valid pixels, and the valid share.
fn depth_errors(
    frames: &[GrayF32],
    truth: &GrayF32,
    step_mm: f64,
    params: &FlowParams,
) -> (f64, f64, f64) {
    let flow = estimate_flow(frames, params).unwrap();
    let z = depth_map(&flow, F_PX, step_mm).unwrap();
    let mut signed: Vec<f64> = z
        .as_slice()
        .iter()
        .zip(truth.as_slice())
        .filter(|(e, t)| e.is_finite() && t.is_finite())
        .map(|(e, t)| f64::from(e - t) / f64::from(*t))
        .collect();
    let valid = signed.len() as f64 / z.len() as f64;
    if signed.is_empty() {
        return (f64::NAN, f64::NAN, 0.0);
    }
    signed.sort_by(f64::total_cmp);
    let mut abs: Vec<f64> = signed.iter().map(|e| e.abs()).collect();
    abs.sort_by(f64::total_cmp);
    (signed[signed.len() / 2], abs[abs.len() / 2], valid)
}

/// Noise-free rows: a texture whose finest octave (1.25 mm = 2.5 px) the 4 × 4 supersampling
/// renders without visible aliasing, and the default 2 px window. Noisy rows: a texture twice
/// as fine (the gradient, not the intensity range, sets the signal-to-noise ratio of flow)
/// and a 4 px window.
#[test]
fn depth_accuracy_against_frames_noise_and_flow() {
    let z = 300.0;
    eprintln!(
        "| surface | u_x (px/frame) | frames | noise | texture (mm) | window σ (px) | systematic (median) | median abs | valid |"
    );
    eprintln!("|---|---|---|---|---|---|---|---|---|");
    for (name, tilt) in [
        ("fronto-parallel", 0.0),
        ("slanted 30°", 30f64.to_radians()),
    ] {
        for (noisy, feature_mm, sigma_px) in [(false, 16.0, 2.0), (true, 5.0, 5.0)] {
            let scene = Scene::new(
                vec![plane(1, z, tilt, 1000.0, noise_texture(7, feature_mm))],
                Light {
                    toward_light: [0.2, -0.3, -1.0],
                    ambient: 0.6,
                    shadows: false,
                },
                SKY,
            );
            let params = FlowParams {
                tensor_sigma_px: sigma_px,
                ..FlowParams::default()
            };
            for u in [0.2, 0.5, 1.0] {
                let step = u * z / F_PX;
                let (frames, truth) = render_frames(&scene, step);
                let input = if noisy {
                    let (lo, hi) = frames[2]
                        .as_slice()
                        .iter()
                        .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
                    add_noise(&frames, 0.025 * f64::from(hi - lo), 11)
                } else {
                    frames
                };
                for n in [3usize, 5] {
                    let sub = &input[(5 - n) / 2..(5 + n) / 2];
                    let (sys, abs, valid) = depth_errors(sub, &truth, step, &params);
                    eprintln!(
                        "| {name} | {u} | {n} | {} | {feature_mm} | {sigma_px} | {:.4} % | {:.4} % | {:.2} |",
                        if noisy { "2.5 %" } else { "none" },
                        100.0 * sys,
                        100.0 * abs,
                        valid
                    );
                    let bar = match (n, noisy) {
                        (5, false) => 3e-4,
                        (3, false) => 8.5e-3,
                        (5, true) => 2e-3,
                        _ => 1e-2,
                    };
                    assert!(
                        sys.abs() < bar,
                        "{name}, u {u}, {n} frames, noisy {noisy}: {sys}"
                    );
                    assert!(valid > 0.5, "{name}, u {u}, {n} frames: valid {valid}");
                }
            }
        }
    }
}

#[test]
fn classification_rejects_untextured_and_occluding_regions() {
    // Textured background at 400 mm, a textured occluder at 250 mm and an untextured board at
    // 320 mm; u_x from 0.45 to 0.72 px/frame.
    let mut occluder = plane(2, 250.0, 0.3, 60.0, noise_texture(3, 6.0));
    occluder.world_from_object.translation = Translation3::new(-25.0, 10.0, 250.0);
    let mut board = plane(
        3,
        320.0,
        -0.2,
        70.0,
        Texture::Solid {
            rgb: [0.6, 0.6, 0.6],
            nir: 0.6,
        },
    );
    board.world_from_object.translation = Translation3::new(45.0, -20.0, 320.0);
    let scene = Scene::new(
        vec![
            plane(1, 400.0, 0.2, 240.0, noise_texture(9, 8.0)),
            occluder,
            board,
        ],
        Light {
            toward_light: [0.2, -0.3, -1.0],
            ambient: 0.6,
            shadows: false,
        },
        SKY,
    );
    let step = 0.3;
    let (frames, truth) = render_frames(&scene, step);
    for n in [3usize, 5] {
        let sub = &frames[(5 - n) / 2..(5 + n) / 2];
        let flow = estimate_flow(sub, &FlowParams::default()).unwrap();
        let (mut bad, mut bad_rejected, mut valid) = (0usize, 0usize, 0usize);
        for y in 0..240 {
            for x in 0..320 {
                let c = flow.class[(x, y)];
                if c == FlowClass::Border as u8 {
                    continue;
                }
                let z = -F_PX * step / f64::from(flow.ux_px[(x, y)]);
                let t = f64::from(truth[(x, y)]);
                // Sky (no depth) and NaN estimates count as errors > 5 %.
                let error = if t.is_finite() && z.is_finite() {
                    ((z - t) / t).abs()
                } else {
                    f64::INFINITY
                };
                if c == FlowClass::Valid as u8 {
                    valid += 1;
                }
                if error > 0.05 {
                    bad += 1;
                    if c != FlowClass::Valid as u8 {
                        bad_rejected += 1;
                    }
                }
            }
        }
        let share = bad_rejected as f64 / bad as f64;
        eprintln!(
            "{n} frames: {bad} pixels with error > 5 %, {:.2} % rejected; {valid} valid; \
             classes (valid, variance, model error, border) {:?}",
            100.0 * share,
            flow.class_shares()
        );
        assert!(share >= 0.95, "{n} frames: {share}");
        assert!(valid > 240 * 320 / 2, "{n} frames: only {valid} valid");
    }
}
