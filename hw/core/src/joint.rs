//! Joint names, limits, states, commands and wrenches.

use glam::DVec3;

use crate::HwError;

/// Kind of an actuated joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum JointKind {
    /// Rotates about an axis; positions in radians, speeds in rad/s.
    Revolute,
    /// Slides along an axis; positions in metres, speeds in m/s.
    Prismatic,
}

/// The allowed range of one joint, in the joint's own coordinates as its
/// datasheet (or URDF) gives them: radians for revolute joints, metres for
/// prismatic ones.
///
/// After power-on an incremental encoder reads `true − offset`, so a robot
/// that has not been homed only knows these limits up to its offset (thesis
/// 5.1.1: the exploratory joint space).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct JointLimits {
    /// Lower limit (rad or m).
    pub lower: f64,
    /// Upper limit (rad or m).
    pub upper: f64,
    /// Largest speed the joint accepts (rad/s or m/s).
    pub max_speed: f64,
}

impl JointLimits {
    /// Whether `position` lies inside `[lower, upper]`.
    pub fn contains(&self, position: f64) -> bool {
        position >= self.lower && position <= self.upper
    }

    /// Width of the range, `upper − lower`.
    pub fn span(&self) -> f64 {
        self.upper - self.lower
    }
}

/// Static description of one actuated joint.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct JointInfo {
    /// Name as the robot's description (URDF) spells it.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Nominal limits.
    pub limits: JointLimits,
}

/// Encoder readings of every actuated joint, in the order of
/// [`Actuators::joints`](crate::Actuators::joints).
#[derive(Clone, Debug, PartialEq)]
pub struct JointState {
    /// Encoder positions: radians (revolute) or metres (prismatic), relative
    /// to the power-on position for incremental encoders.
    pub positions: Vec<f64>,
    /// Time of the reading, seconds since the device started.
    pub timestamp: f64,
}

/// One joint's target: move joint `joint` to encoder position `position` at
/// no more than `speed`.
#[derive(Clone, Debug, PartialEq)]
pub struct JointTarget {
    /// Joint name, as in [`JointInfo::name`].
    pub joint: String,
    /// Target encoder position (rad or m).
    pub position: f64,
    /// Speed (rad/s or m/s); must be finite and positive. Implementations
    /// clamp it to the joint's `max_speed`.
    pub speed: f64,
}

impl JointTarget {
    /// A target for `joint` at `position`, moving at `speed`.
    pub fn new(joint: impl Into<String>, position: f64, speed: f64) -> Self {
        Self {
            joint: joint.into(),
            position,
            speed,
        }
    }

    /// Checks that position and speed are usable numbers; the error names the
    /// joint.
    pub fn validate(&self) -> Result<(), HwError> {
        if !self.position.is_finite() {
            return Err(HwError::InvalidCommand {
                joint: self.joint.clone(),
                reason: format!("target position {} is not finite", self.position),
            });
        }
        if !(self.speed.is_finite() && self.speed > 0.0) {
            return Err(HwError::InvalidCommand {
                joint: self.joint.clone(),
                reason: format!("speed {} must be finite and positive", self.speed),
            });
        }
        Ok(())
    }
}

/// A force and torque measured at an end effector, expressed in the frame
/// named by `frame`.
#[derive(Clone, Debug, PartialEq)]
pub struct Wrench {
    /// Force, newtons.
    pub force: DVec3,
    /// Torque, newton-metres.
    pub torque: DVec3,
    /// Frame the vectors are expressed in (e.g. the end-effector link name).
    pub frame: String,
    /// Time of the reading, seconds since the device started.
    pub timestamp: f64,
}
