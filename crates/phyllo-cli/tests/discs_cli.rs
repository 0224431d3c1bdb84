//! `phyllo discs` on a small rendered campaign: two treatments × three wells × three capture
//! times (control discs grow 2 %/h, treated ones not), a 640×480 set-up profile (f = 1750 px,
//! 20 mm stage, discs at 115 mm: disparity ≈ 304 px); plus the errors a user meets.

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

mod common;
use common::wells::FULL;
use common::{phyllo, s, scratch};
use phyllo::image::io;

#[test]
fn a_rendered_campaign_gives_growth_and_statistics() {
    let dir = scratch("discs_cli");
    std::fs::write(dir.join("discs.toml"), FULL.profile()).unwrap();
    // Replicates: wells 0 and 1 (and 3 and 4) are two subsample discs of one leaf.
    let mut layout = String::from("plate,well,treatment,genotype,leaf,position,replicate\n");
    let mut captures = String::from("capture,time_h,plate,well,first,second\n");
    for w in 0..6 {
        let treatment = if w < 3 { "control" } else { "glyphosate" };
        let replicate = ["leaf1", "leaf1", "leaf2", "leaf3", "leaf3", "leaf4"][w as usize];
        layout += &format!("P1,A{w},{treatment},Col-0,3,middle,{replicate}\n");
        for (k, t) in [0.0f64, 1.5, 3.0].into_iter().enumerate() {
            let r0 = 3.6 + 0.2 * f64::from(w);
            let rate = if w < 3 { 0.02 } else { 0.0 };
            let r = r0 * (rate * t / 2.0).exp();
            let (a, b) = FULL.pair(&dir, &format!("w{w}_t{k}"), Some(r), 10 + w as u64);
            captures += &format!("c{k},{t},P1,A{w},{a},{b}\n");
        }
    }
    // One empty well: an INVALID pair.
    layout += "P1,B0,control,Col-0,3,tip,\n";
    let (a, b) = FULL.pair(&dir, "empty", None, 1);
    captures += &format!("c0,0,P1,B0,{a},{b}\n");
    std::fs::write(dir.join("layout.csv"), layout).unwrap();
    std::fs::write(dir.join("captures.csv"), captures).unwrap();
    let out = dir.join("out");
    let o = phyllo(&[
        "--json",
        "discs",
        &s(&dir.join("captures.csv")),
        "--layout",
        &s(&dir.join("layout.csv")),
        "--config",
        &s(&dir.join("discs.toml")),
        "-o",
        &s(&out),
        "--crops",
        "--rgr-window",
        "0:3",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let crop = io::read(out.join("crops/c2_P1-A0-1.png")).unwrap();
    let mask = io::read(out.join("crops/c2_P1-A0-1_mask.png")).unwrap();
    assert_eq!(crop.size(), mask.size());
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["valid"].as_u64(), Some(18));
    assert_eq!(summary["invalid"].as_u64(), Some(1));
    assert_eq!(summary["plants"].as_u64(), Some(6));
    let obs = std::fs::read_to_string(out.join("observations.csv")).unwrap();
    assert!(
        obs.lines()
            .any(|l| l.contains("P1,B0") && l.contains("INVALID: no disc")),
        "{obs}"
    );
    // Growth: control 2 %/h, treated 0 %/h, from A3D.
    let growth = std::fs::read_to_string(out.join("growth.csv")).unwrap();
    for line in growth.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let rgr: f64 = f[4].parse().unwrap();
        let expected = if f[1] == "control" { 2.0 } else { 0.0 };
        assert!((rgr - expected).abs() < 0.15, "{line}");
        let per_day: f64 = f[6].parse().unwrap();
        assert!((per_day - 24.0 * rgr).abs() < 0.01, "{line}");
    }
    assert_eq!(growth.lines().count(), 1 + 6 * 2);
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("statistics.json")).unwrap())
            .unwrap();
    let per_time = stats["statistics"].as_array().unwrap();
    assert_eq!(per_time.len(), 3);
    assert_eq!(per_time[2]["n"], serde_json::json!([3, 3]));
    assert!(per_time[2]["anova"][1].as_f64().unwrap() <= 1.0);
    // The window RGR per replicate, subsamples averaged: control 2 %/h, treated 0 %/h.
    let window = std::fs::read_to_string(out.join("rgr_window_0-3h.csv")).unwrap();
    let rows: Vec<Vec<&str>> = window
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 4, "{window}");
    for r in &rows {
        let expected = if r[1] == "control" { 2.0 } else { 0.0 };
        let rgr: f64 = r[7].parse().unwrap();
        assert!((rgr - expected).abs() < 0.15, "{window}");
        let discs = r[2].split(' ').count();
        assert_eq!(
            discs,
            if r[0] == "leaf1" || r[0] == "leaf3" {
                2
            } else {
                1
            },
            "{window}"
        );
    }
    let w = &stats["windows"][0]["comparison"];
    assert_eq!(w["n"], serde_json::json!([2, 2]), "{w}");
    let pair = &w["pairwise"][0];
    assert_eq!(
        pair[3].as_f64(),
        Some(2.0),
        "pooled SD: N − k = 2 df: {pair}"
    );
    assert!(
        std::fs::read_to_string(out.join("statistics.md"))
            .unwrap()
            .contains("RGR of A3D over 0 h to 3 h")
    );
    for svg in ["a2d.svg", "a3d.svg", "rgr.svg"] {
        let text = std::fs::read_to_string(out.join(svg)).unwrap();
        assert!(
            text.starts_with("<svg") && text.contains("polyline"),
            "{svg}"
        );
    }
}

#[test]
fn campaign_errors_name_the_file_and_line() {
    let dir = scratch("discs_cli_bad");
    std::fs::write(dir.join("discs.toml"), FULL.profile()).unwrap();
    std::fs::write(
        dir.join("layout.csv"),
        "plate,well,treatment,genotype,leaf,position\nP1,A0,control,Col-0,3,middle\nP1,A1,control,Col-0,3,petiole\n",
    )
    .unwrap();
    let (a, b) = FULL.pair(&dir, "w", Some(4.0), 2);
    std::fs::write(
        dir.join("captures.csv"),
        format!("capture,time_h,plate,well,first,second,first_reference,second_reference\nc0,0,P1,A0,{a},{b},ref1.png,ref2.png\n"),
    )
    .unwrap();
    let run = |layout: &str| {
        let o = phyllo(&[
            "discs",
            &s(&dir.join("captures.csv")),
            "--layout",
            &s(&dir.join(layout)),
            "--config",
            &s(&dir.join("discs.toml")),
            "-o",
            &s(&dir.join("out")),
        ]);
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = run("layout.csv");
    assert!(
        e.contains("layout.csv") && e.contains("line 3") && e.contains("petiole"),
        "{e}"
    );
    std::fs::write(
        dir.join("layout2.csv"),
        "plate,well,treatment,genotype,leaf,position\nP1,A0,control,Col-0,3,middle\n",
    )
    .unwrap();
    let e = run("layout2.csv");
    assert!(e.contains("ref1.png"), "missing reference not named: {e}");
    // A bad profile value names the file.
    std::fs::write(dir.join("discs.toml"), "focal_px = \"wide\"\n").unwrap();
    let e = run("layout2.csv");
    assert!(e.contains("discs.toml"), "{e}");
}
