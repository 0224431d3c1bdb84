//! phyllo measures the 3D structure of plants from images: leaf angles of single plants and
//! canopies from a calibrated stereo rig, depth from small-baseline image sequences, and the
//! 3D surface area and growth of leaf discs in automated screening. It implements the methods
//! of B. Biskup, *Determination of structural parameters of single plants and canopies using
//! 3D techniques*, PhD dissertation, University of Bonn / Forschungszentrum Jülich, 2009 —
//! "the dissertation" (and, in older comments, "the seed") in these docs.
//!
//! This crate is the one API that the `phyllo` command, the screening platform's workers and
//! the Python package call. Every workflow has the same shape ([`workflow`]): a `Config`
//! (serde, the dissertation's defaults, [`workflow::Settings::validate`]), a `run(input,
//! &config, progress)` and a report that writes its own files ([`workflow::Report`]), with
//! one error type ([`Error`]) and one progress and cancellation hook ([`progress`]).
//!
//! Workflows:
//! - [`calibration`]: chessboard images → calibrated camera or stereo rig, with a report.
//! - [`rectification`]: a pair and a rig file → rectified pair; the stage's scan-line angle.
//! - [`stereo`]: the one stereo pipeline ([`stereo::StereoPair`]) and `phyllo disparity` /
//!   `phyllo reconstruct`: disparity, confidence, depth, point clouds.
//! - [`leaf_angles`]: stereo pairs → leaf patches, their zenith, azimuth and 3D area, and the
//!   area-weighted distributions.
//! - [`analyze`]: leaf-angle tables → group distributions, KS tests, time series, periods,
//!   Monte-Carlo resampling.
//! - [`flow_depth`]: 3 or 5 stage frames → small-baseline flow, depth, points.
//! - [`mosaic`]: a views file of a pan/tilt head → world-frame cloud, block-mean mesh, height
//!   map.
//! - [`campaign`]: a leaf-disc campaign → observations, growth, statistics (GROWSCREEN 3D);
//!   [`discs`]: one pair's discs (A2D, A3D).
//! - [`synthetic`]: synthetic scenes with exact ground truth.
//! - [`demo`]: the main job on built-in data: two synthetic canopies measured end to end.
//!
//! Building blocks: [`leaf`] (patch planes, angles, filters, overlays), [`formats`] (every
//! CSV and JSON table phyllo reads or writes, reader beside writer), [`files`] (reading
//! inputs, hashing, writing outputs), [`plot`] (SVG plots), [`preview`] (colour-mapped
//! previews), [`inspect`] (what is in an image file), [`bench`] (benchmark harnesses).
//!
//! Re-exported algorithm crates: [`image`] ([`phyllo_image`]), [`camera`] ([`phyllo_camera`]),
//! [`stereo_match`] ([`phyllo_stereo`]), [`flow`] ([`phyllo_flow`]), [`geometry`]
//! ([`phyllo_geometry`]), [`segment`] ([`phyllo_segment`]), [`analysis`]
//! ([`phyllo_analysis`]), [`synth`] ([`phyllo_synth`]).
//!
//! ```
//! use phyllo::image::GrayF32;
//! use phyllo::preview::{Colormap, preview};
//!
//! let disparity = GrayF32::from_fn(16, 8, |x, _| if x == 0 { f32::NAN } else { x as f32 });
//! let (rgb, range) = preview(&disparity, Colormap::Viridis, None);
//! assert_eq!(range, Some((1.0, 15.0)));
//! assert_eq!(rgb[(0, 0)], [0, 0, 0]); // unknown pixels are black
//! ```
//!
//! A workflow, with its settings from TOML:
//!
//! ```
//! use phyllo::workflow::Settings;
//! use phyllo::leaf_angles::LeafAngleConfig;
//!
//! let text = "[filters]\nmax_zenith_deg = 70\n[matching]\ndisparities = \"150:450\"\n";
//! let config = LeafAngleConfig::from_toml(text, "leaf.toml".as_ref()).unwrap();
//! assert_eq!(config.filters.max_zenith_deg, 70.0);
//! let bad = LeafAngleConfig::from_toml("[filters]\nmax_zenit_deg = 70\n", "leaf.toml".as_ref());
//! let chain = std::iter::successors(
//!     bad.as_ref().err().map(|e| e as &dyn std::error::Error),
//!     |e| e.source(),
//! )
//! .map(|e| e.to_string())
//! .collect::<Vec<_>>()
//! .join(": ");
//! assert!(chain.contains("leaf.toml") && chain.contains("max_zenit_deg"), "{chain}");
//! ```

pub use phyllo_analysis as analysis;
pub use phyllo_camera as camera;
pub use phyllo_flow as flow;
pub use phyllo_geometry as geometry;
pub use phyllo_image as image;
pub use phyllo_light as light_model;
pub use phyllo_segment as segment;
pub use phyllo_stereo as stereo_match;
pub use phyllo_synth as synth;

pub mod analyze;
pub mod bench;
pub mod calibration;
pub mod campaign;
pub mod demo;
pub mod discs;
pub mod downsample;
mod error;
pub mod files;
pub mod flow_depth;
pub mod formats;
pub mod growth_window;
pub mod inspect;
pub mod leaf;
pub mod leaf_angles;
pub mod light;
pub mod mosaic;
pub mod orientation;
pub mod plot;
pub mod preview;
pub mod progress;
pub mod rectification;
pub mod stereo;
pub mod synthetic;
pub mod workflow;

pub use error::{Error, Result};
