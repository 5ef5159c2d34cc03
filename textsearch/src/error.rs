//! The crate's error type.

use thiserror::Error;

/// What went wrong in amb-textsearch. Every variant says what was wrong
/// with the input; nothing here panics on input.
#[derive(Debug, Error)]
pub enum TextError {
    /// A configuration field is out of range.
    #[error("invalid configuration: {field}: {reason}")]
    InvalidConfig {
        /// The field, e.g. `"MserConfig::delta"`.
        field: String,
        /// Why it is invalid.
        reason: String,
    },
    /// An input (image, quadrilateral, word list, training set) is unusable.
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// The OCR engine failed (it could not start, or it failed on an image).
    #[error("OCR failed: {0}")]
    Ocr(String),
    /// A dictionary could not be read or parsed.
    #[error("dictionary {path}: {reason}")]
    Dictionary {
        /// The file, or a description of the source.
        path: String,
        /// What was wrong.
        reason: String,
    },
    /// A gaze or pose target cannot be reached within the joint limits.
    #[error("unreachable: {what} (residual {residual})")]
    Unreachable {
        /// What was asked for.
        what: String,
        /// How far the best reachable answer is (pixels for a gaze).
        residual: f64,
    },
    /// A classifier was asked to classify without any words to go on.
    #[error("no words to classify")]
    NoWords,
    /// A device of `amb-hw` failed.
    #[error(transparent)]
    Hw(#[from] amb_hw::HwError),
}
