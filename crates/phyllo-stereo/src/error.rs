//! The one error type of `phyllo-stereo`.

/// Everything that can go wrong in `phyllo-stereo`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StereoError {
    /// The two images differ in size.
    #[error("the left image is {}×{} px and the right {}×{} px: a stereo pair must have one size", left.0, left.1, right.0, right.1)]
    SizeMismatch {
        /// Left (width, height).
        left: (usize, usize),
        /// Right (width, height).
        right: (usize, usize),
    },
    /// The window does not fit in the image.
    #[error("the {}×{} px window is larger than the {}×{} px image", window.0, window.1, image.0, image.1)]
    WindowTooLarge {
        /// Window (width, height).
        window: (usize, usize),
        /// Image (width, height).
        image: (usize, usize),
    },
    /// The disparity range does not fit in the image.
    #[error("the disparity range {min}..{max} px is wider than the {width} px image allows")]
    RangeTooWide {
        /// Smallest disparity.
        min: i32,
        /// Largest disparity.
        max: i32,
        /// Image width.
        width: usize,
    },
    /// A parameter is out of range.
    #[error("invalid {name} = {value}: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: String,
        /// Its value.
        value: f64,
        /// What is required.
        reason: &'static str,
    },
    /// An input image holds NaN or infinite values.
    #[error("the {image} image holds NaN or infinite values")]
    NonFinite {
        /// "left" or "right".
        image: &'static str,
    },
    /// The caller asked the match to stop ([`match_views`](crate::matcher::match_views)).
    #[error("the match was cancelled")]
    Cancelled,
    /// An image filter refused its input (after the checks above, an internal error).
    #[error(transparent)]
    Image(#[from] phyllo_image::ImageError),
    /// A camera or rig problem.
    #[error(transparent)]
    Camera(#[from] phyllo_camera::CameraError),
}

/// Result alias of `phyllo-stereo`.
pub type Result<T, E = StereoError> = std::result::Result<T, E>;
