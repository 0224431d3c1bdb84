//! `config_spec`: every configuration parameter of a campaign — its type, unit, default,
//! allowed range and where it comes from — written into the database by `phyllo screen init`.
//! A campaign's configuration is checked against it before anything is stored.

use serde_json::Value;

use crate::db::{Tx, Val};
use crate::error::{Result, ScreenError};

/// One parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Param {
    /// `profile` (the leaf-disc profile) or `platform` (queue and watchdog settings).
    pub scope: &'static str,
    /// Its key (a table's keys as `table.key`).
    pub key: &'static str,
    /// `number`, `integer`, `pair` (two numbers), `span` (`MIN:MAX`), `window` (`WxH`),
    /// `text`.
    pub kind: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// Its default, as JSON.
    pub default: &'static str,
    /// Smallest allowed value (numbers, each element of pairs, spans and windows).
    pub min: f64,
    /// Largest allowed value.
    pub max: f64,
    /// Where the default comes from.
    pub source: &'static str,
    /// What it is.
    pub description: &'static str,
}

const S54: &str = "Biskup 2009, §5.4 and Appendix S1";

macro_rules! p {
    ($scope:expr, $key:expr, $kind:expr, $unit:expr, $default:expr, $min:expr, $max:expr, $source:expr, $d:expr) => {
        Param {
            scope: $scope,
            key: $key,
            kind: $kind,
            unit: $unit,
            default: $default,
            min: $min,
            max: $max,
            source: $source,
            description: $d,
        }
    };
}

/// Every parameter phyllo knows.
pub const PARAMS: &[Param] = &[
    p!(
        "profile",
        "focal_px",
        "number",
        "px",
        "3500",
        1.0,
        1e6,
        S54,
        "focal length of the stage camera"
    ),
    p!(
        "profile",
        "principal_point_px",
        "pair",
        "px",
        "[639.5, 479.5]",
        -1e5,
        1e5,
        S54,
        "principal point (x, y)"
    ),
    p!(
        "profile",
        "baseline_mm",
        "number",
        "mm",
        "20",
        1e-3,
        1e4,
        S54,
        "stage shift between the two images of a pair"
    ),
    p!(
        "profile",
        "scan_line_angle_deg",
        "number",
        "°",
        "-0.09",
        -45.0,
        45.0,
        S54,
        "rotation that puts the stage motion along the scan lines"
    ),
    p!(
        "profile",
        "disparities",
        "span",
        "px",
        "\"620:680\"",
        -1e5,
        1e5,
        S54,
        "disparities searched"
    ),
    p!(
        "profile",
        "window",
        "window",
        "px",
        "\"35x15\"",
        1.0,
        1001.0,
        S54,
        "C2 correlation window"
    ),
    p!(
        "profile",
        "median_radius_px",
        "integer",
        "px",
        "25",
        0.0,
        1000.0,
        S54,
        "disc median filter on the disparity"
    ),
    p!(
        "profile",
        "mean_radius_px",
        "integer",
        "px",
        "15",
        0.0,
        1000.0,
        S54,
        "disc mean filter on Z"
    ),
    p!(
        "profile",
        "grid_step_px",
        "integer",
        "px",
        "7",
        1.0,
        1000.0,
        S54,
        "grid step of the A3D mesh"
    ),
    p!(
        "profile",
        "fill_sigma_px",
        "number",
        "px",
        "7",
        0.1,
        1000.0,
        "phyllo",
        "σ of the normalized convolution that fills unmatched pixels"
    ),
    p!(
        "profile",
        "rgr_running_mean_h",
        "number",
        "h",
        "2.5",
        0.0,
        1000.0,
        S54,
        "running mean of RGR (0: none)"
    ),
    p!(
        "profile",
        "lights_on_h",
        "number",
        "h",
        "6",
        0.0,
        24.0,
        "phyllo",
        "lights on (clock hour)"
    ),
    p!(
        "profile",
        "lights_off_h",
        "number",
        "h",
        "22",
        0.0,
        24.0,
        "phyllo",
        "lights off (clock hour)"
    ),
    p!(
        "profile",
        "segmentation.min_gray",
        "number",
        "gray level",
        "100",
        0.0,
        65535.0,
        S54,
        "smallest disc gray value after flat-field correction"
    ),
    p!(
        "profile",
        "segmentation.max_gray",
        "number",
        "gray level",
        "255",
        0.0,
        65535.0,
        S54,
        "largest disc gray value"
    ),
    p!(
        "profile",
        "segmentation.erosion_px",
        "number",
        "px",
        "10",
        0.0,
        1000.0,
        S54,
        "erosion depth by the distance transform"
    ),
    p!(
        "profile",
        "segmentation.ring_fraction",
        "number",
        "1",
        "0.6",
        0.01,
        0.99,
        S54,
        "ring fill that ends the radial profile (× 2πr)"
    ),
    p!(
        "profile",
        "segmentation.min_area_px",
        "integer",
        "px",
        "500",
        1.0,
        1e9,
        S54,
        "smallest disc"
    ),
    p!(
        "profile",
        "segmentation.disparity_tolerance_px",
        "number",
        "px",
        "100",
        0.0,
        1e5,
        S54,
        "accepted deviation of a pair's centroid disparity"
    ),
    p!(
        "profile",
        "segmentation.max_dy_px",
        "number",
        "px",
        "50",
        0.0,
        1e5,
        S54,
        "largest vertical centroid offset of a pair"
    ),
    p!(
        "profile",
        "segmentation.track_radius_px",
        "number",
        "px",
        "360",
        0.0,
        1e5,
        S54,
        "a disc this close to a known one is the same plant"
    ),
    p!(
        "profile",
        "segmentation.roi_margin_px",
        "integer",
        "px",
        "20",
        0.0,
        1e4,
        S54,
        "margin of the ROI crops"
    ),
    p!(
        "platform",
        "lease_s",
        "number",
        "s",
        "60",
        0.1,
        86400.0,
        "phyllo",
        "a running job's lease; renewed by heartbeat every third of it while the job reports progress"
    ),
    p!(
        "platform",
        "stall_s",
        "number",
        "s",
        "600",
        0.1,
        604800.0,
        "phyllo",
        "a job silent in its progress hook this long is hung: its lease is no longer renewed"
    ),
    p!(
        "platform",
        "max_attempts",
        "integer",
        "1",
        "5",
        1.0,
        1000.0,
        "phyllo",
        "failed runs of a job before it is dead"
    ),
    p!(
        "platform",
        "max_rescues",
        "integer",
        "1",
        "100",
        1.0,
        100000.0,
        "phyllo",
        "lost leases (killed workers) of a job before it is dead"
    ),
    p!(
        "platform",
        "backoff_s",
        "number",
        "s",
        "2",
        0.0,
        86400.0,
        "phyllo",
        "first retry delay; doubled per failure"
    ),
    p!(
        "platform",
        "backlog_warn",
        "integer",
        "jobs",
        "1000",
        1.0,
        1e9,
        "Biskup 2009, Appendix S1 (watchdog)",
        "waiting jobs of one type above which the watchdog warns"
    ),
    p!(
        "platform",
        "heartbeat_warn_s",
        "number",
        "s",
        "120",
        0.1,
        86400.0,
        "Biskup 2009, Appendix S1 (watchdog)",
        "node heartbeat age above which the watchdog warns"
    ),
    p!(
        "platform",
        "min_free_mb",
        "number",
        "MiB",
        "1024",
        0.0,
        1e9,
        "Biskup 2009, Appendix S1 (watchdog)",
        "free space of the data root below which the watchdog warns"
    ),
];

/// Writes the specification into `config_spec` (replacing an older one).
pub async fn store(tx: &mut Tx) -> Result<()> {
    tx.exec("DELETE FROM config_spec", &[]).await?;
    for p in PARAMS {
        tx.exec(
            "INSERT INTO config_spec (scope, key, kind, unit, default_json, min_value, max_value, source, description) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9)",
            &[
                p.scope.into(),
                p.key.into(),
                p.kind.into(),
                p.unit.into(),
                p.default.into(),
                Val::from(p.min),
                Val::from(p.max),
                p.source.into(),
                p.description.into(),
            ],
        )
        .await?;
    }
    Ok(())
}

fn lookup<'a>(json: &'a Value, key: &str) -> Option<&'a Value> {
    key.split('.').try_fold(json, |v, k| v.get(k))
}

fn numbers(p: &Param, v: &Value) -> Option<Vec<f64>> {
    match p.kind {
        "number" | "integer" => v.as_f64().map(|x| vec![x]),
        "pair" => v
            .as_array()
            .map(|a| a.iter().filter_map(Value::as_f64).collect()),
        "span" => v.as_str().and_then(|t| {
            let (a, b) = t.split_once(':')?;
            Some(vec![a.trim().parse().ok()?, b.trim().parse().ok()?])
        }),
        "window" => v.as_str().and_then(|t| {
            let (a, b) = t.split_once('x')?;
            Some(vec![a.trim().parse().ok()?, b.trim().parse().ok()?])
        }),
        _ => None,
    }
}

/// Checks a configuration (as the JSON its settings type serializes to) against the
/// specification of `scope`; `source` names it in errors.
pub fn check(scope: &str, json: &Value, source: &str) -> Result<()> {
    for p in PARAMS.iter().filter(|p| p.scope == scope) {
        let Some(v) = lookup(json, p.key) else {
            continue;
        };
        if p.kind == "text" || v.is_null() {
            continue;
        }
        let Some(vals) = numbers(p, v) else {
            return Err(ScreenError::invalid(
                format!("{source}: {}", p.key),
                format!("{v} is not a {} value", p.kind),
            ));
        };
        for x in vals {
            if !(x.is_finite() && x >= p.min && x <= p.max) {
                return Err(ScreenError::invalid(
                    format!("{source}: {}", p.key),
                    format!(
                        "{x} {} is outside its specification [{}, {}] ({})",
                        p.unit, p.min, p.max, p.description
                    ),
                ));
            }
            if p.kind == "integer" && x.fract() != 0.0 {
                return Err(ScreenError::invalid(
                    format!("{source}: {}", p.key),
                    format!("{x} is not a whole number"),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;
    use phyllo::discs::DiscConfig;

    /// The specification's defaults are the profile's defaults, and each is inside its range.
    #[test]
    fn defaults_agree_with_the_profile_and_their_ranges() {
        let json = serde_json::to_value(DiscConfig::default()).unwrap();
        for p in PARAMS.iter().filter(|p| p.scope == "profile") {
            let want: Value = serde_json::from_str(p.default).unwrap();
            let got = lookup(&json, p.key).unwrap_or_else(|| panic!("{} missing", p.key));
            let (a, b) = (numbers(p, &want).unwrap(), numbers(p, got).unwrap());
            assert_eq!(a, b, "{}", p.key);
        }
        check("profile", &json, "defaults").unwrap();
        let mut bad = json.clone();
        bad["segmentation"]["ring_fraction"] = serde_json::json!(1.5);
        let e = check("profile", &bad, "discs.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("discs.toml") && e.contains("segmentation.ring_fraction"),
            "{e}"
        );
    }
}
