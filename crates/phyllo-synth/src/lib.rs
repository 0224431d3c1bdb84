//! `phyllo-synth`: synthetic plant scenes with exact ground truth.
//!
//! A measuring tool is only as trustworthy as its validation; this crate renders scenes whose
//! geometry is known exactly (leaves, discs, chessboards, reference plates) through phyllo's
//! camera model, and writes beside every image its depth, disparity, object labels and a
//! table of each object's normal, zenith, azimuth and true 3D area.
//!
//! - [`shape`]: surfaces in their own frame (polygons, bent polygons, discs, rectangles).
//! - [`texture`]: procedural appearance bound to the surface (noise, veins, dots, checkers).
//! - [`scene`]: objects in the world (x east, y north, z up, mm), light, ray tracing via a
//!   bounding-volume hierarchy.
//! - [`render`]: supersampled Lambertian rendering and per-pixel ground truth.
//! - [`presets`] and [`output`]: ready-made scenes and the files written for them.
//! - [`scenefile`]: scenes from TOML files; [`rng`]: the seeded draws (normal, von Mises).
//! - Internal: `error` ([`SynthError`]).
//!
//! ```
//! use phyllo_synth::presets::small_baseline;
//! use phyllo_synth::render::{render, RenderSettings};
//!
//! let shot = small_baseline(7, 2, 2.0).unwrap();
//! let mut settings = RenderSettings::default();
//! settings.samples_per_axis = 1;
//! let r = render(&shot.scene, &shot.views[0].1, &settings);
//! assert!(r.depth_mm.as_slice().iter().all(|z| z.is_finite() && *z > 150.0));
//! ```

mod error;
pub mod output;
pub mod presets;
pub mod render;
pub mod rng;
pub mod scene;
pub mod scenefile;
pub mod shape;
pub mod texture;

pub use error::{Result, SynthError};
