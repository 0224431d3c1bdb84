//! The one error type of `phyllo-camera`.

use std::path::PathBuf;

/// Everything that can go wrong in `phyllo-camera`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CameraError {
    /// A camera or rig parameter is out of range (NaN, non-positive focal length, …).
    #[error("invalid {name} = {value}: {reason}")]
    InvalidParameter {
        /// The parameter, e.g. `fx_px` or `cameras[1].k1`.
        name: String,
        /// The value given.
        value: f64,
        /// What is required.
        reason: &'static str,
    },
    /// A rig file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// A rig file is not valid (syntax, missing key, wrong value).
    #[error("{}: {reason}", path.display())]
    RigFile {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the key.
        reason: String,
    },
    /// A calibration could not be computed from the views given.
    #[error("{reason}")]
    Calibration {
        /// What is wrong with the views, naming the view.
        reason: String,
    },
}

/// Result alias of `phyllo-camera`.
pub type Result<T, E = CameraError> = std::result::Result<T, E>;

pub(crate) fn check_finite(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(CameraError::InvalidParameter {
            name: name.to_string(),
            value,
            reason: "must be finite",
        })
    }
}
