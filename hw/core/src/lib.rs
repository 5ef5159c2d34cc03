//! # amb-hw: what a robot stack implements to use amb
//!
//! Sensor data (intrinsics, depth and colour frames, joint states, wrenches)
//! and the device traits ([`Actuators`], [`DepthCamera`], [`ZoomCamera`],
//! [`EffortSensor`]) through which every amb algorithm talks to a robot
//! (thesis Chapter 3). `amb-sim` implements them for a simulated robot; a
//! ROS 2 driver or a vendor SDK implements them for a real one.
//!
//! Units are SI (metres, radians, seconds, newtons). The camera frame is
//! x right, y down, z forward. Depth is metres along the optical axis with
//! [`INVALID_DEPTH`] (`0.0`) where there is no return.
//!
//! ```
//! use amb_hw::{Actuators, DepthCamera, HwError, JointTarget};
//!
//! /// Moves every joint to zero and waits for the next frame: written against
//! /// the traits, it runs on the simulator and on a real robot alike.
//! fn zero_and_look(
//!     arm: &mut dyn Actuators,
//!     camera: &mut dyn DepthCamera,
//! ) -> Result<usize, HwError> {
//!     let targets: Vec<JointTarget> = arm
//!         .joints()
//!         .iter()
//!         .map(|j| JointTarget::new(j.name.clone(), 0.0, j.limits.max_speed))
//!         .collect();
//!     arm.command(&targets)?;
//!     while !arm.is_settled()? {
//!         camera.grab()?;
//!     }
//!     Ok(camera.grab()?.depth.valid_count())
//! }
//! # let _ = zero_and_look;
//! ```

mod camera;
mod device;
mod error;
mod joint;

pub use camera::{ColourFrame, DepthImage, INVALID_DEPTH, Intrinsics, RgbdFrame, is_valid_depth};
pub use device::{Actuators, DepthCamera, EffortSensor, ZoomCamera};
pub use error::HwError;
pub use joint::{JointInfo, JointKind, JointLimits, JointState, JointTarget, Wrench};

/// Re-exported so that implementors and users agree on one `image` version.
pub use image;
