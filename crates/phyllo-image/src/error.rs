//! The one error type of `phyllo-image`.

use std::path::PathBuf;

/// Everything that can go wrong in `phyllo-image`.
///
/// Variants that concern a file carry its path; variants that concern an argument name it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImageError {
    /// The file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a valid image of its format (corrupt, truncated, bad header).
    #[error("{}: not a valid {format} file: {reason}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// The format it was read as (`PNG`, `JPEG`, `TIFF`, `PGM`, `PFM`).
        format: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The header declares more pixels than the configured limit; nothing was allocated.
    #[error(
        "{}: declared size {width}x{height} exceeds the limit of {limit_pixels} pixels \
         (raise it with ReadLimits::max_pixels if this image is genuine)",
        path.display()
    )]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Declared width in pixels.
        width: u64,
        /// Declared height in pixels.
        height: u64,
        /// The limit that was exceeded.
        limit_pixels: u64,
    },
    /// The header declares a width or height of zero.
    #[error("{}: image has zero size ({width}x{height})", path.display())]
    ZeroSized {
        /// The file.
        path: PathBuf,
        /// Declared width in pixels.
        width: u64,
        /// Declared height in pixels.
        height: u64,
    },
    /// The file format or its pixel layout is not supported.
    #[error("{}: unsupported: {reason}", path.display())]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// What is unsupported.
        reason: String,
    },
    /// The image could not be encoded in the requested format.
    #[error("{}: cannot write as {format}: {reason}", path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// The target format.
        format: &'static str,
        /// Why.
        reason: String,
    },
    /// Two images that must have the same size do not.
    #[error("size mismatch: {what}: expected {expected:?}, found {found:?} (width, height)")]
    SizeMismatch {
        /// Which images.
        what: &'static str,
        /// Size of the first image.
        expected: (usize, usize),
        /// Size of the other image.
        found: (usize, usize),
    },
    /// A buffer does not hold width × height pixels.
    #[error("buffer holds {found} pixels, but {width}x{height} needs {expected}")]
    BufferLength {
        /// Requested width.
        width: usize,
        /// Requested height.
        height: usize,
        /// width × height.
        expected: usize,
        /// Pixels in the buffer.
        found: usize,
    },
    /// A region of interest does not lie inside the image.
    #[error("region {rect:?} does not lie inside the {width}x{height} image")]
    RoiOutside {
        /// The requested region.
        rect: crate::Rect,
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
    /// A parameter is out of its valid range.
    #[error("invalid {name} = {value}: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// The value given, as text.
        value: String,
        /// What is required.
        reason: &'static str,
    },
}

/// Result alias of `phyllo-image`.
pub type Result<T, E = ImageError> = std::result::Result<T, E>;

pub(crate) fn invalid(
    name: &'static str,
    value: impl ToString,
    reason: &'static str,
) -> ImageError {
    ImageError::InvalidParameter {
        name,
        value: value.to_string(),
        reason,
    }
}
