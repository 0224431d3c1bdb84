//! The one error type of the `phyllo` facade.
//!
//! Errors of the algorithm crates pass through unchanged (they already name their file,
//! parameter or frame); the facade adds what only it knows — which file a table or settings
//! file came from and on which line, which configuration key holds a bad value, which two
//! inputs do not fit together — and keeps the cause as the error's source, so that a caller
//! that walks [`std::error::Error::source`] (the `phyllo` command prints each as "caused by")
//! sees the whole chain.

use std::path::PathBuf;

/// What can go wrong in a workflow of the `phyllo` facade.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An image could not be read, written or processed (the error names the file).
    #[error(transparent)]
    Image(#[from] phyllo_image::ImageError),
    /// Camera model, rig file or calibration error.
    #[error(transparent)]
    Camera(#[from] phyllo_camera::CameraError),
    /// The stereo matcher refused its input.
    #[error(transparent)]
    Stereo(#[from] phyllo_stereo::StereoError),
    /// The small-baseline flow refused its input.
    #[error(transparent)]
    Flow(#[from] phyllo_flow::FlowError),
    /// The leaf-disc segmentation refused its input.
    #[error(transparent)]
    Discs(#[from] phyllo_segment::discs::DiscError),
    /// A point cloud or mesh file could not be read or written.
    #[error(transparent)]
    Ply(#[from] phyllo_geometry::ply::PlyError),
    /// A synthetic scene could not be built or written.
    #[error(transparent)]
    Synth(#[from] phyllo_synth::SynthError),
    /// Light-model error (sun, fits, statistics).
    #[error(transparent)]
    Light(#[from] phyllo_light::LightError),
    /// A file or folder could not be read, written or created.
    #[error("cannot {action} {}", path.display())]
    Io {
        /// "read", "write", "create" or "list".
        action: &'static str,
        /// The file or folder.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// A settings file (TOML) or JSON input does not parse or has an unknown key; the source
    /// names the line and key.
    #[error("{}: not a valid {what}", path.display())]
    Settings {
        /// The file.
        path: PathBuf,
        /// What the file should hold, e.g. "leaf-angle settings file".
        what: &'static str,
        /// The parser's message (line, column, key).
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A table or document could not be encoded (an internal limit of the encoder).
    #[error("cannot encode {what}")]
    Encode {
        /// What was being encoded.
        what: String,
        /// The encoder's message.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A row of a CSV table is wrong.
    #[error("{}: line {line}: {reason}", path.display())]
    Table {
        /// The table.
        path: PathBuf,
        /// The 1-based line (1 is the header).
        line: u64,
        /// What is wrong, naming the column.
        reason: String,
    },
    /// A configuration value is out of range or missing.
    #[error("{key}: {reason}")]
    Config {
        /// The key, as in the settings file (`filters.max_zenith_deg`, `window`).
        key: String,
        /// What is wrong and what is required.
        reason: String,
    },
    /// Two inputs that must have one size do not.
    #[error("{a} is {}×{} px but {b} is {}×{} px: {rule}", a_size.0, a_size.1, b_size.0, b_size.1)]
    SizeMismatch {
        /// The first input.
        a: String,
        /// Its size (px).
        a_size: (usize, usize),
        /// The second input.
        b: String,
        /// Its size (px).
        b_size: (usize, usize),
        /// The rule, e.g. "a stereo pair must have one size".
        rule: &'static str,
    },
    /// The inputs hold nothing to measure, or too little (stated in words).
    #[error("{0}")]
    Input(String),
    /// A step of a workflow failed; the source says why.
    #[error("{task}")]
    During {
        /// The step, naming its input ("leaf angles of pairs/t0_left.png").
        task: String,
        /// Why it failed.
        #[source]
        source: Box<Error>,
    },
    /// The caller cancelled the run (see [`crate::progress::Progress::cancelled`]).
    #[error("cancelled")]
    Cancelled,
}

impl Error {
    /// An [`Error::Config`] for `key`.
    pub fn config(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Config {
            key: key.into(),
            reason: reason.into(),
        }
    }

    /// This error as the cause of a failed step `task`.
    pub fn during(self, task: impl Into<String>) -> Self {
        Self::During {
            task: task.into(),
            source: Box::new(self),
        }
    }

    /// An [`Error::Io`] for `path`.
    pub fn io(action: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            action,
            path: path.into(),
            source,
        }
    }

    /// An [`Error::Table`] at `line` of `path`.
    pub fn table(path: impl Into<PathBuf>, line: u64, reason: impl Into<String>) -> Self {
        Self::Table {
            path: path.into(),
            line,
            reason: reason.into(),
        }
    }
}

/// Result alias of the facade.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Reads a file as text; the error names it.
pub(crate) fn read_text(path: &std::path::Path) -> Result<String> {
    phyllo_image::io::read_text_limited(path, crate::formats::MAX_TEXT_FILE_BYTES)
        .map_err(|e| Error::io("read", path, e))
}

/// Writes a file; the error names it.
pub(crate) fn write_file(path: &std::path::Path, bytes: impl AsRef<[u8]>) -> Result<()> {
    std::fs::write(path, bytes).map_err(|e| Error::io("write", path, e))
}

/// Creates a folder and its parents; the error names it.
pub(crate) fn create_dir(path: &std::path::Path) -> Result<()> {
    std::fs::create_dir_all(path).map_err(|e| Error::io("create", path, e))
}

/// Creates the folder a file goes into.
pub(crate) fn create_parent(path: &std::path::Path) -> Result<()> {
    match path.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(p) => create_dir(p),
        None => Ok(()),
    }
}
