//! Rectifying a stereo pair with a rig file (`phyllo rectify`), including the single camera on
//! a translation stage of Biskup (2009, §5.4), and measuring the stage's angle to the scan
//! lines from a chessboard at two stage positions (`phyllo stage-angle`).

use std::path::{Path, PathBuf};

use phyllo_camera::board::{self, Board, DetectOptions};
use phyllo_camera::rectify::{self, Keep, Rectification};
use phyllo_camera::rigfile::{self, Rig};
use phyllo_image::io::DynImage;
use phyllo_image::resample::rotate_about_centre;
use phyllo_image::{Image, Rect};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::files::{file_hash, read_gray_u8, read_image, same_size, write_image, write_json};
use crate::progress::{Progress, checkpoint};
use crate::workflow::{Report, Settings, Workflow, json};

/// Which pixels a rectification keeps, in settings files.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum KeepPixels {
    /// Every source pixel stays in view (black borders); OpenCV's alpha = 1.
    All,
    /// Only valid pixels (some source pixels are cut); OpenCV's alpha = 0.
    #[default]
    Valid,
}

impl KeepPixels {
    fn keep(self) -> Keep {
        match self {
            Self::All => Keep::AllPixels,
            Self::Valid => Keep::ValidOnly,
        }
    }
}

/// The settings of a rectification.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RectifyConfig {
    /// Which pixels to keep. Default valid.
    pub keep: KeepPixels,
    /// Single camera on a translation stage: the stage step (mm) between the two images
    /// (R = I, t = (b, 0, 0)); for a rig file of one camera.
    pub stage_baseline_mm: Option<f64>,
    /// Rotate both rectified images by this angle (degrees, counter-clockwise positive) so
    /// that the stage motion runs along the scan lines; see [`stage_angle`]. Default 0.
    pub scanline_angle_deg: f64,
}

impl Settings for RectifyConfig {
    const WHAT: &'static str = "rectification settings file";

    fn validate(&self) -> Result<()> {
        if !self.scanline_angle_deg.is_finite() {
            return Err(Error::config("scanline_angle_deg", "must be finite"));
        }
        if let Some(b) = self.stage_baseline_mm
            && !(b.is_finite() && b != 0.0)
        {
            return Err(Error::config(
                "stage_baseline_mm",
                format!("{b}: must be a finite, non-zero step"),
            ));
        }
        Ok(())
    }
}

/// The rectification workflow.
pub struct Rectify;

/// The pair and its rig file.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct RectifyInput {
    /// Rig file: phyllo TOML, OpenCV YAML/XML, or Middlebury calib.txt.
    pub rig: PathBuf,
    /// The left image.
    pub left: PathBuf,
    /// The right image.
    pub right: PathBuf,
}

/// The record of a rectification (`rectify.json`).
#[derive(Clone, Debug, Serialize)]
pub struct RectifyRecord {
    /// Left image.
    pub left: String,
    /// Right image.
    pub right: String,
    /// Its SHA-256.
    pub left_sha256: String,
    /// Its SHA-256.
    pub right_sha256: String,
    /// The rig file.
    pub rig: String,
    /// "all" or "valid".
    pub keep: &'static str,
    /// Rectified focal length (px).
    pub focal_px: f64,
    /// Rectified principal point (px).
    pub cx_px: f64,
    /// Rectified principal point (px).
    pub cy_px: f64,
    /// Baseline (mm).
    pub baseline_mm: f64,
    /// `cx_right − cx_left` (px).
    pub doffs_px: f64,
    /// Applied rotation (degrees).
    pub scanline_angle_deg: f64,
    /// Valid region of the left image: x, y, width, height (px).
    pub valid_left: [usize; 4],
    /// Valid region of the right image: x, y, width, height (px).
    pub valid_right: [usize; 4],
}

/// What a rectification gives.
#[derive(Clone, Debug)]
pub struct RectifyRun {
    /// The rectified left image (RGB if both inputs were, else 8-bit gray).
    pub left: DynImage,
    /// The rectified right image.
    pub right: DynImage,
    /// The rectification (the rectified rig in `rig`).
    pub rectification: Rectification,
    /// The record.
    pub record: RectifyRecord,
}

fn rect4(r: Rect) -> [usize; 4] {
    [r.x, r.y, r.width, r.height]
}

fn rectify_image<T: phyllo_image::resample::Interpolate>(
    r: &Rectification,
    left: &Image<T>,
    right: &Image<T>,
    angle_deg: f64,
    fill: T,
) -> Result<(Image<T>, Image<T>)> {
    let (a, b) = r.apply(left, right, fill)?;
    if angle_deg == 0.0 {
        return Ok((a, b));
    }
    Ok((
        rotate_about_centre(&a, angle_deg, fill),
        rotate_about_centre(&b, angle_deg, fill),
    ))
}

impl Workflow for Rectify {
    const NAME: &'static str = "rectify";
    type Input = RectifyInput;
    type Config = RectifyConfig;
    type Report = RectifyRun;

    fn run(
        input: &RectifyInput,
        config: &RectifyConfig,
        progress: &dyn Progress,
    ) -> Result<RectifyRun> {
        config.validate()?;
        progress.stage("rectify", 1);
        let (left, right) = (read_image(&input.left)?, read_image(&input.right)?);
        same_size(
            &input.left,
            left.size(),
            &input.right,
            right.size(),
            "a stereo pair must have one size",
        )?;
        let size = (left.size().0 as u32, left.size().1 as u32);
        let rig = match (
            rigfile::read(&input.rig, Some(size))?,
            config.stage_baseline_mm,
        ) {
            (Rig::Stereo(s), None) => s,
            (Rig::Stereo(_), Some(_)) => {
                return Err(Error::config(
                    "stage_baseline_mm",
                    format!(
                        "a stage baseline is for a rig file of one camera; {} holds two",
                        input.rig.display()
                    ),
                ));
            }
            (Rig::Mono(c), Some(b)) => rectify::stage_rig(c, b)?,
            (Rig::Mono(_), None) => {
                return Err(Error::config(
                    "stage_baseline_mm",
                    format!(
                        "{} holds one camera: give the stage baseline of a stage set-up",
                        input.rig.display()
                    ),
                ));
            }
        };
        same_size(
            &input.rig,
            (rig.left.width_px as usize, rig.left.height_px as usize),
            &input.left,
            left.size(),
            "the rig's cameras and the images must have one size",
        )?;
        checkpoint(progress)?;
        let keep = config.keep.keep();
        let r = rectify::rectify(&rig, keep)?;
        let angle = config.scanline_angle_deg;
        let (a, b) = match (&left, &right) {
            (DynImage::RgbU8(l), DynImage::RgbU8(rr)) => {
                let (a, b) = rectify_image(&r, l, rr, angle, [0, 0, 0])?;
                (DynImage::RgbU8(a), DynImage::RgbU8(b))
            }
            _ => {
                let (l, rr) = (read_gray_u8(&input.left)?, read_gray_u8(&input.right)?);
                let (a, b) = rectify_image(&r, &l, &rr, angle, 0)?;
                (DynImage::GrayU8(a), DynImage::GrayU8(b))
            }
        };
        let i = r.rig.left.intrinsics;
        let record = RectifyRecord {
            left: input.left.display().to_string(),
            right: input.right.display().to_string(),
            left_sha256: file_hash(&input.left)?,
            right_sha256: file_hash(&input.right)?,
            rig: input.rig.display().to_string(),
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
        };
        progress.advance(1);
        Ok(RectifyRun {
            left: a,
            right: b,
            rectification: r,
            record,
        })
    }
}

/// `rectify.json`: the record and the output folder, in this order.
#[derive(Serialize)]
struct RecordFile<'a> {
    #[serde(flatten)]
    record: &'a RectifyRecord,
    output: String,
}

impl RectifyRun {
    fn record_file(&self, dir: &Path) -> RecordFile<'_> {
        RecordFile {
            record: &self.record,
            output: dir.display().to_string(),
        }
    }
}

impl Report for RectifyRun {
    /// The output folder: `left.png`, `right.png`, `rig.toml` (the rectified rig),
    /// `rectify.json`.
    type Outputs = PathBuf;

    fn write(&self, dir: &PathBuf) -> Result<Vec<PathBuf>> {
        crate::error::create_dir(dir)?;
        let mut written = Vec::new();
        for (name, img) in [("left.png", &self.left), ("right.png", &self.right)] {
            let p = dir.join(name);
            write_image(&p, img)?;
            written.push(p);
        }
        let rig_path = dir.join("rig.toml");
        rigfile::write(&rig_path, &Rig::Stereo(self.rectification.rig))?;
        written.push(rig_path);
        let p = dir.join("rectify.json");
        write_json(&p, &self.record_file(dir))?;
        written.push(p);
        Ok(written)
    }

    fn summary(&self, dir: &PathBuf, _: &[PathBuf]) -> serde_json::Value {
        json(&self.record_file(dir))
    }

    fn text(&self, dir: &PathBuf, _: &[PathBuf]) -> String {
        let r = &self.record;
        format!(
            "rectified: f {:.3} px, cx {:.3}, cy {:.3}, baseline {:.4} mm, doffs {:.3} px; valid left {}×{} at ({}, {}); wrote {}",
            r.focal_px,
            r.cx_px,
            r.cy_px,
            r.baseline_mm,
            r.doffs_px,
            r.valid_left[2],
            r.valid_left[3],
            r.valid_left[0],
            r.valid_left[1],
            dir.display()
        )
    }
}

/// The stage's angle to the scan lines.
#[derive(Clone, Debug, Serialize)]
pub struct StageAngle {
    /// The board at the first stage position.
    pub first: String,
    /// At the second.
    pub second: String,
    /// The angle between the stage motion and the scan lines (degrees): rectify with it.
    pub scanline_angle_deg: f64,
    /// The mean corner shift between the positions (px).
    pub mean_shift_px: f64,
}

/// The angle between the scan lines and the stage motion from a chessboard (`board`, COLSxROWS
/// inner corners) imaged at two stage positions (Biskup 2009's single-camera stage set-up).
pub fn stage_angle(board: &str, first: &Path, second: &Path) -> Result<StageAngle> {
    let board = Board::parse(board, 1.0).map_err(|e| Error::from(e).during("the board"))?;
    let mut corners = Vec::new();
    for p in [first, second] {
        let img = read_gray_u8(p)?;
        let c = board::detect(&img, &board, &DetectOptions::default())
            .map_err(|e| Error::config(p.display().to_string(), format!("board not found: {e}")))?;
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
    let moved = best.map(|b| b.1).unwrap_or_default();
    let angle = rectify::scanline_angle_deg(&corners[0], &moved)?;
    let n = moved.len() as f64;
    let shift = corners[0]
        .iter()
        .zip(&moved)
        .map(|(a, b)| (b[0] - a[0]).hypot(b[1] - a[1]))
        .sum::<f64>()
        / n;
    Ok(StageAngle {
        first: first.display().to_string(),
        second: second.display().to_string(),
        scanline_angle_deg: angle,
        mean_shift_px: shift,
    })
}
