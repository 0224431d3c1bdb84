//! Errors of the light model.

use thiserror::Error;

/// What went wrong, naming the field or value.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum LightError {
    /// A time that cannot be read, or has no zone.
    #[error("time '{text}': {reason}")]
    Time {
        /// The text as given.
        text: String,
        /// Why it was refused.
        reason: String,
    },
    /// A site, setting or value out of its range.
    #[error("{field}: {reason}")]
    Invalid {
        /// The field.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A fit that did not give a usable answer.
    #[error("fit of {model}: {reason}")]
    Fit {
        /// The model.
        model: String,
        /// Why.
        reason: String,
    },
}

impl LightError {
    /// An invalid value.
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Results of this crate.
pub type Result<T> = std::result::Result<T, LightError>;
