//! The `phyllo` binary, run as a user would.

use std::path::PathBuf;

use phyllo::image::io::{self, DynImage};

mod common;
use common::{phyllo, scratch};

fn data(rel: &str) -> String {
    let dir = std::env::var_os("PHYLLO_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data"));
    let p = dir.join(rel);
    assert!(p.is_file(), "test fixture {} is missing", p.display());
    p.display().to_string()
}

#[test]
fn info_json_describes_a_middlebury_disparity_map() {
    let gt = data("middlebury2014_Q_Jadeplant/disp0GT.pfm");
    let out = phyllo(&["--json", "info", &gt]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["width"], 659);
    assert_eq!(v["height"], 497);
    assert_eq!(v["format"], "PFM");
    assert_eq!(v["pixel_type"], "gray f32");
    let unknown = v["unknown_share"].as_f64().expect("number");
    assert!(unknown > 0.01 && unknown < 0.5, "unknown share {unknown}");
    assert_eq!(v["sha256"].as_str().map(str::len), Some(64));
}

#[test]
fn info_text_lists_several_files() {
    let a = data("middlebury2001_2003_Tsukuba_Teddy_Cones/Tsukuba/truedisp.pgm");
    let b = data("plantcv_testdata_plants/FLUO_TV_max.png");
    let out = phyllo(&["info", &a, &b]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.lines().count(), 2);
    assert!(
        text.contains("384x288 gray u8") && text.contains("1388x1038 gray u16"),
        "{text}"
    );
}

#[test]
fn convert_makes_a_colour_mapped_preview_of_a_pfm() {
    let dir = scratch("convert_preview");
    let png = dir.join("disp.png");
    let gt = data("middlebury2014_Q_Jadeplant/disp0GT.pfm");
    let out = phyllo(&[
        "--json",
        "convert",
        &gt,
        png.to_str().expect("utf-8"),
        "--inf-to-nan",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["colormap"], "viridis");
    let DynImage::RgbU8(img) = io::read(&png).expect("preview") else {
        panic!("preview is RGB")
    };
    assert_eq!(img.size(), (659, 497));
    let reference = io::read_pfm(&gt).expect("GT");
    // Unknown pixels are black, known ones are not.
    for (p, d) in img.as_slice().iter().zip(reference.as_slice()) {
        assert_eq!(*p == [0, 0, 0], !d.is_finite());
    }
    // And the float values survive a PFM → TIFF → PFM trip.
    let tif = dir.join("disp.tif");
    let back = dir.join("back.pfm");
    assert!(
        phyllo(&["convert", &gt, tif.to_str().expect("utf-8")])
            .status
            .success()
    );
    assert!(
        phyllo(&[
            "convert",
            tif.to_str().expect("utf-8"),
            back.to_str().expect("utf-8")
        ])
        .status
        .success()
    );
    let again = io::read_pfm(&back).expect("back");
    assert!(
        again
            .as_slice()
            .iter()
            .zip(reference.as_slice())
            .all(|(a, b)| a == b || (a.is_infinite() && b.is_infinite()))
    );
}

#[test]
fn errors_are_one_sentence_naming_the_file_and_fail_the_exit_code() {
    let dir = scratch("convert_errors");
    let missing = dir.join("nope.png");
    let out = phyllo(&[
        "convert",
        missing.to_str().expect("utf-8"),
        dir.join("x.png").to_str().expect("utf-8"),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("error: cannot read the input image") && err.contains("nope.png"),
        "{err}"
    );
    assert!(err.contains("caused by:"), "{err}");

    let corrupt = dir.join("corrupt.pfm");
    std::fs::write(&corrupt, b"Pf\n100 100\n-1\n\0\0").expect("write");
    let out = phyllo(&["info", corrupt.to_str().expect("utf-8")]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("corrupt.pfm") && err.contains("truncated"),
        "{err}"
    );

    let gt = data("middlebury2001_2003_Tsukuba_Teddy_Cones/Tsukuba/truedisp.pgm");
    let out = phyllo(&["convert", &gt, dir.join("x.bmp").to_str().expect("utf-8")]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown output extension"));

    let out = phyllo(&[
        "convert",
        &gt,
        dir.join("x.png").to_str().expect("utf-8"),
        "--range",
        "5:1",
    ]);
    assert!(!out.status.success());
}

#[test]
fn help_names_units_and_defaults() {
    let out = phyllo(&["convert", "--help"]);
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(
        help.contains("MIN:MAX") && help.contains("Default") && help.contains("px"),
        "{help}"
    );
    assert!(help.contains("viridis"), "{help}");
}

#[test]
fn every_synth_preset_renders_with_its_ground_truth() {
    let dir = scratch("synth_presets");
    for preset in phyllo::synth::presets::PRESETS {
        let out = dir.join(preset);
        let o = phyllo(&[
            "--json",
            "synth",
            "--preset",
            preset,
            "-o",
            out.to_str().expect("utf-8"),
            "--samples",
            "1",
            "--seed",
            "3",
        ]);
        assert!(
            o.status.success(),
            "{preset}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let summary: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON summary");
        let shots = summary["shots"].as_array().expect("shots");
        assert!(!shots.is_empty(), "{preset}");
        for shot in shots {
            let folder = out.join(shot["name"].as_str().expect("name"));
            for view in shot["views"].as_array().expect("views") {
                let v = view.as_str().expect("view name");
                for suffix in [".png", "_depth.pfm", "_labels.png"] {
                    assert!(
                        folder.join(format!("{v}{suffix}")).is_file(),
                        "{preset}: {v}{suffix} missing"
                    );
                }
            }
            assert!(folder.join("objects.csv").is_file() && folder.join("objects.json").is_file());
        }
    }
    // The leaflet-pairs ground truth carries the inclination its folder names.
    let objects: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("leaflet-pairs/zenith_60_elevation_45/objects.json"))
            .expect("objects"),
    )
    .expect("JSON");
    let leaflet = objects
        .as_array()
        .expect("list")
        .iter()
        .find(|o| o["name"] == "leaflet")
        .expect("leaflet");
    assert!((leaflet["zenith_deg"].as_f64().expect("zenith") - 60.0).abs() < 1e-9);
    assert!((leaflet["azimuth_deg"].as_f64().expect("azimuth") - 180.0).abs() < 1e-9);
    assert!(leaflet["visible_px"].as_u64().expect("px") > 1000);
    // The same seed writes the same files, bit for bit.
    let again = dir.join("again");
    let o = phyllo(&[
        "synth",
        "--preset",
        "small-baseline",
        "-o",
        again.to_str().expect("utf-8"),
        "--samples",
        "1",
        "--seed",
        "3",
    ]);
    assert!(o.status.success());
    for f in [
        "frame_000.png",
        "frame_004.png",
        "frame_000_depth.pfm",
        "frame_000_disparity.pfm",
        "objects.csv",
    ] {
        assert_eq!(
            std::fs::read(again.join(f)).expect("again"),
            std::fs::read(dir.join("small-baseline").join(f)).expect("first"),
            "{f}"
        );
    }
    let o = phyllo(&[
        "synth",
        "--preset",
        "forest",
        "-o",
        again.to_str().expect("utf-8"),
    ]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("unknown preset"));
}

#[test]
fn scene_files_render_and_bad_ones_name_the_key() {
    let dir = scratch("scene_files");
    let example =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/scenes/leaflet.toml");
    let out = dir.join("out");
    let o = phyllo(&[
        "synth",
        example.to_str().expect("utf-8"),
        "-o",
        out.to_str().expect("utf-8"),
        "--samples",
        "1",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let objects: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("leaflet/objects.json")).expect("objects"),
    )
    .expect("JSON");
    let leaflet = objects
        .as_array()
        .expect("list")
        .iter()
        .find(|o| o["name"] == "leaflet")
        .expect("leaflet");
    assert!((leaflet["zenith_deg"].as_f64().expect("zenith") - 40.0).abs() < 1e-9);
    assert!(out.join("leaflet/rig.toml").is_file() && out.join("leaflet/rig.yml").is_file());

    let text = std::fs::read_to_string(&example).expect("example");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, text.replace("fx_px = 1500.0", "fx_px = nan")).expect("write");
    let o = phyllo(&[
        "synth",
        bad.to_str().expect("utf-8"),
        "-o",
        out.to_str().expect("utf-8"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("bad.toml") && err.contains("fx_px"),
        "{err}"
    );
    std::fs::write(
        &bad,
        text.replace("baseline_mm = 130.0", "baseline_m = 0.13"),
    )
    .expect("write");
    let o = phyllo(&[
        "synth",
        bad.to_str().expect("utf-8"),
        "-o",
        out.to_str().expect("utf-8"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("baseline"), "{err}");
}
