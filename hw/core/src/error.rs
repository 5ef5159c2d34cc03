//! The error type every device trait returns.

/// What went wrong talking to a device. Each variant names the device or
/// joint involved so that a caller can report it or retry.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum HwError {
    /// The device reported an internal fault.
    #[error("{device}: device fault: {message}")]
    DeviceFault {
        /// Device name (e.g. `"depth camera"`, a joint name).
        device: String,
        /// What the device said.
        message: String,
    },
    /// Nothing arrived within the device's deadline (e.g. a dropped frame).
    #[error("{device}: timed out after {after_s} s")]
    Timeout {
        /// Device name.
        device: String,
        /// How long was waited, seconds.
        after_s: f64,
    },
    /// A command would take a joint outside its allowed range.
    #[error("joint {joint}: target {value} is outside its limits [{lower}, {upper}]")]
    LimitViolation {
        /// Joint name.
        joint: String,
        /// Offending value (rad or m).
        value: f64,
        /// Lower limit (rad or m).
        lower: f64,
        /// Upper limit (rad or m).
        upper: f64,
    },
    /// The device is not connected (any more).
    #[error("{device}: disconnected")]
    Disconnected {
        /// Device name.
        device: String,
    },
    /// A command named a joint the device does not have.
    #[error("unknown joint {name:?}")]
    UnknownJoint {
        /// The name that was given.
        name: String,
    },
    /// A command was malformed (non-finite position, non-positive speed).
    #[error("joint {joint}: invalid command: {reason}")]
    InvalidCommand {
        /// Joint name.
        joint: String,
        /// What was wrong.
        reason: String,
    },
    /// An argument other than a joint command was unusable.
    #[error("invalid argument: {what}")]
    InvalidArgument {
        /// What was wrong.
        what: String,
    },
}
