//! `phyllo light`: the canopy light model's commands (flags in [`LightCommand`]) turned into
//! the facade's `light` workflows.

use std::path::PathBuf;

use anyhow::{Context as _, Result, bail};
use clap::{Args, Subcommand};
use phyllo::light::Site;
use phyllo::light::canopy::{LightCanopy, LightCanopyConfig, LightCanopyInput, LightCanopyOutputs};
use phyllo::light::fit::{LightFit, LightFitConfig, LightFitInput, LightFitOutputs};
use phyllo::light_model::canopy::IntegrationParams;
use phyllo::light_model::irradiance::{DirectOn, Faces};
use phyllo::workflow::Settings;

use crate::{emit, execute};

/// `phyllo light …`.
#[derive(Debug, Subcommand)]
pub enum LightCommand {
    /// Light-response curves (ETR, eq. 1; NPQ Hill function, eq. 2) per group from a
    /// fluorescence table, with standard errors, Wald tests between groups and SVG plots.
    Fit(LightFitArgs),
    /// Incident PPFD (eq. 3) and effective ETR (eq. 4) of measured leaf patches, integrated
    /// over the sunlit canopy by the dissertation's Monte-Carlo draw, per plot, time and
    /// treatment.
    Canopy(LightCanopyArgs),
    /// The sun's apparent zenith and azimuth at a site and time (NREL SPA), for checking.
    Sun(LightSunArgs),
}

/// `phyllo light fit`.
#[derive(Debug, Args)]
pub struct LightFitArgs {
    /// Fluorescence table: `ppfd` (or `par`) and `etr`, `dfm` (ΔF/Fm′) and/or `npq`
    /// columns (docs/light.md).
    pub curves: PathBuf,
    /// Settings file (TOML; docs/light.md); flags override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The column naming the groups (for example co2). Default: one group.
    #[arg(long)]
    pub groups: Option<String>,
    /// The column naming the plots: each plot is fitted too.
    #[arg(long)]
    pub plots: Option<String>,
    /// The column naming the plots' blocks: the block ANOVA of each parameter over plots.
    #[arg(long)]
    pub blocks: Option<String>,
    /// Leaf absorptance for ETR from ΔF/Fm′ (default 0.84).
    #[arg(long)]
    pub absorptance: Option<f64>,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// `phyllo light canopy`.
#[derive(Debug, Args)]
pub struct LightCanopyArgs {
    /// patches.csv tables of `phyllo leaf-angles`.
    #[arg(required = true)]
    pub patches: Vec<PathBuf>,
    /// Settings file (TOML; docs/light.md); flags override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The site: LAT,LON,ELEV_M (degrees north, degrees east, metres).
    #[arg(long, allow_hyphen_values = true)]
    pub site: Option<String>,
    /// Capture times: `left,time` with optional plot, treatment, block and slot columns.
    #[arg(long)]
    pub times: PathBuf,
    /// Light: `time` with ppfd_dir_horizontal (or ppfd_dir_normal) and ppfd_diff, or
    /// ppfd_global.
    #[arg(long)]
    pub ppfd: PathBuf,
    /// fits.json of `phyllo light fit` (ETR_max and b per treatment).
    #[arg(long)]
    pub curves: Option<PathBuf>,
    /// Ground area the drawn patches' shadows cover (m², default 0.4).
    #[arg(long)]
    pub ground_m2: Option<f64>,
    /// Repetitions of the draw (default 100).
    #[arg(long)]
    pub repeats: Option<usize>,
    /// Seed of the draws (default 1).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Which face receives direct light: upper (default) or both.
    #[arg(long, value_parser = ["upper", "both"])]
    pub faces: Option<String>,
    /// Apply the dissertation's eq. 3 as printed (cos ψ times the horizontal direct PPFD)
    /// instead of converting it to the beam.
    #[arg(long)]
    pub literal_eq3: bool,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// `phyllo light sun`.
#[derive(Debug, Args)]
pub struct LightSunArgs {
    /// The site: LAT,LON,ELEV_M.
    #[arg(long, allow_hyphen_values = true)]
    pub site: String,
    /// The time, ISO 8601 with its UTC offset (2006-08-01T13:00:00-05:00).
    #[arg(long, allow_hyphen_values = true)]
    pub time: String,
    /// Pressure (hPa); default the standard atmosphere at the elevation.
    #[arg(long)]
    pub pressure_hpa: Option<f64>,
    /// Temperature (°C); default 12.
    #[arg(long, allow_hyphen_values = true)]
    pub temperature_c: Option<f64>,
    /// ΔT = TT − UT (s); default estimated from the date.
    #[arg(long, allow_hyphen_values = true)]
    pub delta_t_s: Option<f64>,
}

/// Parses LAT,LON,ELEV_M.
fn site(text: &str) -> Result<Site> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [lat, lon, elev] = parts.as_slice() else {
        bail!("--site '{text}': expected LAT,LON,ELEV_M (for example 40.04,-88.24,220)");
    };
    let num = |what: &str, s: &str| -> Result<f64> {
        s.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .with_context(|| format!("--site '{text}': {what} '{s}' is not a number"))
    };
    Site::new(
        num("latitude", lat)?,
        num("longitude", lon)?,
        num("elevation", elev)?,
    )
    .with_context(|| format!("--site '{text}'"))
}

/// Runs a `phyllo light` command.
pub fn dispatch(c: &LightCommand, json: bool) -> Result<()> {
    match c {
        LightCommand::Fit(a) => {
            let mut config = LightFitConfig::read_or_default(a.config.as_deref())?;
            if a.groups.is_some() {
                config.groups.clone_from(&a.groups);
            }
            if a.plots.is_some() {
                config.plots.clone_from(&a.plots);
            }
            if a.blocks.is_some() {
                config.blocks.clone_from(&a.blocks);
            }
            if let Some(v) = a.absorptance {
                config.absorptance = v;
            }
            let input = LightFitInput {
                curves: a.curves.clone(),
            };
            execute::<LightFit>(
                &input,
                &config,
                &LightFitOutputs {
                    dir: a.output.clone(),
                },
                json,
            )
        }
        LightCommand::Canopy(a) => {
            let mut config = LightCanopyConfig::read_or_default(a.config.as_deref())?;
            if let Some(s) = &a.site {
                config.site = Some(site(s)?);
            }
            let IntegrationParams {
                ground_m2,
                repeats,
                seed,
            } = config.integration;
            config.integration = IntegrationParams {
                ground_m2: a.ground_m2.unwrap_or(ground_m2),
                repeats: a.repeats.unwrap_or(repeats),
                seed: a.seed.unwrap_or(seed),
            };
            match a.faces.as_deref() {
                Some("both") => config.faces = Faces::Both,
                Some(_) => config.faces = Faces::Upper,
                None => {}
            }
            if a.literal_eq3 {
                config.direct_on = DirectOn::LiteralEq3;
            }
            let input = LightCanopyInput {
                patches: a.patches.clone(),
                times: a.times.clone(),
                ppfd: a.ppfd.clone(),
                curves: a.curves.clone(),
            };
            execute::<LightCanopy>(
                &input,
                &config,
                &LightCanopyOutputs {
                    dir: a.output.clone(),
                },
                json,
            )
        }
        LightCommand::Sun(a) => {
            let mut s = site(&a.site)?;
            if let Some(p) = a.pressure_hpa {
                s.pressure_hpa = p;
            }
            if let Some(t) = a.temperature_c {
                s.temperature_c = t;
            }
            let sun = phyllo::light::sun(&s, &a.time, a.delta_t_s)?;
            let value = serde_json::json!({
                "site": s,
                "time": a.time,
                "zenith_deg": sun.zenith_deg,
                "geometric_zenith_deg": sun.geometric_zenith_deg,
                "elevation_deg": sun.elevation_deg(),
                "azimuth_deg": sun.azimuth_deg,
                "delta_t_s": sun.delta_t_s,
            });
            emit(&value, json, || {
                format!(
                    "zenith {:.4}° (apparent; {:.4}° without refraction), elevation {:.4}°, azimuth {:.4}° from north, ΔT {:.1} s",
                    sun.zenith_deg,
                    sun.geometric_zenith_deg,
                    sun.elevation_deg(),
                    sun.azimuth_deg,
                    sun.delta_t_s
                )
            })
        }
    }
}
