//! phyllo's main job on built-in data (`phyllo demo`): the leaf angles of two synthetic
//! canopies (phyllo-synth's `drought` preset: control and drought-stressed, with steeper
//! leaflets) measured end to end with the known rig — stereo, foliage mask, segmentation,
//! planes, filters — and compared with the scenes' true leaflet angles in a self-contained
//! HTML report.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use phyllo_analysis::angles::{AngleSummary, PatchAngle};
use phyllo_analysis::ks::ks_2samp;
use phyllo_camera::StereoRig;
use phyllo_image::{GrayF32, RgbU8};
use phyllo_synth::render::{Render, RenderSettings, View, render};
use phyllo_synth::scene::Kind;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::files::{write_rgb, write_text};
use crate::formats::patches::{self, PatchRecord};
use crate::leaf::LeafAngles;
use crate::leaf_angles::{LeafAngleConfig, North, RansacConfig, Reference, analyze_pair};
use crate::plot::histogram_pair;
use crate::preview::{Colormap, preview, with_legend};
use crate::progress::{Progress, checkpoint};
use crate::stereo::{DisparityRange, MatchConfig};
use crate::workflow::{Report, Settings, Workflow, json};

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
    let bytes = std::fs::read(path).map_err(|e| Error::io("read", path, e))?;
    Ok(format!("data:image/png;base64,{}", base64(&bytes)))
}

/// The depth extent (near, far; mm) of a rendered view: ground to the tallest leaf.
pub fn depth_extent(depth_mm: &GrayF32) -> (f64, f64) {
    let (z0, z1) = depth_mm
        .as_slice()
        .iter()
        .filter(|v| v.is_finite())
        .fold((f32::MAX, 0.0f32), |a, &v| (a.0.min(v), a.1.max(v)));
    (f64::from(z0), f64::from(z1))
}

/// The leaf-angle settings of the demo: phyllo's defaults, 2 mm RANSAC inliers, the disparity
/// range from the scene's depth extent, and the reference (world up) and north (world +y) as
/// seen from the left view.
pub fn demo_config(left_view: &View, depth_mm: &GrayF32, seed: u64) -> LeafAngleConfig {
    let camera_from_world = left_view.world_from_camera.rotation.inverse();
    let (near_mm, far_mm) = depth_extent(depth_mm);
    LeafAngleConfig {
        reference: Some(Reference::Normal((camera_from_world * Vector3::z()).into())),
        north: Some(North::Vector((camera_from_world * Vector3::y()).into())),
        matching: MatchConfig {
            disparities: DisparityRange::Depth { near_mm, far_mm },
            ..MatchConfig::default()
        },
        ransac: RansacConfig {
            inlier_mm: Some(2.0),
            seed,
            ..RansacConfig::default()
        },
        ..LeafAngleConfig::default()
    }
}

/// The demo's measurement of a rendered pair ([`demo_config`]).
pub fn measure_rendered(
    l: &Render,
    r: &Render,
    rig: &StereoRig,
    left_view: &View,
    seed: u64,
) -> Result<LeafAngles> {
    analyze_pair(
        &l.rgb,
        &r.rgb,
        rig,
        None,
        &demo_config(left_view, &l.depth_mm, seed),
    )
}

/// The demo's settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DemoConfig {
    /// Seed of the scenes, the rendering noise and RANSAC. Default 1.
    pub seed: u64,
}

impl Default for DemoConfig {
    fn default() -> Self {
        Self { seed: 1 }
    }
}

impl Settings for DemoConfig {
    const WHAT: &'static str = "demo settings file";

    fn validate(&self) -> Result<()> {
        Ok(())
    }
}

/// The demo workflow.
pub struct Demo;

/// One canopy of the demo, measured and compared with its truth.
#[derive(Clone, Debug, Serialize)]
pub struct Canopy {
    /// `control` or `drought`.
    pub name: String,
    /// Segments measured.
    pub patches: usize,
    /// Segments kept.
    pub kept: usize,
    /// Measured MTA (degrees).
    pub mta_deg: Option<f64>,
    /// True MTA of the scene's leaflets (degrees).
    pub true_mta_deg: Option<f64>,
    /// KS D of the measured against the true zenith angles.
    pub ks_vs_truth_d: f64,
    /// Its P.
    pub ks_vs_truth_p: f64,
    /// Seconds per stage: rectify, match, segment, planes.
    pub timings_s: [f64; 4],
}

/// A canopy's images and tables, for the report's files.
#[derive(Clone, Debug)]
struct CanopyFiles {
    left: RgbU8,
    right: RgbU8,
    disparity: RgbU8,
    overlay: RgbU8,
    records: Vec<PatchRecord>,
    measured_share: Vec<f64>,
    true_share: Vec<f64>,
}

/// What the demo gives.
#[derive(Clone, Debug)]
pub struct DemoRun {
    /// Per canopy.
    pub canopies: Vec<Canopy>,
    files: Vec<CanopyFiles>,
    /// KS test of the two canopies' measured zenith angles: (D, P).
    pub ks_control_vs_drought: Option<(f64, f64)>,
}

impl Workflow for Demo {
    const NAME: &'static str = "demo";
    type Input = ();
    type Config = DemoConfig;
    type Report = DemoRun;

    fn run(_: &(), config: &DemoConfig, progress: &dyn Progress) -> Result<DemoRun> {
        let shots = phyllo_synth::presets::preset("drought", config.seed)?;
        let settings = RenderSettings {
            samples_per_axis: 3,
            seed: config.seed,
            ..RenderSettings::default()
        };
        progress.stage("canopies", shots.len() as u64);
        let mut canopies = Vec::new();
        let mut files = Vec::new();
        let mut measured_sets: Vec<Vec<f64>> = Vec::new();
        for shot in &shots {
            checkpoint(progress)?;
            let rig = shot.stereo.ok_or_else(|| {
                Error::config(
                    "preset",
                    format!("the drought shot {} has no stereo rig", shot.name),
                )
            })?;
            let (lv, rv) = (&shot.views[0].1, &shot.views[1].1);
            let (l, r) = (
                render(&shot.scene, lv, &settings),
                render(&shot.scene, rv, &settings),
            );
            let result = measure_rendered(&l, &r, &rig, lv, config.seed)
                .map_err(|e| e.during(format!("leaf angles of {}", shot.name)))?;
            let kept: Vec<_> = result.rows.iter().filter(|r| r.kept).collect();
            let zen: Vec<f64> = kept.iter().map(|r| r.zenith_deg).collect();
            let measured = AngleSummary::of(
                &kept
                    .iter()
                    .map(|r| PatchAngle {
                        zenith_deg: r.zenith_deg,
                        area_mm2: r.area_mm2,
                        azimuth_deg: r.azimuth_deg,
                    })
                    .collect::<Vec<_>>(),
            );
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
            let truth = AngleSummary::of(
                &leaves
                    .iter()
                    .zip(&true_zen)
                    .map(|(o, &zenith_deg)| PatchAngle {
                        zenith_deg,
                        area_mm2: o.shape.area_mm2(),
                        azimuth_deg: None,
                    })
                    .collect::<Vec<_>>(),
            );
            let ks = ks_2samp(&zen, &true_zen).ok();
            let (disp_rgb, range) = preview(&result.disparity, Colormap::Viridis, None);
            files.push(CanopyFiles {
                left: l.rgb.clone(),
                right: r.rgb.clone(),
                disparity: with_legend(&disp_rgb, Colormap::Viridis, range.unwrap_or((0.0, 1.0))),
                overlay: crate::leaf::overlay(&result),
                records: result
                    .rows
                    .iter()
                    .map(|row| PatchRecord::from_row("left.png", "right.png", row))
                    .collect(),
                measured_share: measured.zenith_share_10deg.clone(),
                true_share: truth.zenith_share_10deg.clone(),
            });
            canopies.push(Canopy {
                name: shot.name.clone(),
                patches: result.rows.len(),
                kept: kept.len(),
                mta_deg: measured.mta_deg,
                true_mta_deg: truth.mta_deg,
                ks_vs_truth_d: ks.map_or(f64::NAN, |k| k.d),
                ks_vs_truth_p: ks.map_or(f64::NAN, |k| k.p),
                timings_s: result.timings_s,
            });
            measured_sets.push(zen);
            progress.advance(1);
        }
        let ks = match measured_sets.as_slice() {
            [a, b] => ks_2samp(a, b).ok().map(|k| (k.d, k.p)),
            _ => None,
        };
        Ok(DemoRun {
            canopies,
            files,
            ks_control_vs_drought: ks,
        })
    }
}

impl DemoRun {
    fn ks(&self) -> (f64, f64) {
        self.ks_control_vs_drought.unwrap_or((f64::NAN, f64::NAN))
    }
}

impl Report for DemoRun {
    /// The output folder: `report.html`, and per canopy its images and `patches.csv`.
    type Outputs = PathBuf;

    fn write(&self, out: &PathBuf) -> Result<Vec<PathBuf>> {
        crate::error::create_dir(out)?;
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
        let mut written = Vec::new();
        for (c, f) in self.canopies.iter().zip(&self.files) {
            let dir = out.join(&c.name);
            crate::error::create_dir(&dir)?;
            for (name, img) in [
                ("left.png", &f.left),
                ("right.png", &f.right),
                ("disparity.png", &f.disparity),
                ("overlay.png", &f.overlay),
            ] {
                write_rgb(&dir.join(name), img)?;
                written.push(dir.join(name));
            }
            patches::write(&dir.join("patches.csv"), &f.records)?;
            written.push(dir.join("patches.csv"));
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
                histogram_pair(&f.measured_share, &f.true_share),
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
        }
        let (d, p) = self.ks();
        let _ = write!(
            html,
            "<h2>Control against drought</h2><p>Two-sample Kolmogorov–Smirnov test of the measured zenith angles: \
             D = {d:.3}, P = {p:.2e} (the seed: D = 0.27, P = 0.007).</p>\
             <p>Per-patch tables: <code>control/patches.csv</code>, <code>drought/patches.csv</code>.</p></body></html>",
        );
        let report = out.join("report.html");
        write_text(&report, &html)?;
        written.push(report);
        Ok(written)
    }

    fn summary(&self, out: &PathBuf, _: &[PathBuf]) -> serde_json::Value {
        let (d, p) = self.ks();
        serde_json::json!({
            "report": out.join("report.html").display().to_string(),
            "canopies": json(&self.canopies),
            "ks_control_vs_drought_d": d,
            "ks_control_vs_drought_p": p,
        })
    }

    fn text(&self, out: &PathBuf, _: &[PathBuf]) -> String {
        let mut t = String::new();
        for c in &self.canopies {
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
        let (d, p) = self.ks();
        let _ = write!(
            t,
            "control vs drought: KS D {d:.3}, P {p:.2e}\nreport: {}",
            out.join("report.html").display()
        );
        t
    }
}

#[cfg(test)]
mod tests {
    use super::base64;

    #[test]
    fn base64_matches_rfc_4648() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
        assert_eq!(base64(b"f"), "Zg==");
    }
}
