//! Device traits: what a robot stack implements so that amb can drive it.
//!
//! Every trait is object safe and `Send`, takes `&mut self` for anything that
//! talks to hardware, and returns [`HwError`] for what went wrong. None of
//! them mentions a simulator type: a ROS 2 driver or a vendor SDK implements
//! them just as `amb-sim` does.

use crate::{
    ColourFrame, HwError, Intrinsics, JointInfo, JointState, JointTarget, RgbdFrame, Wrench,
};

/// Position-controlled joints with incremental encoders (thesis 3.2: the
/// EPOS position-control interface of BERT).
///
/// Positions are encoder positions: relative to wherever the joint was at
/// power-on until the robot is homed (Chapter 5).
pub trait Actuators: Send {
    /// The actuated joints in order; every `positions` vector follows it.
    fn joints(&self) -> &[JointInfo];

    /// Starts moving the named joints towards their targets. Joints not named
    /// keep their current targets. Returns once the command is accepted, not
    /// when motion ends (see [`Actuators::is_settled`]).
    ///
    /// # Errors
    /// [`HwError::UnknownJoint`] for a name not in [`Actuators::joints`],
    /// [`HwError::InvalidCommand`] for a non-finite position or a bad speed,
    /// [`HwError::LimitViolation`] where the implementation can tell that a
    /// target is outside the allowed range. On any error no joint moves.
    fn command(&mut self, targets: &[JointTarget]) -> Result<(), HwError>;

    /// Reads every joint's encoder.
    fn read_positions(&mut self) -> Result<JointState, HwError>;

    /// Whether every joint has reached its target and stopped moving.
    fn is_settled(&mut self) -> Result<bool, HwError>;

    /// Index of the joint called `name`, or [`HwError::UnknownJoint`].
    fn joint_index(&self, name: &str) -> Result<usize, HwError> {
        self.joints()
            .iter()
            .position(|j| j.name == name)
            .ok_or_else(|| HwError::UnknownJoint {
                name: name.to_owned(),
            })
    }
}

/// A registered RGB-D camera (thesis 3.1: the Kinect in BERT's head).
pub trait DepthCamera: Send {
    /// Intrinsics of the registered depth and colour images.
    fn intrinsics(&self) -> Intrinsics;

    /// Waits for and returns the next frame.
    ///
    /// # Errors
    /// [`HwError::Timeout`] when no frame arrives in time (a dropped frame),
    /// [`HwError::Disconnected`] or [`HwError::DeviceFault`] otherwise.
    fn grab(&mut self) -> Result<RgbdFrame, HwError>;

    /// Waits for the next frame and lets it go without delivering it, for
    /// code that needs only every n-th frame or is waiting for motion to end.
    /// The default grabs and drops the frame (a streaming camera sends it
    /// anyway); an implementation that has to produce each frame, such as a
    /// simulator that renders it, may skip that work. Time advances by one
    /// frame either way.
    ///
    /// # Errors
    /// As [`DepthCamera::grab`].
    fn skip(&mut self) -> Result<(), HwError> {
        self.grab().map(drop)
    }
}

/// A colour camera with discrete zoom levels (thesis 7.3: the pan-tilt-zoom
/// camera used to read text).
pub trait ZoomCamera: Send {
    /// Available zoom levels as magnifications relative to the widest (the
    /// first entry is `1.0`), in increasing order.
    fn zoom_levels(&self) -> &[f32];

    /// Selects zoom level `level` (an index into [`ZoomCamera::zoom_levels`]).
    ///
    /// # Errors
    /// [`HwError::InvalidArgument`] for an index out of range.
    fn set_zoom(&mut self, level: usize) -> Result<(), HwError>;

    /// The current zoom level index.
    fn zoom(&self) -> usize;

    /// Waits for and returns the next frame, with the intrinsics of the zoom
    /// level it was taken at.
    fn grab(&mut self) -> Result<ColourFrame, HwError>;
}

/// A force-torque (effort) sensor at an end effector (thesis 6.3: Baxter's
/// series elastic actuators).
pub trait EffortSensor: Send {
    /// The current wrench at the end effector.
    fn wrench(&mut self) -> Result<Wrench, HwError>;

    /// Every reading taken since the previous call of this method, oldest
    /// first: a 100 Hz sensor (Baxter's, 6.4.4.3) read between 30 Hz camera
    /// frames gives three or four, which a moving-average filter needs all
    /// of. The default returns the current reading alone, for a sensor that
    /// keeps no history.
    ///
    /// # Errors
    /// As [`EffortSensor::wrench`].
    fn readings(&mut self) -> Result<Vec<Wrench>, HwError> {
        Ok(vec![self.wrench()?])
    }
}
