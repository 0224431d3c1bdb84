//! `phyllo light` run as a user would: fit light-response curves, integrate a canopy's light
//! with them, check the sun against pvlib, and refuse bad input with the file and line.

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

use std::path::Path;

mod common;
use common::{ok, phyllo, s, scratch, stderr};

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    s(&p)
}

fn etr(x: f64, etr_max: f64, b: f64) -> f64 {
    etr_max * (1.0 - (-b * x).exp())
}

/// A patches.csv with the columns the light model reads.
fn patches(rows: &[(&str, u32, f64, [f64; 3])]) -> String {
    let mut t = String::from(
        "left,region,id,area_mm2,zenith_deg,azimuth_deg,kept,normal_e,normal_n,normal_u\n",
    );
    for (left, id, area, n) in rows {
        let zenith = n[2].acos().to_degrees();
        t += &format!(
            "{left},,{id},{area},{zenith:.2},,true,{},{},{}\n",
            n[0], n[1], n[2]
        );
    }
    t
}

#[test]
fn fit_then_canopy_give_the_fluxes_that_the_geometry_fixes() {
    let dir = scratch("light-e2e");
    // Ambient: ETR measured; elevated: only ΔF/Fm′ (ETR = ΔF/Fm′ · PPFD · 0.84 · 0.5).
    let mut curves = String::from("co2,ppfd,etr,dfm\n");
    for i in 1..=30 {
        let x = f64::from(i) * 66.0;
        curves += &format!("ambient,{x},{},\n", etr(x, 247.8, 0.0021));
        curves += &format!(
            "elevated,{x},,{}\n",
            etr(x, 278.6, 0.0019) / (x * 0.84 * 0.5)
        );
    }
    let curves = write(&dir, "curves.csv", &curves);
    let fit = dir.join("fit");
    let o = phyllo(&[
        "--json",
        "light",
        "fit",
        &curves,
        "--groups",
        "co2",
        "-o",
        &s(&fit),
    ]);
    ok(&o);
    let fits: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fit.join("fits.json")).unwrap()).unwrap();
    for (k, (m, b)) in [(247.8, 0.0021), (278.6, 0.0019)].into_iter().enumerate() {
        let p = &fits["groups"][k]["etr"]["params"];
        assert!((p[0].as_f64().unwrap() / m - 1.0).abs() < 1e-8, "{p}");
        assert!((p[1].as_f64().unwrap() / b - 1.0).abs() < 1e-8, "{p}");
    }
    assert!(fit.join("etr.svg").is_file() && fit.join("fits.csv").is_file());
    // Plot a: horizontal leaves only; plot b: leaves in every direction.
    let mut rows = vec![];
    for i in 0..40 {
        rows.push(("a.png", i, 300.0 + f64::from(i), [0.0, 0.0, 1.0]));
        let (z, az) = (
            (f64::from(i) * 2.0).to_radians(),
            (f64::from(i) * 37.0).to_radians(),
        );
        rows.push((
            "b.png",
            i,
            300.0 + f64::from(i),
            [z.sin() * az.sin(), z.sin() * az.cos(), z.cos()],
        ));
    }
    let table = write(&dir, "patches.csv", &patches(&rows));
    let times = write(
        &dir,
        "times.csv",
        "left,time,plot,treatment\na.png,2006-07-20T13:00:00-05:00,p1,ambient\nb.png,2006-07-20T13:00:00-05:00,p2,elevated\n",
    );
    let ppfd = write(
        &dir,
        "ppfd.csv",
        "time,ppfd_dir_horizontal,ppfd_diff\n2006-07-20T12:00:00-05:00,1500,300\n2006-07-20T14:00:00-05:00,1400,300\n",
    );
    let out = dir.join("canopy");
    let o = phyllo(&[
        "light",
        "canopy",
        &table,
        "--site",
        "40.04,-88.24,220",
        "--times",
        &times,
        "--ppfd",
        &ppfd,
        "--curves",
        &s(&fit.join("fits.json")),
        "--ground-m2",
        "0.002",
        "-o",
        &s(&out),
    ]);
    ok(&o);
    let integrated = std::fs::read_to_string(out.join("integrated.csv")).unwrap();
    let mut r = csv::Reader::from_reader(integrated.as_bytes());
    let h = r.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let recs: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
    let num = |rec: &csv::StringRecord, name: &str| rec[col(name)].parse::<f64>().unwrap();
    // Horizontal leaves at 13:00 (light interpolated: 1450 direct, 300 diffuse) receive
    // 1750 whatever the sun, and give the ambient curve's ETR at 1750.
    let a = &recs[0];
    assert_eq!(&a[col("plot")], "p1");
    assert!((num(a, "ppfd_all") - 1750.0).abs() < 1e-3, "{integrated}");
    assert!(
        (num(a, "etr_all") - etr(1750.0, 247.8, 0.0021)).abs() < 1e-3,
        "{integrated}"
    );
    // Leaves in any direction: direct per ground area is still the horizontal direct PPFD;
    // the diffuse part is 300 × (leaf area / shadow area).
    let lit = std::fs::read_to_string(out.join("patches_light.csv")).unwrap();
    let mut r = csv::Reader::from_reader(lit.as_bytes());
    let h2 = r.headers().unwrap().clone();
    let c2 = |name: &str| h2.iter().position(|c| c == name).unwrap();
    let (mut area, mut shadow) = (0.0, 0.0);
    for rec in r
        .records()
        .map(Result::unwrap)
        .filter(|r| &r[c2("plot")] == "p2" && &r[c2("sunlit")] == "true")
    {
        area += rec[c2("area_mm2")].parse::<f64>().unwrap();
        shadow += rec[c2("shadow_mm2")].parse::<f64>().unwrap();
    }
    let b = &recs[1];
    let expected = 1450.0 + 300.0 * area / shadow;
    assert!(
        (num(b, "ppfd_all") / expected - 1.0).abs() < 1e-4,
        "{} vs {expected}",
        num(b, "ppfd_all")
    );
    assert!(out.join("diurnal_etr.svg").is_file() && out.join("treatments.csv").is_file());
}

#[test]
fn sun_agrees_with_pvlib_through_the_command() {
    // The first row of crates/phyllo-light/tests/data/sun_pvlib.csv (pvlib nrel_numpy).
    let o = phyllo(&[
        "--json",
        "light",
        "sun",
        "--site",
        "-49.87239226510446,110.36131693734683,347.4068965990251",
        "--time",
        "2024-12-29T21:27:18+00:30",
        "--pressure-hpa",
        "686.5208923021977",
        "--temperature-c",
        "6.215036186240347",
        "--delta-t-s",
        "74.44231720312496",
    ]);
    ok(&o);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(
        (v["zenith_deg"].as_f64().unwrap() - 87.43649780813224).abs() < 1e-3,
        "{v}"
    );
    assert!(
        (v["azimuth_deg"].as_f64().unwrap() - 124.14056276733555).abs() < 1e-3,
        "{v}"
    );
}

#[test]
fn bad_input_is_refused_with_the_file_and_line() {
    let dir = scratch("light-bad");
    let table = write(
        &dir,
        "patches.csv",
        &patches(&[("a.png", 1, 500.0, [0.0, 0.0, 1.0])]),
    );
    let ppfd = write(
        &dir,
        "ppfd.csv",
        "time,ppfd_dir_horizontal,ppfd_diff\n2006-07-20T13:00:00-05:00,1500,300\n",
    );
    let times = write(
        &dir,
        "times.csv",
        "left,time\na.png,2006-07-20T13:00:00-05:00\n",
    );
    let canopy = |table: &str, site: &str, times: &str, ppfd: &str| {
        phyllo(&[
            "light",
            "canopy",
            table,
            "--site",
            site,
            "--times",
            times,
            "--ppfd",
            ppfd,
            "-o",
            &s(&dir.join("out")),
        ])
    };
    let refused = |o: &std::process::Output, needles: &[&str]| {
        assert_eq!(o.status.code(), Some(1), "{}", stderr(o));
        let e = stderr(o);
        for n in needles {
            assert!(e.contains(n), "'{n}' not in: {e}");
        }
    };
    ok(&canopy(&table, "40.04,-88.24,220", &times, &ppfd));
    // A time without a zone.
    let no_zone = write(
        &dir,
        "no_zone.csv",
        "left,time\na.png,2006-07-20T13:00:00\n",
    );
    refused(
        &canopy(&table, "40.04,-88.24,220", &no_zone, &ppfd),
        &["no_zone.csv", "line 2", "no time zone"],
    );
    // A site beyond the pole.
    refused(
        &canopy(&table, "91,-88.24,220", &times, &ppfd),
        &["latitude", "91"],
    );
    // PPFD columns missing.
    let no_cols = write(
        &dir,
        "no_cols.csv",
        "time,direct,diffuse\n2006-07-20T13:00:00-05:00,1500,300\n",
    );
    refused(
        &canopy(&table, "40.04,-88.24,220", &times, &no_cols),
        &["no_cols.csv", "PPFD columns are missing"],
    );
    // A patches table without normals (an old one) and a patch with no azimuth.
    let old = write(
        &dir,
        "old.csv",
        "left,region,area_mm2,zenith_deg,azimuth_deg,kept\na.png,,500,12.5,,true\n",
    );
    refused(
        &canopy(&old, "40.04,-88.24,220", &times, &ppfd),
        &["old.csv", "line 2", "no normal"],
    );
    // A pair missing from the times.
    let other = write(
        &dir,
        "other.csv",
        "left,time\nb.png,2006-07-20T13:00:00-05:00\n",
    );
    refused(
        &canopy(&table, "40.04,-88.24,220", &other, &ppfd),
        &["patches.csv", "a.png", "no row"],
    );
    // A curve with fewer points than parameters.
    let two = write(&dir, "two.csv", "ppfd,etr\n100,20\n200,35\n");
    refused(
        &phyllo(&["light", "fit", &two, "-o", &s(&dir.join("fit"))]),
        &["2 points for 2 parameters"],
    );
    let bad = write(&dir, "bad.csv", "ppfd,etr\n100,20\n200,x\n");
    refused(
        &phyllo(&["light", "fit", &bad, "-o", &s(&dir.join("fit"))]),
        &["bad.csv", "line 3", "'x'"],
    );
}
