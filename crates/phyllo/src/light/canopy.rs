//! `phyllo light canopy`: the light of measured leaf patches — per patch the sun's incidence
//! ψ, incident PPFD (eq. 3), effective ETR (eq. 4) and shadow; per plot and measurement
//! round the Monte-Carlo integration to 1 m² of ground; per treatment and round mean ± SE
//! over plots and, with blocks, the block ANOVA (Biskup 2009, §5.3).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;

use phyllo_light::canopy::{
    EtrCurve, Integrated, IntegrationParams, LitPatch, integrate, light_patch,
};
use phyllo_light::irradiance::{
    DirectOn, Faces, PPFD_PER_W_M2, Ppfd, normal_enu, split_global_ppfd,
};
use phyllo_light::stats::{BlockAnova, MeanSe, block_anova, mean_se};
use phyllo_light::sun::{Site, SunPosition, sun_position};
use serde::{Deserialize, Serialize};

use super::tables::{Capture, LightValues, read_ppfd, read_times};
use crate::error::{Error, Result};
use crate::files::{hashed, write_json, write_text};
use crate::formats::{patches, write_csv};
use crate::plot::{Series, time_plot};
use crate::progress::{Progress, checkpoint};
use crate::workflow::{Report, Settings, Workflow, json};

/// The settings of the canopy light model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LightCanopyConfig {
    /// The site (required).
    pub site: Option<Site>,
    /// Which face of a patch receives direct light. Default `upper`.
    pub faces: Faces,
    /// How direct PPFD on the horizontal is applied. Default `beam` (converted to the
    /// flux normal to the beam); `literal-eq3` is the dissertation's formula as printed.
    pub direct_on: DirectOn,
    /// The Monte-Carlo integration (0.4 m², 100 repetitions, seed 1 by default).
    pub integration: IntegrationParams,
    /// ΔT (s); default estimated from the date.
    pub delta_t_s: Option<f64>,
    /// Largest gap between a capture and the light table's rows outside its span (min).
    /// Default 30.
    pub max_gap_min: f64,
    /// PPFD per W m⁻² of global irradiance, for the Erbs split of `ppfd_global`. Default
    /// 2.10 µmol J⁻¹.
    pub ppfd_per_w_m2: f64,
}

impl Default for LightCanopyConfig {
    fn default() -> Self {
        Self {
            site: None,
            faces: Faces::Upper,
            direct_on: DirectOn::Beam,
            integration: IntegrationParams::default(),
            delta_t_s: None,
            max_gap_min: 30.0,
            ppfd_per_w_m2: PPFD_PER_W_M2,
        }
    }
}

impl Settings for LightCanopyConfig {
    const WHAT: &'static str = "canopy light settings file";

    fn validate(&self) -> Result<()> {
        let Some(site) = &self.site else {
            return Err(Error::config(
                "site",
                "the site (latitude, longitude, elevation) is required",
            ));
        };
        site.validate()?;
        let i = &self.integration;
        if !(i.ground_m2.is_finite() && i.ground_m2 > 0.0) || i.repeats == 0 {
            return Err(Error::config(
                "integration.ground_m2, integration.repeats",
                "the ground area must be positive and the repetitions at least 1",
            ));
        }
        if !(self.max_gap_min.is_finite() && self.max_gap_min >= 0.0) {
            return Err(Error::config(
                "max_gap_min",
                "must be a non-negative number of minutes",
            ));
        }
        if !(self.ppfd_per_w_m2.is_finite() && self.ppfd_per_w_m2 > 0.0) {
            return Err(Error::config("ppfd_per_w_m2", "must be positive"));
        }
        Ok(())
    }
}

/// The input tables.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct LightCanopyInput {
    /// `patches.csv` files of `phyllo leaf-angles` (kept patches are used).
    pub patches: Vec<PathBuf>,
    /// Capture times ([`super::tables::read_times`]).
    pub times: PathBuf,
    /// Light ([`super::tables::read_ppfd`]).
    pub ppfd: PathBuf,
    /// `fits.json` of `phyllo light fit`: ETR_max and b per group (= treatment); without it
    /// no ETR is computed.
    pub curves: Option<PathBuf>,
}

/// One patch's light.
#[derive(Clone, Debug, Serialize)]
pub struct PatchLight {
    /// The pair's left image.
    pub left: String,
    /// The patch id.
    pub id: u32,
    /// Plot, treatment and round.
    pub plot: String,
    /// Treatment.
    pub treatment: String,
    /// Round.
    pub slot: String,
    /// The sun at the capture.
    pub sun: SunPosition,
    /// The light at the capture.
    pub ppfd: Ppfd,
    /// The patch under it.
    pub light: LitPatch,
}

/// One plot at one round.
#[derive(Clone, Debug, Serialize)]
pub struct PlotRound {
    /// The plot.
    pub plot: String,
    /// Its treatment.
    pub treatment: String,
    /// Its block.
    pub block: Option<String>,
    /// The round.
    pub slot: String,
    /// Mean local clock time of its captures (h).
    pub local_hours: f64,
    /// The integration.
    pub integrated: Integrated,
}

/// One treatment at one round, over plots.
#[derive(Clone, Debug, Serialize)]
pub struct TreatmentRound {
    /// The treatment.
    pub treatment: String,
    /// The round.
    pub slot: String,
    /// Mean local time (h).
    pub local_hours: f64,
    /// Integrated PPFD_inci over plots (µmol m⁻² ground s⁻¹).
    pub ppfd: MeanSe,
    /// Integrated ETR_eff over plots.
    pub etr: MeanSe,
}

/// The block ANOVA of one round.
#[derive(Clone, Debug, Serialize)]
pub struct RoundAnova {
    /// The round.
    pub slot: String,
    /// Of the integrated PPFD.
    pub ppfd: BlockAnova,
    /// Of the integrated ETR (without curves: none).
    pub etr: Option<BlockAnova>,
}

/// What the model gave.
#[derive(Clone, Debug, Serialize)]
pub struct LightCanopyReport {
    /// Inputs with their SHA-256.
    pub inputs: Vec<(String, String)>,
    /// The settings.
    pub config: LightCanopyConfig,
    /// Every kept patch.
    #[serde(skip)]
    pub patches: Vec<PatchLight>,
    /// Per plot and round.
    pub plots: Vec<PlotRound>,
    /// Per treatment and round.
    pub treatments: Vec<TreatmentRound>,
    /// Per round with blocks.
    pub anova: Vec<RoundAnova>,
    /// Warnings (budgets not reached, sun down).
    pub warnings: Vec<String>,
}

/// The workflow.
pub struct LightCanopy;

/// ETR curves per group from a `fits.json`.
pub fn read_curves_json(path: &std::path::Path) -> Result<BTreeMap<String, EtrCurve>> {
    let text = crate::error::read_text(path)?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Error::table(path, e.line() as u64, format!("not JSON: {e}")))?;
    let groups = v["groups"].as_array().ok_or_else(|| {
        Error::table(
            path,
            1,
            "no 'groups' list: is this the fits.json of phyllo light fit?",
        )
    })?;
    let mut out = BTreeMap::new();
    for g in groups {
        let name = g["group"].as_str().unwrap_or_default().to_string();
        let p = &g["etr"]["params"];
        if let (Some(m), Some(b)) = (p[0].as_f64(), p[1].as_f64()) {
            out.insert(name, EtrCurve { etr_max: m, b });
        }
    }
    if out.is_empty() {
        return Err(Error::table(path, 1, "no group has an ETR fit"));
    }
    Ok(out)
}

fn ppfd_of(values: LightValues, sun: &SunPosition, capture: &Capture, per_w: f64) -> Result<Ppfd> {
    Ok(match values {
        LightValues::Horizontal { direct, diffuse } => Ppfd {
            direct_horizontal: if sun.is_up() { direct } else { 0.0 },
            diffuse,
        },
        LightValues::Normal { direct, diffuse } => {
            Ppfd::from_normal(direct, diffuse, sun.zenith_deg)
        }
        LightValues::Global(g) => {
            split_global_ppfd(g, sun.zenith_deg, capture.time.local_day_of_year(), per_w)?
        }
    })
}

/// A stable stream per plot and round: FNV-1a over "plot\0slot".
fn stream_of(plot: &str, slot: &str) -> u64 {
    phyllo_image::rng::fnv1a(plot.bytes().chain([0]).chain(slot.bytes()))
}

impl Workflow for LightCanopy {
    const NAME: &'static str = "light-canopy";
    type Input = LightCanopyInput;
    type Config = LightCanopyConfig;
    type Report = LightCanopyReport;

    fn run(
        input: &LightCanopyInput,
        config: &LightCanopyConfig,
        progress: &dyn Progress,
    ) -> Result<LightCanopyReport> {
        config.validate()?;
        let site = config
            .site
            .ok_or_else(|| Error::config("site", "required"))?;
        if input.patches.is_empty() {
            return Err(Error::config("patches", "no patches.csv tables given"));
        }
        let captures = read_times(&input.times)?;
        let light = read_ppfd(&input.ppfd)?;
        let curves = input.curves.as_deref().map(read_curves_json).transpose()?;
        let mut inputs = vec![hashed(&input.times)?, hashed(&input.ppfd)?];
        if let Some(c) = &input.curves {
            inputs.push(hashed(c)?);
        }
        let mut warnings = Vec::new();
        let mut suns: BTreeMap<String, (SunPosition, Ppfd)> = BTreeMap::new();
        let mut out = Vec::new();
        progress.stage("patches", input.patches.len() as u64);
        for table in &input.patches {
            checkpoint(progress)?;
            inputs.push(hashed(table)?);
            let records = patches::read(table)?;
            for (k, r) in records.iter().enumerate().filter(|(_, r)| r.kept) {
                let line = k as u64 + 2;
                let capture = captures.get(&r.left).ok_or_else(|| {
                    Error::table(
                        table,
                        line,
                        format!("pair '{}' has no row in {}", r.left, input.times.display()),
                    )
                })?;
                let normal = match (r.normal_enu, r.azimuth_deg) {
                    (Some(n), _) => n,
                    (None, Some(a)) => normal_enu(r.zenith_deg, a),
                    (None, None) if r.zenith_deg == 0.0 => [0.0, 0.0, 1.0],
                    (None, None) => {
                        return Err(Error::table(
                            table,
                            line,
                            format!(
                                "patch {} has no normal: the table has no normal_e/normal_n/normal_u columns and no \
                                 azimuth for this zenith ({}°); remake it with this phyllo's leaf-angles",
                                r.id, r.zenith_deg
                            ),
                        ));
                    }
                };
                let (sun, ppfd) = match suns.get(&r.left) {
                    Some(v) => *v,
                    None => {
                        let sun = sun_position(&site, &capture.time, config.delta_t_s)?;
                        let values = light.at(&capture.time, config.max_gap_min)?;
                        let ppfd = ppfd_of(values, &sun, capture, config.ppfd_per_w_m2)?;
                        if !sun.is_up() {
                            warnings.push(format!(
                                "{}: the sun is below the horizon at {} (zenith {:.2}°): diffuse light only",
                                r.left,
                                capture.time.to_rfc3339(),
                                sun.zenith_deg
                            ));
                        }
                        suns.insert(r.left.clone(), (sun, ppfd));
                        (sun, ppfd)
                    }
                };
                let curve = match &curves {
                    None => None,
                    Some(c) => Some(
                        match c
                            .get(&capture.treatment)
                            .or_else(|| (c.len() == 1).then(|| c.values().next()).flatten())
                        {
                            Some(v) => *v,
                            None => {
                                return Err(Error::Input(format!(
                                    "treatment '{}' has no ETR fit in {} (groups: {})",
                                    capture.treatment,
                                    input
                                        .curves
                                        .as_ref()
                                        .map(|p| p.display().to_string())
                                        .unwrap_or_default(),
                                    c.keys().cloned().collect::<Vec<_>>().join(", ")
                                )));
                            }
                        },
                    ),
                };
                out.push(PatchLight {
                    left: r.left.clone(),
                    id: r.id,
                    plot: capture.plot.clone(),
                    treatment: capture.treatment.clone(),
                    slot: capture.slot.clone(),
                    sun,
                    ppfd,
                    light: light_patch(
                        r.area_mm2,
                        &normal,
                        &sun,
                        &ppfd,
                        curve.as_ref(),
                        config.faces,
                        config.direct_on,
                    ),
                });
            }
            progress.advance(1);
        }
        if out.is_empty() {
            return Err(Error::Input("no kept patches in the tables".into()));
        }
        // Per plot and round.
        let mut groups: BTreeMap<(String, String), Vec<usize>> = BTreeMap::new();
        for (i, p) in out.iter().enumerate() {
            groups
                .entry((p.plot.clone(), p.slot.clone()))
                .or_default()
                .push(i);
        }
        let mut plots = Vec::new();
        for ((plot, slot), idx) in &groups {
            let lit: Vec<LitPatch> = idx.iter().map(|&i| out[i].light).collect();
            let integrated = integrate(&lit, &config.integration, stream_of(plot, slot));
            if !integrated.reached {
                warnings.push(format!(
                    "plot {plot}, round {slot}: the sunlit patches cover {:.3} m², less than {} m²; every draw takes all of them",
                    integrated.cover_all_m2, config.integration.ground_m2
                ));
            }
            let first = &out[idx[0]];
            let lefts: std::collections::BTreeSet<&str> =
                idx.iter().map(|&i| out[i].left.as_str()).collect();
            let hours: Vec<f64> = lefts
                .iter()
                .filter_map(|l| captures.get(*l))
                .map(|c| c.time.local_hours())
                .collect();
            plots.push(PlotRound {
                plot: plot.clone(),
                treatment: first.treatment.clone(),
                block: captures.get(&first.left).and_then(|c| c.block.clone()),
                slot: slot.clone(),
                local_hours: hours.iter().sum::<f64>() / hours.len() as f64,
                integrated,
            });
        }
        let (treatments, anova) = over_plots(&plots)?;
        let mut recorded = config.clone();
        recorded.site = Some(site.resolved());
        Ok(LightCanopyReport {
            inputs,
            config: recorded,
            patches: out,
            plots,
            treatments,
            anova,
            warnings,
        })
    }
}

fn over_plots(plots: &[PlotRound]) -> Result<(Vec<TreatmentRound>, Vec<RoundAnova>)> {
    let mut by: BTreeMap<(String, String), Vec<&PlotRound>> = BTreeMap::new();
    for p in plots {
        by.entry((p.slot.clone(), p.treatment.clone()))
            .or_default()
            .push(p);
    }
    let treatments = by
        .iter()
        .map(|((slot, t), ps)| TreatmentRound {
            treatment: t.clone(),
            slot: slot.clone(),
            local_hours: ps.iter().map(|p| p.local_hours).sum::<f64>() / ps.len() as f64,
            ppfd: mean_se(
                &ps.iter()
                    .map(|p| p.integrated.ppfd_mean)
                    .collect::<Vec<_>>(),
            ),
            etr: mean_se(&ps.iter().map(|p| p.integrated.etr_mean).collect::<Vec<_>>()),
        })
        .collect();
    let mut anova = Vec::new();
    let slots: std::collections::BTreeSet<&str> = plots.iter().map(|p| p.slot.as_str()).collect();
    for slot in slots {
        let ps: Vec<&PlotRound> = plots.iter().filter(|p| p.slot == slot).collect();
        if ps.iter().any(|p| p.block.is_none()) {
            continue;
        }
        let rows = |f: &dyn Fn(&Integrated) -> f64| -> Vec<(String, String, f64)> {
            ps.iter()
                .map(|p| {
                    (
                        p.treatment.clone(),
                        p.block.clone().unwrap_or_default(),
                        f(&p.integrated),
                    )
                })
                .collect()
        };
        let Ok(ppfd) = block_anova(&rows(&|i| i.ppfd_mean)) else {
            continue;
        };
        let etr = block_anova(&rows(&|i| i.etr_mean)).ok();
        anova.push(RoundAnova {
            slot: slot.to_string(),
            ppfd,
            etr,
        });
    }
    Ok((treatments, anova))
}

/// Where the results go.
#[derive(Clone, Debug)]
pub struct LightCanopyOutputs {
    /// The folder: `patches_light.csv`, `integrated.csv`, `treatments.csv`, `summary.json`,
    /// `diurnal_ppfd.svg`, `diurnal_etr.svg`.
    pub dir: PathBuf,
}

fn g(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        String::new()
    }
}

impl Report for LightCanopyReport {
    type Outputs = LightCanopyOutputs;

    fn write(&self, o: &LightCanopyOutputs) -> Result<Vec<PathBuf>> {
        std::fs::create_dir_all(&o.dir).map_err(|e| Error::io("create", &o.dir, e))?;
        let mut written = vec![];
        let p = o.dir.join("patches_light.csv");
        write_csv(
            &p,
            &[
                "left",
                "id",
                "plot",
                "treatment",
                "slot",
                "sun_zenith_deg",
                "sun_azimuth_deg",
                "ppfd_dir_horizontal",
                "ppfd_diff",
                "area_mm2",
                "psi_deg",
                "ppfd_inci",
                "etr_eff",
                "shadow_mm2",
                "sunlit",
            ],
            self.patches.iter().map(|x| {
                vec![
                    x.left.clone(),
                    x.id.to_string(),
                    x.plot.clone(),
                    x.treatment.clone(),
                    x.slot.clone(),
                    g(x.sun.zenith_deg),
                    g(x.sun.azimuth_deg),
                    g(x.ppfd.direct_horizontal),
                    g(x.ppfd.diffuse),
                    g(x.light.area_mm2),
                    g(x.light.psi_deg),
                    g(x.light.ppfd_inci),
                    g(x.light.etr_eff),
                    g(x.light.shadow_mm2),
                    x.light.sunlit.to_string(),
                ]
            }),
        )?;
        written.push(p);
        let p = o.dir.join("integrated.csv");
        write_csv(
            &p,
            &[
                "plot",
                "treatment",
                "block",
                "slot",
                "local_hours",
                "patches",
                "sunlit",
                "ppfd_mean",
                "ppfd_sd",
                "etr_mean",
                "etr_sd",
                "ppfd_all",
                "etr_all",
                "patches_per_draw",
                "cover_all_m2",
                "reached",
            ],
            self.plots.iter().map(|x| {
                let i = &x.integrated;
                vec![
                    x.plot.clone(),
                    x.treatment.clone(),
                    x.block.clone().unwrap_or_default(),
                    x.slot.clone(),
                    g(x.local_hours),
                    i.patches.to_string(),
                    i.sunlit.to_string(),
                    g(i.ppfd_mean),
                    g(i.ppfd_sd),
                    g(i.etr_mean),
                    g(i.etr_sd),
                    g(i.ppfd_all),
                    g(i.etr_all),
                    g(i.patches_per_draw),
                    g(i.cover_all_m2),
                    i.reached.to_string(),
                ]
            }),
        )?;
        written.push(p);
        let p = o.dir.join("treatments.csv");
        write_csv(
            &p,
            &[
                "treatment",
                "slot",
                "local_hours",
                "plots",
                "ppfd_mean",
                "ppfd_se",
                "ppfd_ci95_low",
                "ppfd_ci95_high",
                "etr_mean",
                "etr_se",
                "etr_ci95_low",
                "etr_ci95_high",
            ],
            self.treatments.iter().map(|x| {
                vec![
                    x.treatment.clone(),
                    x.slot.clone(),
                    g(x.local_hours),
                    x.ppfd.n.to_string(),
                    g(x.ppfd.mean),
                    g(x.ppfd.se),
                    g(x.ppfd.ci95_low),
                    g(x.ppfd.ci95_high),
                    g(x.etr.mean),
                    g(x.etr.se),
                    g(x.etr.ci95_low),
                    g(x.etr.ci95_high),
                ]
            }),
        )?;
        written.push(p);
        let p = o.dir.join("summary.json");
        write_json(&p, &json(self))?;
        written.push(p);
        for (name, title, y, etr) in [
            (
                "diurnal_ppfd.svg",
                "Integrated incident PPFD of the sunlit canopy",
                "PPFD (µmol m⁻² ground s⁻¹)",
                false,
            ),
            (
                "diurnal_etr.svg",
                "Integrated effective ETR of the sunlit canopy",
                "ETR (µmol m⁻² ground s⁻¹)",
                true,
            ),
        ] {
            let mut series: BTreeMap<&str, Vec<(f64, f64, f64)>> = BTreeMap::new();
            for t in &self.treatments {
                let m = if etr { &t.etr } else { &t.ppfd };
                if m.mean.is_finite() {
                    series.entry(&t.treatment).or_default().push((
                        t.local_hours,
                        m.mean,
                        if m.se.is_finite() { m.se } else { 0.0 },
                    ));
                }
            }
            if series.is_empty() {
                continue;
            }
            let series: Vec<Series> = series
                .into_iter()
                .map(|(n, mut pts)| {
                    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                    Series {
                        name: n.to_string(),
                        points: pts,
                    }
                })
                .collect();
            let p = o.dir.join(name);
            write_text(&p, &time_plot(title, y, &series, &[]))?;
            written.push(p);
        }
        Ok(written)
    }

    fn summary(&self, _: &LightCanopyOutputs, written: &[PathBuf]) -> serde_json::Value {
        serde_json::json!({
            "patches": self.patches.len(),
            "plots": json(&self.plots),
            "treatments": json(&self.treatments),
            "anova": json(&self.anova),
            "warnings": self.warnings,
            "written": crate::workflow::display_paths(written),
        })
    }

    fn text(&self, _: &LightCanopyOutputs, written: &[PathBuf]) -> String {
        let mut t = String::new();
        let _ = writeln!(
            t,
            "{} kept patches in {} plot rounds",
            self.patches.len(),
            self.plots.len()
        );
        for x in &self.treatments {
            let _ = writeln!(
                t,
                "{} at {} ({:.2} h): PPFD {:.1} ± {:.1}, ETR {:.1} ± {:.1} µmol m⁻² ground s⁻¹ ({} plots)",
                x.treatment,
                x.slot,
                x.local_hours,
                x.ppfd.mean,
                x.ppfd.se,
                x.etr.mean,
                x.etr.se,
                x.ppfd.n
            );
        }
        for w in &self.warnings {
            let _ = writeln!(t, "warning: {w}");
        }
        let _ = write!(t, "wrote {} files", written.len());
        t
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    #[test]
    fn the_documented_settings_file_reads() {
        let text = "site = { latitude_deg = 40.04, longitude_deg = -88.24, elevation_m = 220.0 }\n\
                    faces = \"both\"\ndirect_on = \"literal-eq3\"\n[integration]\nground_m2 = 0.2\nrepeats = 10\nseed = 3\n";
        let c = LightCanopyConfig::from_toml(text, std::path::Path::new("light.toml")).unwrap();
        assert_eq!(
            (c.faces, c.direct_on, c.integration.repeats),
            (Faces::Both, DirectOn::LiteralEq3, 10)
        );
        let site = c.site.unwrap().resolved();
        assert!(
            (site.pressure_hpa - 987.4).abs() < 0.5 && site.temperature_c == 12.0,
            "{site:?}"
        );
        let e = LightCanopyConfig::from_toml(
            "site = { latitude_deg = 140.0, longitude_deg = 0.0, elevation_m = 0.0 }\n",
            std::path::Path::new("light.toml"),
        )
        .unwrap_err();
        assert!(format!("{e:#}").contains("light.toml"), "{e:#}");
        let e = LightCanopyConfig::from_toml("sight = 1\n", std::path::Path::new("light.toml"))
            .unwrap_err();
        assert!(format!("{e}").contains("light.toml"), "{e}");
    }
}
