//! Benchmarks (`phyllo bench …`): the median time of a pipeline stage with its inputs already
//! loaded, as one serializable line to set beside a peer's time measured in the same run (the
//! scripts of `scripts/bench/`). Speed targets live here and in criterion benches, never in
//! tests.

use std::path::Path;
use std::time::Instant;

use phyllo_camera::{Camera, Distortion, Intrinsics, StereoRig};
use phyllo_flow::{FlowParams, estimate_flow};
use phyllo_image::io::DynImage;
use phyllo_segment::felzenszwalb::{FhParams, segment_gray, segment_rgb};
use phyllo_stereo::matcher::{MatchParams, match_pair};
use phyllo_synth::render::{RenderSettings, render};
use serde::Serialize;

use crate::discs::{DiscConfig, DiscStatus, measure_pair};
use crate::error::{Error, Result};
use crate::files::{read_gray_f32, read_image};

/// Runs `f` `runs` times (at least once) and gives the median and the smallest time (ms);
/// each result is kept alive until timed. The benchmarks' one timing loop.
pub fn timed_runs<T>(runs: usize, mut f: impl FnMut() -> Result<T>) -> Result<(f64, f64)> {
    if runs == 0 {
        return Err(Error::config("runs", "must be at least 1"));
    }
    let mut times = Vec::with_capacity(runs);
    for _ in 0..runs {
        let t = Instant::now();
        let r = f()?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(r);
    }
    times.sort_by(f64::total_cmp);
    Ok((times[times.len() / 2], times[0]))
}

/// `phyllo bench stereo`: one line.
#[derive(Clone, Debug, Serialize)]
pub struct StereoLine {
    /// "phyllo".
    pub tool: &'static str,
    /// Image width (px).
    pub width: usize,
    /// Image height (px).
    pub height: usize,
    /// Disparities searched.
    pub num_disp: i32,
    /// Window `WxH`.
    pub window: String,
    /// Criterion.
    pub criterion: String,
    /// Threads.
    pub threads: usize,
    /// Timed runs.
    pub runs: usize,
    /// Median time (ms).
    pub median_ms: f64,
    /// Fastest time (ms).
    pub min_ms: f64,
}

/// The matcher on a rectified pair, after one warm-up run.
pub fn stereo(left: &Path, right: &Path, params: &MatchParams, runs: usize) -> Result<StereoLine> {
    let (l, r) = (read_gray_f32(left)?, read_gray_f32(right)?);
    timed_runs(1, || Ok(match_pair(&l, &r, params)?))?;
    let (median_ms, min_ms) = timed_runs(runs, || Ok(match_pair(&l, &r, params)?))?;
    Ok(StereoLine {
        tool: "phyllo",
        width: l.width(),
        height: l.height(),
        num_disp: params.disparities.count() as i32,
        window: params.window.to_string(),
        criterion: params.criterion.to_string(),
        threads: phyllo_stereo::threads(),
        runs,
        median_ms,
        min_ms,
    })
}

/// `phyllo bench segment`: one line.
#[derive(Clone, Debug, Serialize)]
pub struct SegmentLine {
    /// "phyllo".
    pub tool: &'static str,
    /// Image width (px).
    pub width: usize,
    /// Image height (px).
    pub height: usize,
    /// Segments found.
    pub segments: usize,
    /// Timed runs.
    pub runs: usize,
    /// Median time (ms).
    pub median_ms: f64,
}

/// The Felzenszwalb segmentation of an image (RGB or gray).
pub fn segment(image: &Path, params: &FhParams, runs: usize) -> Result<SegmentLine> {
    let img = read_image(image)?;
    let run = || match &img {
        DynImage::RgbU8(c) => segment_rgb(c, params),
        other => segment_gray(&other.to_gray_f32(), params),
    };
    let first = run();
    let (median_ms, _) = timed_runs(runs, || Ok(run()))?;
    let (width, height) = img.size();
    Ok(SegmentLine {
        tool: "phyllo",
        width,
        height,
        segments: first.count,
        runs,
        median_ms,
    })
}

/// `phyllo bench flow`: one line.
#[derive(Clone, Debug, Serialize)]
pub struct FlowLine {
    /// "phyllo".
    pub tool: &'static str,
    /// Image width (px).
    pub width: usize,
    /// Image height (px).
    pub height: usize,
    /// Frames.
    pub frames: usize,
    /// Structure-tensor σ (px).
    pub sigma_px: f64,
    /// Pyramid levels.
    pub levels: usize,
    /// Threads.
    pub threads: usize,
    /// Timed runs.
    pub runs: usize,
    /// Median time (ms).
    pub median_ms: f64,
    /// Fastest time (ms).
    pub min_ms: f64,
    /// Pixels × frames per second.
    pub pixel_frames_per_s: f64,
}

/// The small-baseline flow of 3 or 5 frames, after one warm-up run.
pub fn flow(frames: &[std::path::PathBuf], params: &FlowParams, runs: usize) -> Result<FlowLine> {
    let frames = frames
        .iter()
        .map(|p| read_gray_f32(p))
        .collect::<Result<Vec<_>>>()?;
    estimate_flow(&frames, params)?;
    let (median_ms, min_ms) = timed_runs(runs, || Ok(estimate_flow(&frames, params)?))?;
    let (w, h) = frames[0].size();
    Ok(FlowLine {
        tool: "phyllo",
        width: w,
        height: h,
        frames: frames.len(),
        sigma_px: params.tensor_sigma_px,
        levels: params.levels,
        threads: phyllo_stereo::threads(),
        runs,
        median_ms,
        min_ms,
        pixel_frames_per_s: (w * h * frames.len()) as f64 / (median_ms / 1e3),
    })
}

/// `phyllo bench discs`: one line.
#[derive(Clone, Debug, Serialize)]
pub struct DiscsLine {
    /// "phyllo".
    pub tool: &'static str,
    /// Image width (px).
    pub width: usize,
    /// Image height (px).
    pub height: usize,
    /// Discs found.
    pub discs: usize,
    /// Discs measured.
    pub valid: usize,
    /// Threads.
    pub threads: usize,
    /// Timed runs.
    pub runs: usize,
    /// Median time (ms).
    pub median_ms: f64,
    /// Fastest time (ms).
    pub min_ms: f64,
    /// Discs per second.
    pub discs_per_s: f64,
}

/// All discs of one stereo pair, after one warm-up run.
pub fn discs(first: &Path, second: &Path, config: &DiscConfig, runs: usize) -> Result<DiscsLine> {
    let (f, s) = (read_gray_f32(first)?, read_gray_f32(second)?);
    let m = measure_pair(&f, &s, None, config)?;
    let (median_ms, min_ms) = timed_runs(runs, || measure_pair(&f, &s, None, config))?;
    Ok(DiscsLine {
        tool: "phyllo",
        width: f.width(),
        height: f.height(),
        discs: m.discs.len(),
        valid: m
            .discs
            .iter()
            .filter(|d| d.status == DiscStatus::Valid)
            .count(),
        threads: phyllo_stereo::threads(),
        runs,
        median_ms,
        min_ms,
        discs_per_s: m.discs.len() as f64 / (median_ms / 1e3),
    })
}

/// `phyllo bench leaf-angles`: one line.
#[derive(Clone, Debug, Serialize)]
pub struct LeafLine {
    /// "phyllo".
    pub tool: &'static str,
    /// "leaf-angles".
    pub bench: &'static str,
    /// Image width (px).
    pub width: usize,
    /// Image height (px).
    pub height: usize,
    /// Disparities searched.
    pub disparities: String,
    /// Threads.
    pub threads: usize,
    /// Timed runs.
    pub runs: usize,
    /// Median time of the whole pipeline (ms).
    pub median_ms: f64,
    /// Median of the rectification (ms).
    pub median_rectify_ms: f64,
    /// Of the matching (ms).
    pub median_match_ms: f64,
    /// Of the segmentation (ms).
    pub median_segment_ms: f64,
    /// Of the plane fits (ms).
    pub median_planes_ms: f64,
    /// Patches measured.
    pub patches: usize,
    /// Patches kept.
    pub patches_kept: usize,
}

/// The whole automatic leaf-angle pipeline (rectify, match, segment, planes) on the `canopy`
/// scene rendered at `width × height` (the dissertation's 691 × 461 by default), median per
/// stage.
pub fn leaf_angles(width: usize, height: usize, seed: u64, runs: usize) -> Result<LeafLine> {
    if width < 64 || height < 64 {
        return Err(Error::config("width, height", "must be at least 64 px"));
    }
    let mut shot = phyllo_synth::presets::canopy(seed, 45.0, 15.0)?;
    let rig0 = shot
        .stereo
        .ok_or_else(|| Error::config("preset", "the canopy shot has no stereo rig"))?;
    // The preset's camera scaled to the asked width, cropped to the asked height.
    let k = &rig0.left.intrinsics;
    let s = width as f64 / f64::from(rig0.left.width_px);
    let cam = Camera::new(
        width as u32,
        height as u32,
        Intrinsics::new(
            k.fx_px * s,
            k.fy_px * s,
            (width as f64 - 1.0) / 2.0,
            (height as f64 - 1.0) / 2.0,
        ),
        Distortion::NONE,
    )?;
    for v in &mut shot.views {
        v.1.camera = cam;
    }
    let rig = StereoRig::new(cam, cam, rig0.right_from_left)?;
    let settings = RenderSettings {
        samples_per_axis: 2,
        seed,
        ..RenderSettings::default()
    };
    let (lv, rv) = (&shot.views[0].1, &shot.views[1].1);
    let (l, r) = (
        render(&shot.scene, lv, &settings),
        render(&shot.scene, rv, &settings),
    );
    let once = || {
        crate::demo::measure_rendered(&l, &r, &rig, lv, seed)
            .map_err(|e| e.during("leaf angles of the benchmark canopy"))
    };
    let first = once()?;
    let mut stages: [Vec<f64>; 4] = Default::default();
    let (median_ms, _) = timed_runs(runs, || {
        let res = once()?;
        for (v, t) in stages.iter_mut().zip(res.timings_s) {
            v.push(t * 1e3);
        }
        Ok(())
    })?;
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let [mut r0, mut m0, mut s0, mut p0] = stages;
    Ok(LeafLine {
        tool: "phyllo",
        bench: "leaf-angles",
        width,
        height,
        disparities: first.disparities.to_string(),
        threads: phyllo_stereo::threads(),
        runs,
        median_ms,
        median_rectify_ms: median(&mut r0),
        median_match_ms: median(&mut m0),
        median_segment_ms: median(&mut s0),
        median_planes_ms: median(&mut p0),
        patches: first.rows.len(),
        patches_kept: first.rows.iter().filter(|r| r.kept).count(),
    })
}
