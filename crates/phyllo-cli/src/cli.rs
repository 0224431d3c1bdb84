//! Command-line flags, with units and defaults in their help.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use phyllo::stereo::DisparityRange;
use phyllo::stereo_match::matcher::{Criterion, Window};

pub use crate::screen_args::{BenchDashboardArgs, BenchScreenArgs, ScreenCommand};

/// phyllo: leaf angles, depth and leaf-disc growth from images of plants.
#[derive(Debug, Parser)]
#[command(name = "phyllo", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// More log output on stderr (-v info, -vv debug, -vvv trace; RUST_LOG overrides).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// Print a machine-readable JSON summary on stdout instead of text.
    #[arg(long, global = true)]
    pub json: bool,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Convert an image between formats (PNG, JPEG, TIFF, PGM, PFM), e.g. a PFM disparity map
    /// into a colour-mapped PNG preview.
    Convert(ConvertArgs),
    /// Describe image files: size, pixel type, value range, share of unknown pixels, SHA-256.
    Info(InfoArgs),
    /// Render a synthetic scene with exact ground truth (depth, disparity, labels, per-object
    /// normals, zenith, azimuth and 3D area) for validating every measurement.
    Synth(SynthArgs),
    /// Calibrate a camera or a stereo rig from chessboard images; prints a report (views
    /// used, per view RMS, parameters ± SD) and writes the rig file.
    Calibrate(CalibrateArgs),
    /// Rectify a stereo pair with a rig file (Bouguet's method) and write the rectified
    /// images and the rectified rig.
    Rectify(RectifyArgs),
    /// Measure the angle between scan lines and the stage motion from a chessboard imaged
    /// at two stage positions (the dissertation's single-camera stage set-up).
    StageAngle(StageAngleArgs),
    /// Match a stereo pair (the dissertation's C2 correlation, 17×7 window, parabola sub-pixel,
    /// left-right check) into a disparity map (d = x_left − x_right, NaN where invalid).
    Disparity(DisparityArgs),
    /// Match a stereo pair and triangulate it into a point cloud (PLY, mm, left camera frame).
    Reconstruct(ReconstructArgs),
    /// Depth from 3 or 5 frames of one camera shifted along its x axis by a stage (the dissertation's
    /// small-baseline structure-tensor flow): depth PFM, confidence, classes, point cloud.
    FlowDepth(FlowDepthArgs),
    /// Fuse views of a pan/tilt head (a views file: head geometry, camera, per view its angles
    /// and flow-depth points or depth map) into one world-frame point cloud; optionally the
    /// dissertation's block-mean mesh over the pan/tilt grid and a height map of the outer canopy.
    Mosaic(MosaicArgs),
    /// Leaf-disc growth (GROWSCREEN 3D): per stereo pair of a captures list, each disc's A2D
    /// and 3D area A3D; growth rates per plant; group statistics per capture time; plots.
    Discs(DiscsArgs),
    /// Leaf angles of stereo pairs: per leaf patch (automatic segments or manual regions) its
    /// zenith, azimuth, 3D area and fit quality, and the area-weighted distributions.
    LeafAngles(LeafAnglesArgs),
    /// Distributions, group tests and time series of leaf-angle tables (patches.csv of
    /// `phyllo leaf-angles`).
    Analyze(AnalyzeArgs),
    /// The canopy light model (§5.3): light-response fits, incident PPFD and ETR of the
    /// measured leaves, the sun's position.
    #[command(subcommand)]
    Light(crate::light::LightCommand),
    /// Leaf angles of two synthetic canopies (control, drought) measured end to end and
    /// compared with the truth in a self-contained HTML report.
    Demo(DemoArgs),
    /// Benchmarks with the images already loaded; one JSON line per run set.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// The screening platform (GROWSCREEN 3D): campaign database, jobs, workers, watchdog.
    #[command(subcommand)]
    Screen(ScreenCommand),
}

/// `phyllo leaf-angles`.
#[derive(Debug, Args)]
pub struct LeafAnglesArgs {
    /// Rig file (phyllo TOML, OpenCV YAML/XML, Middlebury calib.txt); pairs are rectified
    /// with it.
    #[arg(long)]
    pub rig: PathBuf,
    /// Image pairs: LEFT RIGHT [LEFT RIGHT ...], or one folder: its images whose names hold
    /// "left" are paired with the same names with "right" (sorted by name).
    #[arg(required = true, num_args = 1..)]
    pub pairs: Vec<PathBuf>,
    /// Settings file (TOML) with optional `reference`, `north` and `[matching]`, `[foliage]`,
    /// `[segmentation]`, `[ransac]`, `[filters]` tables (the dissertation's values by default);
    /// see docs/leaf-angles.md. Flags override it. Recorded in summary.json.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Disparity range MIN:MAX (px, rectified), `auto` (a coarse search; the default), or
    /// depth:NEAR:FAR (mm, from the rig).
    #[arg(long, allow_hyphen_values = true)]
    pub disparities: Option<DisparityRange>,
    /// Correlation window WxH. Default 17x7 (the dissertation's).
    #[arg(long)]
    pub window: Option<Window>,
    /// Manual regions: JSON list of {"id": "...", "polygon": [[x, y], ...]} in left-image
    /// pixels; one patch per region (instead of the automatic segmentation).
    #[arg(long)]
    pub rois: Option<PathBuf>,
    /// A constant exclusion mask over the left images (PNG of their size; nonzero pixels are
    /// left out: the reference board, pots, labels).
    #[arg(long)]
    pub exclude_mask: Option<PathBuf>,
    /// Shrink manual regions by this many pixels (the dissertation dropped about 10 px at
    /// 691 × 461 px). Overrides the settings file's rois_inset_px.
    #[arg(long)]
    pub rois_inset_px: Option<f64>,
    /// Work at 1/K of the images' resolution (the dissertation: 5, 691 × 461 px of
    /// 3456 × 2304): images averaged over K × K blocks, the rig and every pixel coordinate
    /// given (regions, reference region, north points, exclusion mask, a MIN:MAX disparity
    /// range) scaled with them.
    #[arg(long)]
    pub downsample: Option<usize>,
    /// Reference plane: the plane through the 3D points of this left-image rectangle
    /// X0,Y0,X1,Y1 (the dissertation's horizontal board).
    #[arg(long, conflicts_with = "reference_normal", allow_hyphen_values = true, value_parser = four)]
    pub reference_roi: Option<[f64; 4]>,
    /// Reference plane normal NX,NY,NZ (up) in the left camera's frame (x right, y down,
    /// z forward).
    #[arg(long, allow_hyphen_values = true, value_parser = three)]
    pub reference_normal: Option<[f64; 3]>,
    /// North as a vector NX,NY,NZ in the left camera's frame.
    #[arg(long, conflicts_with = "north_points", allow_hyphen_values = true, value_parser = three)]
    pub north: Option<[f64; 3]>,
    /// North from the first to the second of two left-image points X0,Y0,X1,Y1 on the
    /// reference plane.
    #[arg(long, allow_hyphen_values = true, value_parser = four)]
    pub north_points: Option<[f64; 4]>,
    /// RANSAC inliers within this distance (mm) instead of the dissertation's ±1 SD rule.
    #[arg(long)]
    pub inlier_mm: Option<f64>,
    /// Print the time of every stage.
    #[arg(long)]
    pub timings: bool,
    /// Also write one point cloud per pair (points_NNN.ply: binary PLY, mm, rectified left
    /// camera frame, colour and the `patch_id` of the kept patch each point belongs to).
    #[arg(long)]
    pub points: bool,
    /// Output folder: patches.csv, summary.json, one overlay PNG per pair.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// `phyllo analyze`.
#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// patches.csv files of `phyllo leaf-angles` (only kept patches are used).
    #[arg(required = true)]
    pub tables: Vec<PathBuf>,
    /// CSV `left,group`: the treatment of each pair (by its left image). Default: one group.
    #[arg(long)]
    pub groups: Option<PathBuf>,
    /// CSV `left,hours`: the capture time of each pair (hours). Enables the time series.
    #[arg(long)]
    pub times: Option<PathBuf>,
    /// orientations.csv files of `phyllo leaf-angles` (leaflets given a base and a tip): their
    /// signed midvein inclination, roll and dihedral, with --times their series and periods.
    /// An orientations.csv beside a patches.csv given is read without this. May be given
    /// more than once.
    #[arg(long)]
    pub orientations: Vec<PathBuf>,
    /// Running-mean window of the MTA series (hours). Default 1 (the dissertation's).
    #[arg(long, default_value_t = 1.0)]
    pub window_h: f64,
    /// Split time (hours) for the oscillation periods of tracked regions (e.g. sunrise):
    /// one period before, one after.
    #[arg(long)]
    pub split_h: Option<f64>,
    /// Ground area seen in each capture (mm²). Enables the dissertation's Monte-Carlo resampling
    /// (§5.3): patches drawn at random up to `--resample-share` × this area of leaf per
    /// capture, `--resample-runs` times, so that captures with more reconstructed patches do
    /// not weigh more.
    #[arg(long)]
    pub ground_mm2: Option<f64>,
    /// Leaf area drawn per capture as a share of the ground area. Default 0.15 (the dissertation's).
    #[arg(long, default_value_t = 0.15)]
    pub resample_share: f64,
    /// Repetitions of the draw. Default 10 (the dissertation's).
    #[arg(long, default_value_t = 10)]
    pub resample_runs: usize,
    /// Seed of the draws.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder: summary.json, series.csv.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// `phyllo demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Which demo: `leaf-angles` (the default) or `screen` (a simulated 48 h screening
    /// campaign of a 24-well plate: acquisition, two workers and the watchdog on SQLite).
    #[arg(value_enum, default_value = "leaf-angles")]
    pub what: DemoKind,
    /// Output folder (created): report.html, and per canopy its images and patches.csv (for
    /// `screen`: the database, the images, the export and summary.json). Default out/demo or
    /// out/demo-screen.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// `screen`: simulated hours. Default 48.
    #[arg(long, default_value_t = 48.0)]
    pub hours: f64,
    /// Seed of the scenes, the rendering noise and RANSAC. Default 1.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// The demos of `phyllo demo`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DemoKind {
    /// Leaf angles of two synthetic canopies, compared with the truth.
    LeafAngles,
    /// The screening platform on a simulated rig.
    Screen,
}

/// What a stereo command matches and how.
#[derive(Debug, Args)]
pub struct StereoArgs {
    /// Left image.
    pub left: PathBuf,
    /// Right image.
    pub right: PathBuf,
    /// Disparity range MIN:MAX in pixels (d = x_left − x_right; may be negative), `auto` (a
    /// coarse search; the default), or depth:NEAR:FAR (mm, from the rig).
    #[arg(long, allow_hyphen_values = true, default_value = "auto")]
    pub disparities: DisparityRange,
    /// Correlation window WxH in pixels (odd). Default 17x7, the dissertation's canopy window
    /// (35x15 for leaf discs).
    #[arg(long, default_value = "17x7")]
    pub window: Window,
    /// Rig file (phyllo TOML, OpenCV YAML/XML or Middlebury calib.txt). Without
    /// --rectified the pair is rectified with it first.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// The pair is already rectified (a rig, if given, must then be a rectified one, e.g.
    /// Middlebury's calib.txt).
    #[arg(long)]
    pub rectified: bool,
    /// Matching criterion: c2 (the dissertation's), zncc or sad. Default c2.
    #[arg(long, default_value = "c2")]
    pub criterion: Criterion,
    /// Left-right check tolerance (px, applied to integer disparities); 'off' disables it.
    /// Default 1.
    #[arg(long, default_value = "1", value_parser = parse_tolerance)]
    pub lr_tolerance: Tolerance,
    /// Reject pixels whose peak ratio is below this (C2/ZNCC: (1 − second)/(1 − best)).
    #[arg(long)]
    pub min_peak_ratio: Option<f32>,
    /// Reject pixels whose left window's standard deviation is below this (gray levels).
    #[arg(long)]
    pub min_texture: Option<f32>,
}

/// `phyllo disparity`.
#[derive(Debug, Args)]
pub struct DisparityArgs {
    /// The pair and the matching settings.
    #[command(flatten)]
    pub stereo: StereoArgs,
    /// Disparity map to write (PFM, f32, NaN = invalid; or TIFF).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Confidence map to write: the peak correlation per pixel (PFM).
    #[arg(long)]
    pub confidence: Option<PathBuf>,
    /// Peak-ratio map to write (PFM; 1 = ambiguous, larger = more distinct).
    #[arg(long)]
    pub peak_ratio: Option<PathBuf>,
    /// Colour-mapped preview with a legend (PNG; unknown pixels black).
    #[arg(long)]
    pub preview: Option<PathBuf>,
}

/// `phyllo reconstruct`.
#[derive(Debug, Args)]
pub struct ReconstructArgs {
    /// The pair and the matching settings (a rig is required for triangulation).
    #[command(flatten)]
    pub stereo: StereoArgs,
    /// Point cloud to write (binary little-endian PLY: x y z in mm, colour, confidence).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Depth map to write (Z in mm, PFM, NaN = unknown).
    #[arg(long)]
    pub depth: Option<PathBuf>,
    /// Disparity map to write too (PFM).
    #[arg(long)]
    pub disparity: Option<PathBuf>,
}

/// `phyllo bench …`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Median matching time over --runs runs (images loaded first), as one JSON line, to set
    /// beside scripts/peers/stereo_peers.py.
    Stereo(BenchStereoArgs),
    /// Median time of the small-baseline flow over --runs runs (frames loaded first), as one
    /// JSON line with pixel-frames per second, to set beside scripts/peers/farneback_flow.py.
    Flow(BenchFlowArgs),
    /// Median time of measuring all discs of one stereo pair (images loaded first), as one
    /// JSON line with discs per second.
    Discs(BenchDiscsArgs),
    /// Median time of the Felzenszwalb segmentation over --runs runs (image loaded first), as
    /// one JSON line, to set beside scikit-image's felzenszwalb.
    Segment(BenchSegmentArgs),
    /// Median time of the automatic leaf-angle pipeline (rectify, match, segment, planes) on
    /// the built-in canopy rendered at the dissertation's 691 × 461 px, per stage, as one JSON line.
    LeafAngles(BenchLeafArgs),
    /// The dissertation's scalability test (Table S3): artificial jobs drained by 1, 2, …
    /// worker processes; jobs per second, overhead per job, speed-up; one JSON line per run.
    Screen(BenchScreenArgs),
    /// The dashboard's page times on a large campaign (default 100,000 observations and
    /// 400,000 jobs, written into a new database at --db, which is replaced): median and
    /// slowest time per page, one JSON line per page.
    Dashboard(BenchDashboardArgs),
}

/// Flow settings shared by `phyllo flow-depth` and `phyllo bench flow`.
#[derive(Debug, Args)]
pub struct FlowSettings {
    /// Standard deviation of the structure tensor's Gaussian window (px). Default 2; use
    /// 3–4 on noisy images.
    #[arg(long, default_value_t = 2.0)]
    pub sigma: f64,
    /// Gaussian high-pass on every frame first, with this σ (px); off by default.
    #[arg(long)]
    pub prefilter: Option<f64>,
    /// Pyramid levels for coarse-to-fine warping (1: none, |u_x| up to about 1 px/frame;
    /// each level doubles the range). Default 1.
    #[arg(long, default_value_t = 1)]
    pub levels: usize,
    /// Largest accepted lower bound on the SD of u_x (px/frame). Default 0.02.
    #[arg(long, default_value_t = 0.02)]
    pub max_sd: f64,
    /// Model error test, relative part ε in λ₃ > κ·median(λ₃) + ε·trace. Default 2.5e-4.
    #[arg(long, default_value_t = 2.5e-4)]
    pub max_model_error: f64,
}

/// `phyllo flow-depth`.
#[derive(Debug, Args)]
pub struct FlowDepthArgs {
    /// Frames in stage order (3 or 5 positions; with --exposures N, N files per position).
    #[arg(required = true, num_args = 3..)]
    pub frames: Vec<PathBuf>,
    /// Stage shift between consecutive positions along the camera's x axis (mm).
    #[arg(long, allow_hyphen_values = true)]
    pub step_mm: f64,
    /// Focal length (px); the principal point is taken at the image centre.
    #[arg(long, conflicts_with = "rig", required_unless_present = "rig")]
    pub focal_px: Option<f64>,
    /// Rig file (phyllo TOML, OpenCV YAML/XML) of the camera; frames are undistorted with it.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Exposures per stage position, averaged (the seed averaged 5–20). Default 1.
    #[arg(long, default_value_t = 1)]
    pub exposures: usize,
    /// Depth map to write (PFM, mm, NaN where not valid). A JSON sidecar with the inputs'
    /// hashes and the settings is written beside it.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Lower bound on the SD of u_x per pixel (PFM, px/frame).
    #[arg(long)]
    pub confidence: Option<PathBuf>,
    /// Classes as a gray PNG (the dissertation's Fig. 4): grey 128 valid, black variance too high,
    /// white model error too high, dark grey 64 image border.
    #[arg(long)]
    pub classes: Option<PathBuf>,
    /// Point cloud of the valid pixels (binary PLY, mm, camera frame of the central position).
    #[arg(long)]
    pub points: Option<PathBuf>,
    /// The flow u_x itself (PFM, px/frame).
    #[arg(long)]
    pub flow: Option<PathBuf>,
    /// Flow settings.
    #[command(flatten)]
    pub settings: FlowSettings,
}

/// `phyllo discs`.
#[derive(Debug, Args)]
pub struct DiscsArgs {
    /// Captures CSV: capture,time_h,plate,well,first,second (optional: first_reference,second_reference)
    /// (image paths relative to it).
    pub captures: PathBuf,
    /// Plate layout CSV: plate,well,treatment,genotype,leaf,position.
    #[arg(long)]
    pub layout: PathBuf,
    /// Set-up profile (TOML; every key optional, the dissertation's values by default).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder: observations.csv, growth.csv, statistics.json, statistics.md,
    /// a2d.svg, a3d.svg, rgr.svg.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write each disc's ROI crop and mask (PNG) into OUT/crops/.
    #[arg(long)]
    pub crops: bool,
    /// RGR of A3D per replicate over FROM:TO hours (0:24 is the dissertation's main
    /// statistic), with the treatment comparison; may be given more than once. Subsample
    /// discs of one replicate (the layout's optional `replicate` column) are averaged.
    #[arg(long = "rgr-window")]
    pub rgr_windows: Vec<String>,
    /// Largest distance of the observations used from each window end (h).
    #[arg(long, default_value_t = 1.0)]
    pub rgr_window_tolerance_h: f64,
    /// Pairwise t tests of the window RGR with each pair's own SD instead of the SD pooled
    /// over all groups (R's pairwise.t.test default, the dissertation's).
    #[arg(long)]
    pub separate_sd: bool,
}

/// `phyllo bench discs`.
#[derive(Debug, Args)]
pub struct BenchDiscsArgs {
    /// First image of the pair.
    pub first: PathBuf,
    /// Second image.
    pub second: PathBuf,
    /// Set-up profile (TOML).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Timed runs after one warm-up run. Default 5.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
}

/// `phyllo mosaic`.
#[derive(Debug, Args)]
pub struct MosaicArgs {
    /// The views file (TOML; see docs/flow.md).
    pub views: PathBuf,
    /// Merged point cloud to write (binary PLY, mm, world frame: x east, y north, z up). A
    /// JSON sidecar with the inputs' hashes is written beside it.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Mesh of the block means to write (binary PLY with faces).
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Blocks per view side for the mesh (the dissertation's quadrants: 2). Default 2.
    #[arg(long, default_value_t = 2)]
    pub blocks: usize,
    /// Height map to write (PFM, highest world z per cell, mm; NaN where empty), with a JSON
    /// sidecar giving the grid's origin and cell size.
    #[arg(long)]
    pub height_map: Option<PathBuf>,
    /// Height-map cell size (mm). Default 100.
    #[arg(long, default_value_t = 100.0)]
    pub cell_mm: f64,
    /// Keep every view's points where views overlap. By default the views are cut to
    /// non-overlapping regions, each surface point kept from the view that sees it closest to
    /// its axis (the dissertation's Fig. 5c,d), so the cloud has no doubled layers.
    #[arg(long)]
    pub keep_overlaps: bool,
}

/// `phyllo bench flow`.
#[derive(Debug, Args)]
pub struct BenchFlowArgs {
    /// Frames in stage order (3 or 5).
    #[arg(required = true, num_args = 3..)]
    pub frames: Vec<PathBuf>,
    /// Timed runs after one warm-up run. Default 5.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// Flow settings.
    #[command(flatten)]
    pub settings: FlowSettings,
}

/// `phyllo bench leaf-angles`.
#[derive(Debug, Args)]
pub struct BenchLeafArgs {
    /// Image width (px). Default 691 (the dissertation's pairs, downsampled 5× from 3456 × 2304).
    #[arg(long, default_value_t = 691)]
    pub width: usize,
    /// Image height (px). Default 461.
    #[arg(long, default_value_t = 461)]
    pub height: usize,
    /// Seed of the scene, the rendering and RANSAC. Default 1.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Timed runs after one warm-up run. Default 5.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
}

/// `phyllo bench segment`.
#[derive(Debug, Args)]
pub struct BenchSegmentArgs {
    /// The image (RGB or gray).
    pub image: PathBuf,
    /// Gaussian smoothing (px). Default 0.5 (the dissertation's).
    #[arg(long, default_value_t = 0.5)]
    pub sigma: f32,
    /// Scale k (gray levels). Default 100 (the dissertation's).
    #[arg(long, default_value_t = 100.0)]
    pub k: f32,
    /// Smallest segment (px). Default 100 (the dissertation's).
    #[arg(long, default_value_t = 100)]
    pub min_size: usize,
    /// Timed runs after one warm-up run. Default 5.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
}

/// `phyllo bench stereo`.
#[derive(Debug, Args)]
pub struct BenchStereoArgs {
    /// Left image (rectified).
    pub left: PathBuf,
    /// Right image (rectified).
    pub right: PathBuf,
    /// Disparity range MIN:MAX (px).
    #[arg(long, allow_hyphen_values = true)]
    pub disparities: phyllo::stereo_match::matcher::DisparitySpan,
    /// Window WxH (px). Default 17x7.
    #[arg(long, default_value = "17x7")]
    pub window: Window,
    /// Criterion: c2, zncc or sad. Default c2.
    #[arg(long, default_value = "c2")]
    pub criterion: Criterion,
    /// Timed runs after one warm-up run. Default 5.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
}

/// `phyllo calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Inner corners of the chessboard, COLSxROWS (e.g. 9x6).
    #[arg(long)]
    pub board: String,
    /// Side of one square (mm); sets the unit of the rig's translation.
    #[arg(long)]
    pub square_mm: f64,
    /// Images of the (left) camera: a glob pattern in quotes, e.g. 'calib/left*.jpg'.
    #[arg(long)]
    pub left: String,
    /// Images of the right camera, for a stereo rig (paired with --left by name,
    /// leftNN ↔ rightNN, or by sorted order).
    #[arg(long)]
    pub right: Option<String>,
    /// Rig file to write; the extension picks the format: .toml (phyllo), .yml/.yaml/.xml
    /// (OpenCV FileStorage).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Folder for one image per view with the detected corners (green) and their
    /// reprojections (red).
    #[arg(long)]
    pub draw: Option<PathBuf>,
    /// Keep k3 at 0.
    #[arg(long)]
    pub fix_k3: bool,
    /// Keep the tangential coefficients p1, p2 at 0.
    #[arg(long)]
    pub fix_tangential: bool,
    /// Refine both cameras' intrinsics in the stereo step (default: fixed from the
    /// single-camera calibrations, as OpenCV's CALIB_FIX_INTRINSIC).
    #[arg(long)]
    pub refine_intrinsics: bool,
    /// Longest detection time per image (s). Default 10.
    #[arg(long, default_value_t = 10.0)]
    pub timeout_s: f64,
    /// Förstner re-refinement radius of each corner (px); 0 keeps the detector's positions;
    /// `auto` (the default) tries 2, 3, 4, 5, 6 and 8 px and keeps, per camera, the radius
    /// whose corners the camera model fits best (the lowest RMS of the views kept).
    #[arg(long, default_value = "auto")]
    pub refine_radius_px: phyllo::calibration::RefineRadius,
    /// Keep views whose reprojection error is an outlier (default: leave the worst out and
    /// recalibrate while one remains and at least 3 views would be left).
    #[arg(long)]
    pub keep_outliers: bool,
    /// Estimate the skew coefficient (u = fx x + skew y + cx), as the dissertation does;
    /// default 0, as OpenCV, for square pixel grids.
    #[arg(long)]
    pub estimate_skew: bool,
    /// The lens model: pinhole (Brown–Conrady, OpenCV's calibrateCamera) or fisheye
    /// (equidistant Kannala–Brandt k1..k4, OpenCV's fisheye module) for wide-angle and
    /// fisheye lenses; the rig file carries it.
    #[arg(long, value_enum, default_value_t = LensArg::Pinhole)]
    pub model: LensArg,
}

/// The lens model `phyllo calibrate` fits.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum LensArg {
    /// Perspective with Brown–Conrady distortion.
    Pinhole,
    /// Equidistant Kannala–Brandt fisheye.
    Fisheye,
}

/// Which pixels a rectification keeps.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum KeepArg {
    /// Every source pixel stays in view (black borders); OpenCV's alpha = 1.
    All,
    /// Only valid pixels (some source pixels are cut); OpenCV's alpha = 0.
    Valid,
}

/// `phyllo rectify`.
#[derive(Debug, Args)]
pub struct RectifyArgs {
    /// Rig file: phyllo TOML, OpenCV YAML/XML, or Middlebury calib.txt. A single-camera rig
    /// needs --stage-baseline-mm.
    #[arg(long)]
    pub rig: PathBuf,
    /// The left image.
    pub left: PathBuf,
    /// The right image.
    pub right: PathBuf,
    /// Output folder: left.png, right.png, rig.toml (the rectified rig), rectify.json.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Which pixels to keep. Default valid.
    #[arg(long, value_enum, default_value_t = KeepArg::Valid)]
    pub keep: KeepArg,
    /// Single camera on a translation stage: the stage step (mm) between the two images
    /// (R = I, t = (b, 0, 0)).
    #[arg(long)]
    pub stage_baseline_mm: Option<f64>,
    /// Rotate both rectified images by this angle (degrees, counter-clockwise positive) so
    /// that the stage motion runs along the scan lines; see `phyllo stage-angle`.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub scanline_angle_deg: f64,
}

/// `phyllo stage-angle`.
#[derive(Debug, Args)]
pub struct StageAngleArgs {
    /// Inner corners of the chessboard, COLSxROWS.
    #[arg(long)]
    pub board: String,
    /// The board at the first stage position.
    pub first: PathBuf,
    /// The board at the second stage position.
    pub second: PathBuf,
}

/// `phyllo synth`.
#[derive(Debug, Args)]
pub struct SynthArgs {
    /// A scene file (TOML; see the phyllo-synth docs, module `scenefile`). Its seed is used
    /// unless --seed is given.
    #[arg(required_unless_present = "preset", conflicts_with = "preset")]
    pub scene: Option<PathBuf>,
    /// Preset scene: chessboard, fisheye-chessboard, small-baseline, leaflet-pairs, canopy, drought,
    /// leaf-movement, plate, cylinder-target.
    #[arg(long)]
    pub preset: Option<String>,
    /// Output folder (created if missing).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Seed of every random choice (poses, textures, noise); the same seed gives the same
    /// files bit for bit. Default: 1 for presets, the scene file's seed otherwise.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Supersampling: N×N samples per pixel (anti-aliasing). Default 4 (16 samples).
    #[arg(long, default_value_t = 4)]
    pub samples: u32,
    /// Standard deviation of additive Gaussian noise, in 8-bit gray levels. Default 0.
    #[arg(long, default_value_t = 0.0)]
    pub noise_sigma: f64,
    /// Shot noise: variance = gain × signal, in 8-bit levels. Default 0 (none).
    #[arg(long, default_value_t = 0.0)]
    pub shot_noise_gain: f64,
    /// Vignetting: brightness falls as 1 − a·(r/r_corner)²; also writes flat_field.png.
    /// Default 0 (none).
    #[arg(long, default_value_t = 0.0)]
    pub vignetting: f64,
    /// Near-infrared gray images (leaves bright, soil and water dark) instead of RGB.
    #[arg(long)]
    pub nir: bool,
    /// Write JPEG (quality 95) instead of PNG images.
    #[arg(long)]
    pub jpeg: bool,
    /// canopy preset: mean leaflet zenith angle (°) of the normal distribution it is drawn
    /// from (clipped to 0°..85°). Default 45.
    #[arg(long, default_value_t = 45.0)]
    pub zenith_mean_deg: f64,
    /// canopy preset: standard deviation of the leaflet zenith (°). Default 15.
    #[arg(long, default_value_t = 15.0)]
    pub zenith_sd_deg: f64,
    /// small-baseline preset: stage step between frames (mm). Default 2 (u_x 4.5–9 px per
    /// frame); 0.2 keeps u_x within 0.45–0.9 px/frame.
    #[arg(long, default_value_t = 2.0)]
    pub step_mm: f64,
}

/// Colour maps for previews of float maps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ColormapArg {
    /// Perceptually uniform, dark blue (low) to yellow (high).
    Viridis,
    /// Black (low) to white (high), written as an 8-bit gray image.
    Gray,
}

/// `phyllo convert`.
#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// Input image (format recognised from its content).
    pub input: PathBuf,
    /// Output image; the format follows the extension: .png, .jpg, .tif, .pgm, .pfm.
    pub output: PathBuf,
    /// Value range mapped onto the 8-bit output, as MIN:MAX in the input's units (e.g. px of
    /// disparity). Only used when the input's values do not fit the output format (float or
    /// 16-bit into PNG/JPEG/8-bit PGM). Default: the input's finite minimum and maximum.
    #[arg(long, value_parser = parse_range)]
    pub range: Option<(f32, f32)>,
    /// Colour map for float maps written to an 8-bit format. Default: viridis; unknown
    /// (NaN, ±inf) pixels are black.
    #[arg(long, value_enum, default_value_t = ColormapArg::Viridis)]
    pub colormap: ColormapArg,
    /// Treat +inf as unknown and write it as NaN (Middlebury PFM → phyllo's convention).
    #[arg(long)]
    pub inf_to_nan: bool,
}

/// `phyllo info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// Image files to describe.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
}

/// A left-right tolerance (px), `None` when off.
pub type Tolerance = Option<f32>;

/// Parses a left-right tolerance: a number of pixels, or `off`.
pub fn parse_tolerance(s: &str) -> Result<Tolerance, String> {
    match s {
        "off" | "none" => Ok(None),
        v => v
            .parse::<f32>()
            .map(Some)
            .map_err(|_| format!("'{v}': a number of pixels or 'off'")),
    }
}

/// Parses `N` comma-separated finite numbers.
pub fn numbers<const N: usize>(spec: &str) -> Result<[f64; N], String> {
    let bad = || format!("'{spec}': expected {N} comma-separated finite numbers");
    let v: Vec<f64> = spec
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    let arr: [f64; N] = v.try_into().map_err(|_| bad())?;
    if arr.iter().any(|x| !x.is_finite()) {
        return Err(bad());
    }
    Ok(arr)
}

/// Parses `X0,Y0,X1,Y1`.
pub fn four(s: &str) -> Result<[f64; 4], String> {
    numbers::<4>(s)
}

/// Parses `X,Y,Z`.
pub fn three(s: &str) -> Result<[f64; 3], String> {
    numbers::<3>(s)
}

/// Parses `MIN:MAX` with MIN < MAX, both finite.
pub fn parse_range(s: &str) -> Result<(f32, f32), String> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("{s:?} is not MIN:MAX"))?;
    let lo: f32 = a
        .trim()
        .parse()
        .map_err(|_| format!("{a:?} is not a number"))?;
    let hi: f32 = b
        .trim()
        .parse()
        .map_err(|_| format!("{b:?} is not a number"))?;
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(format!("range {s:?} needs finite MIN < MAX"));
    }
    Ok((lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tolerances_and_numbers() {
        assert_eq!(parse_tolerance("off"), Ok(None));
        assert_eq!(parse_tolerance("1.5"), Ok(Some(1.5)));
        assert!(parse_tolerance("wide").is_err());
        assert_eq!(three("0, -1,0"), Ok([0.0, -1.0, 0.0]));
        assert!(four("1,2,3").is_err() && three("1,2,nan").is_err());
    }

    #[test]
    fn ranges() {
        assert_eq!(parse_range("0:255"), Ok((0.0, 255.0)));
        assert_eq!(parse_range("-1.5: 2"), Ok((-1.5, 2.0)));
        assert!(parse_range("3:1").is_err());
        assert!(parse_range("nan:1").is_err());
        assert!(parse_range("12").is_err());
    }

    #[test]
    fn clap_definition_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}
