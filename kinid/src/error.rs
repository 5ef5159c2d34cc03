//! The crate's error type.

/// Why a stage of the bootstrap could not produce a result it can stand
/// behind. Each variant names the stage and, where there is one, the joint.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum KinidError {
    /// A configuration value is out of its valid range.
    #[error("invalid configuration: {field} = {value} ({reason})")]
    InvalidConfig {
        /// The field, e.g. `"WaveConfig::amplitude"`.
        field: &'static str,
        /// The offending value, formatted.
        value: String,
        /// What the valid range is.
        reason: &'static str,
    },
    /// An input (image series, pose list, model) is unusable.
    #[error("invalid input to {stage}: {reason}")]
    InvalidInput {
        /// The stage that rejected it, e.g. `"wave detection"`.
        stage: &'static str,
        /// What was wrong.
        reason: String,
    },
    /// A joint named in a configuration or model is not one of the robot's.
    #[error("unknown joint {joint:?} in {stage}")]
    UnknownJoint {
        /// The stage, e.g. `"identification"`.
        stage: &'static str,
        /// The name given.
        joint: String,
    },
    /// The hand was not found after the allowed number of wave episodes.
    #[error(
        "hand not found after {episodes} wave episode(s) of joint {joint:?}: best block correlation {best_correlation:.2} < λ_hand"
    )]
    HandNotFound {
        /// The waved joint.
        joint: String,
        /// Episodes tried.
        episodes: usize,
        /// The highest `min(ρx, ρy)` of any block over all episodes.
        best_correlation: f64,
    },
    /// Visual servoing did not bring the hand within `ε_hand` of the image
    /// centre.
    #[error("centring failed after {steps} step(s): hand still {error_px:.1} px from the target")]
    CentringFailed {
        /// Steps made.
        steps: usize,
        /// Final distance to the target, pixels.
        error_px: f64,
    },
    /// Tracking of the hand was lost and could not be recovered.
    #[error("tracking lost during {stage} (joint {joint:?}): {reason}")]
    TrackingLost {
        /// The stage, e.g. `"hand model"` or `"sweep"`.
        stage: &'static str,
        /// The joint that was moving.
        joint: String,
        /// What the tracker reported.
        reason: String,
    },
    /// A joint's tracked motion does not determine its axis well enough.
    #[error("axis of joint {joint:?} is ill-conditioned: {reason}")]
    IllConditionedAxis {
        /// The joint.
        joint: String,
        /// Why (too little motion, inconsistent screw, large uncertainty).
        reason: String,
    },
    /// No joint configuration inside the limits reaches the target.
    #[error(
        "IK target unreachable: residual {position_err_m:.4} m / {rotation_err_rad:.4} rad after {iterations} iterations"
    )]
    Unreachable {
        /// Remaining position error, metres.
        position_err_m: f64,
        /// Remaining rotation error, radians.
        rotation_err_rad: f64,
        /// Iterations used.
        iterations: usize,
    },
    /// A command would leave a joint's allowed range; it was not sent.
    #[error("joint {joint:?}: command {position} outside the allowed range [{lower}, {upper}]")]
    LimitViolation {
        /// The joint.
        joint: String,
        /// The refused target (rad or m).
        position: f64,
        /// Lower limit (rad or m).
        lower: f64,
        /// Upper limit (rad or m).
        upper: f64,
    },
    /// The robot did not settle in time.
    #[error("joint motion did not settle within {frames} frames during {stage}")]
    NotSettled {
        /// The stage.
        stage: &'static str,
        /// Frames waited.
        frames: usize,
    },
    /// A device error from the robot or camera.
    #[error("hardware: {0}")]
    Hw(#[from] amb_hw::HwError),
    /// An error from `amb-surfel`.
    #[error("surfel: {0}")]
    Surfel(#[from] amb_surfel::SurfelError),
    /// An error from `amb-icp`.
    #[error("ICP: {0}")]
    Icp(#[from] amb_icp::IcpError),
    /// An error from `amb-screw`.
    #[error("screw: {0}")]
    Screw(#[from] amb_screw::ScrewError),
    /// Serialisation of the model failed.
    #[error("serialisation: {0}")]
    Serde(#[from] serde_json::Error),
}
