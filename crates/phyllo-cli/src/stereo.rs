//! `phyllo disparity`, `phyllo reconstruct`, `phyllo bench stereo`.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use phyllo::image::GrayF32;
use phyllo::image::io::{self, DynImage};
use phyllo::preview::{Colormap, preview, with_legend};
use phyllo::stereo::{self, StereoInput};
use phyllo::stereo_match::matcher::{Criterion, MatchParams, match_pair};
use serde::Serialize;

use crate::cli::{BenchSegmentArgs, BenchStereoArgs, DisparityArgs, ReconstructArgs, StereoArgs};
use crate::info::emit;

pub fn range(spec: &str) -> Result<(i32, i32)> {
    let bad = || anyhow!("--disparities '{spec}': expected MIN:MAX in pixels, e.g. 0:159");
    let (a, b) = spec.split_once(':').ok_or_else(bad)?;
    Ok((
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    ))
}

pub fn window(spec: &str) -> Result<(usize, usize)> {
    let bad = || anyhow!("--window '{spec}': expected WxH in pixels, both odd, e.g. 17x7");
    let lower = spec.to_ascii_lowercase();
    let (a, b) = lower.split_once('x').ok_or_else(bad)?;
    Ok((
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    ))
}

fn criterion(spec: &str) -> Result<Criterion> {
    Criterion::parse(spec).ok_or_else(|| anyhow!("--criterion '{spec}': expected c2, zncc or sad"))
}

fn params(a: &StereoArgs) -> Result<MatchParams> {
    let (min_disparity, max_disparity) = range(&a.disparities)?;
    let (window_width, window_height) = window(&a.window)?;
    let lr_tolerance_px = match a.lr_tolerance.as_str() {
        "off" | "none" => None,
        v => Some(
            v.parse()
                .map_err(|_| anyhow!("--lr-tolerance '{v}': a number of pixels or 'off'"))?,
        ),
    };
    Ok(MatchParams {
        window_width,
        window_height,
        min_disparity,
        max_disparity,
        criterion: criterion(&a.criterion)?,
        lr_tolerance_px,
        min_peak_ratio: a.min_peak_ratio,
        min_texture: a.min_texture,
        ..MatchParams::default()
    })
}

fn input(a: &StereoArgs) -> Result<StereoInput> {
    Ok(StereoInput {
        left: a.left.clone(),
        right: a.right.clone(),
        rig: a.rig.clone(),
        rectified: a.rectified,
        params: params(a)?,
    })
}

/// Creates the folder an output goes into.
pub fn ensure_parent(path: &Path) -> Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create {}", parent.display()))?;
    }
    Ok(())
}

pub fn write_map(path: &Path, map: &GrayF32) -> Result<()> {
    ensure_parent(path)?;
    io::write(path, &DynImage::GrayF32(map.clone()))
        .with_context(|| format!("cannot write {}", path.display()))
}

#[derive(Serialize)]
struct Summary<'a> {
    record: &'a stereo::StereoRecord,
    outputs: Vec<String>,
    points: Option<usize>,
}

pub fn disparity(a: &DisparityArgs, json: bool) -> Result<()> {
    let run = stereo::run(&input(&a.stereo)?).context("stereo matching failed")?;
    write_map(&a.output, &run.result.disparity)?;
    let mut outputs = vec![a.output.display().to_string()];
    if let Some(p) = &a.confidence {
        write_map(p, &run.result.peak)?;
        outputs.push(p.display().to_string());
    }
    if let Some(p) = &a.peak_ratio {
        write_map(p, &run.result.peak_ratio)?;
        outputs.push(p.display().to_string());
    }
    if let Some(p) = &a.preview {
        let (rgb, r) = preview(&run.result.disparity, Colormap::Viridis, None);
        let img = with_legend(&rgb, Colormap::Viridis, r.unwrap_or((0.0, 1.0)));
        ensure_parent(p)?;
        io::write(p, &DynImage::RgbU8(img))
            .with_context(|| format!("cannot write {}", p.display()))?;
        outputs.push(p.display().to_string());
    }
    let s = Summary {
        record: &run.record,
        outputs,
        points: None,
    };
    emit(&s, json, || {
        format!(
            "disparity of {}×{} px: {:.1} % valid, matched in {:.3} s; wrote {}",
            run.record.size_px.0,
            run.record.size_px.1,
            100.0 * run.record.valid_share,
            run.record.match_s,
            s.outputs.join(", ")
        )
    })
}

pub fn reconstruct(a: &ReconstructArgs, json: bool) -> Result<()> {
    if a.stereo.rig.is_none() {
        bail!("reconstruct needs --rig: triangulation needs the focal length and baseline");
    }
    let run = stereo::run(&input(&a.stereo)?).context("stereo matching failed")?;
    let (depth, _) = run
        .geometry()
        .ok_or_else(|| anyhow!("no rig to triangulate with"))?;
    let cloud = run
        .cloud()
        .ok_or_else(|| anyhow!("no rig to triangulate with"))?;
    ensure_parent(&a.output)?;
    phyllo::geometry::ply::write(&a.output, &cloud).context("cannot write the point cloud")?;
    let mut outputs = vec![a.output.display().to_string()];
    if let Some(p) = &a.depth {
        write_map(p, &depth)?;
        outputs.push(p.display().to_string());
    }
    if let Some(p) = &a.disparity {
        write_map(p, &run.result.disparity)?;
        outputs.push(p.display().to_string());
    }
    let n = cloud.points_mm.len();
    let s = Summary {
        record: &run.record,
        outputs,
        points: Some(n),
    };
    emit(&s, json, || {
        format!("{n} points; wrote {}", s.outputs.join(", "))
    })
}

/// Runs `f` `runs` times (at least once) and gives the median and the smallest time (ms);
/// each result is kept alive until timed. The benchmarks' one timing loop.
pub fn timed_runs<T>(runs: usize, mut f: impl FnMut() -> Result<T>) -> Result<(f64, f64)> {
    if runs == 0 {
        bail!("--runs must be at least 1");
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

#[derive(Serialize)]
struct BenchLine {
    tool: &'static str,
    width: usize,
    height: usize,
    num_disp: i32,
    window: String,
    criterion: String,
    threads: usize,
    runs: usize,
    median_ms: f64,
    min_ms: f64,
}

#[expect(
    clippy::print_stdout,
    reason = "the benchmark's one JSON line is its output"
)]
pub fn bench(a: &BenchStereoArgs) -> Result<()> {
    let (min_disparity, max_disparity) = range(&a.disparities)?;
    let (window_width, window_height) = window(&a.window)?;
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let read =
        |p: &Path| io::read_gray_f32(p).with_context(|| format!("cannot read {}", p.display()));
    let (l, r) = (read(&a.left)?, read(&a.right)?);
    let p = MatchParams {
        window_width,
        window_height,
        min_disparity,
        max_disparity,
        criterion: criterion(&a.criterion)?,
        ..MatchParams::default()
    };
    match_pair(&l, &r, &p).context("matching failed")?;
    let (median_ms, min_ms) =
        timed_runs(a.runs, || match_pair(&l, &r, &p).context("matching failed"))?;
    let line = BenchLine {
        tool: "phyllo",
        width: l.width(),
        height: l.height(),
        num_disp: max_disparity - min_disparity + 1,
        window: a.window.clone(),
        criterion: a.criterion.clone(),
        threads: phyllo::stereo_match::threads(),
        runs: a.runs,
        median_ms,
        min_ms,
    };
    println!("{}", serde_json::to_string(&line).context("cannot encode")?);
    Ok(())
}

#[derive(Serialize)]
struct SegmentLine {
    tool: &'static str,
    width: usize,
    height: usize,
    segments: usize,
    runs: usize,
    median_ms: f64,
}

#[expect(
    clippy::print_stdout,
    reason = "the benchmark's one JSON line is its output"
)]
pub fn bench_segment(a: &BenchSegmentArgs) -> Result<()> {
    use phyllo::segment::felzenszwalb::{FhParams, segment_gray, segment_rgb};
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let img = io::read(&a.image).with_context(|| format!("cannot read {}", a.image.display()))?;
    let p = FhParams {
        sigma: a.sigma,
        k: a.k,
        min_size: a.min_size,
    };
    let run = || match &img {
        DynImage::RgbU8(c) => segment_rgb(c, &p),
        other => segment_gray(&other.to_gray_f32(), &p),
    };
    let first = run();
    let (median_ms, _) = timed_runs(a.runs, || Ok(run()))?;
    let (width, height) = img.size();
    let line = SegmentLine {
        tool: "phyllo",
        width,
        height,
        segments: first.count,
        runs: a.runs,
        median_ms,
    };
    println!("{}", serde_json::to_string(&line).context("cannot encode")?);
    Ok(())
}
