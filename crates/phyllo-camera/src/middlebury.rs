//! Middlebury stereo `calib.txt` (2014 format): `cam0=[f 0 cx0; 0 f cy; 0 0 1]`, `cam1=[…]`,
//! `doffs` (px, = cx1 − cx0), `baseline` (mm), `width`, `height`, `ndisp`, …
//!
//! The pair is rectified: the right camera sits `baseline` mm along the left camera's +x, and
//! depth follows from a disparity d as Z = f·b/(d + doffs).

use std::path::Path;

use nalgebra::Isometry3;

use crate::error::{CameraError, Result};
use crate::model::{Camera, Distortion, Intrinsics};
use crate::stereo::StereoRig;

/// The contents of a Middlebury `calib.txt`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MiddleburyCalib {
    /// The rectified rig (no distortion; R = I, T = (−baseline, 0, 0)).
    pub rig: StereoRig,
    /// x-difference of the principal points, cx1 − cx0 (px).
    pub doffs_px: f64,
    /// Upper bound of the disparities (px), if given.
    pub ndisp: Option<u32>,
}

impl MiddleburyCalib {
    /// Depth (mm) of a disparity `d_px`: f·b / (d + doffs).
    pub fn depth_mm(&self, d_px: f64) -> f64 {
        self.rig.left.intrinsics.fx_px * self.rig.baseline_mm() / (d_px + self.doffs_px)
    }
}

fn err(path: &Path, reason: impl Into<String>) -> CameraError {
    CameraError::RigFile {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

fn camera_matrix(path: &Path, key: &str, v: &str) -> Result<[f64; 9]> {
    let inner = v.trim().trim_start_matches('[').trim_end_matches(']');
    let values: Vec<f64> = inner
        .split(|c: char| c == ';' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse::<f64>()
                .map_err(|_| err(path, format!("{key}: {t:?} is not a number")))
        })
        .collect::<Result<_>>()?;
    values
        .try_into()
        .map_err(|v: Vec<f64>| err(path, format!("{key}: expected 9 values, found {}", v.len())))
}

/// Reads a Middlebury `calib.txt`.
pub fn read(path: &Path) -> Result<MiddleburyCalib> {
    parse(
        &crate::read_text_limited(path, crate::rigfile::MAX_RIG_FILE_BYTES)?,
        path,
    )
}

/// [`read`] on text already read; `path` names it in errors.
pub fn parse(text: &str, path: &Path) -> Result<MiddleburyCalib> {
    let mut get = std::collections::BTreeMap::new();
    for line in text.lines() {
        if let Some((k, v)) = line.split_once('=') {
            get.insert(k.trim().to_string(), v.trim().to_string());
        }
    }
    let need = |k: &str| {
        get.get(k)
            .ok_or_else(|| err(path, format!("missing key {k}")))
    };
    let scalar = |k: &str| -> Result<f64> {
        let v = need(k)?;
        let x: f64 = v
            .parse()
            .map_err(|_| err(path, format!("{k}: {v:?} is not a number")))?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(err(path, format!("{k} = {x}: must be finite")))
        }
    };
    let m0 = camera_matrix(path, "cam0", need("cam0")?)?;
    let m1 = camera_matrix(path, "cam1", need("cam1")?)?;
    let (w, h) = (scalar("width")?, scalar("height")?);
    if !(w >= 1.0 && h >= 1.0 && w <= f64::from(u32::MAX) && h <= f64::from(u32::MAX)) {
        return Err(err(path, format!("image size {w}x{h} is not valid")));
    }
    let cam = |m: [f64; 9], key: &str| {
        Camera::new(
            w as u32,
            h as u32,
            Intrinsics {
                fx_px: m[0],
                fy_px: m[4],
                cx_px: m[2],
                cy_px: m[5],
                skew_px: m[1],
            },
            Distortion::NONE,
        )
        .map_err(|e| err(path, format!("{key}: {e}")))
    };
    let baseline = scalar("baseline")?;
    let rig = StereoRig::new(
        cam(m0, "cam0")?,
        cam(m1, "cam1")?,
        Isometry3::translation(-baseline, 0.0, 0.0),
    )
    .map_err(|e| err(path, e.to_string()))?;
    let doffs_px = scalar("doffs")?;
    let ndisp = get.get("ndisp").and_then(|v| v.parse().ok());
    Ok(MiddleburyCalib {
        rig,
        doffs_px,
        ndisp,
    })
}
