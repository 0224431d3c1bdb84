//! phyllo-light against its peers, on fixtures that `scripts/peers/light_fixtures.py` made
//! with pvlib 0.16.1, scipy 1.17.1 and statsmodels 0.15.0 (committed; the peers are not in
//! the CI venv):
//!
//! - the sun's apparent zenith and azimuth against pvlib's NREL SPA (`nrel_numpy`) for 1,000
//!   random sites and times from 1950 to 2050, written in random UTC offsets: within 0.001°;
//! - the ETR (eq. 1) and Hill (eq. 2) fits against scipy's `curve_fit`: parameters within
//!   1e-6 relative, standard errors within 1e-4 relative; a fit from a bad start that scipy
//!   cannot finish is an error here too;
//! - the Wald tests against statsmodels' `wald_test`, the block ANOVA against `anova_lm`:
//!   within 1e-6 relative;
//! - the Erbs split against pvlib's `erbs`.

#![allow(
    clippy::unwrap_used,
    clippy::print_stderr,
    reason = "test code: failures are test failures; figures go to the log"
)]

use phyllo_light::fit::{FitOptions, Model, fit, wald};
use phyllo_light::irradiance::erbs;
use phyllo_light::stats::block_anova;
use phyllo_light::sun::{Site, sun_position};
use phyllo_light::time::ZonedTime;
use serde_json::Value;

fn data(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

fn nums(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(num).collect()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn sun_position_agrees_with_pvlib_spa() {
    let mut r = csv::Reader::from_path(data("sun_pvlib.csv")).unwrap();
    let (mut worst_z, mut worst_a, mut rows) = (0.0f64, 0.0f64, 0);
    for rec in r.records() {
        let rec = rec.unwrap();
        let f = |i: usize| rec[i].parse::<f64>().unwrap();
        let time = ZonedTime::parse(&rec[0]).unwrap();
        let site = Site {
            latitude_deg: f(1),
            longitude_deg: f(2),
            elevation_m: f(3),
            pressure_hpa: f(4),
            temperature_c: f(5),
        };
        let s = sun_position(&site, &time, Some(f(6))).unwrap();
        let dz = (s.zenith_deg - f(7)).abs();
        let da = ((s.azimuth_deg - f(9) + 540.0).rem_euclid(360.0) - 180.0).abs();
        assert!(
            (s.geometric_zenith_deg - f(8)).abs() < 1e-3,
            "{} geometric {s:?}",
            &rec[0]
        );
        worst_z = worst_z.max(dz);
        worst_a = worst_a.max(da);
        rows += 1;
    }
    eprintln!(
        "sun vs pvlib nrel_numpy, {rows} rows: worst |Δzenith| {worst_z:.2e}°, worst |Δazimuth| {worst_a:.2e}°"
    );
    assert_eq!(rows, 1000);
    assert!(worst_z < 1e-3 && worst_a < 1e-3);
}

#[test]
fn fits_and_wald_tests_agree_with_scipy_and_statsmodels() {
    let fx: Value =
        serde_json::from_str(&std::fs::read_to_string(data("fits_scipy.json")).unwrap()).unwrap();
    let (mut worst_p, mut worst_se, mut worst_w) = (0.0f64, 0.0f64, 0.0f64);
    let (mut worst_wp, mut worst_same) = (0.0f64, 0.0f64);
    for case in fx["cases"].as_array().unwrap() {
        for (model, key, y_key) in [(Model::Etr, "etr", "etr"), (Model::Hill, "npq", "npq")] {
            let x = nums(&case["etr"][0]["ppfd"]);
            let fits: Vec<_> = case[key]
                .as_array()
                .unwrap()
                .iter()
                .map(|g| {
                    let f = fit(model, &x, &nums(&g[y_key]), &FitOptions::default()).unwrap();
                    for (i, (p, s)) in nums(&g["params"]).iter().zip(nums(&g["se"])).enumerate() {
                        worst_p = worst_p.max(rel(f.params[i], *p));
                        worst_se = worst_se.max(rel(f.se[i], s));
                    }
                    f
                })
                .collect();
            let w = wald(&fits[0], &fits[1]).unwrap();
            for (mine, theirs) in w
                .iter()
                .zip(case[format!("{key}_wald")].as_array().unwrap())
            {
                // W relative (absolute below 1: a W of 0.002 is the square of a difference
                // of nearly equal estimates, whose last digits are the fits' rounding); P
                // absolute (a P of 1e-24 carries those digits times W / 2).
                let w = num(&theirs["statistic"]);
                worst_w = worst_w.max((mine.statistic - w).abs() / w.max(1.0));
                worst_wp = worst_wp.max((mine.p - num(&theirs["p"])).abs());
            }
            // The test itself on the very estimates statsmodels was given: to rounding.
            let given: Vec<_> = fits
                .iter()
                .zip(case[key].as_array().unwrap())
                .map(|(f, g)| phyllo_light::fit::Fit {
                    params: nums(&g["params"]),
                    se: nums(&g["se"]),
                    ..f.clone()
                })
                .collect();
            for (mine, theirs) in wald(&given[0], &given[1])
                .unwrap()
                .iter()
                .zip(case[format!("{key}_wald")].as_array().unwrap())
            {
                worst_same = worst_same
                    .max(rel(mine.statistic, num(&theirs["statistic"])))
                    .max(rel(mine.p, num(&theirs["p"])));
            }
        }
    }
    eprintln!(
        "fits vs curve_fit: worst relative parameter {worst_p:.2e}, SE {worst_se:.2e}; Wald vs statsmodels: \
         W {worst_w:.2e} relative (absolute below 1), P {worst_wp:.2e} absolute; on the same estimates {worst_same:.2e}"
    );
    assert!(worst_p < 1e-6 && worst_se < 1e-4);
    assert!(worst_w < 1e-6 && worst_wp < 1e-6 && worst_same < 1e-10);
    // The bad start: scipy gives no usable covariance; phyllo refuses.
    let bad = &fx["bad_start"];
    assert!(
        bad["scipy"].as_str().unwrap().contains("Covariance"),
        "{}",
        bad["scipy"]
    );
    let e = fit(
        Model::Hill,
        &nums(&bad["ppfd"]),
        &nums(&bad["npq"]),
        &FitOptions {
            start: Some(nums(&bad["start"])),
            ..FitOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    eprintln!("bad start: {e}");
    assert!(e.contains("Hill") && e.contains("start"), "{e}");
}

#[test]
fn block_anova_agrees_with_statsmodels() {
    let fx: Value =
        serde_json::from_str(&std::fs::read_to_string(data("anova_statsmodels.json")).unwrap())
            .unwrap();
    let mut worst = 0.0f64;
    for case in fx["cases"].as_array().unwrap() {
        let rows: Vec<(String, String, f64)> = case["cells"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| {
                (
                    c["treatment"].as_str().unwrap().to_string(),
                    c["block"].as_str().unwrap().to_string(),
                    num(&c["y"]),
                )
            })
            .collect();
        let a = block_anova(&rows).unwrap();
        assert_eq!(a.df_treatment, num(&case["df_treatment"]));
        assert_eq!(a.df_error, num(&case["df_error"]));
        worst = worst
            .max(rel(a.f, num(&case["f"])))
            .max(rel(a.p, num(&case["p"])));
    }
    eprintln!("block ANOVA vs statsmodels anova_lm: worst relative {worst:.2e}");
    assert!(worst < 1e-6);
}

#[test]
fn erbs_split_agrees_with_pvlib() {
    let mut r = csv::Reader::from_path(data("erbs_pvlib.csv")).unwrap();
    let mut worst = 0.0f64;
    for rec in r.records() {
        let rec = rec.unwrap();
        let f = |i: usize| rec[i].parse::<f64>().unwrap();
        let s = erbs(f(2), f(1), rec[0].parse().unwrap());
        for (mine, theirs) in [
            (s.direct_normal, f(3)),
            (s.diffuse_horizontal, f(4)),
            (s.kt, f(5)),
        ] {
            worst = worst.max((mine - theirs).abs() / theirs.abs().max(1.0));
        }
    }
    eprintln!("Erbs vs pvlib: worst {worst:.2e}");
    assert!(worst < 1e-9);
}
