//! # amb-homing: visual homing at power-on (thesis Chapter 5)
//!
//! A robot with incremental encoders does not know its joint angles after
//! power-on: each encoder reads 0 wherever the joint happened to be. With
//! the kinematic model it built itself (`amb-kinid`, Chapter 4) and its
//! camera, this crate finds the offsets `o` (true angle = encoder + o)
//! without limit switches or absolute encoders, and without ever driving a
//! joint past its limits.
//!
//! ```
//! use amb_hw::{JointInfo, JointKind, JointLimits};
//! use amb_homing::ExploratorySpace;
//! // A joint within ±25° of its zero at power-on may only be commanded
//! // inside its range shrunk by 25° (5.1.1).
//! let wrist = JointInfo {
//!     name: "wrist".into(),
//!     kind: JointKind::Revolute,
//!     limits: JointLimits { lower: -1.2, upper: 1.2, max_speed: 0.5 },
//! };
//! let space = ExploratorySpace::new(&[wrist], &[25f64.to_radians()])?;
//! let (lo, hi) = space.range(0);
//! assert!((hi - (1.2 - 25f64.to_radians())).abs() < 1e-12 && lo == -hi);
//! # Ok::<(), amb_homing::HomingError>(())
//! ```
//!
//! Stages: [`explore`] (5.1.1, the exploratory joint space and the guarded
//! robot), [`poseset`] (5.1.3, exploratory pose sets, eq. 5.1 by PSO),
//! [`measure`] (5.1.5, the wrist frame by motion and the hand model placed
//! by ICP), [`calib`] (5.1.6, offset calibration, eq. 5.3), and
//! [`home::home_arm`] (5.1.3–5.1.6 end to end on a [`Guarded`] robot);
//! [`board`] and [`neck`] (5.1.2, the marker board and neck homing);
//! [`support`] (beyond the thesis: keeping the hand clear of the table).
//! docs/CHAPTER5.md is the guide.

pub mod board;
pub mod calib;
mod error;
pub mod explore;
pub mod home;
pub mod measure;
pub mod neck;
pub mod poseset;
pub mod support;

pub use board::{
    BoardConfig, BoardDetection, BoardDetector, BoardLayout, BoardPose, board_pose, detect_board,
};
pub use calib::{CalibConfig, Calibration, HandMeasurement, Trust, calibrate};
pub use error::HomingError;
pub use explore::{ExploratorySpace, Guarded, Homed};
pub use poseset::{PoseSet, PoseSetConfig, optimise_pose_set};
