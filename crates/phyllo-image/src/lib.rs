//! `phyllo-image`: the image layer of phyllo.
//!
//! Everything else in phyllo stands on these pieces:
//!
//! - [`Image`]: contiguous, row-major pixels of any [`Pixel`] type (gray `u8`/`u16`/`f32`,
//!   RGB, masks as `bool`, labels as `u32`), with cheap [`ImageView`]s of sub-rectangles.
//! - [`io`]: PNG, JPEG, TIFF, PGM and PFM, read and write, with the image size checked against
//!   [`io::ReadLimits`] before any pixel buffer is allocated.
//! - [`color`]: RGB → gray, RGB ↔ HSV.
//! - [`filter`]: Gaussian, box, disc median and mean, morphology, exact distance transform,
//!   normalized convolution.
//! - [`label`]: connected components; [`resample`]: bilinear sampling, remap, rotation.
//! - [`rng`]: the one seeded generator (SplitMix64) of every random algorithm in phyllo.
//! - Internal: `image` (the [`Image`] type), `error` ([`ImageError`]), `rows` (the row kernels
//!   the filters share), `testutil` (seeded random images for the unit tests).
//!
//! Conventions: pixel `(x, y)` is column `x`, row `y` from the top-left; its centre is at
//! coordinates `(x, y)`. Unknown values in float maps are NaN. Each filter documents its
//! border rule. Errors are [`ImageError`], which names the file or parameter at fault.
//!
//! ```
//! use phyllo_image::{GrayF32, filter::{median::median_disc, mean::mean_disc}};
//!
//! // A disparity map with a hole and an outlier, cleaned the way the dissertation does (§5.4).
//! let mut disparity = GrayF32::new(64, 48, 650.0);
//! disparity[(10, 10)] = f32::NAN;
//! disparity[(30, 20)] = 900.0;
//! let smooth = mean_disc(&median_disc(&disparity, 25), 15);
//! assert!(smooth.as_slice().iter().all(|&d| d == 650.0));
//! ```

pub mod color;
mod error;
pub mod filter;
mod image;
pub mod io;
pub mod label;
pub mod resample;
pub mod rng;
mod rows;
#[cfg(test)]
mod testutil;

pub use crate::error::{ImageError, Result};
pub use crate::image::{
    GrayF32, GrayU8, GrayU16, Image, ImageView, Mask, Pixel, Rect, RgbU8, ToF32,
};
pub use crate::io::DynImage;
