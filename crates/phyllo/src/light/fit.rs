//! `phyllo light fit`: light-response curves per group (and per plot) from a fluorescence
//! table, the Wald test of each parameter between every two groups, and with plots in
//! blocks the block ANOVA of each parameter over plots (the dissertation's Table 1).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use phyllo_light::fit::{Fit, FitOptions, Model, Wald, etr_from_yield, fit, wald};
use phyllo_light::stats::{BlockAnova, MeanSe, block_anova, mean_se};
use serde::{Deserialize, Serialize};

use super::tables::{CurvePoint, read_curves};
use crate::error::{Error, Result};
use crate::files::{hashed, write_json, write_text};
use crate::formats::write_csv;
use crate::plot::{CurveGroup, curve_plot};
use crate::progress::{Progress, checkpoint};
use crate::workflow::{Report, Settings, Workflow, json};

/// The settings of the fits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LightFitConfig {
    /// The column that names the groups (for example `co2`); None: one group, "all".
    pub groups: Option<String>,
    /// The column that names the plots; with it each plot is fitted too.
    pub plots: Option<String>,
    /// The column that names the blocks of the plots; with it each parameter gets the
    /// block ANOVA over plots.
    pub blocks: Option<String>,
    /// Leaf absorptance α for ETR from ΔF/Fm′. Default 0.84 (the Mini-PAM's default; the
    /// dissertation measured 0.903–0.904 per plot: give yours).
    pub absorptance: f64,
    /// Share of absorbed light going to PS II. Default 0.5 (both photosystems excited
    /// equally, as in the dissertation).
    pub ps2_share: f64,
    /// Confidence level of the parameter intervals. Default 0.95.
    pub confidence: f64,
    /// Start of the ETR fit [etr_max, b]; default from the data.
    pub etr_start: Option<Vec<f64>>,
    /// Start of the NPQ fit [npq_min, npq_increase, c, d]; default from the data.
    pub npq_start: Option<Vec<f64>>,
}

impl Default for LightFitConfig {
    fn default() -> Self {
        Self {
            groups: None,
            plots: None,
            blocks: None,
            absorptance: 0.84,
            ps2_share: 0.5,
            confidence: 0.95,
            etr_start: None,
            npq_start: None,
        }
    }
}

impl Settings for LightFitConfig {
    const WHAT: &'static str = "light-response fit settings file";

    fn validate(&self) -> Result<()> {
        let unit = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 && v <= 1.0 {
                Ok(())
            } else {
                Err(Error::config(key, format!("{v} is not within (0, 1]")))
            }
        };
        unit("absorptance", self.absorptance)?;
        unit("ps2_share", self.ps2_share)?;
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(Error::config(
                "confidence",
                format!("{} is not within (0, 1)", self.confidence),
            ));
        }
        for (key, start, k) in [
            ("etr_start", &self.etr_start, 2),
            ("npq_start", &self.npq_start, 4),
        ] {
            if let Some(s) = start
                && (s.len() != k || s.iter().any(|v| !v.is_finite()))
            {
                return Err(Error::config(key, format!("needs {k} finite values")));
            }
        }
        if self.blocks.is_some() && self.plots.is_none() {
            return Err(Error::config(
                "blocks",
                "blocks need plots (the plots are the replicates)",
            ));
        }
        Ok(())
    }
}

/// The input: a fluorescence table.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct LightFitInput {
    /// The table ([`super::tables::read_curves`]).
    pub curves: PathBuf,
}

/// The fits of one group or plot.
#[derive(Clone, Debug, Serialize)]
pub struct GroupFits {
    /// The group.
    pub group: String,
    /// The plot, for per-plot fits.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plot: Option<String>,
    /// The block of the plot.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub block: Option<String>,
    /// Where ETR came from: "measured" or "ΔF/Fm′ × PPFD × absorptance × PS II share".
    pub etr_source: String,
    /// The ETR fit (eq. 1).
    pub etr: Option<Fit>,
    /// The NPQ fit (eq. 2).
    pub npq: Option<Fit>,
    #[serde(skip)]
    etr_points: Vec<(f64, f64)>,
    #[serde(skip)]
    npq_points: Vec<(f64, f64)>,
}

/// The Wald tests between two groups.
#[derive(Clone, Debug, Serialize)]
pub struct GroupWald {
    /// The first group.
    pub a: String,
    /// The second.
    pub b: String,
    /// Per ETR parameter.
    pub etr: Vec<Wald>,
    /// Per NPQ parameter.
    pub npq: Vec<Wald>,
}

/// One parameter over plots: mean ± SE per group and the block ANOVA.
#[derive(Clone, Debug, Serialize)]
pub struct ParameterOverPlots {
    /// "etr" or "npq".
    pub model: String,
    /// The parameter.
    pub parameter: String,
    /// Per group over its plots.
    pub groups: BTreeMap<String, MeanSe>,
    /// The block ANOVA, with blocks.
    pub anova: Option<BlockAnova>,
}

/// What the fits gave.
#[derive(Clone, Debug, Serialize)]
pub struct LightFitReport {
    /// The table and its SHA-256.
    pub input: (String, String),
    /// The settings.
    pub config: LightFitConfig,
    /// Fits per group.
    pub groups: Vec<GroupFits>,
    /// Wald tests between every two groups.
    pub wald: Vec<GroupWald>,
    /// Fits per plot (with `plots`).
    pub plots: Vec<GroupFits>,
    /// Parameters over plots (with `plots`).
    pub over_plots: Vec<ParameterOverPlots>,
}

/// The workflow.
pub struct LightFit;

/// A plot's block and points.
type PlotPoints<'a> = (Option<String>, Vec<&'a CurvePoint>);

fn column<'a>(
    p: &'a CurvePoint,
    name: &Option<String>,
    path: &Path,
    what: &str,
) -> Result<Option<&'a str>> {
    match name {
        None => Ok(None),
        Some(n) => p
            .fields
            .get(&n.to_lowercase())
            .map(|s| Some(s.as_str()))
            .ok_or_else(|| Error::table(path, 1, format!("no column '{n}' (the {what} column)"))),
    }
}

fn fit_points(
    group: &str,
    plot: Option<&str>,
    points: &[&CurvePoint],
    config: &LightFitConfig,
) -> Result<GroupFits> {
    let measured: Vec<(f64, f64)> = points
        .iter()
        .filter_map(|p| p.etr.map(|e| (p.ppfd, e)))
        .collect();
    let (etr_points, source) = if measured.is_empty() {
        let computed: Vec<(f64, f64)> = points
            .iter()
            .filter_map(|p| {
                p.dfm.map(|y| {
                    (
                        p.ppfd,
                        etr_from_yield(y, p.ppfd, config.absorptance, config.ps2_share),
                    )
                })
            })
            .collect();
        (computed, "ΔF/Fm′ × PPFD × absorptance × PS II share")
    } else {
        (measured, "measured")
    };
    let npq_points: Vec<(f64, f64)> = points
        .iter()
        .filter_map(|p| p.npq.map(|v| (p.ppfd, v)))
        .collect();
    let name = match plot {
        Some(p) => format!("group {group}, plot {p}"),
        None => format!("group {group}"),
    };
    let run = |model: Model, pts: &[(f64, f64)], start: &Option<Vec<f64>>| -> Result<Option<Fit>> {
        if pts.is_empty() {
            return Ok(None);
        }
        let (x, y): (Vec<f64>, Vec<f64>) = pts.iter().copied().unzip();
        let options = FitOptions {
            start: start.clone(),
            confidence: config.confidence,
            ..FitOptions::default()
        };
        fit(model, &x, &y, &options)
            .map(Some)
            .map_err(|e| Error::Input(format!("{name}: {e}")))
    };
    Ok(GroupFits {
        group: group.to_string(),
        plot: plot.map(str::to_string),
        block: None,
        etr_source: source.to_string(),
        etr: run(Model::Etr, &etr_points, &config.etr_start)?,
        npq: run(Model::Hill, &npq_points, &config.npq_start)?,
        etr_points,
        npq_points,
    })
}

impl Workflow for LightFit {
    const NAME: &'static str = "light-fit";
    type Input = LightFitInput;
    type Config = LightFitConfig;
    type Report = LightFitReport;

    fn run(
        input: &LightFitInput,
        config: &LightFitConfig,
        progress: &dyn Progress,
    ) -> Result<LightFitReport> {
        config.validate()?;
        let path = &input.curves;
        let points = read_curves(path)?;
        let mut by_group: BTreeMap<String, Vec<&CurvePoint>> = BTreeMap::new();
        let mut by_plot: BTreeMap<(String, String), PlotPoints<'_>> = BTreeMap::new();
        for p in &points {
            let g = column(p, &config.groups, path, "group")?
                .unwrap_or("all")
                .to_string();
            by_group.entry(g.clone()).or_default().push(p);
            if let Some(plot) = column(p, &config.plots, path, "plot")? {
                let block = column(p, &config.blocks, path, "block")?.map(str::to_string);
                let e = by_plot
                    .entry((g, plot.to_string()))
                    .or_insert((block.clone(), vec![]));
                if e.0 != block {
                    return Err(Error::table(
                        path,
                        p.line,
                        format!("plot {plot} is in two blocks"),
                    ));
                }
                e.1.push(p);
            }
        }
        progress.stage("fit", (by_group.len() + by_plot.len()) as u64);
        let mut groups = Vec::new();
        for (g, pts) in &by_group {
            checkpoint(progress)?;
            groups.push(fit_points(g, None, pts, config)?);
            progress.advance(1);
        }
        let mut plots = Vec::new();
        for ((g, plot), (block, pts)) in &by_plot {
            checkpoint(progress)?;
            let mut f = fit_points(g, Some(plot), pts, config)?;
            f.block.clone_from(block);
            plots.push(f);
            progress.advance(1);
        }
        let mut tests = Vec::new();
        for i in 0..groups.len() {
            for j in i + 1..groups.len() {
                let (a, b) = (&groups[i], &groups[j]);
                let w = |x: &Option<Fit>, y: &Option<Fit>| match (x, y) {
                    (Some(x), Some(y)) => wald(x, y).map_err(Error::from),
                    _ => Ok(vec![]),
                };
                tests.push(GroupWald {
                    a: a.group.clone(),
                    b: b.group.clone(),
                    etr: w(&a.etr, &b.etr)?,
                    npq: w(&a.npq, &b.npq)?,
                });
            }
        }
        let over_plots = parameters_over_plots(&plots)?;
        Ok(LightFitReport {
            input: hashed(path)?,
            config: config.clone(),
            groups,
            wald: tests,
            plots,
            over_plots,
        })
    }
}

fn parameters_over_plots(plots: &[GroupFits]) -> Result<Vec<ParameterOverPlots>> {
    let mut out = Vec::new();
    if plots.is_empty() {
        return Ok(out);
    }
    for (model, key) in [(Model::Etr, "etr"), (Model::Hill, "npq")] {
        for (k, name) in model.names().iter().enumerate() {
            let mut groups: BTreeMap<String, Vec<f64>> = BTreeMap::new();
            let mut rows = Vec::new();
            for p in plots {
                let f = if key == "etr" { &p.etr } else { &p.npq };
                if let Some(f) = f {
                    groups.entry(p.group.clone()).or_default().push(f.params[k]);
                    if let Some(b) = &p.block {
                        rows.push((p.group.clone(), b.clone(), f.params[k]));
                    }
                }
            }
            if groups.is_empty() {
                continue;
            }
            let anova = if rows.len()
                == plots
                    .iter()
                    .filter(|p| {
                        if key == "etr" {
                            p.etr.is_some()
                        } else {
                            p.npq.is_some()
                        }
                    })
                    .count()
                && !rows.is_empty()
            {
                Some(block_anova(&rows)?)
            } else {
                None
            };
            out.push(ParameterOverPlots {
                model: key.into(),
                parameter: (*name).to_string(),
                groups: groups
                    .iter()
                    .map(|(g, v)| (g.clone(), mean_se(v)))
                    .collect(),
                anova,
            });
        }
    }
    Ok(out)
}

/// Where the fits go.
#[derive(Clone, Debug)]
pub struct LightFitOutputs {
    /// The folder: `fits.json`, `fits.csv`, `residuals.csv`, `etr.svg`, `npq.svg`.
    pub dir: PathBuf,
}

fn curve_groups(groups: &[GroupFits], etr: bool) -> Vec<CurveGroup> {
    groups
        .iter()
        .filter_map(|g| {
            let (f, pts) = if etr {
                (g.etr.as_ref()?, &g.etr_points)
            } else {
                (g.npq.as_ref()?, &g.npq_points)
            };
            let x1 = pts.iter().map(|p| p.0).fold(0.0, f64::max);
            Some(CurveGroup {
                name: g.group.clone(),
                points: pts.clone(),
                curve: (0..=100)
                    .map(|i| {
                        let x = x1 * f64::from(i) / 100.0;
                        (x, f.value(x))
                    })
                    .collect(),
            })
        })
        .collect()
}

/// Five significant digits, in exponent form below 0.01.
fn sig(v: f64) -> String {
    if v != 0.0 && v.abs() < 0.01 {
        format!("{v:.4e}")
    } else {
        let digits = 4 - (v.abs().max(1.0).log10().floor() as i32).min(4);
        format!("{v:.*}", digits.max(0) as usize)
    }
}

impl Report for LightFitReport {
    type Outputs = LightFitOutputs;

    fn write(&self, o: &LightFitOutputs) -> Result<Vec<PathBuf>> {
        std::fs::create_dir_all(&o.dir).map_err(|e| Error::io("create", &o.dir, e))?;
        let mut written = vec![];
        let fits = o.dir.join("fits.json");
        write_json(&fits, &json(self))?;
        written.push(fits);
        let mut rows = Vec::new();
        let mut residuals = Vec::new();
        for g in self.groups.iter().chain(&self.plots) {
            for f in [&g.etr, &g.npq].into_iter().flatten() {
                let model = if f.model == Model::Etr { "etr" } else { "npq" };
                for k in 0..f.params.len() {
                    rows.push(vec![
                        g.group.clone(),
                        g.plot.clone().unwrap_or_default(),
                        model.to_string(),
                        f.names[k].clone(),
                        format!("{}", f.params[k]),
                        format!("{}", f.se[k]),
                        format!("{}", f.ci_low[k]),
                        format!("{}", f.ci_high[k]),
                        format!("{}", f.r2),
                        f.n.to_string(),
                    ]);
                }
                let pts = if f.model == Model::Etr {
                    &g.etr_points
                } else {
                    &g.npq_points
                };
                for (p, r) in pts.iter().zip(&f.residuals) {
                    residuals.push(vec![
                        g.group.clone(),
                        g.plot.clone().unwrap_or_default(),
                        model.to_string(),
                        format!("{}", p.0),
                        format!("{}", p.1),
                        format!("{}", p.1 - r),
                        format!("{r}"),
                    ]);
                }
            }
        }
        let csv = o.dir.join("fits.csv");
        write_csv(
            &csv,
            &[
                "group",
                "plot",
                "model",
                "parameter",
                "estimate",
                "se",
                "ci_low",
                "ci_high",
                "r2",
                "n",
            ],
            rows,
        )?;
        written.push(csv);
        let res = o.dir.join("residuals.csv");
        write_csv(
            &res,
            &[
                "group", "plot", "model", "ppfd", "observed", "fitted", "residual",
            ],
            residuals,
        )?;
        written.push(res);
        for (etr, name, title, y) in [
            (
                true,
                "etr.svg",
                "ETR light response (eq. 1)",
                "ETR (µmol m⁻² s⁻¹)",
            ),
            (false, "npq.svg", "NPQ light response (eq. 2)", "NPQ"),
        ] {
            let groups = curve_groups(&self.groups, etr);
            if !groups.is_empty() {
                let p = o.dir.join(name);
                write_text(&p, &curve_plot(title, "PPFD (µmol m⁻² s⁻¹)", y, &groups))?;
                written.push(p);
            }
        }
        Ok(written)
    }

    fn summary(&self, _: &LightFitOutputs, written: &[PathBuf]) -> serde_json::Value {
        serde_json::json!({
            "groups": json(&self.groups),
            "wald": json(&self.wald),
            "over_plots": json(&self.over_plots),
            "written": crate::workflow::display_paths(written),
        })
    }

    fn text(&self, _: &LightFitOutputs, written: &[PathBuf]) -> String {
        let mut t = String::new();
        for g in &self.groups {
            for f in [&g.etr, &g.npq].into_iter().flatten() {
                let params: Vec<String> = (0..f.params.len())
                    .map(|k| format!("{} = {} ± {}", f.names[k], sig(f.params[k]), sig(f.se[k])))
                    .collect();
                let _ = writeln!(
                    t,
                    "{}: {} (n {}, R² {:.3}): {}",
                    g.group,
                    f.model.label(),
                    f.n,
                    f.r2,
                    params.join(", ")
                );
            }
        }
        for w in &self.wald {
            for x in w.etr.iter().chain(&w.npq) {
                let _ = writeln!(
                    t,
                    "Wald {} vs {}: {} W = {:.3}, P = {:.4}",
                    w.a, w.b, x.parameter, x.statistic, x.p
                );
            }
        }
        for p in &self.over_plots {
            if let Some(a) = &p.anova {
                let _ = writeln!(
                    t,
                    "block ANOVA of {} over plots: F({}, {}) = {:.2}, P = {:.4}",
                    p.parameter, a.df_treatment, a.df_error, a.f, a.p
                );
            }
        }
        let _ = write!(t, "wrote {} files", written.len());
        t
    }
}
