//! Each subcommand: its flags into the workflow's config, input and outputs, then
//! [`crate::execute`]. Flags override a settings file's values.

use anyhow::{Context, Result, bail};
use phyllo::analyze::{Analyze, AnalyzeConfig, AnalyzeInput, ResamplingConfig};
use phyllo::calibration::{Calibrate, CalibrationConfig, CalibrationImages, CalibrationOutputs};
use phyllo::campaign::{CampaignInput, DiscCampaign};
use phyllo::demo::{Demo, DemoConfig};
use phyllo::discs::DiscConfig;
use phyllo::files::{expand_glob, stereo_pairs};
use phyllo::flow::FlowParams;
use phyllo::flow_depth::{FlowDepth, FlowDepthConfig, FlowInput, FlowOutputs};
use phyllo::growth_window::RgrWindow;
use phyllo::leaf_angles::{LeafAngleInput, LeafAngleOutputs, LeafAngleWorkflow, North, Reference};
use phyllo::mosaic::{Mosaic, MosaicConfig, MosaicOutputs};
use phyllo::rectification::{KeepPixels, Rectify, RectifyConfig, RectifyInput};
use phyllo::segment::felzenszwalb::FhParams;
use phyllo::stereo::{MatchConfig, Stereo, StereoConfig, StereoInput, StereoOutputs};
use phyllo::stereo_match::matcher::MatchParams;
use phyllo::synthetic::{Synth, SynthConfig, SynthSource};
use phyllo::workflow::Settings;

use crate::cli::{
    AnalyzeArgs, BenchCommand, CalibrateArgs, Command, DemoKind, DiscsArgs, FlowDepthArgs,
    FlowSettings, KeepArg, LeafAnglesArgs, LensArg, MosaicArgs, RectifyArgs, StereoArgs, SynthArgs,
};
use crate::execute;

/// Runs a subcommand.
pub fn dispatch(command: &Command, json: bool) -> Result<()> {
    match command {
        Command::Convert(a) => crate::convert::run(a, json),
        Command::Info(a) => crate::info::run(a, json),
        Command::Synth(a) => synth(a, json),
        Command::Calibrate(a) => calibrate(a, json),
        Command::Rectify(a) => rectify(a, json),
        Command::StageAngle(a) => {
            let r = phyllo::rectification::stage_angle(&a.board, &a.first, &a.second)
                .context("cannot measure the stage angle")?;
            let angle = r.scanline_angle_deg;
            let shift = r.mean_shift_px;
            crate::emit(&serde_json::to_value(&r)?, json, || {
                format!(
                    "stage motion is {angle:.4}° from the scan lines (mean shift {shift:.1} px); rectify with --scanline-angle-deg {angle:.4}"
                )
            })
        }
        Command::Disparity(a) => {
            let outputs = StereoOutputs {
                disparity: Some(a.output.clone()),
                confidence: a.confidence.clone(),
                peak_ratio: a.peak_ratio.clone(),
                preview: a.preview.clone(),
                ..StereoOutputs::default()
            };
            stereo(&a.stereo, false, &outputs, json)
        }
        Command::Reconstruct(a) => {
            let outputs = StereoOutputs {
                points: Some(a.output.clone()),
                depth: a.depth.clone(),
                disparity: a.disparity.clone(),
                ..StereoOutputs::default()
            };
            stereo(&a.stereo, true, &outputs, json)
        }
        Command::LeafAngles(a) => leaf_angles(a, json),
        Command::Analyze(a) => analyze(a, json),
        Command::Light(c) => crate::light::dispatch(c, json),
        Command::FlowDepth(a) => flow_depth(a, json),
        Command::Mosaic(a) => mosaic(a, json),
        Command::Discs(a) => discs(a, json),
        Command::Demo(a) if a.what == DemoKind::Screen => crate::screen::demo(a, json),
        Command::Demo(a) => {
            let out = a.output.clone().unwrap_or_else(|| "out/demo".into());
            execute::<Demo>(&(), &DemoConfig { seed: a.seed }, &out, json)
        }
        Command::Bench(b) => bench(b),
        Command::Screen(s) => crate::screen::dispatch(s, json),
    }
}

fn synth(a: &SynthArgs, json: bool) -> Result<()> {
    let source = match (&a.scene, &a.preset) {
        (Some(path), _) => SynthSource::Scene(path.clone()),
        (None, Some(name)) => SynthSource::Preset(name.clone()),
        (None, None) => bail!("give a scene file or --preset NAME"),
    };
    let config = SynthConfig {
        seed: a.seed,
        samples: a.samples,
        noise_sigma: a.noise_sigma,
        shot_noise_gain: a.shot_noise_gain,
        vignetting: a.vignetting,
        nir: a.nir,
        jpeg: a.jpeg,
        canopy_zenith_mean_deg: a.zenith_mean_deg,
        canopy_zenith_sd_deg: a.zenith_sd_deg,
        small_baseline_step_mm: a.step_mm,
    };
    execute::<Synth>(&source, &config, &a.output, json)
}

fn calibrate(a: &CalibrateArgs, json: bool) -> Result<()> {
    let config = CalibrationConfig {
        board: a.board.clone(),
        square_mm: a.square_mm,
        timeout_s: a.timeout_s,
        refine_radius_px: a.refine_radius_px,
        fix_k3: a.fix_k3,
        fix_tangential: a.fix_tangential,
        refine_intrinsics: a.refine_intrinsics,
        keep_outliers: a.keep_outliers,
        estimate_skew: a.estimate_skew,
        model: match a.model {
            LensArg::Pinhole => phyllo::camera::LensModel::Pinhole,
            LensArg::Fisheye => phyllo::camera::LensModel::Fisheye,
        },
    };
    // Fail on an unwritable rig format before spending time on detection.
    phyllo::calibration::check_rig_path(&a.output)?;
    let images = CalibrationImages {
        left: expand_glob(&a.left, "--left")?,
        right: a
            .right
            .as_deref()
            .map(|p| expand_glob(p, "--right"))
            .transpose()?,
    };
    let outputs = CalibrationOutputs {
        rig: a.output.clone(),
        draw: a.draw.clone(),
    };
    execute::<Calibrate>(&images, &config, &outputs, json)
}

fn rectify(a: &RectifyArgs, json: bool) -> Result<()> {
    let config = RectifyConfig {
        keep: match a.keep {
            KeepArg::All => KeepPixels::All,
            KeepArg::Valid => KeepPixels::Valid,
        },
        stage_baseline_mm: a.stage_baseline_mm,
        scanline_angle_deg: a.scanline_angle_deg,
    };
    let input = RectifyInput {
        rig: a.rig.clone(),
        left: a.left.clone(),
        right: a.right.clone(),
    };
    execute::<Rectify>(&input, &config, &a.output, json)
}

fn match_config(a: &StereoArgs) -> MatchConfig {
    MatchConfig {
        window: a.window,
        disparities: a.disparities,
        criterion: a.criterion,
        lr_tolerance_px: a.lr_tolerance,
        min_peak_ratio: a.min_peak_ratio,
        min_texture: a.min_texture,
    }
}

fn stereo(a: &StereoArgs, triangulate: bool, outputs: &StereoOutputs, json: bool) -> Result<()> {
    let config = StereoConfig {
        matching: match_config(a),
        rectified: a.rectified,
        triangulate,
    };
    let input = StereoInput {
        left: a.left.clone(),
        right: a.right.clone(),
        rig: a.rig.clone(),
    };
    execute::<Stereo>(&input, &config, outputs, json)
}

fn leaf_angles(a: &LeafAnglesArgs, json: bool) -> Result<()> {
    let mut config = phyllo::leaf_angles::read_config(a.config.as_deref())?;
    if let Some(inset) = a.rois_inset_px {
        config.rois_inset_px = inset;
    }
    if a.downsample.is_some() {
        config.downsample = a.downsample;
    }
    if let Some(d) = a.disparities {
        config.matching.disparities = d;
    }
    if let Some(w) = a.window {
        config.matching.window = w;
    }
    if let Some(mm) = a.inlier_mm {
        config.ransac.inlier_mm = Some(mm);
    }
    match (a.reference_roi, a.reference_normal) {
        (Some(r), _) => config.reference = Some(Reference::Roi(r)),
        (None, Some(n)) => config.reference = Some(Reference::Normal(n)),
        (None, None) => {}
    }
    match (a.north, a.north_points) {
        (Some(v), _) => config.north = Some(North::Vector(v)),
        (None, Some(p)) => config.north = Some(North::Points(p)),
        (None, None) => {}
    }
    if config.reference.is_none() {
        bail!(
            "give the reference plane: --reference-roi X0,Y0,X1,Y1 or --reference-normal NX,NY,NZ"
        );
    }
    if config.north.is_none() {
        bail!("give north: --north NX,NY,NZ or --north-points X0,Y0,X1,Y1");
    }
    let input = LeafAngleInput {
        rig: a.rig.clone(),
        pairs: stereo_pairs(&a.pairs)?,
        rois: a.rois.clone(),
        config_file: a.config.clone(),
        keep_points: a.points,
        exclude_mask: a.exclude_mask.clone(),
    };
    let outputs = LeafAngleOutputs {
        dir: a.output.clone(),
        points: a.points,
        timings: a.timings,
    };
    execute::<LeafAngleWorkflow>(&input, &config, &outputs, json)
}

fn analyze(a: &AnalyzeArgs, json: bool) -> Result<()> {
    let config = AnalyzeConfig {
        window_h: a.window_h,
        split_h: a.split_h,
        resampling: a.ground_mm2.map(|ground_mm2| ResamplingConfig {
            ground_mm2,
            share: a.resample_share,
            runs: a.resample_runs,
            seed: a.seed,
        }),
    };
    let input = AnalyzeInput {
        tables: a.tables.clone(),
        groups: a.groups.clone(),
        times: a.times.clone(),
        orientations: a.orientations.clone(),
    };
    execute::<Analyze>(&input, &config, &a.output, json)
}

fn flow_params(s: &FlowSettings) -> FlowParams {
    FlowParams {
        tensor_sigma_px: s.sigma,
        prefilter_sigma_px: s.prefilter,
        levels: s.levels,
        max_sd_ux_px: s.max_sd,
        max_model_error: s.max_model_error,
        ..FlowParams::default()
    }
}

fn flow_depth(a: &FlowDepthArgs, json: bool) -> Result<()> {
    let config = FlowDepthConfig {
        step_mm: a.step_mm,
        exposures: a.exposures,
        focal_px: a.focal_px,
        flow: flow_params(&a.settings),
    };
    let input = FlowInput {
        frames: a.frames.clone(),
        rig: a.rig.clone(),
    };
    let outputs = FlowOutputs {
        depth: a.output.clone(),
        confidence: a.confidence.clone(),
        flow: a.flow.clone(),
        classes: a.classes.clone(),
        points: a.points.clone(),
    };
    execute::<FlowDepth>(&input, &config, &outputs, json)
}

fn mosaic(a: &MosaicArgs, json: bool) -> Result<()> {
    let config = MosaicConfig {
        mesh_blocks: a.mesh.as_ref().map(|_| a.blocks),
        height_map_cell_mm: a.height_map.as_ref().map(|_| a.cell_mm),
        keep_overlaps: a.keep_overlaps,
        ..MosaicConfig::default()
    };
    let outputs = MosaicOutputs {
        cloud: a.output.clone(),
        mesh: a.mesh.clone(),
        height_map: a.height_map.clone(),
    };
    execute::<Mosaic>(&a.views, &config, &outputs, json)
}

fn discs(a: &DiscsArgs, json: bool) -> Result<()> {
    let config = DiscConfig::read_or_default(a.config.as_deref())?;
    let input = CampaignInput {
        captures: a.captures.clone(),
        layout: a.layout.clone(),
        crops: a.crops.then(|| a.output.join("crops")),
        rgr_windows: a
            .rgr_windows
            .iter()
            .map(|w| {
                let mut w = RgrWindow::parse(w)?;
                w.tolerance_h = a.rgr_window_tolerance_h;
                w.pooled_sd = !a.separate_sd;
                w.validate()?;
                Ok(w)
            })
            .collect::<phyllo::Result<Vec<_>>>()?,
    };
    execute::<DiscCampaign>(&input, &config, &a.output, json)
}

/// Prints a benchmark's one JSON line.
#[expect(
    clippy::print_stdout,
    reason = "the benchmark's one JSON line is its output"
)]
pub(crate) fn line(value: &impl serde::Serialize) -> Result<()> {
    println!("{}", serde_json::to_string(value)?);
    Ok(())
}

fn bench(b: &BenchCommand) -> Result<()> {
    use phyllo::bench;
    match b {
        BenchCommand::Stereo(a) => {
            let params = MatchParams {
                window: a.window,
                disparities: a.disparities,
                criterion: a.criterion,
                ..MatchParams::default()
            };
            line(&bench::stereo(&a.left, &a.right, &params, a.runs)?)
        }
        BenchCommand::Flow(a) => line(&bench::flow(&a.frames, &flow_params(&a.settings), a.runs)?),
        BenchCommand::Discs(a) => {
            let config = DiscConfig::read_or_default(a.config.as_deref())?;
            line(&bench::discs(&a.first, &a.second, &config, a.runs)?)
        }
        BenchCommand::Segment(a) => {
            let p = FhParams {
                sigma: a.sigma,
                k: a.k,
                min_size: a.min_size,
            };
            line(&bench::segment(&a.image, &p, a.runs)?)
        }
        BenchCommand::LeafAngles(a) => {
            line(&bench::leaf_angles(a.width, a.height, a.seed, a.runs)?)
        }
        BenchCommand::Screen(a) => crate::screen::bench(a),
        BenchCommand::Dashboard(a) => crate::screen::bench_dashboard(a),
    }
}
