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
//!
//! ```no_run
//! // The whole of Chapter 4 on the simulator (about 20 s in release; the
//! // `bootstrap` example also validates and scores the result).
//! use amb_kinid::{bootstrap, BootstrapConfig};
//! let mut robot = amb_sim::Sim::default_rig()?;
//! let result = bootstrap(&mut robot, &BootstrapConfig::default(), &mut |stage| eprintln!("{stage:?}"))?;
//! std::fs::write("model.urdf", result.model.to_urdf("my_robot"))?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The model it returns is a zero-reference chain of joint axes in the
//! camera frame; forward kinematics is a product of exponentials:
//!
//! ```
//! use amb_hw::{JointKind, JointLimits};
//! use amb_kinid::{ChainSide, KinematicModel, ModelJoint};
//! use glam::{DAffine3, DVec3};
//! let limits = JointLimits { lower: -1.0, upper: 1.0, max_speed: 1.0 };
//! // An elbow about the camera's y axis through (0, 0, 0.5), and the hand
//! // 0.2 m beyond it.
//! let elbow = ModelJoint {
//!     name: "elbow".into(), kind: JointKind::Revolute, axis: DVec3::Y,
//!     point: DVec3::new(0.0, 0.0, 0.5), side: ChainSide::Hand, zero: 0.0, limits,
//!     axis_std_rad: 0.0, point_std_m: 0.0,
//! };
//! let model = KinematicModel::new(vec![elbow], DAffine3::from_translation(DVec3::new(0.0, 0.0, 0.7)))?;
//! let hand = model.forward(&[std::f64::consts::FRAC_PI_2])?;
//! assert!((hand.translation - DVec3::new(0.2, 0.0, 0.5)).length() < 1e-12);
//! # Ok::<(), amb_kinid::KinidError>(())
//! ```
//!
//! Stages, each usable on its own: [`wave::find_hand`] (4.2.1),
//! [`servo::centre_hand`] (4.2.2), [`scan::build_hand_model`] and
//! [`scan::prune_static`] (4.2.3), [`sweep::sweep_joint`] and
//! [`identify::fit_axis`] (4.2.4), [`KinematicModel`] (4.2.4.3) with
//! [`KinematicModel::ik`], [`KinematicModel::to_dh`],
//! [`KinematicModel::to_urdf`]. docs/CHAPTER4.md is the guide.

pub mod bootstrap;
mod error;
pub mod flow;
pub mod identify;
pub mod lk;
pub mod model;
pub mod robot;
pub mod scan;
pub mod servo;
pub mod sweep;
pub mod track;
pub mod wave;
pub mod zncc;

pub use bootstrap::{Bootstrap, BootstrapConfig, Stage, bootstrap};
pub use error::KinidError;
pub use flow::{BlockFlow, FlowConfig, block_flow};
pub use model::{ChainSide, DhRow, IkConfig, IkSolution, KinematicModel, ModelJoint};
pub use wave::{WaveConfig, WaveDetection, detect_wave, find_hand};
