//! `phyllo-stereo`: correlation stereo on rectified pairs and triangulation.
//!
//! - [`matcher`]: block matching with the dissertation's C2 criterion (also ZNCC, SAD), parabola
//!   sub-pixel refinement and the left-right check in one disparity space; disparity and
//!   confidence maps. Each pixel's pass over the disparities runs with AVX2 where the CPU has
//!   it (picked at run time, bit-identical to the portable pass).
//! - [`reference`](mod@reference): a deliberately direct implementation of the same matcher, the yardstick of
//!   the fast one's tests.
//! - [`triangulate`]: disparity → depth and point maps for rectified rigs (Z = f·b/(d + doffs)),
//!   and the two-ray triangulation of a general rig (Biskup 2009, §1.2.4).
//! - Internal: `error` ([`StereoError`]).
//!
//! ```
//! use phyllo_image::GrayF32;
//! use phyllo_stereo::matcher::{match_pair, DisparitySpan, MatchParams};
//!
//! // A textured image and its copy shifted 5 px to the left: disparity 5.
//! let tex = |x: usize, y: usize| {
//!     let (x, y) = (x as f32, y as f32);
//!     100.0 + 30.0 * (0.7 * x + 0.3 * y).sin() + 20.0 * (0.23 * x - 0.9 * y).sin() + 10.0 * (1.9 * x).sin()
//! };
//! let left = GrayF32::from_fn(96, 40, |x, y| tex(x, y));
//! let right = GrayF32::from_fn(96, 40, |x, y| tex(x + 5, y));
//! let params = MatchParams { disparities: DisparitySpan::new(0, 15), ..MatchParams::default() };
//! let d = match_pair(&left, &right, &params).unwrap();
//! assert!((d.disparity[(50, 20)] - 5.0).abs() < 0.1, "{}", d.disparity[(50, 20)]);
//! ```

mod error;
pub mod matcher;
pub mod reference;
pub mod triangulate;

pub use error::{Result, StereoError};

/// Number of threads the matcher runs on (rayon's pool; `RAYON_NUM_THREADS` sets it).
pub fn threads() -> usize {
    rayon::current_num_threads()
}
