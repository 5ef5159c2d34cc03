//! # amb-sim: a simulated RGB-D robot for amb
//!
//! A robot read from URDF (primitives, STL, OBJ and Collada meshes,
//! `package://` paths), driven through the [`amb_hw`] traits:
//!
//! - **Camera** ([`render`], [`kinect`]): software z-buffer rasterisation
//!   into registered 640x480 depth and colour, with a Kinect v1 depth model
//!   (1/8-pixel disparity quantisation, σ(z) = 1.5 mm·z², dropouts at edges,
//!   grazing angles and outside 0.5–4 m), procedural texture and lighting on
//!   every surface, a wall, a floor and a moving distractor; optionally a
//!   fiducial marker board of AprilTags ([`board`]) for neck homing.
//! - **Actuators**: position control at bounded speed, stepped at the frame
//!   rate in lock-step with the camera; incremental encoders that read
//!   `true − power-on offset`; joint play; every joint-limit hit and every
//!   collision ([`collision`], parry3d) recorded as a [`Fault`] that stops
//!   the motion.
//! - **Faults on demand** ([`Injection`]): dropped frames, a frozen camera,
//!   encoder glitches, an occluder.
//! - **Ground truth** ([`GroundTruth`]) for scoring, behind an explicit call.
//! - **Printed objects and a zoom camera** (thesis Chapter 7): household
//!   packages with coloured artwork and text described in JSON
//!   ([`printed::ObjectSpec`]), drawn with image textures ([`texture`]:
//!   anisotropic trilinear filtering, glare); a person presents them
//!   ([`Sim::present_object`]) and the hand holds them
//!   ([`Sim::grasp_presented`]); a 2048x1536 four-level zoom camera on the
//!   head ([`Sim::zoom_camera`], [`amb_hw::ZoomCamera`]).
//! - **Cardboard world** ([`cardboard`], thesis Chapter 6): a flat-pack box
//!   on a table, top and front cameras, a suction arm, a hinge-test arm
//!   with a 100 Hz effort sensor; the card bends only along true hinges.
//!
//! Rigs ([`Rig`]) are TOML files naming the URDF, the camera mount, the
//! actuated joints, power-on offsets, noise and scene (docs/RIG.md).
//!
//! ```
//! use amb_hw::{Actuators, DepthCamera};
//! let mut sim = amb_sim::Sim::default_rig()?; // BERT-like torso, noise on
//! let frame = sim.grab()?;                    // advances time by 1/30 s
//! assert!(frame.depth.valid_count() > 100_000);
//! let hand = sim.ground_truth().camera_from_hand(); // evaluation only
//! assert!(hand.translation.z > 0.5); // the hand is in front of the camera
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod board;
pub mod cardboard;
pub mod collision;
mod error;
mod gauss;
mod iso9283;
pub mod kinect;
pub mod mesh;
pub mod printed;
pub mod render;
mod rig;
pub mod robot;
mod sim;
pub mod stage;
pub mod texture;

pub use board::{MarkerBoard, TagFamily};
pub use error::SimError;
pub use iso9283::{Repeatability, measure_repeatability, repeatability};
pub use kinect::DepthNoise;
pub use mesh::TriMesh;
pub use printed::{ObjectSpec, PrintedObject};
pub use render::Gloss;
pub use rig::{
    CameraMount, DEFAULT_RIG, DEFAULT_URDF, Noise, Rig, RigJoint, Scene, SceneObject, ZoomMount,
};
pub use sim::{
    Fault, FaultKind, GRASP_CLEARANCE_M, GRASP_REACH_M, GroundTruth, HoldState, Injection, Sim,
    SimZoomCamera,
};
pub use texture::{Texture, TexturedMesh};
