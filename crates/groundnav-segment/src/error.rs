//! The error type of this crate.

/// Everything that can go wrong when segmenting a frame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SegmentError {
    /// The image is smaller than the stage can work on.
    #[error("image is {width}x{height} pixels; this stage needs at least {min_width}x{min_height}")]
    ImageTooSmall {
        /// Width of the offending image, pixels.
        width: u32,
        /// Height of the offending image, pixels.
        height: u32,
        /// Smallest accepted width, pixels.
        min_width: u32,
        /// Smallest accepted height, pixels.
        min_height: u32,
    },
    /// Two inputs that must describe the same pixel grid do not.
    #[error(
        "{what} is {got_width}x{got_height} pixels but the frame is {want_width}x{want_height}"
    )]
    SizeMismatch {
        /// Which input had the wrong size.
        what: &'static str,
        /// Its width, pixels.
        got_width: u32,
        /// Its height, pixels.
        got_height: u32,
        /// The frame's width, pixels.
        want_width: u32,
        /// The frame's height, pixels.
        want_height: u32,
    },
    /// A parameter is outside the range the algorithm accepts.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParameter {
        /// The parameter's field name.
        name: &'static str,
        /// Why it was rejected.
        reason: String,
    },
    /// A label map is not a dense labelling `0..count`.
    #[error("invalid label map: {0}")]
    InvalidLabels(String),
    /// A dataset could not be read.
    #[error("dataset: {0}")]
    Dataset(String),
    /// A trained model does not fit the features (wrong dimension, version, ...).
    #[error("model problem: {0}")]
    Model(String),
    /// The deadline of [`crate::Segmenter::segment_within`] passed before the mask was done.
    #[error("segmentation stopped at its deadline ({stage})")]
    DeadlinePassed {
        /// The stage it stopped before.
        stage: &'static str,
    },
}

/// Shorthand for results of this crate.
pub type Result<T, E = SegmentError> = std::result::Result<T, E>;

pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> SegmentError {
    SegmentError::InvalidParameter {
        name,
        reason: reason.into(),
    }
}
