//! The one error type of `phyllo-flow`.

/// Everything that can go wrong in `phyllo-flow`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FlowError {
    /// Two images that must have one size differ.
    #[error("the images are {}×{} px and {}×{} px: they must have one size", a.0, a.1, b.0, b.1)]
    SizeMismatch {
        /// First (width, height).
        a: (usize, usize),
        /// Second (width, height).
        b: (usize, usize),
    },
    /// The integration window does not fit in the image.
    #[error("the {}×{} px window is larger than the {}×{} px image", window.0, window.1, image.0, image.1)]
    WindowTooLarge {
        /// Window (width, height).
        window: (usize, usize),
        /// Image (width, height).
        image: (usize, usize),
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
    /// Flow needs at least 3 frames.
    #[error("{got} frame(s) given: small-baseline flow needs 3 or 5 frames")]
    TooFewFrames {
        /// Frames given.
        got: usize,
    },
    /// No optimized filters for this number of frames.
    #[error("{got} frames given: phyllo has optimized derivative filters for 3 and 5 frames only")]
    FrameCount {
        /// Frames given.
        got: usize,
    },
    /// A frame differs in size from the first.
    #[error("frame {index} is {}×{} px but frame 0 is {}×{} px: all frames must have one size", size.0, size.1, first.0, first.1)]
    FrameSize {
        /// Index of the frame.
        index: usize,
        /// Its size.
        size: (usize, usize),
        /// The first frame's size.
        first: (usize, usize),
    },
    /// A frame holds NaN or infinite values.
    #[error("frame {index} holds NaN or infinite values")]
    NonFiniteFrame {
        /// Index of the frame.
        index: usize,
    },
    /// An image filter refused its input (after the checks above, an internal error).
    #[error(transparent)]
    Image(#[from] phyllo_image::ImageError),
}

/// Result alias of `phyllo-flow`.
pub type Result<T, E = FlowError> = std::result::Result<T, E>;
