//! The crate's error type.

/// Why homing could not produce offsets it can stand behind. A homing run
/// never returns a confident wrong answer: when the evidence does not pin
/// the offsets down, the answer is one of these.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum HomingError {
    /// A configuration value is out of its valid range.
    #[error("invalid configuration: {field} = {value} ({reason})")]
    InvalidConfig {
        /// The field, e.g. `"PoseSetConfig::margin_px"`.
        field: &'static str,
        /// The offending value, formatted.
        value: String,
        /// What the valid range is.
        reason: &'static str,
    },
    /// An input (model, joint list, measurement) is unusable.
    #[error("invalid input to {stage}: {reason}")]
    InvalidInput {
        /// The stage that rejected it, e.g. `"exploratory space"`.
        stage: &'static str,
        /// What was wrong.
        reason: String,
    },
    /// A command would leave the exploratory joint space (5.1.1); nothing
    /// was sent.
    #[error(
        "joint {joint:?}: target {position} rad is outside the exploratory range [{lower}, {upper}]"
    )]
    OutsideExploratorySpace {
        /// Joint name.
        joint: String,
        /// The refused target (rad or m, encoder reading).
        position: f64,
        /// Exploratory lower limit (rad or m).
        lower: f64,
        /// Exploratory upper limit (rad or m).
        upper: f64,
    },
    /// The marker board was not seen anywhere in the neck's exploratory
    /// space (5.1.2).
    #[error("marker board not found after searching {poses} neck poses")]
    BoardNotFound {
        /// Neck poses searched.
        poses: usize,
    },
    /// The board was found but the neck servo could not bring its centre
    /// to the recorded position (5.1.2).
    #[error("neck servo failed: {reason}")]
    NeckServoFailed {
        /// What went wrong, with figures.
        reason: String,
    },
    /// The hand was not found at any exploratory pose or fallback pose
    /// (5.1.3, 5.1.4).
    #[error("hand not seen at {poses} exploratory pose(s)")]
    HandNotSeen {
        /// Poses tried.
        poses: usize,
    },
    /// Wrist-axis measurements disagreed with the commanded motion more than
    /// allowed, after the allowed retries (5.1.5).
    #[error("wrist measurement of joint {joint:?} inconsistent: {reason}")]
    InconsistentWrist {
        /// The wrist joint being measured.
        joint: String,
        /// What disagreed, with figures.
        reason: String,
    },
    /// The calibration's minimum does not pin the offsets down (5.1.6):
    /// another minimum explains the measurements almost as well, or the
    /// best one explains them badly.
    #[error("offsets not unique enough to trust: {reason}")]
    NotUnique {
        /// Figures: residuals of the best and the competing minimum, and
        /// their distance.
        reason: String,
    },
    /// A saved result (e.g. a [`HandReference`](crate::measure::HandReference))
    /// could not be written or read.
    #[error("{path}: {reason}")]
    Persist {
        /// The file or folder.
        path: String,
        /// What went wrong.
        reason: String,
    },
    /// An error from the robot.
    #[error(transparent)]
    Hw(#[from] amb_hw::HwError),
    /// An error from a Chapter 4 stage (wave detection, tracking, model).
    #[error(transparent)]
    Kinid(#[from] amb_kinid::KinidError),
}
