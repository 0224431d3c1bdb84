//! `phyllo flow-depth` and `phyllo bench flow`, run as a user would, on phyllo-synth's
//! small-baseline scene with a 0.2 mm step (u_x 0.45–0.9 px/frame), 8-bit PNG frames.

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

use std::path::Path;

use phyllo::geometry::ply;
use phyllo::image::io;

mod common;
use common::{ok, phyllo, s, scratch};

fn frames(dir: &Path) -> Vec<String> {
    (0..5)
        .map(|k| s(&dir.join(format!("frame_{k:03}.png"))))
        .collect()
}

#[test]
fn flow_depth_of_a_rendered_stage_sequence() {
    let dir = scratch("flow_cli");
    ok(&phyllo(&[
        "synth",
        "--preset",
        "small-baseline",
        "--step-mm",
        "0.2",
        "-o",
        &s(&dir),
    ]));
    let f = frames(&dir);
    let out = dir.join("out");
    let depth = out.join("depth.pfm");
    let mut args = vec!["--json", "flow-depth"];
    args.extend(f.iter().map(String::as_str));
    let (d, c, k, p) = (
        s(&depth),
        s(&out.join("sd.pfm")),
        s(&out.join("classes.png")),
        s(&out.join("cloud.ply")),
    );
    args.extend([
        "--step-mm",
        "0.2",
        "--focal-px",
        "900",
        "-o",
        &d,
        "--confidence",
        &c,
        "--classes",
        &k,
        "--points",
        &p,
    ]);
    let o = phyllo(&args);
    ok(&o);
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let valid = summary["record"]["class_shares"][0].as_f64().unwrap();
    assert!(valid > 0.7, "valid share {valid}");
    assert!(summary["record"]["median_abs_uy_px"].as_f64().unwrap() < 0.01);
    // The sidecar records every input's hash.
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(depth.with_extension("json")).unwrap())
            .unwrap();
    assert_eq!(record["frames"].as_array().unwrap().len(), 5);
    assert_eq!(record["frames"][0][1].as_str().unwrap().len(), 64);
    // Depth against the truth of the central frame.
    let est = io::read_pfm(&depth).unwrap();
    let truth = io::read_pfm(dir.join("frame_002_depth.pfm")).unwrap();
    let mut rel: Vec<f64> = est
        .as_slice()
        .iter()
        .zip(truth.as_slice())
        .filter(|(e, t)| e.is_finite() && t.is_finite())
        .map(|(e, t)| (f64::from(*e - *t) / f64::from(*t)).abs())
        .collect();
    rel.sort_by(f64::total_cmp);
    let median = rel[rel.len() / 2];
    assert!(median < 0.01, "median relative depth error {median}");
    let cloud = ply::read(Path::new(&p)).unwrap();
    assert_eq!(cloud.points_mm.len(), rel.len());
    let classes = io::read(&k).unwrap();
    assert_eq!(classes.size(), (640, 480));

    // The rig file of the scene gives the same depth; two identical exposures per position
    // average to the same frames.
    let depth_rig = out.join("depth_rig.pfm");
    let mut args = vec!["flow-depth"];
    for p in &f {
        args.extend([p.as_str(), p.as_str()]);
    }
    let (r, dr) = (s(&dir.join("camera.toml")), s(&depth_rig));
    args.extend([
        "--exposures",
        "2",
        "--step-mm",
        "0.2",
        "--rig",
        &r,
        "-o",
        &dr,
    ]);
    ok(&phyllo(&args));
    let est_rig = io::read_pfm(&depth_rig).unwrap();
    for (a, b) in est.as_slice().iter().zip(est_rig.as_slice()) {
        assert!(a == b || (a.is_nan() && b.is_nan()), "{a} vs {b}");
    }
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(depth_rig.with_extension("json")).unwrap())
            .unwrap();
    assert_eq!(record["exposures"].as_u64(), Some(2));
    assert_eq!(record["rig"][1].as_str().unwrap().len(), 64);

    // bench flow prints one JSON line.
    let mut bench = vec!["bench", "flow"];
    bench.extend(f[1..4].iter().map(String::as_str));
    bench.extend(["--runs", "1"]);
    let o = phyllo(&bench);
    ok(&o);
    let line: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(line["frames"].as_u64(), Some(3));
    assert!(line["pixel_frames_per_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn bad_flow_input_is_a_clear_error() {
    let dir = scratch("flow_cli_bad");
    ok(&phyllo(&[
        "synth",
        "--preset",
        "small-baseline",
        "--step-mm",
        "0.2",
        "-o",
        &s(&dir),
    ]));
    let f = frames(&dir);
    let out = s(&dir.join("d.pfm"));
    let err = |args: &[&str]| {
        let o = phyllo(args);
        assert!(!o.status.success(), "{args:?} succeeded");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    // Frames of different sizes: the file is named.
    let small = dir.join("small.png");
    let img = io::read(&f[2]).unwrap();
    let io::DynImage::RgbU8(rgb) = img else {
        panic!("RGB expected")
    };
    let crop = phyllo::image::Image::from_fn(320, 240, |x, y| rgb[(x, y)]);
    io::write(&small, &io::DynImage::RgbU8(crop)).unwrap();
    let small = s(&small);
    // (frames, stage step, what the error must name): too few frames (clap wants 3), four
    // (no filters for four), a zero step, frames of different sizes, a missing file.
    let cases: [(Vec<&str>, &str, &[&str]); 5] = [
        (vec![&f[0], &f[1]], "0.2", &["3"]),
        (vec![&f[0], &f[1], &f[2], &f[3]], "0.2", &["3 and 5"]),
        (vec![&f[0], &f[1], &f[2]], "0", &["non-zero"]),
        (
            vec![&f[0], &f[1], &small],
            "0.2",
            &["small.png", "one size"],
        ),
        (vec![&f[0], &f[1], "nope.png"], "0.2", &["nope.png"]),
    ];
    for (frames, step, want) in cases {
        let mut args = vec!["flow-depth"];
        args.extend(frames);
        args.extend(["--step-mm", step, "--focal-px", "900", "-o", &out]);
        let e = err(&args);
        for w in want {
            assert!(e.contains(w), "{args:?}: no {w:?} in {e}");
        }
    }
}

/// Depth of the ground plane z = 0 seen from a head 3 m up, for a pan and tilt (analytic).
fn ground_depth(pan: f64, tilt: f64, f: f64) -> phyllo::image::GrayF32 {
    use phyllo::geometry::mosaic::PanTiltHead;
    let head = PanTiltHead {
        origin_mm: [0.0, 0.0, 3000.0],
        camera_offset_mm: [0.0, 200.0, 0.0],
        ..PanTiltHead::default()
    };
    let pose = head.world_from_camera(pan, tilt);
    phyllo::image::GrayF32::from_fn(80, 60, |x, y| {
        let d = pose.rotation
            * nalgebra::Vector3::new((x as f64 - 39.5) / f, (y as f64 - 29.5) / f, 1.0);
        let t = -pose.translation.vector.z / d.z;
        if t > 0.0 { t as f32 } else { f32::NAN }
    })
}

#[test]
fn mosaic_of_views_from_a_views_file() {
    let dir = scratch("mosaic_cli");
    let f = 100.0;
    let mut entries = String::new();
    for (i, (pan, tilt)) in [(-10.0, -50.0), (10.0, -50.0), (-10.0, -70.0), (10.0, -70.0)]
        .into_iter()
        .enumerate()
    {
        let depth = ground_depth(pan, tilt, f);
        let name = format!("view_{i}.pfm");
        io::write(dir.join(&name), &io::DynImage::GrayF32(depth.clone())).unwrap();
        if i == 3 {
            // The last view as a point cloud in its camera frame.
            let k = phyllo::camera::Intrinsics::new(f, f, 39.5, 29.5);
            let pm = phyllo::flow::point_map(&depth, &k);
            let cloud = ply::PointCloud::from_point_map(&pm, None, None);
            ply::write(&dir.join("view_3.ply"), &cloud).unwrap();
            entries += &format!(
                "[[view]]\npan_deg = {pan}\ntilt_deg = {tilt}\npoints = \"view_3.ply\"\n\n"
            );
        } else {
            entries +=
                &format!("[[view]]\npan_deg = {pan}\ntilt_deg = {tilt}\ndepth = \"{name}\"\n\n");
        }
    }
    let views = dir.join("views.toml");
    std::fs::write(
        &views,
        format!(
            "[head]\norigin_mm = [0, 0, 3000]\ncamera_offset_mm = [0, 200, 0]\n\n[camera]\nfocal_px = {f}\nwidth_px = 80\nheight_px = 60\n\n{entries}"
        ),
    )
    .unwrap();
    let (cloud, mesh, hm) = (
        s(&dir.join("canopy.ply")),
        s(&dir.join("mesh.ply")),
        s(&dir.join("height.pfm")),
    );
    let o = phyllo(&[
        "--json",
        "mosaic",
        &s(&views),
        "-o",
        &cloud,
        "--mesh",
        &mesh,
        "--blocks",
        "2",
        "--height-map",
        &hm,
        "--cell-mm",
        "200",
    ]);
    ok(&o);
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["mesh_vertices"].as_u64(), Some(16));
    assert_eq!(summary["mesh_faces"].as_u64(), Some(18));
    let c = ply::read(Path::new(&cloud)).unwrap();
    // The four views overlap: the cut keeps each view's region once.
    let record = &summary["record"]["cut"];
    let dropped =
        record["dropped_overlap"].as_u64().unwrap() + record["dropped_seam"].as_u64().unwrap();
    assert!(dropped > 4 * 80 * 60 / 10, "{record}");
    let total: u64 = summary["record"]["views"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v[2].as_u64().unwrap())
        .sum();
    assert!(total > 4 * 80 * 60 * 9 / 10, "{total}");
    assert_eq!(c.points_mm.len() as u64 + dropped, total);
    for p in &c.points_mm {
        assert!(p[2].abs() < 1.0, "point {p:?} off the ground");
    }
    // --keep-overlaps keeps every point.
    let all = s(&dir.join("all.ply"));
    ok(&phyllo(&[
        "mosaic",
        &s(&views),
        "-o",
        &all,
        "--keep-overlaps",
    ]));
    assert_eq!(
        ply::read(Path::new(&all)).unwrap().points_mm.len() as u64,
        total
    );
    let h = io::read_pfm(&hm).unwrap();
    assert!(
        h.as_slice()
            .iter()
            .filter(|v| v.is_finite())
            .all(|v| v.abs() < 1.0)
    );
    let header = std::fs::read(&mesh).unwrap();
    assert!(String::from_utf8_lossy(&header[..header.len().min(600)]).contains("element face 18"));

    // A view without its tilt angle is named.
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[head]\norigin_mm = [0, 0, 3000]\n[camera]\nfocal_px = 100\n[[view]]\npan_deg = 0\ndepth = \"view_0.pfm\"\n",
    )
    .unwrap();
    let o = phyllo(&["mosaic", &s(&bad), "-o", &s(&dir.join("x.ply"))]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("tilt_deg") && e.contains("bad.toml"), "{e}");
    // A missing depth file is named.
    std::fs::write(
        &bad,
        "[head]\norigin_mm = [0, 0, 3000]\n[camera]\nfocal_px = 100\n[[view]]\npan_deg = 0\ntilt_deg = -40\ndepth = \"nope.pfm\"\n",
    )
    .unwrap();
    let o = phyllo(&["mosaic", &s(&bad), "-o", &s(&dir.join("x.ply"))]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("nope.pfm"), "{e}");
}
