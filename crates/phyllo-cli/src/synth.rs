//! `phyllo synth`: render a preset scene with its ground truth.

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use phyllo::synth::output::write_shot;
use phyllo::synth::presets;
use phyllo::synth::render::RenderSettings;

use crate::cli::SynthArgs;

#[derive(serde::Serialize)]
struct Summary {
    /// The preset name or the scene file.
    source: String,
    seed: u64,
    output: String,
    settings: RenderSettings,
    shots: Vec<phyllo::synth::output::ShotSummary>,
}

pub fn run(args: &SynthArgs, json: bool) -> Result<()> {
    let (source, shots, seed) = match (&args.scene, &args.preset) {
        (Some(path), _) => {
            let (shot, file_seed) = phyllo::synth::scenefile::read(path)
                .with_context(|| format!("cannot read the scene file {}", path.display()))?;
            (
                path.display().to_string(),
                vec![shot],
                args.seed.unwrap_or(file_seed),
            )
        }
        (None, Some(name)) => {
            let seed = args.seed.unwrap_or(1);
            let options = presets::PresetOptions {
                canopy_zenith_mean_deg: args.zenith_mean_deg,
                canopy_zenith_sd_deg: args.zenith_sd_deg,
                small_baseline_step_mm: args.step_mm,
            };
            (
                name.clone(),
                presets::preset_with(name, seed, &options).context("cannot build the scene")?,
                seed,
            )
        }
        (None, None) => anyhow::bail!("give a scene file or --preset NAME"),
    };
    let settings = RenderSettings {
        samples_per_axis: args.samples.max(1),
        exposure: 1.0,
        noise_sigma: args.noise_sigma,
        shot_noise_gain: args.shot_noise_gain,
        vignetting: args.vignetting,
        nir: args.nir,
        seed,
    };
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;
    let bar = ProgressBar::new(shots.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} shots {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut written = Vec::with_capacity(shots.len());
    for shot in &shots {
        bar.set_message(shot.name.clone());
        written.push(
            write_shot(&args.output, shot, &settings, args.jpeg)
                .with_context(|| format!("cannot write shot {:?}", shot.name))?,
        );
        bar.inc(1);
    }
    bar.finish_and_clear();
    let summary = Summary {
        source,
        seed,
        output: args.output.display().to_string(),
        settings,
        shots: written,
    };
    let params = args.output.join("synth.json");
    std::fs::write(
        &params,
        serde_json::to_string_pretty(&summary).context("cannot encode the summary")?,
    )
    .with_context(|| format!("cannot write {}", params.display()))?;
    crate::info::emit(&summary, json, || {
        let views: usize = summary.shots.iter().map(|s| s.views.len()).sum();
        format!(
            "rendered {} (seed {}): {} shots, {views} views into {}",
            summary.source,
            summary.seed,
            summary.shots.len(),
            summary.output
        )
    })
}
