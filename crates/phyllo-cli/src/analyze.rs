//! `phyllo analyze`: distributions per group, KS tests between groups, and time series
//! (MTA with a running mean and the FWHM; tracked regions' angles and oscillation periods).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, bail};
use phyllo::analysis::angles::{circular_mean_deg, fwhm_deg, histogram, mean_tilt_deg};
use phyllo::analysis::ks::ks_2samp;
use phyllo::analysis::resample::{ResampleParams, resample};
use phyllo::analysis::series::{dominant_period, running_mean};
use serde::Serialize;

use crate::cli::AnalyzeArgs;
use crate::info::emit;

/// One kept patch.
struct Row {
    left: String,
    region: String,
    area_mm2: f64,
    zenith_deg: f64,
    azimuth_deg: Option<f64>,
}

fn read_patches(path: &Path, rows: &mut Vec<Row>) -> Result<()> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| {
        header.iter().position(|h| *h == name).with_context(|| {
            format!(
                "{}: line 1: no column '{name}' (is this a patches.csv of phyllo leaf-angles?)",
                path.display()
            )
        })
    };
    let (cl, cr, ca, cz, caz, ck) = (
        col("left")?,
        col("region")?,
        col("area_mm2")?,
        col("zenith_deg")?,
        col("azimuth_deg")?,
        col("kept")?,
    );
    for (k, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let lineno = k + 2;
        if f.len() != header.len() {
            bail!(
                "{}: line {lineno}: {} fields, the header has {}",
                path.display(),
                f.len(),
                header.len()
            );
        }
        if f[ck] != "true" {
            continue;
        }
        let num = |i: usize, what: &str| -> Result<f64> {
            f[i].parse::<f64>().with_context(|| {
                format!(
                    "{}: line {lineno}: {what} '{}' is not a number",
                    path.display(),
                    f[i]
                )
            })
        };
        rows.push(Row {
            left: f[cl].to_string(),
            region: f[cr].to_string(),
            area_mm2: num(ca, "area_mm2")?,
            zenith_deg: num(cz, "zenith_deg")?,
            azimuth_deg: if f[caz].is_empty() {
                None
            } else {
                Some(num(caz, "azimuth_deg")?)
            },
        });
    }
    Ok(())
}

/// `key,value` CSV (header line first) into a map.
fn read_map(path: &Path, value: &str) -> Result<BTreeMap<String, String>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut out = BTreeMap::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let Some((a, b)) = line.split_once(',') else {
            bail!("{}: line {}: expected left,{value}", path.display(), k + 1);
        };
        out.insert(a.trim().to_string(), b.trim().to_string());
    }
    Ok(out)
}

#[derive(Serialize)]
struct GroupSummary {
    group: String,
    patches: usize,
    mta_deg: Option<f64>,
    fwhm_deg: Option<f64>,
    zenith_share_10deg: Vec<f64>,
    azimuth_circular_mean_deg: Option<f64>,
    azimuth_resultant_length: Option<f64>,
    /// With `--ground-mm2`: the group's patches resampled to the leaf-area budget of its
    /// captures.
    #[serde(skip_serializing_if = "Option::is_none")]
    resampled: Option<ResampledSummary>,
}

/// The Monte-Carlo resampling of one set of patches.
#[derive(Serialize)]
struct ResampledSummary {
    captures: usize,
    budget_mm2: f64,
    repetitions: usize,
    seed: u64,
    budget_reached: bool,
    mta_deg: f64,
    mta_sd_deg: f64,
    patches_per_draw: f64,
    area_per_draw_mm2: f64,
    zenith_share_10deg: Vec<f64>,
}

/// Resamples `rows` when `--ground-mm2` is given, to the leaf-area budget of the captures
/// (left images) they come from.
fn resampled(a: &AnalyzeArgs, rows: &[&Row], salt: u64) -> Option<ResampledSummary> {
    let ground = a.ground_mm2?;
    let captures = rows
        .iter()
        .map(|r| r.left.as_str())
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    let (z, w): (Vec<f64>, Vec<f64>) = rows.iter().map(|r| (r.zenith_deg, r.area_mm2)).unzip();
    let p = ResampleParams {
        budget_mm2: a.resample_share * ground * captures as f64,
        repetitions: a.resample_runs,
        seed: a.seed ^ salt,
    };
    resample(&z, &w, &p).map(|r| ResampledSummary {
        captures,
        budget_mm2: p.budget_mm2,
        repetitions: p.repetitions,
        seed: p.seed,
        budget_reached: r.budget_reached,
        mta_deg: r.mta_deg,
        mta_sd_deg: r.mta_sd_deg,
        patches_per_draw: r.patches_per_draw,
        area_per_draw_mm2: r.area_per_draw_mm2,
        zenith_share_10deg: r.zenith_share_10deg,
    })
}

/// A stable 64-bit salt for a name (FNV-1a), so that each group and time point draws its own
/// stream from the one `--seed`.
fn salt(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

#[derive(Serialize)]
struct KsRow {
    a: String,
    b: String,
    d: f64,
    p: f64,
}

#[derive(Serialize)]
struct TrackedRegion {
    region: String,
    points: usize,
    period_h: Option<f64>,
    period_before_split_h: Option<f64>,
    period_after_split_h: Option<f64>,
}

pub fn run(a: &AnalyzeArgs, json: bool) -> Result<()> {
    if let Some(g) = a.ground_mm2
        && !(g.is_finite() && g > 0.0)
    {
        bail!("--ground-mm2 must be a positive area in mm², not {g}");
    }
    if !(a.resample_share.is_finite() && a.resample_share > 0.0) || a.resample_runs == 0 {
        bail!("--resample-share must be positive and --resample-runs at least 1");
    }
    let mut rows = Vec::new();
    for t in &a.tables {
        read_patches(t, &mut rows)?;
    }
    let groups = a
        .groups
        .as_deref()
        .map(|p| read_map(p, "group"))
        .transpose()?;
    let times = a
        .times
        .as_deref()
        .map(|p| -> Result<BTreeMap<String, f64>> {
            read_map(p, "hours")?
                .into_iter()
                .map(|(k, v)| {
                    let h = v.parse::<f64>().with_context(|| {
                        format!("{}: '{v}' is not a number of hours", p.display())
                    })?;
                    Ok((k, h))
                })
                .collect()
        })
        .transpose()?;
    let group_of = |left: &str| {
        groups.as_ref().map_or("all".to_string(), |g| {
            g.get(left).cloned().unwrap_or_else(|| "ungrouped".into())
        })
    };
    let mut by_group: BTreeMap<String, Vec<&Row>> = BTreeMap::new();
    for r in &rows {
        by_group.entry(group_of(&r.left)).or_default().push(r);
    }
    let summaries: Vec<GroupSummary> = by_group
        .iter()
        .map(|(g, rs)| {
            let zen: Vec<f64> = rs.iter().map(|r| r.zenith_deg).collect();
            let area: Vec<f64> = rs.iter().map(|r| r.area_mm2).collect();
            let h = histogram(&zen, &area, 0.0, 90.0, 10.0);
            let (az, aw): (Vec<f64>, Vec<f64>) = rs
                .iter()
                .filter_map(|r| r.azimuth_deg.map(|v| (v, r.area_mm2)))
                .unzip();
            let circ = circular_mean_deg(&az, &aw);
            GroupSummary {
                resampled: resampled(a, rs, salt(g)),
                group: g.clone(),
                patches: rs.len(),
                mta_deg: mean_tilt_deg(&zen, &area),
                fwhm_deg: fwhm_deg(&h),
                zenith_share_10deg: h.share,
                azimuth_circular_mean_deg: circ.map(|c| c.0),
                azimuth_resultant_length: circ.map(|c| c.1),
            }
        })
        .collect();
    let names: Vec<&String> = by_group.keys().collect();
    let mut ks = Vec::new();
    for i in 0..names.len() {
        for j in i + 1..names.len() {
            let za: Vec<f64> = by_group[names[i]].iter().map(|r| r.zenith_deg).collect();
            let zb: Vec<f64> = by_group[names[j]].iter().map(|r| r.zenith_deg).collect();
            if let Ok(r) = ks_2samp(&za, &zb) {
                ks.push(KsRow {
                    a: names[i].clone(),
                    b: names[j].clone(),
                    d: r.d,
                    p: r.p,
                });
            }
        }
    }
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("cannot create {}", a.output.display()))?;
    // Plots: area-weighted zenith (10°) and azimuth (30°) histograms per group.
    let zen_groups: Vec<(String, Vec<f64>)> = summaries
        .iter()
        .map(|g| (g.group.clone(), g.zenith_share_10deg.clone()))
        .collect();
    let zen_edges: Vec<f64> = (0..=9).map(|i| 10.0 * f64::from(i)).collect();
    let az_edges: Vec<f64> = (0..=12).map(|i| 30.0 * f64::from(i)).collect();
    let az_groups: Vec<(String, Vec<f64>)> = by_group
        .iter()
        .map(|(g, rs)| {
            let (az, aw): (Vec<f64>, Vec<f64>) = rs
                .iter()
                .filter_map(|r| r.azimuth_deg.map(|v| (v, r.area_mm2)))
                .unzip();
            (g.clone(), histogram(&az, &aw, 0.0, 360.0, 30.0).share)
        })
        .collect();
    let mut plots = vec![
        (
            "zenith.svg",
            crate::plot::bar_plot(
                "Zenith angle distribution",
                "zenith (°)",
                &zen_edges,
                &zen_groups,
            ),
        ),
        (
            "azimuth.svg",
            crate::plot::bar_plot(
                "Azimuth distribution",
                "azimuth (° from north)",
                &az_edges,
                &az_groups,
            ),
        ),
    ];
    let mut mta_series: Vec<crate::plot::Series> = Vec::new();
    let mut tracked = Vec::new();
    if let Some(times) = &times {
        // MTA per time point and group, with the running mean and the FWHM.
        let mut series = String::from("group,hours,patches,mta_deg,mta_running_deg,fwhm_deg");
        if a.ground_mm2.is_some() {
            series +=
                ",mta_resampled_deg,mta_resampled_sd_deg,mta_resampled_running_deg,budget_reached";
        }
        series.push('\n');
        for (g, rs) in &by_group {
            let mut at: BTreeMap<i64, (f64, Vec<&Row>)> = BTreeMap::new();
            for r in rs {
                if let Some(&h) = times.get(&r.left) {
                    at.entry((h * 1e6).round() as i64)
                        .or_insert((h, Vec::new()))
                        .1
                        .push(r);
                }
            }
            let t: Vec<f64> = at.values().map(|v| v.0).collect();
            let mta: Vec<f64> = at
                .values()
                .map(|v| {
                    let (z, w): (Vec<f64>, Vec<f64>) =
                        v.1.iter().map(|r| (r.zenith_deg, r.area_mm2)).unzip();
                    mean_tilt_deg(&z, &w).unwrap_or(f64::NAN)
                })
                .collect();
            let run = running_mean(&t, &mta, a.window_h);
            // Resampled per time point (the seed's §5.3), when asked for.
            let res: Vec<Option<ResampledSummary>> = at
                .iter()
                .map(|(key, v)| resampled(a, &v.1, salt(g) ^ (*key as u64)))
                .collect();
            let res_mta: Vec<f64> = res
                .iter()
                .map(|r| r.as_ref().map_or(f64::NAN, |r| r.mta_deg))
                .collect();
            let res_run = running_mean(&t, &res_mta, a.window_h);
            let mut points = Vec::new();
            for (k, v) in at.values().enumerate() {
                let (z, w): (Vec<f64>, Vec<f64>) =
                    v.1.iter().map(|r| (r.zenith_deg, r.area_mm2)).unzip();
                let f = fwhm_deg(&histogram(&z, &w, 0.0, 90.0, 10.0));
                // The plot shows the resampled MTA when resampling is on.
                let shown = if a.ground_mm2.is_some() {
                    res_run[k]
                } else {
                    run[k]
                };
                points.push((t[k], shown, f.map_or(0.0, |x| x / 2.0)));
                let _ = write!(
                    series,
                    "{g},{:.4},{},{:.3},{:.3},{}",
                    t[k],
                    v.1.len(),
                    mta[k],
                    run[k],
                    f.map_or(String::new(), |x| format!("{x:.2}"))
                );
                if a.ground_mm2.is_some() {
                    let _ = match &res[k] {
                        Some(r) => write!(
                            series,
                            ",{:.3},{:.3},{:.3},{}",
                            r.mta_deg, r.mta_sd_deg, res_run[k], r.budget_reached
                        ),
                        None => write!(series, ",,,,"),
                    };
                }
                series.push('\n');
            }
            mta_series.push(crate::plot::Series {
                name: g.clone(),
                points,
            });
        }
        std::fs::write(a.output.join("series.csv"), series).context("cannot write series.csv")?;
        // Tracked manual regions: angle over time and dominant periods.
        let mut by_region: BTreeMap<&str, Vec<(f64, f64)>> = BTreeMap::new();
        for r in rows.iter().filter(|r| !r.region.is_empty()) {
            if let Some(&h) = times.get(&r.left) {
                by_region
                    .entry(&r.region)
                    .or_default()
                    .push((h, r.zenith_deg));
            }
        }
        for (region, mut pts) in by_region {
            pts.sort_by(|x, y| x.0.total_cmp(&y.0));
            let period = |p: &[(f64, f64)]| -> Option<f64> {
                if p.len() < 6 {
                    return None;
                }
                let (t, z): (Vec<f64>, Vec<f64>) = p.iter().copied().unzip();
                let span = t[t.len() - 1] - t[0];
                let step = span / (t.len() - 1) as f64;
                dominant_period(&t, &z, 2.5 * step, span)
            };
            let (before, after) = match a.split_h {
                Some(s) => {
                    let b: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.0 <= s).collect();
                    let af: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.0 > s).collect();
                    (period(&b), period(&af))
                }
                None => (None, None),
            };
            tracked.push(TrackedRegion {
                region: region.to_string(),
                points: pts.len(),
                period_h: period(&pts),
                period_before_split_h: before,
                period_after_split_h: after,
            });
        }
    }
    if !mta_series.is_empty() {
        plots.push((
            "mta.svg",
            crate::plot::time_plot(
                "Mean tilt angle (running mean; band: FWHM of the zenith distribution)",
                "MTA (°)",
                &mta_series,
                &[],
            ),
        ));
    }
    for (name, svg) in &plots {
        let p = a.output.join(name);
        std::fs::write(&p, svg).with_context(|| format!("cannot write {}", p.display()))?;
    }
    let summary = serde_json::json!({
        "tables": a.tables.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "groups": summaries,
        "ks_tests": ks,
        "tracked_regions": tracked,
        "window_h": a.window_h,
        "resampling": a.ground_mm2.map(|g| serde_json::json!({
            "ground_mm2": g,
            "share": a.resample_share,
            "repetitions": a.resample_runs,
            "seed": a.seed,
        })),
    });
    std::fs::write(
        a.output.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )
    .context("cannot write summary.json")?;
    emit(&summary, json, || {
        let mut t = String::new();
        for g in &summaries {
            let _ = writeln!(
                t,
                "{}: {} patches, MTA {}, FWHM {}",
                g.group,
                g.patches,
                g.mta_deg.map_or("n/a".into(), |m| format!("{m:.1}°")),
                g.fwhm_deg.map_or("n/a".into(), |m| format!("{m:.1}°"))
            );
            if let Some(r) = &g.resampled {
                let _ = writeln!(
                    t,
                    "  resampled to {:.0} mm² × {}: MTA {:.1}° ± {:.1}°, {:.0} patches per draw{}",
                    r.budget_mm2,
                    r.repetitions,
                    r.mta_deg,
                    r.mta_sd_deg,
                    r.patches_per_draw,
                    if r.budget_reached {
                        ""
                    } else {
                        " (budget not reached: all patches used)"
                    }
                );
            }
        }
        for k in &ks {
            let _ = writeln!(t, "KS {} vs {}: D {:.3}, P {:.3e}", k.a, k.b, k.d, k.p);
        }
        for r in &tracked {
            let f = |v: Option<f64>| v.map_or("n/a".into(), |h| format!("{:.2} h", h));
            let _ = writeln!(
                t,
                "region {}: {} points, period {}, before {}, after {}",
                r.region,
                r.points,
                f(r.period_h),
                f(r.period_before_split_h),
                f(r.period_after_split_h)
            );
        }
        let _ = write!(t, "wrote {}", a.output.join("summary.json").display());
        t
    })
}
