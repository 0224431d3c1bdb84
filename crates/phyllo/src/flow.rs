//! The small-baseline pipeline: 3 or 5 frames from one camera on a stage (optionally several
//! exposures per position, averaged) → undistortion (when the rig has distortion) →
//! structure-tensor flow → depth `Z = −f·V_x/u_x`, point map and point cloud in the camera
//! frame of the central frame, with the inputs' hashes and the settings recorded.

use std::path::PathBuf;
use std::time::Instant;

use phyllo_camera::rigfile::{self, Rig};
use phyllo_camera::{Camera, Intrinsics};
use phyllo_geometry::ply::PointCloud;
use phyllo_image::GrayF32;
use phyllo_stereo::flow::{self, Flow, FlowParams};
use phyllo_stereo::triangulate::PointMap;
use serde::Serialize;

use crate::calibration::{Error, file_hash};

/// Where the focal length comes from.
#[derive(Clone, Debug)]
pub enum Optics {
    /// A focal length (px); the principal point is the image centre, no distortion.
    FocalPx(f64),
    /// A rig file (phyllo TOML, OpenCV YAML/XML): its (left) camera; frames are undistorted
    /// with it first when it has distortion.
    Rig(PathBuf),
}

/// What [`run`] needs.
#[derive(Clone, Debug)]
pub struct FlowInput {
    /// Frames in stage order; with `exposures` > 1, consecutive groups of that many files
    /// are exposures of one position and are averaged.
    pub frames: Vec<PathBuf>,
    /// Exposures per stage position (≥ 1).
    pub exposures: usize,
    /// Stage shift between consecutive positions along the camera's x axis (mm).
    pub step_mm: f64,
    /// The camera.
    pub optics: Optics,
    /// Flow settings.
    pub params: FlowParams,
}

/// What [`run`] gives.
#[derive(Clone, Debug)]
pub struct FlowRun {
    /// Flow, confidence and classes.
    pub flow: Flow,
    /// Depth (mm), NaN where not valid.
    pub depth_mm: GrayF32,
    /// Point map (mm) in the camera frame of the central frame: each valid pixel's point where
    /// its window's estimate holds ([`flow::support_point_map`]).
    pub points: PointMap,
    /// The central frame (after averaging and undistortion), for colouring points.
    pub reference: GrayF32,
    /// The intrinsics used.
    pub intrinsics: Intrinsics,
    /// What was done, for the output's sidecar.
    pub record: FlowRecord,
}

/// The provenance of a run.
#[derive(Clone, Debug, Serialize)]
pub struct FlowRecord {
    /// (path, SHA-256) of every input file, in order.
    pub frames: Vec<(String, String)>,
    /// The rig file and its SHA-256, if one was used.
    pub rig: Option<(String, String)>,
    /// Exposures averaged per position.
    pub exposures: usize,
    /// Stage positions.
    pub positions: usize,
    /// Stage step (mm).
    pub step_mm: f64,
    /// Focal length (px) and principal point (px).
    pub focal_px: f64,
    /// Principal point (px).
    pub principal_point_px: (f64, f64),
    /// Whether the frames were undistorted.
    pub undistorted: bool,
    /// The flow settings (Debug form).
    pub params: String,
    /// Image size (px).
    pub size_px: (usize, usize),
    /// Shares of (valid, variance too high, model error too high, border) pixels.
    pub class_shares: [f64; 4],
    /// Median u_x over valid pixels (px/frame).
    pub median_ux_px: Option<f64>,
    /// Median |u_y| over valid pixels (px/frame): ≈ 0 when the stage moves along x.
    pub median_abs_uy_px: Option<f64>,
    /// Seconds spent estimating the flow.
    pub flow_s: f64,
}

/// Runs the pipeline.
pub fn run(input: &FlowInput) -> Result<FlowRun, Error> {
    if input.exposures == 0 {
        return Err(Error::Input("--exposures must be at least 1".into()));
    }
    if !input.frames.len().is_multiple_of(input.exposures) {
        return Err(Error::Input(format!(
            "{} files do not split into positions of {} exposures each",
            input.frames.len(),
            input.exposures
        )));
    }
    let positions = input.frames.len() / input.exposures;
    if positions < 3 {
        return Err(Error::Input(format!(
            "{positions} stage position(s) given: small-baseline flow needs 3 or 5"
        )));
    }
    if !(input.step_mm.is_finite() && input.step_mm != 0.0) {
        return Err(Error::Input(format!(
            "the stage step is {} mm: it must be a finite, non-zero shift",
            input.step_mm
        )));
    }
    let mut images = Vec::with_capacity(input.frames.len());
    for p in &input.frames {
        let img = phyllo_image::io::read_gray_f32(p).map_err(|source| Error::Image {
            path: p.clone(),
            source,
        })?;
        if let Some(first) = images.first().map(GrayF32::size)
            && img.size() != first
        {
            return Err(Error::Input(format!(
                "{} is {}×{} px but {} is {}×{} px: all frames must have one size",
                p.display(),
                img.width(),
                img.height(),
                input.frames[0].display(),
                first.0,
                first.1
            )));
        }
        images.push(img);
    }
    let (w, h) = images[0].size();
    let (camera, rig_record) = match &input.optics {
        Optics::FocalPx(f) => {
            if !(f.is_finite() && *f > 0.0) {
                return Err(Error::Input(format!("the focal length {f} px must be > 0")));
            }
            let cam = Camera::new(
                w as u32,
                h as u32,
                Intrinsics::new(*f, *f, (w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0),
                phyllo_camera::Distortion::NONE,
            )?;
            (cam, None)
        }
        Optics::Rig(path) => {
            let cam = match rigfile::read(path, Some((w as u32, h as u32)))? {
                Rig::Mono(c) => c,
                Rig::Stereo(s) => s.left,
            };
            (cam, Some((path.display().to_string(), file_hash(path)?)))
        }
    };
    let undistort = camera.distortion != phyllo_camera::Distortion::NONE;
    let groups: Vec<Vec<GrayF32>> = images
        .chunks(input.exposures)
        .map(<[GrayF32]>::to_vec)
        .collect();
    let mut frames = flow::average_exposures(&groups).map_err(|e| Error::Input(e.to_string()))?;
    if undistort {
        let (mx, my) = phyllo_camera::rectify::undistort_maps(&camera);
        frames = frames
            .iter()
            .map(|f| phyllo_image::resample::remap(f, &mx, &my, 0.0))
            .collect::<Result<_, _>>()
            .map_err(|source| Error::Image {
                path: input.frames[0].clone(),
                source,
            })?;
    }
    let t = Instant::now();
    let fl =
        flow::estimate_flow(&frames, &input.params).map_err(|e| Error::Input(e.to_string()))?;
    let flow_s = t.elapsed().as_secs_f64();
    let k = camera.intrinsics;
    let depth_mm =
        flow::depth_map(&fl, k.fx_px, input.step_mm).map_err(|e| Error::Input(e.to_string()))?;
    let points =
        flow::support_point_map(&fl, &k, input.step_mm).map_err(|e| Error::Input(e.to_string()))?;
    let mut hashes = Vec::with_capacity(input.frames.len());
    for p in &input.frames {
        hashes.push((p.display().to_string(), file_hash(p)?));
    }
    let record = FlowRecord {
        frames: hashes,
        rig: rig_record,
        exposures: input.exposures,
        positions,
        step_mm: input.step_mm,
        focal_px: k.fx_px,
        principal_point_px: (k.cx_px, k.cy_px),
        undistorted: undistort,
        params: format!("{:?}", input.params),
        size_px: (w, h),
        class_shares: fl.class_shares(),
        median_ux_px: fl.median_ux_px(),
        median_abs_uy_px: fl.median_abs_uy_px(),
        flow_s,
    };
    let reference = frames[fl.reference_frame].clone();
    Ok(FlowRun {
        flow: fl,
        depth_mm,
        points,
        reference,
        intrinsics: k,
        record,
    })
}

impl FlowRun {
    /// The valid points as a cloud, grey from the central frame, confidence `1 − sd/|u_x|`
    /// clamped to [0, 1], with the frame and provenance in the header comments.
    pub fn cloud(&self) -> PointCloud {
        let gray = self.reference.map(|v| {
            let g = v.round().clamp(0.0, 255.0) as u8;
            [g, g, g]
        });
        let conf = GrayF32::from_fn(self.depth_mm.width(), self.depth_mm.height(), |x, y| {
            let u = self.flow.ux_px[(x, y)].abs();
            (1.0 - self.flow.sd_ux_px[(x, y)] / u).clamp(0.0, 1.0)
        });
        let mut cloud = PointCloud::from_point_map(&self.points, Some(&gray), Some(&conf));
        cloud.comments = vec![
            "phyllo flow-depth: small-baseline structure-tensor flow".into(),
            "frame: camera of the central stage position; unit: mm".into(),
            format!(
                "step_mm {} positions {}",
                self.record.step_mm, self.record.positions
            ),
        ];
        cloud
    }
}
