//! The analysis of leaf-angle tables (`phyllo analyze`): distributions per treatment group,
//! Kolmogorov–Smirnov tests between groups, and time series — the MTA of each group with a
//! running mean and the FWHM, and the angles and oscillation periods of tracked manual
//! regions (Biskup 2009, §5.1) — optionally with the Monte-Carlo resampling of patches to a
//! fixed leaf area per capture (§5.3); and the leaflets' orientation from `orientations.csv`
//! (signed midvein inclination, roll, dihedral; with times their series and the periods of the
//! inclination before and after a split time: [`OrientationSummary`]).

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use phyllo_analysis::angles::{AngleSummary, PatchAngle, fwhm_deg, histogram, mean_tilt_deg};
use phyllo_analysis::ks::ks_2samp;
use phyllo_analysis::resample::{ResampleParams, resample};
use phyllo_analysis::series::{dominant_period, running_mean};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::files::{write_json, write_text};
use crate::formats::keyed;
use crate::formats::orientations as formats_orientations;
use crate::formats::patches::{self, PatchRecord};
use crate::formats::series::{self, ResampledPoint, SeriesRow};
use crate::formats::write_csv;
use crate::plot::{HeatPanel, Series, bar_plot, heat_map, time_plot};
use crate::progress::{Progress, checkpoint};
use crate::workflow::{Report, Settings, Workflow, json};

mod orientations;

pub use orientations::{OrientationPoint, OrientationSummary};

/// The Monte-Carlo resampling (Biskup 2009, §5.3): patches drawn at random up to `share` ×
/// `ground_mm2` of leaf area per capture, `runs` times, so that captures with more
/// reconstructed patches do not weigh more.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ResamplingConfig {
    /// Ground area seen in each capture (mm²); required.
    pub ground_mm2: f64,
    /// Leaf area drawn per capture as a share of the ground area. Default 0.15 (the
    /// dissertation's).
    pub share: f64,
    /// Repetitions of the draw. Default 10 (the dissertation's).
    pub runs: usize,
    /// Seed of the draws; each group and time point draws its own stream from it.
    /// Default 1.
    pub seed: u64,
}

impl Default for ResamplingConfig {
    fn default() -> Self {
        Self {
            ground_mm2: f64::NAN,
            share: 0.15,
            runs: 10,
            seed: 1,
        }
    }
}

/// The settings of the analysis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnalyzeConfig {
    /// Running-mean window of the MTA series (h). Default 1 (the dissertation's).
    pub window_h: f64,
    /// Split time (h) for the oscillation periods of tracked regions (e.g. sunrise): one
    /// period before, one after. Default none.
    pub split_h: Option<f64>,
    /// Resampling, when given.
    pub resampling: Option<ResamplingConfig>,
}

impl Default for AnalyzeConfig {
    fn default() -> Self {
        Self {
            window_h: 1.0,
            split_h: None,
            resampling: None,
        }
    }
}

impl Settings for AnalyzeConfig {
    const WHAT: &'static str = "analysis settings file";

    fn validate(&self) -> Result<()> {
        if !(self.window_h.is_finite() && self.window_h > 0.0) {
            return Err(Error::config(
                "window_h",
                format!("{}: must be a positive number of hours", self.window_h),
            ));
        }
        if let Some(s) = self.split_h
            && !s.is_finite()
        {
            return Err(Error::config("split_h", "must be finite"));
        }
        if let Some(r) = &self.resampling {
            if !(r.ground_mm2.is_finite() && r.ground_mm2 > 0.0) {
                return Err(Error::config(
                    "resampling.ground_mm2",
                    format!("{}: must be a positive area in mm²", r.ground_mm2),
                ));
            }
            if !(r.share.is_finite() && r.share > 0.0) || r.runs == 0 {
                return Err(Error::config(
                    "resampling.share, resampling.runs",
                    "the share must be positive and the runs at least 1",
                ));
            }
        }
        Ok(())
    }
}

/// The tables to analyse.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct AnalyzeInput {
    /// `patches.csv` files of the leaf-angle workflow (only kept patches are used).
    pub tables: Vec<PathBuf>,
    /// `left,group` table: the treatment of each pair. Default: one group, "all".
    pub groups: Option<PathBuf>,
    /// `left,hours` table: the capture time of each pair; enables the time series.
    pub times: Option<PathBuf>,
    /// `orientations.csv` tables of the leaf-angle workflow (leaflets with a base and a tip).
    /// An `orientations.csv` beside a `patches.csv` of [`AnalyzeInput::tables`] is read too.
    #[serde(default)]
    pub orientations: Vec<PathBuf>,
}

impl AnalyzeInput {
    /// The orientation tables: those given, then those beside the patch tables, each once.
    pub fn orientation_tables(&self) -> Vec<PathBuf> {
        let mut out = self.orientations.clone();
        for t in &self.tables {
            let beside = t.with_file_name("orientations.csv");
            if beside.is_file() && !out.contains(&beside) {
                out.push(beside);
            }
        }
        out
    }
}

/// The workflow.
pub struct Analyze;

/// One group's distributions.
#[derive(Clone, Debug, Serialize)]
pub struct GroupSummary {
    /// The group.
    pub group: String,
    /// Kept patches.
    pub patches: usize,
    /// The area-weighted distributions.
    #[serde(flatten)]
    pub angles: AngleSummary,
    /// With resampling: the group's patches resampled to the leaf-area budget of its
    /// captures.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resampled: Option<ResampledSummary>,
}

/// The Monte-Carlo resampling of one set of patches.
#[derive(Clone, Debug, Serialize)]
pub struct ResampledSummary {
    /// Captures (left images) the patches come from.
    pub captures: usize,
    /// Leaf area drawn per run (mm²).
    pub budget_mm2: f64,
    /// Runs.
    pub repetitions: usize,
    /// This set's seed.
    pub seed: u64,
    /// Whether the draws reached the budget (else every patch was used).
    pub budget_reached: bool,
    /// Mean MTA over the runs (degrees).
    pub mta_deg: f64,
    /// Its SD over the runs.
    pub mta_sd_deg: f64,
    /// Patches per draw.
    pub patches_per_draw: f64,
    /// Leaf area per draw (mm²).
    pub area_per_draw_mm2: f64,
    /// Mean share per 10° zenith bin.
    pub zenith_share_10deg: Vec<f64>,
}

/// A Kolmogorov–Smirnov test of two groups' zenith angles.
#[derive(Clone, Debug, Serialize)]
pub struct KsRow {
    /// First group.
    pub a: String,
    /// Second group.
    pub b: String,
    /// D.
    pub d: f64,
    /// P.
    pub p: f64,
}

/// A tracked manual region's series.
#[derive(Clone, Debug, Serialize)]
pub struct TrackedRegion {
    /// The region's id.
    pub region: String,
    /// Time points.
    pub points: usize,
    /// The dominant period (h), from at least 6 points.
    pub period_h: Option<f64>,
    /// Before the split time.
    pub period_before_split_h: Option<f64>,
    /// After it.
    pub period_after_split_h: Option<f64>,
}

/// The zenith distribution of one group at one time.
#[derive(Clone, Debug, Serialize)]
pub struct ZenithAtTime {
    /// The group.
    pub group: String,
    /// The time (h).
    pub hours: f64,
    /// Kept patches.
    pub patches: usize,
    /// Area-weighted share of each 10° class, [0°, 10°) to [80°, 90°]; sums to 1.
    pub share_10deg: Vec<f64>,
}

/// What the analysis gives.
#[derive(Clone, Debug)]
pub struct AnalyzeReport {
    /// The tables read.
    pub tables: Vec<PathBuf>,
    /// The settings.
    pub config: AnalyzeConfig,
    /// Per group.
    pub groups: Vec<GroupSummary>,
    /// Between every two groups.
    pub ks_tests: Vec<KsRow>,
    /// With times: the MTA series per group and time (`series.csv`).
    pub series: Option<Vec<SeriesRow>>,
    /// With times: the tracked manual regions.
    pub tracked_regions: Vec<TrackedRegion>,
    /// With times: the normalized, area-weighted zenith distribution in 10° classes on
    /// [0°, 90°] per group and time (the dissertation's Fig. 6a), `zenith_by_time.csv`.
    pub zenith_by_time: Vec<ZenithAtTime>,
    /// The orientation tables read.
    pub orientation_tables: Vec<PathBuf>,
    /// Per leaflet region with a base and a tip: its orientation over the pairs.
    pub orientations: Vec<OrientationSummary>,
    /// With times: each region's orientation per capture time (`orientation_series.csv`).
    pub orientation_series: Vec<OrientationPoint>,
    /// The SVG plots by file name (`zenith.svg`, `azimuth.svg`, with times `mta.svg`).
    pub plots: Vec<(&'static str, String)>,
}

/// A stable 64-bit salt for a name (FNV-1a), so that each group and time point draws its own
/// stream from the one seed.
fn salt(name: &str) -> u64 {
    phyllo_image::rng::fnv1a(name.bytes())
}

/// Resamples `rows` to the leaf-area budget of the captures (left images) they come from.
fn resampled(
    r: Option<&ResamplingConfig>,
    rows: &[&PatchRecord],
    salt: u64,
) -> Option<ResampledSummary> {
    let r = r?;
    let captures = rows
        .iter()
        .map(|r| r.left.as_str())
        .collect::<BTreeSet<_>>()
        .len();
    let (z, w): (Vec<f64>, Vec<f64>) = rows.iter().map(|r| (r.zenith_deg, r.area_mm2)).unzip();
    let p = ResampleParams {
        budget_mm2: r.share * r.ground_mm2 * captures as f64,
        repetitions: r.runs,
        seed: r.seed ^ salt,
    };
    resample(&z, &w, &p).map(|d| ResampledSummary {
        captures,
        budget_mm2: p.budget_mm2,
        repetitions: p.repetitions,
        seed: p.seed,
        budget_reached: d.budget_reached,
        mta_deg: d.mta_deg,
        mta_sd_deg: d.mta_sd_deg,
        patches_per_draw: d.patches_per_draw,
        area_per_draw_mm2: d.area_per_draw_mm2,
        zenith_share_10deg: d.zenith_share_10deg,
    })
}

fn angles(rows: &[&PatchRecord]) -> Vec<PatchAngle> {
    rows.iter().map(|r| r.angle()).collect()
}

impl Workflow for Analyze {
    const NAME: &'static str = "analyze";
    type Input = AnalyzeInput;
    type Config = AnalyzeConfig;
    type Report = AnalyzeReport;

    fn run(
        input: &AnalyzeInput,
        config: &AnalyzeConfig,
        progress: &dyn Progress,
    ) -> Result<AnalyzeReport> {
        config.validate()?;
        if input.tables.is_empty() {
            return Err(Error::config("tables", "no patches.csv tables given"));
        }
        progress.stage("tables", input.tables.len() as u64);
        let mut rows = Vec::new();
        for t in &input.tables {
            checkpoint(progress)?;
            rows.extend(patches::read(t)?.into_iter().filter(|r| r.kept));
            progress.advance(1);
        }
        let groups = input
            .groups
            .as_deref()
            .map(keyed::read_groups)
            .transpose()?;
        let times = input.times.as_deref().map(keyed::read_times).transpose()?;
        let orientation_tables = input.orientation_tables();
        let mut orientation_rows = Vec::new();
        for t in &orientation_tables {
            orientation_rows.extend(formats_orientations::read(t)?);
        }
        let group_of = |left: &str| {
            groups.as_ref().map_or("all".to_string(), |g| {
                g.get(left).cloned().unwrap_or_else(|| "ungrouped".into())
            })
        };
        let mut by_group: BTreeMap<String, Vec<&PatchRecord>> = BTreeMap::new();
        for r in &rows {
            by_group.entry(group_of(&r.left)).or_default().push(r);
        }
        let rs = config.resampling.as_ref();
        let summaries: Vec<GroupSummary> = by_group
            .iter()
            .map(|(g, rows)| GroupSummary {
                resampled: resampled(rs, rows, salt(g)),
                group: g.clone(),
                patches: rows.len(),
                angles: AngleSummary::of(&angles(rows)),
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
        // Plots: area-weighted zenith (10°) and azimuth (30°) histograms per group.
        let zen_groups: Vec<(String, Vec<f64>)> = summaries
            .iter()
            .map(|g| (g.group.clone(), g.angles.zenith_share_10deg.clone()))
            .collect();
        let zen_edges: Vec<f64> = (0..=9).map(|i| 10.0 * f64::from(i)).collect();
        let az_edges: Vec<f64> = (0..=12).map(|i| 30.0 * f64::from(i)).collect();
        let az_groups: Vec<(String, Vec<f64>)> = by_group
            .iter()
            .map(|(g, rows)| {
                let (az, aw): (Vec<f64>, Vec<f64>) = rows
                    .iter()
                    .filter_map(|r| r.azimuth_deg.map(|v| (v, r.area_mm2)))
                    .unzip();
                (g.clone(), histogram(&az, &aw, 0.0, 360.0, 30.0).share)
            })
            .collect();
        let mut plots = vec![
            (
                "zenith.svg",
                bar_plot(
                    "Zenith angle distribution",
                    "zenith (°)",
                    &zen_edges,
                    &zen_groups,
                ),
            ),
            (
                "azimuth.svg",
                bar_plot(
                    "Azimuth distribution",
                    "azimuth (° from north)",
                    &az_edges,
                    &az_groups,
                ),
            ),
        ];
        let mut series_rows = None;
        let mut tracked = Vec::new();
        let mut zenith_by_time = Vec::new();
        if let Some(times) = &times {
            let (rows_out, mta_series, zenith) = time_series(&by_group, times, config);
            series_rows = Some(rows_out);
            zenith_by_time = zenith;
            let panels: Vec<HeatPanel> = by_group
                .keys()
                .map(|g| HeatPanel {
                    name: g.clone(),
                    columns: zenith_by_time
                        .iter()
                        .filter(|z| &z.group == g)
                        .map(|z| (z.hours, z.share_10deg.clone()))
                        .collect(),
                })
                .collect();
            plots.push((
                "zenith_heatmap.svg",
                heat_map(
                    "Zenith angle distribution over time (area-weighted share)",
                    "time (h)",
                    "zenith (°)",
                    10.0,
                    &panels,
                ),
            ));
            tracked = tracked_regions(&rows, times, config.split_h);
            if !mta_series.is_empty() {
                plots.push((
                    "mta.svg",
                    time_plot(
                        "Mean tilt angle (running mean; band: FWHM of the zenith distribution)",
                        "MTA (°)",
                        &mta_series,
                        &[],
                    ),
                ));
            }
        }
        let (orientations, orientation_series, orientation_plot) =
            orientations::summarize(&orientation_rows, times.as_ref(), config.split_h);
        if !orientation_plot.is_empty() {
            plots.push((
                "orientation.svg",
                time_plot(
                    "Signed midvein inclination of the tracked leaflets",
                    "midvein inclination (°)",
                    &orientation_plot,
                    &[],
                ),
            ));
        }
        Ok(AnalyzeReport {
            tables: input.tables.clone(),
            orientation_tables,
            orientations,
            orientation_series,
            config: *config,
            groups: summaries,
            ks_tests: ks,
            series: series_rows,
            tracked_regions: tracked,
            zenith_by_time,
            plots,
        })
    }
}

/// The MTA per time point and group, with the running mean and the FWHM (and the resampled
/// MTA when configured): the rows of `series.csv`, the series of the MTA plot, and the
/// zenith distribution per group and time.
fn time_series(
    by_group: &BTreeMap<String, Vec<&PatchRecord>>,
    times: &BTreeMap<String, f64>,
    config: &AnalyzeConfig,
) -> (Vec<SeriesRow>, Vec<Series>, Vec<ZenithAtTime>) {
    let rs = config.resampling.as_ref();
    let mut zenith = Vec::new();
    let mut out = Vec::new();
    let mut plot = Vec::new();
    for (g, rows) in by_group {
        let mut at: BTreeMap<i64, (f64, Vec<&PatchRecord>)> = BTreeMap::new();
        for r in rows {
            if let Some(&h) = times.get(&r.left) {
                at.entry((h * 1e6).round() as i64)
                    .or_insert((h, Vec::new()))
                    .1
                    .push(r);
            }
        }
        let zw = |v: &[&PatchRecord]| -> (Vec<f64>, Vec<f64>) {
            v.iter().map(|r| (r.zenith_deg, r.area_mm2)).unzip()
        };
        let t: Vec<f64> = at.values().map(|v| v.0).collect();
        let mta: Vec<f64> = at
            .values()
            .map(|v| {
                let (z, w) = zw(&v.1);
                mean_tilt_deg(&z, &w).unwrap_or(f64::NAN)
            })
            .collect();
        let run = running_mean(&t, &mta, config.window_h);
        let res: Vec<Option<ResampledSummary>> = at
            .iter()
            .map(|(key, v)| resampled(rs, &v.1, salt(g) ^ (*key as u64)))
            .collect();
        let res_mta: Vec<f64> = res
            .iter()
            .map(|r| r.as_ref().map_or(f64::NAN, |r| r.mta_deg))
            .collect();
        let res_run = running_mean(&t, &res_mta, config.window_h);
        let mut points = Vec::new();
        for (k, v) in at.values().enumerate() {
            let (z, w) = zw(&v.1);
            let hist = histogram(&z, &w, 0.0, 90.0, 10.0);
            let f = fwhm_deg(&hist);
            zenith.push(ZenithAtTime {
                group: g.clone(),
                hours: t[k],
                patches: v.1.len(),
                share_10deg: hist.share,
            });
            // The plot shows the resampled MTA when resampling is on.
            let shown = if rs.is_some() { res_run[k] } else { run[k] };
            points.push((t[k], shown, f.map_or(0.0, |x| x / 2.0)));
            out.push(SeriesRow {
                group: g.clone(),
                hours: t[k],
                patches: v.1.len(),
                mta_deg: mta[k],
                mta_running_deg: run[k],
                fwhm_deg: f,
                resampled: res[k].as_ref().map(|r| ResampledPoint {
                    mta_deg: r.mta_deg,
                    mta_sd_deg: r.mta_sd_deg,
                    mta_running_deg: res_run[k],
                    budget_reached: r.budget_reached,
                }),
            });
        }
        plot.push(Series {
            name: g.clone(),
            points,
        });
    }
    (out, plot, zenith)
}

/// The dominant period (h) of a series of (time, value) points sorted by time, from at least
/// 6 points: the Lomb–Scargle periodogram between 2.5 sampling steps and the series' span.
pub(crate) fn series_period(p: &[(f64, f64)]) -> Option<f64> {
    if p.len() < 6 {
        return None;
    }
    let (t, z): (Vec<f64>, Vec<f64>) = p.iter().copied().unzip();
    let span = t[t.len() - 1] - t[0];
    let step = span / (t.len() - 1) as f64;
    dominant_period(&t, &z, 2.5 * step, span)
}

/// Tracked manual regions: their zenith over time and dominant periods (before and after the
/// split time when given).
fn tracked_regions(
    rows: &[PatchRecord],
    times: &BTreeMap<String, f64>,
    split_h: Option<f64>,
) -> Vec<TrackedRegion> {
    let mut by_region: BTreeMap<&str, Vec<(f64, f64)>> = BTreeMap::new();
    for r in rows.iter().filter(|r| !r.region.is_empty()) {
        if let Some(&h) = times.get(&r.left) {
            by_region
                .entry(&r.region)
                .or_default()
                .push((h, r.zenith_deg));
        }
    }
    by_region
        .into_iter()
        .map(|(region, mut pts)| {
            pts.sort_by(|x, y| x.0.total_cmp(&y.0));
            let (before, after) = match split_h {
                Some(s) => {
                    let b: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.0 <= s).collect();
                    let a: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.0 > s).collect();
                    (series_period(&b), series_period(&a))
                }
                None => (None, None),
            };
            TrackedRegion {
                region: region.to_string(),
                points: pts.len(),
                period_h: series_period(&pts),
                period_before_split_h: before,
                period_after_split_h: after,
            }
        })
        .collect()
}

impl AnalyzeReport {
    /// The content of `summary.json`.
    pub fn summary_json(&self) -> serde_json::Value {
        let r = self.config.resampling;
        serde_json::json!({
            "tables": self.tables.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
            "groups": json(&self.groups),
            "ks_tests": json(&self.ks_tests),
            "tracked_regions": json(&self.tracked_regions),
            "orientation_tables": self
                .orientation_tables
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>(),
            "orientations": json(&self.orientations),
            "zenith_by_time": json(&self.zenith_by_time),
            "window_h": self.config.window_h,
            "resampling": r.map(|g| serde_json::json!({
                "ground_mm2": g.ground_mm2,
                "share": g.share,
                "repetitions": g.runs,
                "seed": g.seed,
            })),
        })
    }
}

impl Report for AnalyzeReport {
    /// The output folder.
    type Outputs = PathBuf;

    fn write(&self, dir: &PathBuf) -> Result<Vec<PathBuf>> {
        crate::error::create_dir(dir)?;
        let mut written = Vec::new();
        if let Some(rows) = &self.series {
            let p = dir.join("series.csv");
            series::write(&p, rows, self.config.resampling.is_some())?;
            written.push(p);
            let p = dir.join("zenith_by_time.csv");
            let mut header = vec![
                "group".to_string(),
                "hours".to_string(),
                "patches".to_string(),
            ];
            header.extend((0..9).map(|k| format!("share_{}_{}deg", 10 * k, 10 * k + 10)));
            let header: Vec<&str> = header.iter().map(String::as_str).collect();
            write_csv(
                &p,
                &header,
                self.zenith_by_time.iter().map(|z| {
                    let mut f = vec![
                        z.group.clone(),
                        format!("{}", z.hours),
                        z.patches.to_string(),
                    ];
                    f.extend(z.share_10deg.iter().map(|v| format!("{v:.5}")));
                    f
                }),
            )?;
            written.push(p);
        }
        if !self.orientation_series.is_empty() {
            let p = dir.join("orientation_series.csv");
            write_csv(
                &p,
                orientations::SERIES_COLUMNS,
                orientations::series_rows(&self.orientation_series),
            )?;
            written.push(p);
        }
        for (name, svg) in &self.plots {
            let p = dir.join(name);
            write_text(&p, svg)?;
            written.push(p);
        }
        let p = dir.join("summary.json");
        write_json(&p, &self.summary_json())?;
        written.push(p);
        Ok(written)
    }

    fn summary(&self, _: &PathBuf, _: &[PathBuf]) -> serde_json::Value {
        self.summary_json()
    }

    fn text(&self, dir: &PathBuf, _: &[PathBuf]) -> String {
        use std::fmt::Write as _;
        let mut t = String::new();
        let deg = |v: Option<f64>| v.map_or("n/a".into(), |m| format!("{m:.1}°"));
        for g in &self.groups {
            let _ = writeln!(
                t,
                "{}: {} patches, MTA {}, FWHM {}",
                g.group,
                g.patches,
                deg(g.angles.mta_deg),
                deg(g.angles.fwhm_deg)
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
        for k in &self.ks_tests {
            let _ = writeln!(t, "KS {} vs {}: D {:.3}, P {:.3e}", k.a, k.b, k.d, k.p);
        }
        for r in &self.tracked_regions {
            let f = |v: Option<f64>| v.map_or("n/a".into(), |h| format!("{h:.2} h"));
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
        for o in &self.orientations {
            let f = |v: Option<f64>| v.map_or("n/a".into(), |h| format!("{h:.2} h"));
            let _ = writeln!(
                t,
                "leaflet {}: {} pairs, midvein inclination {} ({} to {}), roll {}, period {}, \
                 before {}, after {}",
                o.region,
                o.pairs,
                deg(o.midvein_inclination_mean_deg),
                deg(o.midvein_inclination_min_deg),
                deg(o.midvein_inclination_max_deg),
                deg(o.roll_mean_deg),
                f(o.period_h),
                f(o.period_before_split_h),
                f(o.period_after_split_h)
            );
        }
        let _ = write!(t, "wrote {}", dir.join("summary.json").display());
        t
    }
}
