//! The leaflets' orientation over the pairs (Biskup 2009, §5.1: leaf movement): from the
//! `orientations.csv` tables of `phyllo leaf-angles`, per region its signed midvein
//! inclination, roll and dihedral angle, and, with capture times, their series and the
//! dominant period of the inclination before and after a split time (sunrise).

use std::collections::BTreeMap;

use serde::Serialize;

use crate::formats::orientations::OrientationRecord;
use crate::plot::Series;

/// One region's orientation over the pairs.
#[derive(Clone, Debug, Serialize)]
pub struct OrientationSummary {
    /// The region's id.
    pub region: String,
    /// Pairs whose midvein inclination was measured.
    pub pairs: usize,
    /// Mean signed midvein inclination (°; negative: the tip below the base).
    pub midvein_inclination_mean_deg: Option<f64>,
    /// Its smallest value (°).
    pub midvein_inclination_min_deg: Option<f64>,
    /// Its largest value (°).
    pub midvein_inclination_max_deg: Option<f64>,
    /// Mean roll about the midvein (°).
    pub roll_mean_deg: Option<f64>,
    /// Mean dihedral angle (°; 180 = flat).
    pub dihedral_mean_deg: Option<f64>,
    /// With times: the dominant period of the signed inclination (h), from at least 6 points.
    pub period_h: Option<f64>,
    /// Before the split time.
    pub period_before_split_h: Option<f64>,
    /// After it.
    pub period_after_split_h: Option<f64>,
}

/// One region at one capture time (`orientation_series.csv`).
#[derive(Clone, Debug, Serialize)]
pub struct OrientationPoint {
    /// The region's id.
    pub region: String,
    /// The pair's left image.
    pub left: String,
    /// Its capture time (h).
    pub hours: f64,
    /// Signed midvein inclination (°).
    pub midvein_inclination_deg: Option<f64>,
    /// Roll (°).
    pub roll_deg: Option<f64>,
    /// Dihedral angle (°).
    pub dihedral_deg: Option<f64>,
}

/// The columns of `orientation_series.csv`.
pub const SERIES_COLUMNS: &[&str] = &[
    "region",
    "left",
    "hours",
    "midvein_inclination_deg",
    "roll_deg",
    "dihedral_deg",
];

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

/// Per region (sorted by id): the summary and, with `times`, the series (sorted by time) and
/// the series' plot lines. Rows whose pair has no time are left out of the series only.
pub(crate) fn summarize(
    records: &[OrientationRecord],
    times: Option<&BTreeMap<String, f64>>,
    split_h: Option<f64>,
) -> (Vec<OrientationSummary>, Vec<OrientationPoint>, Vec<Series>) {
    let mut by_region: BTreeMap<&str, Vec<&OrientationRecord>> = BTreeMap::new();
    for r in records {
        by_region.entry(&r.region).or_default().push(r);
    }
    let (mut summaries, mut points, mut plot) = (Vec::new(), Vec::new(), Vec::new());
    for (region, rows) in by_region {
        let incl: Vec<f64> = rows
            .iter()
            .filter_map(|r| r.midvein_inclination_deg)
            .collect();
        let mut series: Vec<(f64, &OrientationRecord)> = times
            .map(|t| {
                rows.iter()
                    .filter_map(|r| t.get(&r.left).map(|&h| (h, *r)))
                    .collect()
            })
            .unwrap_or_default();
        series.sort_by(|a, b| a.0.total_cmp(&b.0));
        let signed: Vec<(f64, f64)> = series
            .iter()
            .filter_map(|(h, r)| r.midvein_inclination_deg.map(|v| (*h, v)))
            .collect();
        let part = |before: bool| -> Vec<(f64, f64)> {
            split_h.map_or_else(Vec::new, |s| {
                signed
                    .iter()
                    .copied()
                    .filter(|p| (p.0 <= s) == before)
                    .collect()
            })
        };
        summaries.push(OrientationSummary {
            region: region.to_string(),
            pairs: incl.len(),
            midvein_inclination_mean_deg: mean(incl.iter().copied()),
            midvein_inclination_min_deg: incl.iter().copied().reduce(f64::min),
            midvein_inclination_max_deg: incl.iter().copied().reduce(f64::max),
            roll_mean_deg: mean(rows.iter().filter_map(|r| r.roll_deg)),
            dihedral_mean_deg: mean(rows.iter().filter_map(|r| r.dihedral_deg)),
            period_h: super::series_period(&signed),
            period_before_split_h: super::series_period(&part(true)),
            period_after_split_h: super::series_period(&part(false)),
        });
        if !signed.is_empty() {
            plot.push(Series {
                name: region.to_string(),
                points: signed.iter().map(|&(h, v)| (h, v, f64::NAN)).collect(),
            });
        }
        points.extend(series.into_iter().map(|(h, r)| OrientationPoint {
            region: region.to_string(),
            left: r.left.clone(),
            hours: h,
            midvein_inclination_deg: r.midvein_inclination_deg,
            roll_deg: r.roll_deg,
            dihedral_deg: r.dihedral_deg,
        }));
    }
    (summaries, points, plot)
}

/// The rows of `orientation_series.csv`.
pub(crate) fn series_rows(points: &[OrientationPoint]) -> impl Iterator<Item = Vec<String>> + '_ {
    let f = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.2}"));
    points.iter().map(move |p| {
        vec![
            p.region.clone(),
            p.left.clone(),
            format!("{}", p.hours),
            f(p.midvein_inclination_deg),
            f(p.roll_deg),
            f(p.dihedral_deg),
        ]
    })
}
