//! phyllo measures the 3D structure of plants from images: leaf angles of single plants and
//! canopies from a calibrated stereo rig, depth from small-baseline image sequences, and the
//! 3D surface area and growth of leaf discs in automated screening (Biskup 2009).
//!
//! This crate is the one API that the `phyllo` command, the screening workers and any binding
//! call. It re-exports the algorithm crates and holds the pipelines that join them. So far:
//!
//! - [`image`]: the image layer ([`phyllo_image`]): types, I/O, colour, filters, resampling.
//! - [`camera`]: camera model, stereo rigs, rig files ([`phyllo_camera`]).
//! - [`synth`]: synthetic scenes with exact ground truth ([`phyllo_synth`]).
//! - [`calibration`]: chessboard images → calibrated camera or stereo rig, with a report.
//! - [`stereo`]: a pair (and a rig) → rectified pair → disparity, confidence, depth, points.
//! - [`stereo_match`], [`geometry`]: the matcher and triangulation ([`phyllo_stereo`]), point
//!   clouds ([`phyllo_geometry`]).
//! - [`segment`]: foliage masks and Felzenszwalb segmentation ([`phyllo_segment`]).
//! - [`leaf`]: planes, angles and 3D areas of labelled leaf patches.
//! - [`analysis`]: leaf-angle distributions, KS tests, periods ([`phyllo_analysis`]).
//! - [`inspect`]: what is in an image file (size, type, value range, unknown pixels, hash).
//! - [`preview`]: colour-mapped 8-bit previews of float maps (disparity, depth).
//! - [`flow`]: 3 or 5 stage frames → small-baseline flow, depth, points.
//! - [`mosaic`]: a views file of a pan/tilt head → world-frame cloud, block-mean mesh, height map.
//! - [`discs`]: a leaf-disc stereo pair → A2D and A3D per disc (GROWSCREEN 3D).
//! - [`campaign`]: layout, captures and a set-up profile → observations, growth, statistics.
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

pub use phyllo_analysis as analysis;
pub use phyllo_camera as camera;
pub use phyllo_geometry as geometry;
pub use phyllo_image as image;
pub use phyllo_segment as segment;
pub use phyllo_stereo as stereo_match;
pub use phyllo_synth as synth;

pub mod calibration;
pub mod campaign;
pub mod discs;
pub mod flow;
pub mod inspect;
pub mod leaf;
pub mod mosaic;
pub mod preview;
pub mod stereo;
