//! The one error type of `phyllo-synth`.

use std::path::PathBuf;

/// Everything that can go wrong in `phyllo-synth`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SynthError {
    /// Writing an image failed.
    #[error(transparent)]
    Image(#[from] phyllo_image::ImageError),
    /// A camera or rig is invalid, or a rig file could not be written.
    #[error(transparent)]
    Camera(#[from] phyllo_camera::CameraError),
    /// A file or folder could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// A ground-truth file could not be encoded.
    #[error("{}: {reason}", path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A scene file is not valid (syntax, missing key, wrong value).
    #[error("{}: {reason}", path.display())]
    SceneFile {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the key.
        reason: String,
    },
    /// No preset has this name.
    #[error("unknown preset {name:?} (available: {available})")]
    UnknownPreset {
        /// The name asked for.
        name: String,
        /// The names that exist.
        available: String,
    },
    /// A preset could not place its objects (e.g. no board pose keeps all corners in view).
    #[error("preset {preset}: {reason}")]
    Placement {
        /// The preset.
        preset: &'static str,
        /// What failed.
        reason: String,
    },
}

/// Result alias of `phyllo-synth`.
pub type Result<T, E = SynthError> = std::result::Result<T, E>;
