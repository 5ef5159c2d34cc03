//! The flat-pack cardboard box world of thesis Chapter 6.
//!
//! A Baxter-like two-arm setup (6.3, Fig. 6.1): a flat-pack box lying
//! printed side up on a single-colour table, a top camera looking straight
//! down at the work area (6.4.4: image plane parallel to the box) and a
//! front camera watching the hinge-test area; a vacuum-gripper arm that
//! slides and turns the box ([`SuctionArm`]) and a second arm that plays a
//! recorded hinge-test motion about a fixed *ideal hinge* line
//! ([`TestArm`]), with a noisy 100 Hz effort sensor at its finger
//! (6.4.4.3). The card bends only along its true hinges: lifted over a true
//! hinge the face turns about that hinge and the effort grows slowly;
//! where there is none the finger meets the card's stiffness and the effort
//! rises sharply.
//!
//! Stages, one module each:
//!
//! - [`spec`]: what a box is ([`BoxSpec`]: outline, true hinges, decoy
//!   lines, colours, mechanics), JSON, validation, Box A and Box B (6.5).
//! - [`geometry`]: the card cut into faces along its hinges, the face
//!   tree, triangulation.
//! - [`physics`]: the quasi-static hinge test and the effort noise.
//! - [`world`]: the world, its devices and its ground truth.
//!
//! ```
//! use amb_hw::{Actuators, EffortSensor, JointTarget};
//! use amb_sim::cardboard::{BoxSpec, CardboardConfig, CardboardSim};
//! let sim = CardboardSim::new(BoxSpec::box_b(), CardboardConfig::default())?;
//! let mut test = sim.test_arm();
//! test.command(&[JointTarget::new("test_phase", 0.2, 0.3)])?;
//! sim.advance(1.0);
//! let samples = test.effort_samples(); // 100 Hz
//! assert_eq!(samples.len(), 100);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod geometry;
pub mod physics;
pub mod spec;
pub mod world;

pub use geometry::{CardGeometry, Face, Hinge, TreeLink};
pub use physics::{Contact, EffortNoise, IdealHinge};
pub use spec::{BoxSpec, BoxSpecError, CreaseLook, DecoyKind, DecoyLine, HingeSpec};
pub use world::{
    BoxCamera, BoxTruth, CARD_Z, CameraId, CameraPlacement, CardboardConfig, CardboardNoise,
    CardboardSim, DamageLimits, SUCTION_JOINTS, SuctionArm, SuctionArmConfig, TEST_JOINT, TestArm,
    TestArmConfig,
};
