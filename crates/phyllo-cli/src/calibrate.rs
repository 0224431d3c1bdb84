//! `phyllo calibrate`: chessboard images → rig file and report.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use phyllo::calibration::{self, CalibrationInput, CalibrationReport, CameraReport, ImageRecord};
use phyllo::camera::board::{Board, DetectOptions};
use phyllo::camera::calibrate::{CalibrateOptions, board_pose, project_board};
use phyllo::camera::rigfile::{self, Rig};

use crate::cli::CalibrateArgs;
use crate::info::emit;

/// Expands a glob pattern into sorted paths; an error names the pattern if nothing matches.
pub fn expand(pattern: &str, what: &str) -> Result<Vec<PathBuf>> {
    let mut paths: Vec<PathBuf> = glob::glob(pattern)
        .with_context(|| format!("{what}: '{pattern}' is not a valid glob pattern"))?
        .filter_map(std::result::Result::ok)
        .filter(|p| p.is_file())
        .collect();
    paths.sort();
    if paths.is_empty() {
        bail!("{what}: no files match '{pattern}'");
    }
    Ok(paths)
}

fn camera_text(out: &mut String, name: &str, c: &CameraReport, images: &[ImageRecord]) {
    let (i, d, sd) = (&c.camera.intrinsics, &c.camera.distortion, &c.sd);
    let _ = writeln!(
        out,
        "{name}: {} of {} views, RMS {:.3} px ({} iterations)",
        c.views,
        images.len(),
        c.rms_px,
        c.iterations
    );
    let _ = writeln!(
        out,
        "  fx {:.3} ± {:.3}  fy {:.3} ± {:.3}  cx {:.3} ± {:.3}  cy {:.3} ± {:.3} px",
        i.fx_px, sd.fx_px, i.fy_px, sd.fy_px, i.cx_px, sd.cx_px, i.cy_px, sd.cy_px
    );
    let _ = writeln!(
        out,
        "  k1 {:.5} ± {:.5}  k2 {:.5} ± {:.5}  p1 {:.6} ± {:.6}  p2 {:.6} ± {:.6}  k3 {:.5} ± {:.5}",
        d.k1, sd.k1, d.k2, sd.k2, d.p1, sd.p1, d.p2, sd.p2, d.k3, sd.k3
    );
    for im in images {
        match (&im.not_found, im.rms_px) {
            (Some(why), _) => {
                let _ = writeln!(out, "  {}  not found: {why}", im.path);
            }
            (None, Some(rms)) => {
                let flag = if im.outlier { "  OUTLIER" } else { "" };
                let _ = writeln!(out, "  {}  RMS {rms:.3} px{flag}", im.path);
            }
            (None, None) => {}
        }
    }
}

fn report_text(r: &CalibrationReport, output: &std::path::Path) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "board {}x{} inner corners, {} mm squares; images {}×{} px; detection {:.2} s, calibration {:.2} s",
        r.board_cols,
        r.board_rows,
        r.square_mm,
        r.image_size_px.0,
        r.image_size_px.1,
        r.detect_s,
        r.calibrate_s
    );
    camera_text(
        &mut out,
        if r.right.is_some() {
            "left camera"
        } else {
            "camera"
        },
        &r.left,
        &r.left_images,
    );
    if let Some(rc) = &r.right {
        camera_text(&mut out, "right camera", rc, &r.right_images);
    }
    if let Some(s) = &r.stereo {
        let _ = writeln!(
            out,
            "stereo: {} pairs, RMS {:.3} px, epipolar RMS {:.3} px",
            s.pairs, s.rms_px, s.epipolar_rms_px
        );
        let (t, st) = (s.translation_mm, s.sd_translation_mm);
        let _ = writeln!(
            out,
            "  T = ({:.4} ± {:.4}, {:.4} ± {:.4}, {:.4} ± {:.4}) mm, baseline {:.4} mm",
            t[0], st[0], t[1], st[1], t[2], st[2], s.baseline_mm
        );
        let (a, sa) = (s.rotation_deg, s.sd_rotation_deg);
        let _ = writeln!(
            out,
            "  R = rotation vector ({:.4} ± {:.4}, {:.4} ± {:.4}, {:.4} ± {:.4})°, convergence {:.3}°",
            a[0], sa[0], a[1], sa[1], a[2], sa[2], s.convergence_deg
        );
    }
    for w in &r.warnings {
        let _ = writeln!(out, "warning: {w}");
    }
    let _ = write!(out, "wrote {}", output.display());
    out
}

pub fn run(args: &CalibrateArgs, json: bool) -> Result<()> {
    let board = Board::parse(&args.board, args.square_mm).context("--board/--square-mm")?;
    if !(args.timeout_s.is_finite() && args.timeout_s > 0.0) {
        bail!("--timeout-s must be a positive number of seconds");
    }
    let input = CalibrationInput {
        board,
        left: expand(&args.left, "--left")?,
        right: args
            .right
            .as_deref()
            .map(|p| expand(p, "--right"))
            .transpose()?,
        detect: DetectOptions {
            timeout: Duration::from_secs_f64(args.timeout_s),
            refine_radius_px: (args.refine_radius_px > 0).then_some(args.refine_radius_px),
        },
        calibrate: CalibrateOptions {
            fix_k3: args.fix_k3,
            fix_tangential: args.fix_tangential,
            refine_intrinsics: args.refine_intrinsics,
            ..CalibrateOptions::default()
        },
    };
    // Fail on an unwritable rig format before spending time on detection.
    match args
        .output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("toml" | "yml" | "yaml" | "xml") => {}
        _ => bail!(
            "{}: the rig file must end in .toml, .yml, .yaml or .xml",
            args.output.display()
        ),
    }
    let (rig, report, detections) =
        calibration::calibrate_images(&input).context("calibration failed")?;
    crate::stereo::ensure_parent(&args.output)?;
    rigfile::write(&args.output, &rig).context("cannot write the rig file")?;
    if let Some(dir) = &args.draw {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let (left_cam, right_cam) = match &rig {
            Rig::Mono(c) => (*c, None),
            Rig::Stereo(s) => (s.left, Some(s.right)),
        };
        let sets = [
            (&input.left, &detections.left, Some(left_cam)),
            (
                input.right.as_ref().unwrap_or(&input.left),
                &detections.right,
                right_cam,
            ),
        ];
        for (paths, found, cam) in sets {
            let Some(cam) = cam else { continue };
            for (path, corners) in paths.iter().zip(found) {
                let Some(corners) = corners else { continue };
                let img = calibration::read_gray_u8(path)?;
                let reproj: Vec<(f64, f64)> = board_pose(&cam, &board, corners)
                    .map(|pose| {
                        project_board(&cam, &board, &pose)
                            .into_iter()
                            .flatten()
                            .collect()
                    })
                    .unwrap_or_default();
                let drawn = calibration::draw_corners(&img, &corners.image_px, &reproj);
                let name = path
                    .file_stem()
                    .map_or_else(|| "view".into(), |s| s.to_string_lossy().into_owned());
                let out = dir.join(format!("{name}_corners.png"));
                phyllo::image::io::write(&out, &phyllo::image::io::DynImage::RgbU8(drawn))
                    .with_context(|| format!("cannot write {}", out.display()))?;
            }
        }
    }
    emit(&report, json, || report_text(&report, &args.output))
}
