//! A mosaic of 3 × 3 pan/tilt views of a known surface (a textured ground plane 3 m below the
//! head), each reconstructed by small-baseline flow from 5 rendered frames: every confident
//! point must land within 0.5 % of its viewing distance of the true surface (issue 7); cut to
//! non-overlapping regions (the seed's Fig. 5c,d), no two points of different views lie closer
//! than the sampling distance and the cut cloud covers what the views covered (issue 24).

#![allow(
    clippy::unwrap_used,
    clippy::print_stderr,
    reason = "test code: a failed unwrap is a failed test; figures go to the test log"
)]

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use phyllo::camera::{Camera, Distortion, Intrinsics};
use phyllo::flow::{FlowParams, estimate_flow, support_point_map};
use std::collections::HashMap;

use phyllo::geometry::mosaic::{
    CutParams, MosaicView, PanTiltHead, cut, grid_mesh, height_map, merge, merge_kept,
};
use phyllo::image::GrayF32;
use phyllo::synth::render::{RenderSettings, View, render};
use phyllo::synth::scene::{Kind, Light, Object, Scene};
use phyllo::synth::shape::Shape;
use phyllo::synth::texture::{Albedo, Texture};

const F_PX: f64 = 300.0;
const STEP_MM: f64 = 4.0;

#[test]
fn mosaic_of_nine_views_lands_on_the_ground() {
    let ground = Object {
        id: 1,
        name: "ground".into(),
        kind: Kind::Background,
        shape: Shape::Rect {
            width_mm: 60_000.0,
            height_mm: 60_000.0,
        },
        texture: Texture::Noise {
            rgb: [0.45, 0.5, 0.35],
            variation: 0.6,
            feature_mm: 600.0,
            nir: 0.5,
            seed: 5,
        },
        world_from_object: Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.0),
            UnitQuaternion::identity(),
        ),
    };
    let scene = Scene::new(
        vec![ground],
        Light {
            toward_light: [0.3, -0.2, 1.0],
            ambient: 0.6,
            shadows: false,
        },
        Albedo {
            rgb: [0.6, 0.7, 0.8],
            nir: 0.3,
        },
    );
    let head = PanTiltHead {
        origin_mm: [0.0, 0.0, 3000.0],
        camera_offset_mm: [0.0, 300.0, 0.0],
        ..PanTiltHead::default()
    };
    let intrinsics = Intrinsics::new(F_PX, F_PX, 119.5, 89.5);
    let camera = Camera::new(240, 180, intrinsics, Distortion::NONE).unwrap();
    let mut views = Vec::new();
    let mut per_view_valid = Vec::new();
    for tilt in [-45.0, -60.0, -75.0] {
        for pan in [-15.0, 0.0, 15.0] {
            let centre = View {
                camera,
                world_from_camera: head.world_from_camera(pan, tilt),
            };
            let frames: Vec<GrayF32> = (0..5)
                .map(|k| {
                    let v = centre.moved_along_x((k as f64 - 2.0) * STEP_MM);
                    render(&scene, &v, &RenderSettings::default()).gray_linear
                })
                .collect();
            let flow = estimate_flow(&frames, &FlowParams::default()).unwrap();
            per_view_valid.push(flow.class_shares()[0]);
            let points = support_point_map(&flow, &intrinsics, STEP_MM).unwrap();
            views.push(MosaicView::from_point_map(pan, tilt, &points));
        }
    }
    let (points, ranges) = merge(&head, &views);
    let worst = points
        .iter()
        .zip(&ranges)
        .map(|(p, r)| f64::from(p[2]).abs() / f64::from(*r))
        .fold(0.0f64, f64::max);
    let mut rel: Vec<f64> = points
        .iter()
        .zip(&ranges)
        .map(|(p, r)| f64::from(p[2]).abs() / f64::from(*r))
        .collect();
    rel.sort_by(f64::total_cmp);
    eprintln!(
        "{} confident points of {} pixels; distance to the ground / viewing distance: median {:.4} %, \
         99th percentile {:.4} %, worst {:.4} %",
        points.len(),
        9 * 240 * 180,
        100.0 * rel[rel.len() / 2],
        100.0 * rel[rel.len() * 99 / 100],
        100.0 * worst
    );
    eprintln!("valid share per view: {per_view_valid:.2?}");
    assert!(points.len() > 9 * 240 * 180 / 2, "{} points", points.len());
    assert!(worst < 0.005, "worst {worst}");
    // The seed's quadrant mesh: 6 × 6 nodes on the ground, 50 triangles.
    let mesh = grid_mesh(&head, &views, 2);
    assert_eq!(mesh.vertices.len(), 36);
    assert_eq!(mesh.faces.len(), 50);
    for v in &mesh.vertices {
        assert!(v[2].abs() < 10.0, "mesh vertex {v:?}");
    }
    // Height map: the ground everywhere a point fell.
    let hm = height_map(&points, 250.0).unwrap();
    for z in hm.z_mm.as_slice().iter().filter(|z| z.is_finite()) {
        assert!(z.abs() < 40.0, "{z}");
    }

    // The cut: each view keeps its own region.
    let c = cut(&head, &views, &CutParams::default());
    let (kept, kept_ranges) = merge_kept(&head, &views, Some(&c));
    assert_eq!(kept.len(), c.kept());
    let owners = |keep: Option<&Vec<Vec<bool>>>| -> Vec<usize> {
        views
            .iter()
            .enumerate()
            .flat_map(|(i, v)| {
                let n = keep.map_or(v.points_mm.len(), |k| k[i].iter().filter(|k| **k).count());
                std::iter::repeat_n(i, n)
            })
            .collect()
    };
    let before = close_pairs(&points, &ranges, &owners(None));
    let after = close_pairs(&kept, &kept_ranges, &owners(Some(&c.keep)));
    // Coverage: each dropped point has a kept point within two sampling distances.
    let flags: Vec<bool> = c.keep.iter().flatten().copied().collect();
    let dropped: Vec<([f32; 3], f32)> = points
        .iter()
        .zip(&ranges)
        .zip(&flags)
        .filter(|(_, k)| !**k)
        .map(|((p, r), _)| (*p, *r))
        .collect();
    let holes = uncovered(&dropped, &kept, 2.0);
    eprintln!(
        "cut: {} of {} points kept ({} dropped in other views' regions, {} at the seams); \
         points of different views closer than the sampling distance: {before} before, {after} \
         after; dropped points without a kept point within two sampling distances: {holes} of {}",
        kept.len(),
        points.len(),
        c.dropped_overlap,
        c.dropped_seam,
        dropped.len()
    );
    assert!(
        before > 10_000,
        "the views do not overlap: {before} close pairs"
    );
    assert_eq!(after, 0, "doubled points remain");
    assert_eq!(holes, 0, "the cut left holes");
    assert!(kept.len() < points.len() * 3 / 4, "{} kept", kept.len());
}

/// Points of `dropped` (with their ranges) without a point of `kept` within `factor` pixel
/// footprints (range / f).
fn uncovered(dropped: &[([f32; 3], f32)], kept: &[[f32; 3]], factor: f64) -> usize {
    let cell = dropped
        .iter()
        .map(|(_, r)| factor * f64::from(*r) / F_PX)
        .fold(0.0f64, f64::max);
    let key = |p: &[f32; 3]| p.map(|c| (f64::from(c) / cell).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, p) in kept.iter().enumerate() {
        grid.entry(key(p)).or_default().push(i);
    }
    dropped
        .iter()
        .filter(|(p, r)| {
            let limit = factor * f64::from(*r) / F_PX;
            let k = key(p);
            !(0..27).any(|d| {
                let c = [k[0] + d % 3 - 1, k[1] + d / 3 % 3 - 1, k[2] + d / 9 - 1];
                grid.get(&c).into_iter().flatten().any(|&j| {
                    let q = &kept[j];
                    (0..3)
                        .map(|e| (f64::from(p[e]) - f64::from(q[e])).powi(2))
                        .sum::<f64>()
                        < limit * limit
                })
            })
        })
        .count()
}

/// Points of different views closer than the sampling distance: the larger of the two points'
/// pixel footprints (range / f).
fn close_pairs(points: &[[f32; 3]], ranges: &[f32], owner: &[usize]) -> usize {
    let footprint: Vec<f64> = ranges.iter().map(|r| f64::from(*r) / F_PX).collect();
    let cell = footprint.iter().copied().fold(0.0f64, f64::max);
    let key = |p: &[f32; 3]| p.map(|c| (f64::from(c) / cell).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, p) in points.iter().enumerate() {
        grid.entry(key(p)).or_default().push(i);
    }
    let mut pairs = 0;
    for (i, p) in points.iter().enumerate() {
        let k = key(p);
        for d in 0..27 {
            let c = [k[0] + d % 3 - 1, k[1] + d / 3 % 3 - 1, k[2] + d / 9 - 1];
            for &j in grid.get(&c).into_iter().flatten() {
                if j > i && owner[j] != owner[i] {
                    let q = &points[j];
                    let d2: f64 = (0..3)
                        .map(|e| (f64::from(p[e]) - f64::from(q[e])).powi(2))
                        .sum();
                    let limit = footprint[i].max(footprint[j]);
                    if d2 < limit * limit {
                        pairs += 1;
                    }
                }
            }
        }
    }
    pairs
}
