//! `phyllo demo`: leaf angles of two synthetic canopies (phyllo-synth's `drought` preset:
//! control and drought-stressed, with steeper leaflets), measured end to end with the known
//! rig — stereo, foliage mask, segmentation, planes, filters — and compared with the scenes'
//! true leaflet angles in a self-contained HTML report.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use nalgebra::Vector3;
use phyllo::analysis::angles::{histogram, mean_tilt_deg};
use phyllo::analysis::ks::ks_2samp;
use phyllo::geometry::plane::{InlierRule, RansacParams};
use phyllo::image::RgbU8;
use phyllo::image::io::{self, DynImage};
use phyllo::leaf::{LeafAngleConfig, North, PatchFilters, Reference, analyze_pair, overlay};
use phyllo::preview::{Colormap, preview, with_legend};
use phyllo::segment::felzenszwalb::FhParams;
use phyllo::segment::foliage::FoliageParams;
use phyllo::stereo_match::matcher::MatchParams;
use phyllo::synth::render::{RenderSettings, render};
use phyllo::synth::scene::Kind;
use serde::Serialize;

use crate::cli::DemoArgs;
use crate::info::emit;

const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Base64 (RFC 4648) of bytes, for images embedded in the report.
fn base64(bytes: &[u8]) -> String {
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(B64[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

fn png_data_uri(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    Ok(format!("data:image/png;base64,{}", base64(&bytes)))
}

fn write_rgb(path: &Path, img: &RgbU8) -> Result<()> {
    io::write(path, &DynImage::RgbU8(img.clone()))
        .with_context(|| format!("cannot write {}", path.display()))
}

/// An SVG bar chart of two histograms (measured, true) over 0°–90°.
fn svg_histograms(measured: &[f64], truth: &[f64]) -> String {
    let (w, h, pad) = (360.0, 160.0, 24.0);
    let bins = measured.len().max(1) as f64;
    let top = measured.iter().chain(truth).copied().fold(0.01, f64::max);
    let bw = (w - 2.0 * pad) / bins;
    let mut s =
        format!("<svg xmlns='http://www.w3.org/2000/svg' width='{w}' height='{h}' font-size='10'>");
    for (k, (m, t)) in measured.iter().zip(truth).enumerate() {
        let x = pad + k as f64 * bw;
        let (hm, ht) = (m / top * (h - 2.0 * pad), t / top * (h - 2.0 * pad));
        let _ = write!(
            s,
            "<rect x='{:.1}' y='{:.1}' width='{:.1}' height='{hm:.1}' fill='#2a788e'/>\
             <rect x='{:.1}' y='{:.1}' width='{:.1}' height='{ht:.1}' fill='none' stroke='#fde725' stroke-width='2'/>",
            x + 1.0,
            h - pad - hm,
            bw - 2.0,
            x + 1.0,
            h - pad - ht,
            bw - 2.0
        );
        let _ = write!(
            s,
            "<text x='{:.1}' y='{:.1}'>{}</text>",
            x + 2.0,
            h - 8.0,
            k * 10
        );
    }
    s += "<text x='24' y='12'>zenith (°): filled = measured (A3D-weighted), outline = true</text></svg>";
    s
}

#[derive(Serialize)]
struct Canopy {
    name: String,
    patches: usize,
    kept: usize,
    mta_deg: Option<f64>,
    true_mta_deg: Option<f64>,
    ks_vs_truth_d: f64,
    ks_vs_truth_p: f64,
    timings_s: [f64; 4],
}

#[derive(Serialize)]
struct Demo {
    report: String,
    canopies: Vec<Canopy>,
    ks_control_vs_drought_d: f64,
    ks_control_vs_drought_p: f64,
}

/// The disparity search range of a rendered scene from its known depth extent (ground to the
/// tallest leaf), with a margin.
fn search_range(
    rig: &phyllo::camera::StereoRig,
    depth_mm: &phyllo::image::GrayF32,
) -> Result<(i32, i32)> {
    let rect = phyllo::camera::rectify::rectify(rig, phyllo::camera::rectify::Keep::ValidOnly)?;
    let fb = rect.rig.left.intrinsics.fx_px * rect.baseline_mm;
    let (z0, z1) = depth_mm
        .as_slice()
        .iter()
        .filter(|v| v.is_finite())
        .fold((f32::MAX, 0.0f32), |a, &v| (a.0.min(v), a.1.max(v)));
    Ok((
        ((fb / f64::from(z1)) * 0.85) as i32 - 8,
        ((fb / f64::from(z0)) * 1.15) as i32 + 8,
    ))
}

/// The demo's measurement of a rendered pair: the given search range ([`search_range`]), the
/// demo settings, and the reference (world up) and north (world +y) seen from the left view.
fn measure_rendered(
    l: &phyllo::synth::render::Render,
    r: &phyllo::synth::render::Render,
    rig: &phyllo::camera::StereoRig,
    left_view: &phyllo::synth::render::View,
    seed: u64,
    (min_disparity, max_disparity): (i32, i32),
) -> Result<phyllo::leaf::LeafAngles> {
    let base = demo_config(seed);
    let cfg = LeafAngleConfig {
        matching: MatchParams {
            min_disparity,
            max_disparity,
            ..base.matching
        },
        ..base
    };
    let camera_from_world = left_view.world_from_camera.rotation.inverse();
    Ok(analyze_pair(
        &l.rgb,
        &r.rgb,
        rig,
        Reference::Normal(camera_from_world * Vector3::z()),
        North::Vector(camera_from_world * Vector3::y()),
        None,
        &cfg,
    )?)
}

/// The leaf-angle settings of the demo: phyllo's defaults, 2 mm RANSAC inliers.
fn demo_config(seed: u64) -> LeafAngleConfig {
    LeafAngleConfig {
        matching: MatchParams::default(),
        foliage: FoliageParams::default(),
        segmentation: FhParams::default(),
        surface_step_px: Some(phyllo::leaf::DEFAULT_SURFACE_STEP_PX),
        ransac: RansacParams {
            rule: InlierRule::ThresholdMm(2.0),
            seed,
            ..RansacParams::default()
        },
        filters: PatchFilters::default(),
    }
}

#[derive(Serialize)]
struct LeafBenchLine {
    tool: &'static str,
    bench: &'static str,
    width: usize,
    height: usize,
    disparities: String,
    threads: usize,
    runs: usize,
    median_ms: f64,
    median_rectify_ms: f64,
    median_match_ms: f64,
    median_segment_ms: f64,
    median_planes_ms: f64,
    patches: usize,
    patches_kept: usize,
}

/// `phyllo bench leaf-angles`: the whole automatic pipeline (rectify, match, segment,
/// planes) on the `canopy` scene rendered at the seed's resolution, median per stage.
pub fn bench(a: &crate::cli::BenchLeafArgs) -> Result<()> {
    use phyllo::camera::{Camera, Distortion, Intrinsics, StereoRig};
    if a.runs == 0 {
        anyhow::bail!("--runs must be at least 1");
    }
    if a.width < 64 || a.height < 64 {
        anyhow::bail!("--width and --height must be at least 64 px");
    }
    let mut shot = phyllo::synth::presets::canopy(a.seed, 45.0, 15.0)
        .context("cannot build the canopy scene")?;
    let rig0 = shot.stereo.context("the canopy preset has no rig")?;
    // The preset's camera scaled to the asked width, cropped to the asked height.
    let k = &rig0.left.intrinsics;
    let s = a.width as f64 / f64::from(rig0.left.width_px);
    let cam = Camera::new(
        a.width as u32,
        a.height as u32,
        Intrinsics::new(
            k.fx_px * s,
            k.fy_px * s,
            (a.width as f64 - 1.0) / 2.0,
            (a.height as f64 - 1.0) / 2.0,
        ),
        Distortion::NONE,
    )?;
    for v in &mut shot.views {
        v.1.camera = cam;
    }
    let rig = StereoRig::new(cam, cam, rig0.right_from_left)?;
    let settings = RenderSettings {
        samples_per_axis: 2,
        seed: a.seed,
        ..RenderSettings::default()
    };
    let (lv, rv) = (&shot.views[0].1, &shot.views[1].1);
    let (l, r) = (
        render(&shot.scene, lv, &settings),
        render(&shot.scene, rv, &settings),
    );
    let (min_disparity, max_disparity) = search_range(&rig, &l.depth_mm)?;
    let once = || {
        measure_rendered(&l, &r, &rig, lv, a.seed, (min_disparity, max_disparity))
            .context("leaf angles of the benchmark canopy")
    };
    let first = once()?;
    let mut stages: [Vec<f64>; 4] = Default::default();
    let (median_ms, _) = crate::stereo::timed_runs(a.runs, || {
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
    let line = LeafBenchLine {
        tool: "phyllo",
        bench: "leaf-angles",
        width: a.width,
        height: a.height,
        disparities: format!("{min_disparity}:{max_disparity}"),
        threads: phyllo::stereo_match::threads(),
        runs: a.runs,
        median_ms,
        median_rectify_ms: median(&mut r0),
        median_match_ms: median(&mut m0),
        median_segment_ms: median(&mut s0),
        median_planes_ms: median(&mut p0),
        patches: first.rows.len(),
        patches_kept: first.rows.iter().filter(|r| r.kept).count(),
    };
    #[allow(clippy::print_stdout, reason = "the benchmark's one JSON line")]
    {
        println!("{}", serde_json::to_string(&line).context("cannot encode")?);
    }
    Ok(())
}

pub fn run(args: &DemoArgs, json: bool) -> Result<()> {
    let out = &args.output;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let shots = phyllo::synth::presets::preset("drought", args.seed)
        .context("cannot build the drought scenes")?;
    let settings = RenderSettings {
        samples_per_axis: 3,
        seed: args.seed,
        ..RenderSettings::default()
    };
    let mut html = String::from(
        "<!doctype html><html><head><meta charset='utf-8'><title>phyllo demo: leaf angles</title>\
         <style>body{font-family:sans-serif;max-width:1100px;margin:auto}img{max-width:32%}\
         td,th{padding:2px 8px;text-align:right}</style></head><body>\
         <h1>phyllo demo: leaf angles of two synthetic canopies</h1>\
         <p>phyllo-synth's <code>drought</code> preset renders a control canopy (leaflet zenith ~ N(65.5°, 10°)) \
         and a drought-stressed one (~ N(75°, 7°)), the seed's medians (§5.1). phyllo measures them with the known \
         rig: C2 stereo (17×7, parabola, left-right check), HSV foliage mask, Felzenszwalb segments \
         (σ 0.5, k 100, min 100) split where the disparity steps by more than 1 px, RANSAC + PCA planes, the seed's patch filters.</p>",
    );
    let mut canopies = Vec::new();
    let mut measured_sets: Vec<Vec<f64>> = Vec::new();
    for shot in &shots {
        let dir = out.join(&shot.name);
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let rig = shot.stereo.context("the preset has no rig")?;
        let (lv, rv) = (&shot.views[0].1, &shot.views[1].1);
        let (l, r) = (
            render(&shot.scene, lv, &settings),
            render(&shot.scene, rv, &settings),
        );
        write_rgb(&dir.join("left.png"), &l.rgb)?;
        write_rgb(&dir.join("right.png"), &r.rgb)?;
        let result = measure_rendered(
            &l,
            &r,
            &rig,
            lv,
            args.seed,
            search_range(&rig, &l.depth_mm)?,
        )
        .with_context(|| format!("leaf angles of {}", shot.name))?;
        let kept: Vec<_> = result.rows.iter().filter(|r| r.kept).collect();
        let zen: Vec<f64> = kept.iter().map(|r| r.zenith_deg).collect();
        let area: Vec<f64> = kept.iter().map(|r| r.area_mm2).collect();
        let leaves: Vec<_> = shot
            .scene
            .objects
            .iter()
            .filter(|o| o.kind == Kind::Leaf)
            .collect();
        let true_zen: Vec<f64> = leaves
            .iter()
            .map(|o| {
                let n = o.world_from_object.rotation * Vector3::z();
                (n.z.abs() / n.norm()).min(1.0).acos().to_degrees()
            })
            .collect();
        let true_area: Vec<f64> = leaves.iter().map(|o| o.shape.area_mm2()).collect();
        let ks = ks_2samp(&zen, &true_zen).ok();
        let (hm, ht) = (
            histogram(&zen, &area, 0.0, 90.0, 10.0),
            histogram(&true_zen, &true_area, 0.0, 90.0, 10.0),
        );
        let (disp_rgb, range) = preview(&result.disparity, Colormap::Viridis, None);
        write_rgb(
            &dir.join("disparity.png"),
            &with_legend(&disp_rgb, Colormap::Viridis, range.unwrap_or((0.0, 1.0))),
        )?;
        write_rgb(&dir.join("overlay.png"), &overlay(&result))?;
        let mut csv = String::from(
            "id,pixels,pixels_with_points,area_mm2,zenith_deg,azimuth_deg,variance_mm2,inlier_share,kept,rejected_by\n",
        );
        for r in &result.rows {
            let _ = writeln!(
                csv,
                "{},{},{},{:.1},{:.2},{},{:.3},{:.3},{},{}",
                r.id,
                r.pixels,
                r.pixels_with_points,
                r.area_mm2,
                r.zenith_deg,
                r.azimuth_deg.map_or(String::new(), |a| format!("{a:.2}")),
                r.variance_mm2,
                r.inlier_share,
                r.kept,
                r.rejected_by.unwrap_or("")
            );
        }
        std::fs::write(dir.join("patches.csv"), csv).context("cannot write patches.csv")?;
        let c = Canopy {
            name: shot.name.clone(),
            patches: result.rows.len(),
            kept: kept.len(),
            mta_deg: mean_tilt_deg(&zen, &area),
            true_mta_deg: mean_tilt_deg(&true_zen, &true_area),
            ks_vs_truth_d: ks.map_or(f64::NAN, |k| k.d),
            ks_vs_truth_p: ks.map_or(f64::NAN, |k| k.p),
            timings_s: result.timings_s,
        };
        let _ = write!(
            html,
            "<h2>{}</h2><p><img src='{}' alt='left'> <img src='{}' alt='disparity'> <img src='{}' alt='patches'></p>\
             <p>left image · disparity (px) · kept patches coloured by zenith (0°–90°)</p>{}\
             <table><tr><th>segments</th><th>kept</th><th>MTA measured</th><th>MTA true</th><th>KS D vs true</th>\
             <th>P</th><th>s: rectify, match, segment, planes</th></tr><tr><td>{}</td><td>{}</td><td>{:.1}°</td>\
             <td>{:.1}°</td><td>{:.3}</td><td>{:.3}</td><td>{:.2}, {:.2}, {:.2}, {:.2}</td></tr></table>",
            c.name,
            png_data_uri(&dir.join("left.png"))?,
            png_data_uri(&dir.join("disparity.png"))?,
            png_data_uri(&dir.join("overlay.png"))?,
            svg_histograms(&hm.share, &ht.share),
            c.patches,
            c.kept,
            c.mta_deg.unwrap_or(f64::NAN),
            c.true_mta_deg.unwrap_or(f64::NAN),
            c.ks_vs_truth_d,
            c.ks_vs_truth_p,
            c.timings_s[0],
            c.timings_s[1],
            c.timings_s[2],
            c.timings_s[3]
        );
        canopies.push(c);
        measured_sets.push(zen);
    }
    let ks = match measured_sets.as_slice() {
        [a, b] => ks_2samp(a, b).ok(),
        _ => None,
    };
    let _ = write!(
        html,
        "<h2>Control against drought</h2><p>Two-sample Kolmogorov–Smirnov test of the measured zenith angles: \
         D = {:.3}, P = {:.2e} (the seed: D = 0.27, P = 0.007).</p>\
         <p>Per-patch tables: <code>control/patches.csv</code>, <code>drought/patches.csv</code>.</p></body></html>",
        ks.map_or(f64::NAN, |k| k.d),
        ks.map_or(f64::NAN, |k| k.p)
    );
    let report: PathBuf = out.join("report.html");
    std::fs::write(&report, html).with_context(|| format!("cannot write {}", report.display()))?;
    let summary = Demo {
        report: report.display().to_string(),
        canopies,
        ks_control_vs_drought_d: ks.map_or(f64::NAN, |k| k.d),
        ks_control_vs_drought_p: ks.map_or(f64::NAN, |k| k.p),
    };
    emit(&summary, json, || {
        let mut t = String::new();
        for c in &summary.canopies {
            let _ = writeln!(
                t,
                "{}: {} of {} segments kept, MTA {:.1}° (true {:.1}°)",
                c.name,
                c.kept,
                c.patches,
                c.mta_deg.unwrap_or(f64::NAN),
                c.true_mta_deg.unwrap_or(f64::NAN)
            );
        }
        let _ = write!(
            t,
            "control vs drought: KS D {:.3}, P {:.2e}\nreport: {}",
            summary.ks_control_vs_drought_d, summary.ks_control_vs_drought_p, summary.report
        );
        t
    })
}

#[cfg(test)]
mod tests {
    use super::base64;

    #[test]
    fn base64_matches_rfc_4648() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
    }
}
