//! Rendering synthetic scenes with exact ground truth (`phyllo synth`): a preset of
//! [`phyllo_synth::presets`] or a scene file of [`phyllo_synth::scenefile`], written shot by
//! shot with depth, disparity, labels, per-object geometry and the rig, and a `synth.json`
//! with every setting and the seed. The same seed gives the same files bit for bit.

use std::path::PathBuf;

use phyllo_synth::output::{Shot, ShotSummary, write_shot};
use phyllo_synth::presets;
use phyllo_synth::render::RenderSettings;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::files::write_json;
use crate::progress::{Progress, checkpoint};
use crate::workflow::{Report, Settings, Workflow, json};

/// What to render.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SynthSource {
    /// A preset: chessboard, fisheye-chessboard, small-baseline, leaflet-pairs, canopy, drought,
    /// leaf-movement, plate, cylinder-target, disc-pair.
    Preset(String),
    /// A scene file (TOML); its seed is used unless the config gives one.
    Scene(PathBuf),
}

impl Default for SynthSource {
    fn default() -> Self {
        Self::Preset("canopy".into())
    }
}

/// How to render.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SynthConfig {
    /// Seed of every random choice (poses, textures, noise). Default: 1 for presets, the
    /// scene file's seed otherwise.
    pub seed: Option<u64>,
    /// Supersampling: N×N samples per pixel. Default 4.
    pub samples: u32,
    /// Standard deviation of additive Gaussian noise (8-bit gray levels). Default 0.
    pub noise_sigma: f64,
    /// Shot noise: variance = gain × signal (8-bit levels). Default 0.
    pub shot_noise_gain: f64,
    /// Vignetting: brightness falls as 1 − a·(r/r_corner)²; also writes flat_field.png.
    /// Default 0.
    pub vignetting: f64,
    /// Near-infrared gray images (leaves bright, soil and water dark) instead of RGB.
    pub nir: bool,
    /// JPEG (quality 95) instead of PNG images.
    pub jpeg: bool,
    /// Preset options (canopy zenith distribution, small-baseline step).
    pub canopy_zenith_mean_deg: f64,
    /// `canopy`: standard deviation of the leaflet zenith (°). Default 15.
    pub canopy_zenith_sd_deg: f64,
    /// `small-baseline`: stage step between frames (mm). Default 2.
    pub small_baseline_step_mm: f64,
}

impl Default for SynthConfig {
    fn default() -> Self {
        let o = presets::PresetOptions::default();
        Self {
            seed: None,
            samples: 4,
            noise_sigma: 0.0,
            shot_noise_gain: 0.0,
            vignetting: 0.0,
            nir: false,
            jpeg: false,
            canopy_zenith_mean_deg: o.canopy_zenith_mean_deg,
            canopy_zenith_sd_deg: o.canopy_zenith_sd_deg,
            small_baseline_step_mm: o.small_baseline_step_mm,
        }
    }
}

impl Settings for SynthConfig {
    const WHAT: &'static str = "synth settings file";

    fn validate(&self) -> Result<()> {
        for (key, v) in [
            ("noise_sigma", self.noise_sigma),
            ("shot_noise_gain", self.shot_noise_gain),
            ("vignetting", self.vignetting),
            ("canopy_zenith_mean_deg", self.canopy_zenith_mean_deg),
            ("canopy_zenith_sd_deg", self.canopy_zenith_sd_deg),
            ("small_baseline_step_mm", self.small_baseline_step_mm),
        ] {
            if !v.is_finite() {
                return Err(Error::config(key, format!("{v}: must be finite")));
            }
        }
        Ok(())
    }
}

/// The synth workflow.
pub struct Synth;

/// The shots, rendered when written.
pub struct SynthRun {
    /// The preset name or the scene file.
    pub source: String,
    /// The seed used.
    pub seed: u64,
    /// The scenes.
    pub shots: Vec<Shot>,
    /// The render settings.
    pub settings: RenderSettings,
    /// JPEG instead of PNG.
    pub jpeg: bool,
}

/// `synth.json`: what was rendered, in this order.
#[derive(Serialize)]
struct SynthFile<'a> {
    source: &'a str,
    seed: u64,
    output: String,
    settings: RenderSettings,
    shots: &'a [ShotSummary],
}

impl Workflow for Synth {
    const NAME: &'static str = "synth";
    type Input = SynthSource;
    type Config = SynthConfig;
    type Report = SynthRun;

    fn run(source: &SynthSource, config: &SynthConfig, _: &dyn Progress) -> Result<SynthRun> {
        config.validate()?;
        let (name, shots, seed) = match source {
            SynthSource::Scene(path) => {
                let (shot, file_seed) = phyllo_synth::scenefile::read(path)?;
                (
                    path.display().to_string(),
                    vec![shot],
                    config.seed.unwrap_or(file_seed),
                )
            }
            SynthSource::Preset(name) => {
                let seed = config.seed.unwrap_or(1);
                let options = presets::PresetOptions {
                    canopy_zenith_mean_deg: config.canopy_zenith_mean_deg,
                    canopy_zenith_sd_deg: config.canopy_zenith_sd_deg,
                    small_baseline_step_mm: config.small_baseline_step_mm,
                };
                (
                    name.clone(),
                    presets::preset_with(name, seed, &options)?,
                    seed,
                )
            }
        };
        let settings = RenderSettings {
            samples_per_axis: config.samples.max(1),
            exposure: 1.0,
            noise_sigma: config.noise_sigma,
            shot_noise_gain: config.shot_noise_gain,
            vignetting: config.vignetting,
            nir: config.nir,
            seed,
        };
        Ok(SynthRun {
            source: name,
            seed,
            shots,
            settings,
            jpeg: config.jpeg,
        })
    }
}

impl SynthRun {
    /// Renders and writes the shots into `dir` with `progress`; returns their summaries.
    pub fn write_with(
        &self,
        dir: &std::path::Path,
        progress: &dyn Progress,
    ) -> Result<Vec<ShotSummary>> {
        crate::error::create_dir(dir)?;
        progress.stage("shots", self.shots.len() as u64);
        let mut written = Vec::with_capacity(self.shots.len());
        for shot in &self.shots {
            checkpoint(progress)?;
            written.push(
                write_shot(dir, shot, &self.settings, self.jpeg)
                    .map_err(|e| Error::from(e).during(format!("shot {:?}", shot.name)))?,
            );
            progress.advance(1);
        }
        let file = SynthFile {
            source: &self.source,
            seed: self.seed,
            output: dir.display().to_string(),
            settings: self.settings,
            shots: &written,
        };
        write_json(&dir.join("synth.json"), &file)?;
        Ok(written)
    }
}

impl Report for SynthRun {
    /// The output folder.
    type Outputs = PathBuf;

    fn write(&self, dir: &PathBuf) -> Result<Vec<PathBuf>> {
        self.write_with(dir, &crate::progress::Quiet)?;
        Ok(vec![dir.join("synth.json")])
    }

    fn summary(&self, dir: &PathBuf, _: &[PathBuf]) -> serde_json::Value {
        let text = std::fs::read_to_string(dir.join("synth.json")).unwrap_or_default();
        serde_json::from_str(&text).unwrap_or_else(|_| {
            json(&serde_json::json!({"source": self.source, "seed": self.seed}))
        })
    }

    fn text(&self, dir: &PathBuf, _: &[PathBuf]) -> String {
        let views: usize = self.shots.iter().map(|s| s.views.len()).sum();
        format!(
            "rendered {} (seed {}): {} shots, {views} views into {}",
            self.source,
            self.seed,
            self.shots.len(),
            dir.display()
        )
    }
}
