//! `phyllo-camera`: the camera model of phyllo, rigs of cameras, and rig files.
//!
//! - [`Camera`]: pinhole intrinsics (fx, fy, cx, cy, skew, in px) with Brown–Conrady
//!   distortion (k1, k2, p1, p2, k3; OpenCV's definition) for an image of a given size;
//!   projection, unprojection to rays, iterative undistortion.
//! - [`corners`]: sub-pixel refinement of chessboard corners.
//! - [`zhang`]: homographies and Zhang's closed-form intrinsics and poses (calibration start).
//! - [`StereoRig`]: two cameras and the pose `right_from_left` (rotation, translation in mm).
//! - [`rigfile`]: phyllo's TOML rig format, OpenCV's FileStorage YAML/XML (M1 D1 M2 D2 R T,
//!   or `camera_matrix`/`distortion_coefficients`), Middlebury `calib.txt` ([`middlebury`]);
//!   [`opencv_storage`] reads and writes the FileStorage syntax.
//! - [`board`]: chessboards and their detection; [`calibrate`]: single-camera and stereo
//!   calibration with parameter standard deviations; [`rectify`]: Bouguet rectification, remap
//!   tables, undistortion, the stage rig and its scan-line angle.
//! - Internal: `model` ([`Camera`], [`Intrinsics`], [`Distortion`]), `stereo` ([`StereoRig`]),
//!   `lm` (block-structured Levenberg–Marquardt), `error` ([`CameraError`]).
//!
//! Frames follow OpenCV: x right, y down, z forward (optical axis), lengths in mm. Pixel
//! `(u, v)` has its centre at image coordinates `(u, v)`.
//!
//! ```
//! use nalgebra::Vector3;
//! use phyllo_camera::{Camera, Distortion, Intrinsics};
//!
//! let cam = Camera::new(640, 480, Intrinsics::new(500.0, 500.0, 319.5, 239.5), Distortion::NONE).unwrap();
//! let (u, v) = cam.project(&Vector3::new(10.0, -5.0, 1000.0)).unwrap();
//! assert!((u - 324.5).abs() < 1e-12 && (v - 237.0).abs() < 1e-12);
//! let ray = cam.ray(u, v).unwrap();
//! assert!((ray.x / ray.z - 0.01).abs() < 1e-12);
//! ```

pub mod board;
pub mod calibrate;
pub mod corners;
mod error;
mod lm;
pub mod middlebury;
mod model;
pub mod opencv_storage;
pub mod rectify;
pub mod residuals;
pub mod rigfile;
mod stereo;
pub mod zhang;

pub use error::{CameraError, Result};
pub use model::{Camera, Distortion, Intrinsics, LensModel};
pub use stereo::StereoRig;

/// Reads a text file of at most `max_bytes`; errors name the file.
pub(crate) fn read_text_limited(path: &std::path::Path, max_bytes: u64) -> Result<String> {
    phyllo_image::io::read_text_limited(path, max_bytes).map_err(|source| CameraError::Io {
        path: path.to_path_buf(),
        source,
    })
}
