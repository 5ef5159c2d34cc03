//! # amb-kinid: the robot bootstraps its kinematic model from vision
//!
//! Thesis Chapter 4 end to end: a robot that knows only the order, ranges
//! and gear ratios of its joints finds its hand by waving it (4.2.1),
//! centres it (4.2.2), builds a surfel model of it (4.2.3), tracks it while
//! it sweeps each joint and turns each tracked motion into a joint axis by
//! screw fits (4.2.4), and assembles a zero-reference kinematic model from
//! the camera to the hand (4.2.4.3) with forward kinematics, Jacobian,
//! inverse kinematics, Denavit–Hartenberg parameters and URDF export.
//!
//! Everything here talks to the robot through the `amb-hw` traits
//! ([`amb_hw::Actuators`], [`amb_hw::DepthCamera`]) and never reads ground
//! truth.

pub mod bootstrap;
mod error;
pub mod flow;
pub mod identify;
pub mod model;
pub mod robot;
pub mod scan;
pub mod servo;
pub mod sweep;
pub mod track;
pub mod wave;

pub use bootstrap::{Bootstrap, BootstrapConfig, Stage, bootstrap};
pub use error::KinidError;
pub use flow::{BlockFlow, FlowConfig, block_flow};
pub use model::{ChainSide, DhRow, IkConfig, IkSolution, KinematicModel, ModelJoint};
pub use wave::{WaveConfig, WaveDetection, detect_wave, find_hand};
