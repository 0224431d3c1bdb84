//! `phyllo rectify` and `phyllo stage-angle`.

use anyhow::{Context, Result, bail};
use phyllo::calibration::read_gray_u8;
use phyllo::camera::board::{self, Board, DetectOptions};
use phyllo::camera::rectify::{self, Keep};
use phyllo::camera::rigfile::{self, Rig};
use phyllo::image::io::{self, DynImage};
use phyllo::image::resample::rotate_about_centre;
use phyllo::image::{Image, Rect};
use serde::Serialize;

use crate::cli::{KeepArg, RectifyArgs, StageAngleArgs};
use crate::info::emit;

#[derive(Serialize)]
struct RectifyReport {
    left: String,
    right: String,
    left_sha256: String,
    right_sha256: String,
    rig: String,
    keep: &'static str,
    focal_px: f64,
    cx_px: f64,
    cy_px: f64,
    baseline_mm: f64,
    doffs_px: f64,
    scanline_angle_deg: f64,
    /// x, y, width, height (px).
    valid_left: [usize; 4],
    /// x, y, width, height (px).
    valid_right: [usize; 4],
    output: String,
}

fn rect4(r: Rect) -> [usize; 4] {
    [r.x, r.y, r.width, r.height]
}

fn rectify_image<T: phyllo::image::resample::Interpolate>(
    r: &rectify::Rectification,
    left: &Image<T>,
    right: &Image<T>,
    angle_deg: f64,
    fill: T,
) -> Result<(Image<T>, Image<T>)> {
    let (a, b) = r.apply(left, right, fill).context("rectification failed")?;
    if angle_deg == 0.0 {
        return Ok((a, b));
    }
    Ok((
        rotate_about_centre(&a, angle_deg, fill),
        rotate_about_centre(&b, angle_deg, fill),
    ))
}

pub fn run(args: &RectifyArgs, json: bool) -> Result<()> {
    let read =
        |p: &std::path::Path| io::read(p).with_context(|| format!("cannot read {}", p.display()));
    let (left, right) = (read(&args.left)?, read(&args.right)?);
    if left.size() != right.size() {
        bail!(
            "{} is {}×{} px but {} is {}×{} px: a stereo pair must have one size",
            args.left.display(),
            left.size().0,
            left.size().1,
            args.right.display(),
            right.size().0,
            right.size().1
        );
    }
    let size = (left.size().0 as u32, left.size().1 as u32);
    let rig = match (
        rigfile::read(&args.rig, Some(size)).context("cannot read the rig")?,
        args.stage_baseline_mm,
    ) {
        (Rig::Stereo(s), None) => s,
        (Rig::Stereo(_), Some(_)) => bail!(
            "--stage-baseline-mm is for a single-camera rig file; {} holds two cameras",
            args.rig.display()
        ),
        (Rig::Mono(c), Some(b)) => rectify::stage_rig(c, b).context("--stage-baseline-mm")?,
        (Rig::Mono(_), None) => bail!(
            "{} holds one camera: give --stage-baseline-mm for a stage set-up",
            args.rig.display()
        ),
    };
    if (rig.left.width_px, rig.left.height_px) != size {
        bail!(
            "the rig's cameras are {}×{} px but the images {}×{} px",
            rig.left.width_px,
            rig.left.height_px,
            size.0,
            size.1
        );
    }
    let keep = match args.keep {
        KeepArg::All => Keep::AllPixels,
        KeepArg::Valid => Keep::ValidOnly,
    };
    let r = rectify::rectify(&rig, keep).context("rectification failed")?;
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;
    let angle = args.scanline_angle_deg;
    let (a, b) = match (&left, &right) {
        (DynImage::RgbU8(l), DynImage::RgbU8(rr)) => {
            let (a, b) = rectify_image(&r, l, rr, angle, [0, 0, 0])?;
            (DynImage::RgbU8(a), DynImage::RgbU8(b))
        }
        _ => {
            let (l, rr) = (read_gray_u8(&args.left)?, read_gray_u8(&args.right)?);
            let (a, b) = rectify_image(&r, &l, &rr, angle, 0)?;
            (DynImage::GrayU8(a), DynImage::GrayU8(b))
        }
    };
    for (name, img) in [("left.png", &a), ("right.png", &b)] {
        let p = args.output.join(name);
        io::write(&p, img).with_context(|| format!("cannot write {}", p.display()))?;
    }
    let rig_path = args.output.join("rig.toml");
    rigfile::write(&rig_path, &Rig::Stereo(r.rig)).context("cannot write the rectified rig")?;
    let sha = |p: &std::path::Path| {
        phyllo::inspect::file_sha256(p).with_context(|| format!("cannot hash {}", p.display()))
    };
    let i = r.rig.left.intrinsics;
    let report = RectifyReport {
        left: args.left.display().to_string(),
        right: args.right.display().to_string(),
        left_sha256: sha(&args.left)?,
        right_sha256: sha(&args.right)?,
        rig: args.rig.display().to_string(),
        keep: match keep {
            Keep::AllPixels => "all",
            Keep::ValidOnly => "valid",
        },
        focal_px: i.fx_px,
        cx_px: i.cx_px,
        cy_px: i.cy_px,
        baseline_mm: r.baseline_mm,
        doffs_px: r.doffs_px,
        scanline_angle_deg: angle,
        valid_left: rect4(r.valid_left),
        valid_right: rect4(r.valid_right),
        output: args.output.display().to_string(),
    };
    let text = serde_json::to_string_pretty(&report).context("cannot encode the report")?;
    let report_path = args.output.join("rectify.json");
    std::fs::write(&report_path, &text)
        .with_context(|| format!("cannot write {}", report_path.display()))?;
    emit(&report, json, || {
        format!(
            "rectified: f {:.3} px, cx {:.3}, cy {:.3}, baseline {:.4} mm, doffs {:.3} px; valid left {}×{} at ({}, {}); wrote {}",
            report.focal_px,
            report.cx_px,
            report.cy_px,
            report.baseline_mm,
            report.doffs_px,
            report.valid_left[2],
            report.valid_left[3],
            report.valid_left[0],
            report.valid_left[1],
            args.output.display()
        )
    })
}

#[derive(Serialize)]
struct StageAngle {
    first: String,
    second: String,
    scanline_angle_deg: f64,
    mean_shift_px: f64,
}

pub fn stage_angle(args: &StageAngleArgs, json: bool) -> Result<()> {
    let board = Board::parse(&args.board, 1.0).context("--board")?;
    let mut corners = Vec::new();
    for p in [&args.first, &args.second] {
        let img = read_gray_u8(p)?;
        let c = board::detect(&img, &board, &DetectOptions::default())
            .map_err(|e| anyhow::anyhow!("{}: board not found: {e}", p.display()))?;
        corners.push(c.image_px);
    }
    // The two detections may number a symmetric board differently: take the relabelling
    // with the smallest motion spread.
    let mut best: Option<(f64, Vec<[f64; 2]>)> = None;
    for s in board.symmetries() {
        let second: Vec<[f64; 2]> = s.iter().map(|&i| corners[1][i]).collect();
        let d: Vec<(f64, f64)> = corners[0]
            .iter()
            .zip(&second)
            .map(|(a, b)| (b[0] - a[0], b[1] - a[1]))
            .collect();
        let n = d.len() as f64;
        let (mx, my) = (
            d.iter().map(|v| v.0).sum::<f64>() / n,
            d.iter().map(|v| v.1).sum::<f64>() / n,
        );
        let spread = d
            .iter()
            .map(|v| (v.0 - mx).powi(2) + (v.1 - my).powi(2))
            .sum::<f64>();
        if best.as_ref().is_none_or(|b| spread < b.0) {
            best = Some((spread, second));
        }
    }
    let second = best.map(|b| b.1).unwrap_or_default();
    let angle = rectify::scanline_angle_deg(&corners[0], &second).context("stage angle")?;
    let n = second.len() as f64;
    let shift = corners[0]
        .iter()
        .zip(&second)
        .map(|(a, b)| (b[0] - a[0]).hypot(b[1] - a[1]))
        .sum::<f64>()
        / n;
    let out = StageAngle {
        first: args.first.display().to_string(),
        second: args.second.display().to_string(),
        scanline_angle_deg: angle,
        mean_shift_px: shift,
    };
    emit(&out, json, || {
        format!(
            "stage motion is {angle:.4}° from the scan lines (mean shift {shift:.1} px); rectify with --scanline-angle-deg {angle:.4}"
        )
    })
}
