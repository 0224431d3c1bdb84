//! The main statistic of the dissertation's leaf-disc study (§5.4, Biskup et al. 2009): the
//! relative growth rate of A3D per replicate over a chosen window (0–24 h: "one full diel
//! cycle of growth"; also 0–48 h), with the A3D of the subsample discs of one leaf averaged
//! first ("for each replicate, A3D of two subsamples ... was averaged"). Treatments are then
//! compared on it as the dissertation does: outliers beyond ±2 SD of the group median
//! removed, one-way ANOVA, Levene's test, and pairwise t tests with Holm's correction. The
//! t tests pool the SD over all groups by default (R's `pairwise.t.test`, which the
//! dissertation used); `pooled_sd = false` gives each pair's own two-sample test.
//!
//! A replicate is the layout's `replicate` column (the leaf the discs were punched from):
//! discs of wells with one treatment and one replicate are its subsamples. Without that
//! column every disc is its own replicate. Per disc the valid observations nearest to the
//! window's ends are used, within `tolerance_h`. A disc without both is left out, with its
//! reason.

use std::collections::BTreeMap;

use phyllo_analysis::groups::{
    anova, cv_percent, levene, mean, outliers, pairwise_t, pairwise_t_pooled, variance,
};
use phyllo_analysis::growth::{nearest_within, rgr_percent_per_h};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::formats::layout::Layout;
use crate::formats::observations::Observation;

/// One window.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RgrWindow {
    /// Start (h of the campaign's clock).
    pub from_h: f64,
    /// End (h).
    pub to_h: f64,
    /// Largest distance of the observation used from each end (h). Default 1.
    pub tolerance_h: f64,
    /// Pairwise t tests with the SD pooled over all groups (R's default). Default true.
    pub pooled_sd: bool,
}

impl RgrWindow {
    /// `FROM:TO` in hours (`0:24`), with the default tolerance (1 h) and pooled SD.
    pub fn parse(text: &str) -> Result<Self> {
        let bad = || {
            Error::config(
                "rgr window",
                format!("'{text}': expected FROM:TO in hours, as 0:24"),
            )
        };
        let (a, b) = text.split_once(':').ok_or_else(bad)?;
        let (from_h, to_h) = (
            a.trim().parse::<f64>().map_err(|_| bad())?,
            b.trim().parse::<f64>().map_err(|_| bad())?,
        );
        let w = Self {
            from_h,
            to_h,
            tolerance_h: 1.0,
            pooled_sd: true,
        };
        w.validate()?;
        Ok(w)
    }

    /// Checks it: finite ends with `from < to`, a non-negative tolerance below half the window.
    pub fn validate(&self) -> Result<()> {
        if !(self.from_h.is_finite() && self.to_h.is_finite() && self.from_h < self.to_h) {
            return Err(Error::config(
                "rgr window",
                format!(
                    "{}:{}: the start must come before the end",
                    self.from_h, self.to_h
                ),
            ));
        }
        if !(self.tolerance_h >= 0.0 && self.tolerance_h < (self.to_h - self.from_h) / 2.0) {
            return Err(Error::config(
                "rgr window tolerance_h",
                format!(
                    "{}: must be at least 0 and under half the window",
                    self.tolerance_h
                ),
            ));
        }
        Ok(())
    }

    /// A name for files: `0-24h`.
    pub fn label(&self) -> String {
        format!("{}-{}h", self.from_h, self.to_h)
    }
}

/// One replicate's RGR over the window.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReplicateRgr {
    /// The replicate (the layout's `replicate`, or the disc's plant id).
    pub replicate: String,
    /// Its treatment.
    pub treatment: String,
    /// Its discs (plant ids).
    pub discs: Vec<String>,
    /// Mean time of the observations used at the start (h).
    pub time_from_h: f64,
    /// At the end (h).
    pub time_to_h: f64,
    /// Mean A3D of its discs at the start (mm²).
    pub a3d_from_mm2: f64,
    /// At the end (mm²).
    pub a3d_to_mm2: f64,
    /// RGR of the mean A3D (% h⁻¹).
    pub rgr_percent_per_h: f64,
}

/// The treatment comparison on the replicates' RGR.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WindowComparison {
    /// Treatments in order.
    pub treatments: Vec<String>,
    /// Replicates kept per treatment.
    pub n: Vec<usize>,
    /// Replicates removed as outliers per treatment.
    pub outliers: Vec<Vec<String>>,
    /// Mean RGR per treatment (% h⁻¹).
    pub mean: Vec<f64>,
    /// Its SD.
    pub sd: Vec<f64>,
    /// CV (%).
    pub cv_percent: Vec<f64>,
    /// ANOVA (F, P).
    pub anova: Option<(f64, f64)>,
    /// Levene (W, P).
    pub levene: Option<(f64, f64)>,
    /// Pairwise t tests: (a, b, t, df, P, Holm P).
    pub pairwise: Vec<(String, String, f64, f64, f64, f64)>,
}

/// What one window gave.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WindowRgr {
    /// The window.
    pub window: RgrWindow,
    /// Per replicate.
    pub replicates: Vec<ReplicateRgr>,
    /// Discs left out, with the reason.
    pub excluded: Vec<(String, String)>,
    /// The comparison.
    pub comparison: WindowComparison,
}

/// The window's RGR per replicate and the treatment comparison.
pub fn window_rgr(
    observations: &[Observation],
    layout: &Layout,
    window: &RgrWindow,
) -> Result<WindowRgr> {
    window.validate()?;
    let mut by_disc: BTreeMap<&str, Vec<&Observation>> = BTreeMap::new();
    for o in observations
        .iter()
        .filter(|o| o.is_valid() && o.a3d_mm2.is_some())
    {
        by_disc.entry(o.plant_id.as_str()).or_default().push(o);
    }
    // Per replicate: (disc, (t0, a0), (t1, a1)).
    type Ends = (String, (f64, f64), (f64, f64));
    let mut reps: BTreeMap<(String, String), Vec<Ends>> = BTreeMap::new();
    let mut excluded = Vec::new();
    for (disc, list) in &by_disc {
        let t: Vec<f64> = list.iter().map(|o| o.time_h).collect();
        let (i0, i1) = (
            nearest_within(&t, window.from_h, window.tolerance_h),
            nearest_within(&t, window.to_h, window.tolerance_h),
        );
        let (Some(i0), Some(i1)) = (i0, i1) else {
            let missing = if i0.is_none() {
                window.from_h
            } else {
                window.to_h
            };
            excluded.push((
                (*disc).to_string(),
                format!(
                    "no valid A3D within {} h of {} h",
                    window.tolerance_h, missing
                ),
            ));
            continue;
        };
        let o = list[0];
        let replicate = layout
            .get(&(o.plate.clone(), o.well.clone()))
            .map(|w| w.replicate.clone())
            .filter(|r| !r.is_empty())
            .unwrap_or_else(|| (*disc).to_string());
        let a = |i: usize| list[i].a3d_mm2.unwrap_or(f64::NAN);
        reps.entry((o.treatment.clone(), replicate))
            .or_default()
            .push(((*disc).to_string(), (t[i0], a(i0)), (t[i1], a(i1))));
    }
    let replicates: Vec<ReplicateRgr> = reps
        .into_iter()
        .map(|((treatment, replicate), ends)| {
            let n = ends.len() as f64;
            let avg = |f: &dyn Fn(&Ends) -> f64| ends.iter().map(f).sum::<f64>() / n;
            let (t0, a0, t1, a1) = (
                avg(&|e| e.1.0),
                avg(&|e| e.1.1),
                avg(&|e| e.2.0),
                avg(&|e| e.2.1),
            );
            ReplicateRgr {
                replicate,
                treatment,
                discs: ends.iter().map(|e| e.0.clone()).collect(),
                time_from_h: t0,
                time_to_h: t1,
                a3d_from_mm2: a0,
                a3d_to_mm2: a1,
                rgr_percent_per_h: rgr_percent_per_h(t0, a0, t1, a1),
            }
        })
        .collect();
    let comparison = compare(&replicates, window.pooled_sd);
    Ok(WindowRgr {
        window: *window,
        replicates,
        excluded,
        comparison,
    })
}

fn compare(replicates: &[ReplicateRgr], pooled_sd: bool) -> WindowComparison {
    let mut groups: BTreeMap<&str, Vec<(&str, f64)>> = BTreeMap::new();
    for r in replicates
        .iter()
        .filter(|r| r.rgr_percent_per_h.is_finite())
    {
        groups
            .entry(r.treatment.as_str())
            .or_default()
            .push((r.replicate.as_str(), r.rgr_percent_per_h));
    }
    compare_groups(&groups, pooled_sd)
}

/// The dissertation's treatment comparison (§5.4) of named values per treatment: outliers
/// beyond ±2 SD of the group median removed (and named), one-way ANOVA, Levene's test, and
/// pairwise t tests with Holm's correction, the SD pooled over all groups or per pair. The
/// disc campaign's per-time statistics use it too.
pub(crate) fn compare_groups(
    groups: &BTreeMap<&str, Vec<(&str, f64)>>,
    pooled_sd: bool,
) -> WindowComparison {
    let treatments: Vec<String> = groups.keys().map(|k| (*k).to_string()).collect();
    let (mut kept, mut removed) = (Vec::<Vec<f64>>::new(), Vec::new());
    for g in groups.values() {
        let v: Vec<f64> = g.iter().map(|x| x.1).collect();
        let (k, r) = outliers(&v, 2.0);
        kept.push(k.iter().map(|&i| v[i]).collect());
        removed.push(r.iter().map(|&i| g[i].0.to_string()).collect());
    }
    let refs: Vec<&[f64]> = kept.iter().map(Vec::as_slice).collect();
    let tests = if pooled_sd {
        pairwise_t_pooled(&refs)
    } else {
        pairwise_t(&refs)
    };
    WindowComparison {
        n: kept.iter().map(Vec::len).collect(),
        outliers: removed,
        mean: kept.iter().map(|v| mean(v)).collect(),
        sd: kept
            .iter()
            .map(|v| {
                if v.len() > 1 {
                    variance(v).sqrt()
                } else {
                    f64::NAN
                }
            })
            .collect(),
        cv_percent: kept
            .iter()
            .map(|v| if v.len() > 1 { cv_percent(v) } else { f64::NAN })
            .collect(),
        anova: anova(&refs).ok().map(|f| (f.f, f.p)),
        levene: levene(&refs).ok().map(|f| (f.f, f.p)),
        pairwise: tests
            .map(|p| {
                p.into_iter()
                    .map(|q| {
                        (
                            treatments[q.a].clone(),
                            treatments[q.b].clone(),
                            q.test.t,
                            q.test.df,
                            q.test.p,
                            q.p_holm,
                        )
                    })
                    .collect()
            })
            .unwrap_or_default(),
        treatments,
    }
}

/// The replicates as CSV rows (`replicate,treatment,discs,time_from_h,time_to_h,
/// a3d_from_mm2,a3d_to_mm2,rgr_percent_per_h`; discs joined by spaces).
pub fn csv_rows(w: &WindowRgr) -> Vec<Vec<String>> {
    w.replicates
        .iter()
        .map(|r| {
            vec![
                r.replicate.clone(),
                r.treatment.clone(),
                r.discs.join(" "),
                format!("{:.3}", r.time_from_h),
                format!("{:.3}", r.time_to_h),
                format!("{:.4}", r.a3d_from_mm2),
                format!("{:.4}", r.a3d_to_mm2),
                format!("{:.5}", r.rgr_percent_per_h),
            ]
        })
        .collect()
}

/// The header of [`csv_rows`].
pub const CSV_HEADER: [&str; 8] = [
    "replicate",
    "treatment",
    "discs",
    "time_from_h",
    "time_to_h",
    "a3d_from_mm2",
    "a3d_to_mm2",
    "rgr_percent_per_h",
];

/// A Markdown section for `statistics.md`.
pub fn markdown(w: &WindowRgr) -> String {
    use std::fmt::Write as _;
    let c = &w.comparison;
    let mut s = format!(
        "## RGR of A3D over {} h to {} h per replicate\n\nSubsample discs of one replicate averaged; outliers beyond ±2 SD of the \
         median removed; pairwise t tests {} with Holm's correction.\n\n| treatment | n | mean RGR (%/h) | SD | CV (%) | outliers removed |\n|---|---|---|---|---|---|\n",
        w.window.from_h,
        w.window.to_h,
        if w.window.pooled_sd {
            "with the SD pooled over all groups"
        } else {
            "with each pair's own SD"
        }
    );
    for i in 0..c.treatments.len() {
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} | {:.4} | {:.2} | {} |",
            c.treatments[i],
            c.n[i],
            c.mean[i],
            c.sd[i],
            c.cv_percent[i],
            c.outliers[i].join(" ")
        );
    }
    if let Some((f, p)) = c.anova {
        let _ = writeln!(s, "\nANOVA F = {f:.4}, P = {p:.4e}");
    }
    if let Some((l, p)) = c.levene {
        let _ = writeln!(s, "Levene W = {l:.4}, P = {p:.4e}");
    }
    for (a, b, t, df, p, ph) in &c.pairwise {
        let _ = writeln!(
            s,
            "- {a} vs {b}: t = {t:.4} ({df} df), P = {p:.4e}, Holm P = {ph:.4e}"
        );
    }
    for (d, why) in &w.excluded {
        let _ = writeln!(s, "- left out: {d}: {why}");
    }
    s.push('\n');
    s
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;
    use crate::formats::layout::Well;

    fn obs(well: &str, t: f64, a3d: f64) -> Observation {
        Observation {
            capture: format!("c{t}"),
            time_h: t,
            plate: "P1".into(),
            well: well.into(),
            plant_id: format!("P1:{well}:1"),
            treatment: if well.starts_with('A') {
                "water"
            } else {
                "glyphosate"
            }
            .into(),
            a2d_px: 0,
            a2d_mm2: None,
            a3d_mm2: Some(a3d),
            status: "VALID".into(),
            input_sha256: (String::new(), String::new()),
        }
    }

    #[test]
    fn subsamples_are_averaged_before_the_rate_and_gaps_are_named() {
        let mut layout = Layout::new();
        for (w, rep) in [
            ("A1", "L1"),
            ("A2", "L1"),
            ("A3", "L2"),
            ("B1", "L3"),
            ("B2", ""),
        ] {
            layout.insert(
                ("P1".into(), w.into()),
                Well {
                    treatment: String::new(),
                    genotype: String::new(),
                    leaf: Some(9),
                    position: "middle".into(),
                    replicate: rep.into(),
                },
            );
        }
        let mut o = vec![
            obs("A1", 0.2, 100.0),
            obs("A1", 24.1, 150.0),
            obs("A2", 0.0, 60.0),
            obs("A2", 23.9, 90.0),
            obs("A3", 0.0, 50.0),
            obs("A3", 24.0, 70.0),
            obs("B1", 0.0, 80.0),
            obs("B1", 24.0, 80.0),
            // B2 has no observation near 24 h.
            obs("B2", 0.0, 80.0),
            obs("B2", 21.0, 80.0),
        ];
        o.push(Observation {
            status: "INVALID: water".into(),
            ..obs("A3", 12.0, 1.0)
        });
        let w = window_rgr(&o, &layout, &RgrWindow::parse("0:24").unwrap()).unwrap();
        let l1 = w.replicates.iter().find(|r| r.replicate == "L1").unwrap();
        // Mean A3D 80 → 120 between mean times 0.1 h and 24.0 h.
        assert_eq!(l1.discs, ["P1:A1:1", "P1:A2:1"]);
        assert!(
            (l1.rgr_percent_per_h - 100.0 * (1.5f64).ln() / 23.9).abs() < 1e-9,
            "{l1:?}"
        );
        assert_eq!(w.excluded.len(), 1);
        assert!(
            w.excluded[0].0 == "P1:B2:1" && w.excluded[0].1.contains("24 h"),
            "{:?}",
            w.excluded
        );
        assert_eq!(w.comparison.treatments, ["glyphosate", "water"]);
        assert_eq!(w.comparison.n, [1, 2]);
        assert!(RgrWindow::parse("24:0").is_err() && RgrWindow::parse("0-24").is_err());
    }
}
