//! The small-baseline pipeline: 3 or 5 frames from one camera on a stage (optionally several
//! exposures per position, averaged) → undistortion (when the rig has distortion) →
//! structure-tensor flow → depth `Z = −f·V_x/u_x`, point map and point cloud in the camera
//! frame of the central frame, with the inputs' hashes and the settings recorded.

use std::path::PathBuf;
use std::time::Instant;

use phyllo_flow::FlowClass;
use phyllo_image::io::DynImage;
use serde::Deserialize;

use phyllo_camera::rigfile::{self, Rig};
use phyllo_camera::{Camera, Intrinsics};
use phyllo_flow::PointMap;
use phyllo_flow::{self as flow, Flow, FlowParams};
use phyllo_geometry::ply::PointCloud;
use phyllo_image::GrayF32;
use serde::Serialize;

use crate::error::Error;
use crate::files::{file_hash, read_gray_f32, same_size, write_image, write_map, write_sidecar};
use crate::progress::{Progress, checkpoint};
use crate::workflow::{Report, Settings, Workflow, display_paths, json};

/// The settings of the small-baseline workflow.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FlowDepthConfig {
    /// Stage shift between consecutive positions along the camera's x axis (mm); required.
    pub step_mm: f64,
    /// Exposures per stage position, averaged (Biskup 2009 averaged 5–20). Default 1.
    pub exposures: usize,
    /// Focal length (px), the principal point at the image centre, no distortion; used when
    /// the input has no rig file.
    pub focal_px: Option<f64>,
    /// The flow's settings.
    pub flow: FlowParams,
}

impl Default for FlowDepthConfig {
    fn default() -> Self {
        Self {
            step_mm: f64::NAN,
            exposures: 1,
            focal_px: None,
            flow: FlowParams::default(),
        }
    }
}

impl Settings for FlowDepthConfig {
    const WHAT: &'static str = "flow-depth settings file";

    fn validate(&self) -> Result<(), Error> {
        if self.exposures == 0 {
            return Err(Error::config("exposures", "must be at least 1"));
        }
        if !(self.step_mm.is_finite() && self.step_mm != 0.0) {
            return Err(Error::config(
                "step_mm",
                format!(
                    "{} mm: the stage step must be a finite, non-zero shift",
                    self.step_mm
                ),
            ));
        }
        if let Some(f) = self.focal_px
            && !(f.is_finite() && f > 0.0)
        {
            return Err(Error::config("focal_px", format!("{f} px: must be > 0")));
        }
        Ok(())
    }
}

/// What [`run`] needs besides the config.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct FlowInput {
    /// Frames in stage order; with `exposures` > 1, consecutive groups of that many files
    /// are exposures of one position and are averaged.
    pub frames: Vec<PathBuf>,
    /// A rig file (phyllo TOML, OpenCV YAML/XML): its (left) camera; frames are undistorted
    /// with it first when it has distortion. Without one the config's `focal_px` is used.
    pub rig: Option<PathBuf>,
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
    /// The flow settings.
    pub params: FlowParams,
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
pub fn run(
    input: &FlowInput,
    config: &FlowDepthConfig,
    progress: &dyn Progress,
) -> Result<FlowRun, Error> {
    config.validate()?;
    let exposures = config.exposures;
    if !input.frames.len().is_multiple_of(exposures) {
        return Err(Error::config(
            "exposures",
            format!(
                "{} files do not split into positions of {exposures} exposures each",
                input.frames.len()
            ),
        ));
    }
    let positions = input.frames.len() / exposures;
    if positions < 3 {
        return Err(Error::Input(format!(
            "{positions} stage position(s) given: small-baseline flow needs 3 or 5"
        )));
    }
    progress.stage("read", input.frames.len() as u64);
    let mut images: Vec<GrayF32> = Vec::with_capacity(input.frames.len());
    for p in &input.frames {
        checkpoint(progress)?;
        let img = read_gray_f32(p)?;
        if let Some(first) = images.first() {
            same_size(
                p,
                img.size(),
                &input.frames[0],
                first.size(),
                "all frames must have one size",
            )?;
        }
        images.push(img);
        progress.advance(1);
    }
    let (w, h) = images[0].size();
    let (camera, rig_record) = match (&input.rig, config.focal_px) {
        (None, Some(f)) => {
            let cam = Camera::new(
                w as u32,
                h as u32,
                Intrinsics::new(f, f, (w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0),
                phyllo_camera::Distortion::NONE,
            )?;
            (cam, None)
        }
        (Some(path), None) => {
            let cam = match rigfile::read(path, Some((w as u32, h as u32)))? {
                Rig::Mono(c) => c,
                Rig::Stereo(s) => s.left,
            };
            (cam, Some((path.display().to_string(), file_hash(path)?)))
        }
        _ => {
            return Err(Error::config(
                "focal_px, rig",
                "give the camera either as a focal length or as a rig file, not both",
            ));
        }
    };
    let undistort = camera.distortion != phyllo_camera::Distortion::NONE;
    let groups: Vec<Vec<GrayF32>> = images.chunks(exposures).map(<[GrayF32]>::to_vec).collect();
    let mut frames = flow::average_exposures(&groups)?;
    if undistort {
        let (mx, my) = phyllo_camera::rectify::undistort_maps(&camera);
        frames = frames
            .iter()
            .map(|f| phyllo_image::resample::remap(f, &mx, &my, 0.0))
            .collect::<Result<_, _>>()?;
    }
    checkpoint(progress)?;
    progress.stage("flow", 1);
    let t = Instant::now();
    let fl = flow::estimate_flow(&frames, &config.flow)?;
    let flow_s = t.elapsed().as_secs_f64();
    progress.advance(1);
    let k = camera.intrinsics;
    let depth_mm = flow::depth_map(&fl, k.fx_px, config.step_mm)?;
    let points = flow::support_point_map(&fl, &k, config.step_mm)?;
    let mut hashes = Vec::with_capacity(input.frames.len());
    for p in &input.frames {
        hashes.push((p.display().to_string(), file_hash(p)?));
    }
    let record = FlowRecord {
        frames: hashes,
        rig: rig_record,
        exposures,
        positions,
        step_mm: config.step_mm,
        focal_px: k.fx_px,
        principal_point_px: (k.cx_px, k.cy_px),
        undistorted: undistort,
        params: config.flow.clone(),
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

/// The small-baseline workflow (`phyllo flow-depth`).
pub struct FlowDepth;

impl Workflow for FlowDepth {
    const NAME: &'static str = "flow-depth";
    type Input = FlowInput;
    type Config = FlowDepthConfig;
    type Report = FlowRun;

    fn run(
        input: &FlowInput,
        config: &FlowDepthConfig,
        progress: &dyn Progress,
    ) -> Result<FlowRun, Error> {
        run(input, config, progress)
    }
}

/// Where a [`FlowRun`] writes.
#[derive(Clone, Debug, Default)]
pub struct FlowOutputs {
    /// Depth map (PFM, mm, NaN where not valid), with a JSON sidecar of the record.
    pub depth: PathBuf,
    /// Lower bound on the SD of u_x per pixel (PFM, px/frame).
    pub confidence: Option<PathBuf>,
    /// The flow u_x itself (PFM, px/frame).
    pub flow: Option<PathBuf>,
    /// Classes as a gray PNG (Biskup 2009, Fig. 4 of §5.2): 128 valid, 0 variance too high,
    /// 255 model error too high, 64 image border.
    pub classes: Option<PathBuf>,
    /// Point cloud of the valid pixels (binary PLY, mm, camera frame of the central position).
    pub points: Option<PathBuf>,
}

impl Report for FlowRun {
    type Outputs = FlowOutputs;

    fn write(&self, o: &FlowOutputs) -> Result<Vec<PathBuf>, Error> {
        write_map(&o.depth, &self.depth_mm)?;
        let mut written = vec![o.depth.clone(), write_sidecar(&o.depth, &self.record)?];
        if let Some(p) = &o.confidence {
            write_map(p, &self.flow.sd_ux_px)?;
            written.push(p.clone());
        }
        if let Some(p) = &o.flow {
            write_map(p, &self.flow.ux_px)?;
            written.push(p.clone());
        }
        if let Some(p) = &o.classes {
            let img = self.flow.class.map(|c| match FlowClass::from_u8(c) {
                Some(FlowClass::Valid) => 128u8,
                Some(FlowClass::VarianceTooHigh) => 0,
                Some(FlowClass::ModelErrorTooHigh) => 255,
                _ => 64,
            });
            write_image(p, &DynImage::GrayU8(img))?;
            written.push(p.clone());
        }
        if let Some(p) = &o.points {
            crate::error::create_parent(p)?;
            phyllo_geometry::ply::write(p, &self.cloud())?;
            written.push(p.clone());
        }
        Ok(written)
    }

    fn summary(&self, o: &FlowOutputs, written: &[PathBuf]) -> serde_json::Value {
        serde_json::json!({
            "record": json(&self.record),
            "outputs": display_paths(written),
            "points": o.points.as_ref().map(|_| self.cloud().points_mm.len()),
        })
    }

    fn text(&self, _: &FlowOutputs, written: &[PathBuf]) -> String {
        let r = &self.record;
        let [v, var, me, b] = r.class_shares;
        format!(
            "flow of {}×{} px from {} positions: {:.1} % valid ({:.1} % variance too high, {:.1} % \
             model error too high, {:.1} % border), median u_x {:.3} px/frame, median |u_y| {:.4}, \
             {:.3} s; wrote {}",
            r.size_px.0,
            r.size_px.1,
            r.positions,
            100.0 * v,
            100.0 * var,
            100.0 * me,
            100.0 * b,
            r.median_ux_px.unwrap_or(f64::NAN),
            r.median_abs_uy_px.unwrap_or(f64::NAN),
            r.flow_s,
            display_paths(written).join(", ")
        )
    }
}
