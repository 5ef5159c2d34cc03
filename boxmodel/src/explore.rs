//! # Building a box's model by testing its potential hinges (thesis 6.4.4, 6.5)
//!
//! [`BoxExplorer`] is the robot's side of the thesis's experiment, on any
//! robot with the four devices of thesis 6.3:
//!
//! - a **holding arm** with a vacuum cup that slides and turns the box on
//!   the table: five [`Actuators`] joints ([`GripperJoints`]: the cup's x,
//!   y and yaw in the world, its lift above the card, and the vacuum valve
//!   as a 0..1 pseudo-joint);
//! - a **test arm** that plays the recorded hinge-test motion as one joint
//!   (its phase, [`play_test_motion`]) and reports its effort
//!   ([`EffortSensor`]);
//! - a **top camera** looking down at the table (the thesis's wrist camera
//!   raised over the box), calibrated;
//! - a **front camera** watching the test area (the chest camera),
//!   calibrated.
//!
//! Its steps, each a method:
//!
//! 1. [`BoxExplorer::survey`]: park the cup, find the outline from above
//!    (6.4.4), build the hinge-less model (6.4.1), its colour histogram and
//!    its pose on the table.
//! 2. [`BoxExplorer::propose`]: potential hinges (beyond the thesis, which
//!    gave them by hand).
//! 3. [`BoxExplorer::record_profile`]: the effort profile of the test
//!    motion over a known hinge (6.4.4.3, done once per robot and motion).
//! 4. [`BoxExplorer::test_hinge`]: one potential hinge, tested (6.4.4.2–
//!    6.4.4.4): choose where to hold the box so that the finger lifts the
//!    card across the hinge, grip it, slide it so the hinge lies on the
//!    test line ([`aligning_pose`]), track it with the front camera while
//!    the motion plays (planar mode) under the haptic monitor, release it,
//!    find it again from above, and decide: an abort says no hinge; a bend
//!    that the hinge, moved by eq. 6.15 no further than
//!    [`ExploreConfig::same_hinge_m`], explains says a hinge is there.
//! 5. [`BoxExplorer::classify`]: every proposal in turn, best first. A
//!    proposal that would cross a confirmed hinge, or that is the same
//!    hinge as a confirmed one, is decided without a test (a flat-pack
//!    box's hinges do not cross, 6.4.1); each confirmed hinge joins the
//!    model.
//!
//! The thesis refines a hinge only when the visual test fails; here every
//! hinge the haptic test passes is refined, because a hinge 1 cm off
//! still passes the visual test (boxfit stays above ζ_v = 0.45) and
//! refining it costs a fraction of a second.
//!
//! The holding arm never gets a target outside its joints' limits: a test
//! that would need one is reported [`Verdict::Untestable`].
//!
//! ```no_run
//! # fn demo() -> Result<(), Box<dyn std::error::Error>> {
//! use amb_boxmodel::explore::{BoxExplorer, Devices, ExploreConfig, RigCalibration};
//! use amb_sim::cardboard::{BoxSpec, CARD_Z, CardboardConfig, CardboardSim};
//! let sim = CardboardSim::new(BoxSpec::box_b(), CardboardConfig::default())?;
//! let devices = Devices {
//!     gripper: sim.suction_arm(),
//!     tester: sim.test_arm(),
//!     top: sim.top_camera(),
//!     front: sim.front_camera(),
//! };
//! let ideal = sim.ideal_hinge(); // where the test motion was recorded
//! let calibration = RigCalibration::new(
//!     sim.top_camera().world_from_camera(),
//!     sim.front_camera().world_from_camera(),
//!     CARD_Z,
//!     ideal.centre.into(),
//!     ideal.direction().truncate(),
//! );
//! let mut explorer = BoxExplorer::survey(devices, calibration, ExploreConfig::default())?;
//! let proposals = explorer.propose(&Default::default())?;
//! println!("{} potential hinges", proposals.proposals.len());
//! # Ok(()) }
//! ```

use amb_hw::{Actuators, DepthCamera, EffortSensor, HwError, Intrinsics, JointTarget};
use glam::{DAffine3, DQuat, DVec2, DVec3};
use image::RgbImage;

use crate::BoxModelError;
use crate::fitness::{ColourModel, Fitness, FitnessConfig, FrameFeatures};
use crate::geom::{point_in_polygon, point_segment_distance};
use crate::hinge::{
    EffortProfile, HapticConfig, HapticMonitor, HapticVerdict, TestLine, TestMotion, aligning_pose,
    cup_target, play_test_motion,
};
use crate::model::{BoxModel, BoxModelConfig};
use crate::outline::{OutlineConfig, extract_outline};
use crate::propose::{HingeProposal, Proposals, ProposeConfig, propose};
use crate::refine::{RefineConfig, RefinedHinge, TestFrame, refine_hinge, visual_test};
use crate::track::{BoxState, BoxTracker, Motion, TrackerConfig};

/// The holding arm's joint names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GripperJoints {
    /// The cup's x on the table, world (m).
    pub x: String,
    /// The cup's y on the table, world (m).
    pub y: String,
    /// The cup's yaw about the world's z (rad); the box turns with it.
    pub yaw: String,
    /// The cup's height above a card lying on the table (m); 0 presses it
    /// onto the card.
    pub lift: String,
    /// The vacuum valve, 0 (off) to 1 (on).
    pub vacuum: String,
}

impl Default for GripperJoints {
    /// The names of `amb-sim`'s cardboard world.
    fn default() -> Self {
        Self {
            x: "suction_x".into(),
            y: "suction_y".into(),
            yaw: "suction_yaw".into(),
            lift: "suction_lift".into(),
            vacuum: "suction_vacuum".into(),
        }
    }
}

/// Parameters of [`BoxExplorer`].
#[derive(Debug, Clone, PartialEq)]
pub struct ExploreConfig {
    /// The holding arm's joints.
    pub joints: GripperJoints,
    /// The test arm's phase joint.
    pub test_joint: String,
    /// Where the cup waits while the top camera looks: x (m), y (m), lift
    /// (m), out of the camera's view (the thesis raises the arm to look).
    pub park: [f64; 3],
    /// The cup's lift while it travels over the card (m).
    pub travel_lift_m: f64,
    /// The lift encoder must read within this of 0 once the cup is
    /// pressed onto the card (m).
    pub press_tolerance_m: f64,
    /// Preferred distance of the cup from the hinge (m); closer ones down
    /// to [`Self::min_hold_distance_m`] are tried where the card is narrow.
    pub hold_distance_m: f64,
    /// Smallest distance of the cup from the hinge (m).
    pub min_hold_distance_m: f64,
    /// Smallest distance of the cup's centre from the outline (m): the
    /// cup's radius (a 16 mm suction cup; amb-sim grips at the cup's
    /// centre).
    pub cup_clearance_m: f64,
    /// Where the test finger first meets the card: this far across the
    /// test line, on the lifted side (m; a property of the recorded
    /// motion).
    pub finger_lever_m: f64,
    /// Smallest distance of that contact from the outline (m).
    pub contact_clearance_m: f64,
    /// Smallest distance of the contact, and of the cup, from a confirmed
    /// hinge or a potential hinge not yet decided (m; see
    /// [`BoxExplorer::set_avoid_lines`]).
    pub contact_line_clearance_m: f64,
    /// The test motion's top phase (rad).
    pub top_phase_rad: f64,
    /// The test motion's speed, a fraction of the joint's top speed.
    pub test_speed: f64,
    /// Every this-many-th front frame of the motion's outgoing half is
    /// tracked (the way back shows the same bends again).
    pub track_every: usize,
    /// Most frames of one test motion.
    pub max_frames: usize,
    /// Most top-camera frames to wait for the holding arm to settle.
    pub settle_frames: usize,
    /// The card must be seen to bend by at least this fraction of the top
    /// phase (else [`AbsentReason::NotBent`]).
    pub min_bend_fraction: f64,
    /// Frames whose tracked hinge angle is at least this (rad) are used by
    /// eq. 6.15 (a flat frame says nothing of where the hinge is).
    pub refine_min_angle_rad: f64,
    /// Two hinges are the same hinge when each end of one lies within
    /// this of the other's line (m) ...
    pub same_hinge_m: f64,
    /// ... and their directions differ by at most this (degrees).
    pub same_hinge_deg: f64,
    /// A proposal that cannot be tested is decided absent by sight when its
    /// crease coverage ([`HingeProposal::crease_coverage`]) is below this
    /// ([`AbsentReason::NoCrease`]); above, it stays
    /// [`Verdict::Untestable`].
    pub untestable_max_crease: f64,
    /// Tracking rounds on the top camera to find the box again after a
    /// test.
    pub locate_rounds: usize,
    /// Tracking rounds on the front camera's first frame before the motion
    /// (6.4.4.4: "refined with a round of tracking").
    pub start_rounds: usize,
    /// The box model's settings.
    pub model: BoxModelConfig,
    /// The outline's settings.
    pub outline: OutlineConfig,
    /// The fitness's settings.
    pub fitness: FitnessConfig,
    /// The tracker's settings (both cameras).
    pub tracker: TrackerConfig,
    /// The haptic test's settings (ζ_h, the moving average).
    pub haptic: HapticConfig,
    /// Eq. 6.15's settings (and ζ_v).
    pub refine: RefineConfig,
}

impl Default for ExploreConfig {
    fn default() -> Self {
        Self {
            joints: GripperJoints::default(),
            test_joint: "test_phase".into(),
            park: [0.40, 0.45, 0.30],
            travel_lift_m: 0.03,
            press_tolerance_m: 0.0005,
            hold_distance_m: 0.04,
            min_hold_distance_m: 0.015,
            cup_clearance_m: 0.008,
            finger_lever_m: 0.05,
            contact_clearance_m: 0.008,
            contact_line_clearance_m: 0.01,
            top_phase_rad: 0.9,
            test_speed: 0.2,
            track_every: 6,
            max_frames: 5000,
            settle_frames: 3000,
            min_bend_fraction: 0.5,
            refine_min_angle_rad: 0.15,
            same_hinge_m: 0.015,
            same_hinge_deg: 10.0,
            untestable_max_crease: 0.3,
            locate_rounds: 3,
            start_rounds: 2,
            model: BoxModelConfig::default(),
            outline: OutlineConfig::default(),
            fitness: FitnessConfig::default(),
            tracker: TrackerConfig::default(),
            haptic: HapticConfig::default(),
            refine: RefineConfig::default(),
        }
    }
}

impl ExploreConfig {
    fn validate(&self) -> Result<(), BoxModelError> {
        let bad = |field: &'static str, value: f64, reason: &'static str| {
            Err(BoxModelError::InvalidExploreConfig {
                field,
                value,
                reason,
            })
        };
        for (field, v) in [
            ("travel_lift_m", self.travel_lift_m),
            ("press_tolerance_m", self.press_tolerance_m),
            ("hold_distance_m", self.hold_distance_m),
            ("min_hold_distance_m", self.min_hold_distance_m),
            ("finger_lever_m", self.finger_lever_m),
            ("top_phase_rad", self.top_phase_rad),
            ("test_speed", self.test_speed),
            ("same_hinge_m", self.same_hinge_m),
            ("same_hinge_deg", self.same_hinge_deg),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, v, "must be finite and > 0");
            }
        }
        for (field, v) in [
            ("cup_clearance_m", self.cup_clearance_m),
            ("contact_clearance_m", self.contact_clearance_m),
            ("contact_line_clearance_m", self.contact_line_clearance_m),
            ("refine_min_angle_rad", self.refine_min_angle_rad),
            ("untestable_max_crease", self.untestable_max_crease),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, v, "must be finite and ≥ 0");
            }
        }
        if self.min_hold_distance_m > self.hold_distance_m {
            return bad(
                "min_hold_distance_m",
                self.min_hold_distance_m,
                "must be ≤ hold_distance_m",
            );
        }
        if !(self.min_bend_fraction >= 0.0 && self.min_bend_fraction <= 1.0) {
            return bad(
                "min_bend_fraction",
                self.min_bend_fraction,
                "must be in [0, 1]",
            );
        }
        if self.test_speed > 1.0 {
            return bad("test_speed", self.test_speed, "must be ≤ 1");
        }
        for (field, v) in [
            ("track_every", self.track_every),
            ("max_frames", self.max_frames),
            ("settle_frames", self.settle_frames),
            ("locate_rounds", self.locate_rounds),
        ] {
            if v == 0 {
                return bad(field, 0.0, "must be ≥ 1");
            }
        }
        if !self.park.iter().all(|v| v.is_finite()) {
            return bad("park", f64::NAN, "must be finite");
        }
        Ok(())
    }
}

/// The robot's four devices (see the module docs).
#[derive(Debug)]
pub struct Devices<G, T, C, F> {
    /// The holding arm ([`GripperJoints`]).
    pub gripper: G,
    /// The test arm and its effort sensor.
    pub tester: T,
    /// The top camera.
    pub top: C,
    /// The front camera.
    pub front: F,
}

/// What the robot knows of its rig: the cameras' calibrated poses, the
/// table's height and the recorded test motion's hinge line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigCalibration {
    /// The top camera's optical frame in the world (m).
    pub world_from_top: DAffine3,
    /// The front camera's optical frame in the world (m).
    pub world_from_front: DAffine3,
    /// Height of a card lying on the table: the plane of its top face,
    /// world z (m).
    pub table_z: f64,
    /// The test motion's ideal hinge line (world, m).
    pub line: TestLine,
}

impl RigCalibration {
    /// The calibration from the cameras' poses, the card plane's height
    /// and the test line's centre and direction on the table (world, m).
    /// The lifted side is to the right of `direction` seen from above.
    pub fn new(
        world_from_top: DAffine3,
        world_from_front: DAffine3,
        table_z: f64,
        line_centre: DVec2,
        line_direction: DVec2,
    ) -> Self {
        let d = line_direction.normalize_or_zero();
        Self {
            world_from_top,
            world_from_front,
            table_z,
            line: TestLine {
                centre: line_centre,
                direction: d,
                lift_side: DVec2::new(d.y, -d.x),
            },
        }
    }
}

/// Why a potential hinge was decided absent.
#[derive(Debug, Clone, PartialEq)]
pub enum AbsentReason {
    /// The haptic test aborted the motion (6.4.4.3).
    HapticAbort {
        /// The phase then (rad).
        phase: f64,
        /// How far the filtered effort exceeded the profile (N).
        excess_n: f64,
    },
    /// The card bent, but about a hinge further from the proposal than
    /// [`ExploreConfig::same_hinge_m`] (or the bend is not explained by
    /// any hinge near it): the hinge eq. 6.15 found.
    Elsewhere {
        /// The hinge eq. 6.15 moved the proposal to.
        refined: (usize, usize),
    },
    /// The card bent (no haptic abort) but the front camera's tracker,
    /// bending the model about this hinge, lost the box: the motion is
    /// not this hinge's.
    Unexplained {
        /// The tracked frame it was lost on.
        frame: usize,
    },
    /// The card bent (no abort), but a hinge already confirmed (index into
    /// the model's hinges) explains the motion at least as well as this
    /// one: the finger lifted a face about that hinge.
    BentConfirmed {
        /// The confirmed hinge.
        hinge: usize,
        /// Its mean boxfit over the test's frames.
        boxfit: f64,
    },
    /// The motion ran to its end without an abort, but the part this hinge
    /// would turn was not seen to bend (less than
    /// [`ExploreConfig::min_bend_fraction`] of the top phase): the finger
    /// lifted something else, a flap about a hinge of its own. The plan
    /// puts the finger on the face just across the potential hinge (no
    /// known line between), so a real hinge there would have turned.
    NotBent {
        /// The largest hinge angle tracked (rad).
        max_angle: f64,
    },
    /// It cannot be tested on this rig (see [`Verdict::Untestable`]) and
    /// the survey image shows no crease along it (edgels cover less than
    /// [`ExploreConfig::untestable_max_crease`] of it): by sight alone, no
    /// hinge. (A box whose hinges leave no mark would fool this; the
    /// haptic test is the evidence wherever it can be run.)
    NoCrease {
        /// The proposal's crease coverage.
        coverage: f64,
    },
    /// It would cross this confirmed hinge (index into the model's
    /// hinges): a flat-pack box's hinges do not cross.
    Crosses {
        /// The confirmed hinge.
        hinge: usize,
    },
}

/// What a test (or the model) says of a potential hinge.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// A hinge is there; `hinge` is where (edge points of the model).
    Present {
        /// The hinge, refined by eq. 6.15 (edge points of the model).
        hinge: (usize, usize),
        /// Its axis (canonical frame, m), refined to between edge points.
        axis: (DVec2, DVec2),
    },
    /// The same hinge as this confirmed one (index into the model's
    /// hinges): decided without a test.
    Duplicate {
        /// The confirmed hinge.
        hinge: usize,
    },
    /// No hinge there.
    Absent(AbsentReason),
    /// It cannot be tested on this rig.
    Untestable {
        /// Why.
        reason: String,
    },
}

impl Verdict {
    /// Whether it says a hinge is there (`Present` or `Duplicate`).
    pub fn is_present(&self) -> bool {
        matches!(self, Verdict::Present { .. } | Verdict::Duplicate { .. })
    }
}

/// Where a test holds the box and what it lifts (box frame, m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestPlan {
    /// Where the cup holds the card.
    pub hold: DVec2,
    /// Where the finger first meets it.
    pub contact: DVec2,
    /// The box's pose for the test (world).
    pub world_from_box: DAffine3,
    /// Area of the card the motion lifts (m²).
    pub lifted_area_m2: f64,
}

/// One tracked frame of a test motion.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackedFrame {
    /// The test arm's phase (rad).
    pub phase: f64,
    /// The tracked state (the root face in the front camera; the tested
    /// hinge's angle).
    pub state: BoxState,
    /// Its boxfit.
    pub boxfit: f64,
}

/// Everything one hinge test did and saw.
#[derive(Debug, Clone)]
pub struct HingeTest {
    /// The potential hinge tested (edge points of the model).
    pub proposed: (usize, usize),
    /// The verdict.
    pub verdict: Verdict,
    /// Where it held the box; `None` if untestable.
    pub plan: Option<TestPlan>,
    /// The model the front camera tracked: the outline and the tested
    /// hinge, rooted at the held face.
    pub tracked_model: Option<BoxModel>,
    /// The motion and its effort; `None` if untestable.
    pub motion: Option<TestMotion>,
    /// Every tracked frame.
    pub frames: Vec<TrackedFrame>,
    /// The visual test (6.4.4.4) over the tracked frames, with the hinge
    /// where it was proposed.
    pub visual_passed: bool,
    /// Eq. 6.15's answer, when the haptic test passed and the card bent.
    pub refined: Option<RefinedHinge>,
    /// The front frame where the card was bent most, with its state.
    pub peak: Option<(RgbImage, BoxState)>,
    /// Wall time spent tracking the front camera's frames (features and
    /// search, s): a report, measured with `std::time::Instant`.
    pub tracking_s: f64,
    /// Wall time spent in eq. 6.15 and in checking the confirmed hinges
    /// against the frames (s).
    pub refine_s: f64,
}

/// One proposal's outcome in [`BoxExplorer::classify`].
#[derive(Debug, Clone)]
pub struct ProposalOutcome {
    /// Index into the proposals given.
    pub proposal: usize,
    /// The verdict.
    pub verdict: Verdict,
    /// The test, when one was run.
    pub test: Option<HingeTest>,
}

/// Builds a box's articulated model by testing its potential hinges (see
/// the module docs).
#[derive(Debug)]
pub struct BoxExplorer<G, T, C, F> {
    devices: Devices<G, T, C, F>,
    calibration: RigCalibration,
    config: ExploreConfig,
    /// The outline and the confirmed hinges.
    model: BoxModel,
    colour: ColourModel,
    world_from_box: DAffine3,
    survey_image: RgbImage,
    survey_world_from_box: DAffine3,
    /// Potential hinges the finger and the cup keep clear of.
    avoid: Vec<(DVec2, DVec2)>,
    top_k: Intrinsics,
    front_k: Intrinsics,
}

impl<G, T, C, F> BoxExplorer<G, T, C, F>
where
    G: Actuators,
    T: Actuators + EffortSensor,
    C: DepthCamera,
    F: DepthCamera,
{
    /// Step 1: parks the cup, finds the box's outline in the top camera
    /// (6.4.4), builds its hinge-less model (6.4.1) and colour histogram
    /// (6.4.2.2), and its pose on the table.
    ///
    /// # Errors
    /// [`BoxModelError::InvalidExploreConfig`]; device errors;
    /// [`extract_outline`]'s (no box, several contours, a hole, ...);
    /// [`BoxModel::from_polygon`]'s; [`ColourModel::from_state`]'s.
    pub fn survey(
        devices: Devices<G, T, C, F>,
        calibration: RigCalibration,
        config: ExploreConfig,
    ) -> Result<Self, BoxModelError> {
        config.validate()?;
        for name in [
            &config.joints.x,
            &config.joints.y,
            &config.joints.yaw,
            &config.joints.lift,
            &config.joints.vacuum,
        ] {
            devices.gripper.joint_index(name)?;
        }
        devices.tester.joint_index(&config.test_joint)?;
        let top_k = devices.top.intrinsics();
        let front_k = devices.front.intrinsics();
        let mut explorer = Self {
            devices,
            calibration,
            model: BoxModel::from_polygon(
                &[DVec2::ZERO, DVec2::X, DVec2::Y],
                &BoxModelConfig::default(),
            )?,
            colour: ColourModel::from_histogram(vec![1.0])?,
            config,
            world_from_box: DAffine3::IDENTITY,
            survey_image: RgbImage::new(0, 0),
            survey_world_from_box: DAffine3::IDENTITY,
            avoid: Vec::new(),
            top_k,
            front_k,
        };
        explorer.park()?;
        let frame = explorer.devices.top.grab()?;
        let world_from_table =
            DAffine3::from_translation(DVec3::new(0.0, 0.0, explorer.calibration.table_z));
        let top_from_world = explorer.calibration.world_from_top.inverse();
        // A crease drawn dark enough on a box close to the table's colour
        // can cut the box's mask in two; then bridge it by closing, up to
        // 3 px, before giving up (closing always would fill narrow notches
        // of the cut, such as Box A's 3 mm one).
        let camera_from_table = top_from_world * world_from_table;
        let mut outline_config = explorer.config.outline.clone();
        let outline = loop {
            match extract_outline(&frame.colour, &top_k, &camera_from_table, &outline_config) {
                Err(BoxModelError::SeveralContours { .. })
                    if outline_config.clean_radius_px < 3 =>
                {
                    outline_config.clean_radius_px += 1;
                }
                other => break other?,
            }
        };
        let model = BoxModel::from_polygon(&outline.polygon_m, &explorer.config.model)?;
        let world_from_box =
            world_from_table * DAffine3::from_translation(model.centre_in_input().extend(0.0));
        let features = FrameFeatures::new(&frame.colour, &explorer.config.fitness)?;
        explorer.colour = ColourModel::from_state(
            &features,
            &model,
            &top_k,
            &(top_from_world * world_from_box),
            &[],
            &explorer.config.fitness,
        )?;
        explorer.model = model;
        explorer.world_from_box = world_from_box;
        explorer.survey_image = frame.colour;
        explorer.survey_world_from_box = world_from_box;
        Ok(explorer)
    }

    /// The model: the outline and every hinge confirmed so far.
    pub fn model(&self) -> &BoxModel {
        &self.model
    }

    /// The box's colour histogram.
    pub fn colour(&self) -> &ColourModel {
        &self.colour
    }

    /// The box frame's pose in the world, as last seen from above (m).
    pub fn world_from_box(&self) -> DAffine3 {
        self.world_from_box
    }

    /// The top camera's image of the survey.
    pub fn survey_image(&self) -> &RgbImage {
        &self.survey_image
    }

    /// The box frame's pose in the world when the survey image was taken
    /// (m).
    pub fn world_from_box_at_survey(&self) -> DAffine3 {
        self.survey_world_from_box
    }

    /// The top camera's intrinsics.
    pub fn top_intrinsics(&self) -> Intrinsics {
        self.top_k
    }

    /// Potential hinges (canonical frame, m) a test must not put the
    /// finger or the cup on (within
    /// [`ExploreConfig::contact_line_clearance_m`]), besides the confirmed
    /// hinges: if one is a real hinge, a finger pushing right at it needs a
    /// large force to turn it, and the effort can rise faster than the
    /// filtered effort that the haptic test watches. [`BoxExplorer::classify`]
    /// sets these to the proposals with crease evidence not yet decided.
    pub fn set_avoid_lines(&mut self, lines: Vec<(DVec2, DVec2)>) {
        self.avoid = lines;
    }

    /// The rig's calibration.
    pub fn calibration(&self) -> &RigCalibration {
        &self.calibration
    }

    /// The settings.
    pub fn config(&self) -> &ExploreConfig {
        &self.config
    }

    /// The devices (e.g. to read the test arm's joints between tests).
    pub fn devices_mut(&mut self) -> &mut Devices<G, T, C, F> {
        &mut self.devices
    }

    /// The front camera's intrinsics.
    pub fn front_intrinsics(&self) -> Intrinsics {
        self.front_k
    }

    /// Step 2: potential hinges of the model, from the survey image.
    ///
    /// # Errors
    /// [`propose`]'s.
    pub fn propose(&self, config: &ProposeConfig) -> Result<Proposals, BoxModelError> {
        let top_from_box = self.calibration.world_from_top.inverse() * self.world_from_box;
        propose(
            &self.model,
            &self.survey_image,
            &self.top_k,
            &top_from_box,
            config,
        )
    }

    /// Step 3: plays the test motion over the known hinge `hinge` (edge
    /// points of the model) with no haptic monitor, and returns the effort
    /// profile of its outgoing half (6.4.4.3) with the motion.
    ///
    /// # Errors
    /// [`BoxModelError::DegenerateHinge`] when the hinge cannot be placed
    /// for a test on this rig; device errors;
    /// [`EffortProfile::from_run`]'s.
    pub fn record_profile(
        &mut self,
        hinge: (usize, usize),
    ) -> Result<(EffortProfile, TestMotion), BoxModelError> {
        let plan = self
            .plan(hinge)
            .map_err(|reason| BoxModelError::DegenerateHinge { reason })?;
        self.bring_to_test(&plan)?;
        self.rest_test_arm()?;
        let motion = play_test_motion(
            &mut self.devices.tester,
            &mut self.devices.front,
            &self.config.test_joint,
            self.config.top_phase_rad,
            self.config.test_speed,
            None,
            self.config.max_frames,
            |_, _| Ok(()),
        );
        let released = self.release_and_locate();
        let motion = motion?;
        released?;
        let run: Vec<(f64, f64)> = motion
            .samples
            .iter()
            .take_while(|s| s.phase < motion.max_phase - 1e-3)
            .map(|s| (s.phase, s.force_n))
            .collect();
        Ok((EffortProfile::from_run(&run, &self.config.haptic)?, motion))
    }

    /// Where a test of `hinge` would hold the box, and the pose it would
    /// slide it to; `Err` says why it cannot be tested.
    pub fn plan(&self, hinge: (usize, usize)) -> Result<TestPlan, String> {
        let c = &self.config;
        let p = self.model.edge_points();
        let (Some(&a), Some(&b)) = (p.get(hinge.0), p.get(hinge.1)) else {
            return Err(format!("edge points {hinge:?} are not the model's"));
        };
        // The test model carries the tested hinge only: the others stay
        // flat while this one bends.
        let mut test = strip_hinges(&self.model);
        if let Err(e) = test.add_hinge(hinge.0.min(hinge.1), hinge.0.max(hinge.1)) {
            return Err(e.to_string());
        }
        let d = (b - a).normalize_or_zero();
        if d == DVec2::ZERO {
            return Err("its end points coincide".into());
        }
        let n = d.perp();
        let mid = 0.5 * (a + b);
        let clearance = |q: DVec2| -> f64 {
            if !point_in_polygon(q, p) {
                return f64::NEG_INFINITY;
            }
            (0..p.len())
                .map(|i| point_segment_distance(q, p[i], p[(i + 1) % p.len()]))
                .fold(f64::INFINITY, f64::min)
        };
        // Lines the finger must not push at: a hinge right under the
        // finger needs a large force to turn (a short lever), faster than
        // the filtered effort can rise.
        let tested = (a, b);
        let mut avoid: Vec<(DVec2, DVec2)> = (0..self.model.hinges().len())
            .filter_map(|h| self.model.hinge_axis(h).ok())
            .collect();
        avoid.extend(self.avoid.iter().copied());
        avoid.retain(|l| !self.same_hinge(*l, tested));
        let near_line = |q: DVec2| {
            avoid
                .iter()
                .any(|l| point_segment_distance(q, l.0, l.1) < c.contact_line_clearance_m)
        };
        // The finger must meet the face just across the tested hinge: no
        // known line between them.
        let crosses_line = |from: DVec2, to: DVec2| {
            avoid
                .iter()
                .any(|l| crate::geom::segments_cross(from, to, l.0, l.1))
        };
        let half = 0.5 * a.distance(b);
        let mut shifts = vec![0.0];
        for k in 1..=2 {
            let t = k as f64 * 0.02;
            if t <= half - 0.01 {
                shifts.extend([t, -t]);
            }
        }
        let mut options = Vec::new();
        let mut why_not = None;
        // Across offsets: the hinge placed this far from the test line
        // towards the lifted side, so the finger meets the card nearer it
        // (a narrow flap); the nearest the line first.
        let across: Vec<f64> = (0..4)
            .map(|k| k as f64 * 0.01)
            .filter(|delta| c.finger_lever_m - delta >= 0.015 - 1e-12)
            .collect();
        for side in [1.0, -1.0] {
            'side: for &delta in &across {
                for &shift in &shifts {
                    let centre = mid + shift * d;
                    let contact = centre - side * (c.finger_lever_m - delta) * n;
                    if clearance(contact) < c.contact_clearance_m {
                        continue;
                    }
                    if near_line(contact) || crosses_line(centre, contact) {
                        why_not = Some(
                            "the finger would push at or beyond another potential hinge"
                                .to_string(),
                        );
                        continue;
                    }
                    let mut t = c.hold_distance_m;
                    let hold = loop {
                        let q = centre + side * t * n;
                        if clearance(q) >= c.cup_clearance_m && !near_line(q) {
                            break Some(q);
                        }
                        t -= 0.005;
                        if t < c.min_hold_distance_m - 1e-9 {
                            break None;
                        }
                    };
                    let Some(hold) = hold else { continue };
                    let mut rooted = test.clone();
                    if rooted.set_root_point(hold).is_err() {
                        continue;
                    }
                    let lifted = rooted.face_area(1).unwrap_or(f64::INFINITY);
                    // The line through the hinge moved `delta` towards the
                    // hold: the hinge lies `delta` beyond the test line.
                    let offset = shift * d + side * delta * n;
                    // The pose only needs which side is held: a point far
                    // out on it (the cup itself may sit between the moved
                    // line and the hinge).
                    let held_side = centre + side * n;
                    let Ok(target) = aligning_pose(
                        &self.world_from_box,
                        a + offset,
                        b + offset,
                        held_side,
                        &self.calibration.line,
                    ) else {
                        continue;
                    };
                    let plan = TestPlan {
                        hold,
                        contact,
                        world_from_box: target,
                        lifted_area_m2: lifted,
                    };
                    if let Err(why) = self.reachable(&plan) {
                        why_not = Some(why);
                        continue;
                    }
                    // The first that works on this side: the nearest the
                    // line and the hinge's middle.
                    options.push(plan);
                    break 'side;
                }
            }
        }
        // Lift the smaller part: it weighs less and the held part is the
        // steadier on the table.
        options
            .into_iter()
            .min_by(|x, y| x.lifted_area_m2.total_cmp(&y.lifted_area_m2))
            .ok_or_else(|| {
                why_not
                    .unwrap_or_else(|| "no side of it has room for the cup and the finger".into())
            })
    }

    /// Step 4: tests one potential hinge (see the module docs).
    ///
    /// # Errors
    /// Device errors, [`BoxModelError::ArmNotSettled`],
    /// [`BoxModelError::BoxLost`] when the box cannot be found from above
    /// after the test; the tracker's and eq. 6.15's. A hinge that cannot
    /// be tested is a [`Verdict::Untestable`], not an error.
    pub fn test_hinge(
        &mut self,
        hinge: (usize, usize),
        profile: &EffortProfile,
    ) -> Result<HingeTest, BoxModelError> {
        let hinge = (hinge.0.min(hinge.1), hinge.0.max(hinge.1));
        let mut out = HingeTest {
            proposed: hinge,
            verdict: Verdict::Untestable {
                reason: String::new(),
            },
            plan: None,
            tracked_model: None,
            motion: None,
            frames: Vec::new(),
            visual_passed: false,
            refined: None,
            peak: None,
            tracking_s: 0.0,
            refine_s: 0.0,
        };
        let plan = match self.plan(hinge) {
            Ok(plan) => plan,
            Err(reason) => {
                out.verdict = Verdict::Untestable { reason };
                return Ok(out);
            }
        };
        out.plan = Some(plan);
        let world_from_box = self.bring_to_test(&plan)?;

        let mut base = strip_hinges(&self.model);
        base.set_root_point(plan.hold)?;
        let mut tracked = base.clone();
        tracked.add_hinge(hinge.0, hinge.1)?;
        let result = self.watch_test(&tracked, world_from_box, profile);
        let released = self.release_and_locate();
        let (motion, frames, features, lost, peak, tracking_s, held_pose) = result?;
        released?;
        out.tracking_s = tracking_s;
        out.tracked_model = Some(tracked);
        out.peak = peak;
        out.visual_passed = visual_test(
            &frames.iter().map(|f| f.boxfit).collect::<Vec<_>>(),
            self.config.refine.zeta_v,
        );
        let abort = motion.abort;
        out.motion = Some(motion);
        let max_angle = frames
            .iter()
            .map(|f| f.state.angles[0].abs())
            .fold(0.0, f64::max);
        out.verdict = if let Some(HapticVerdict::Abort {
            phase,
            filtered_n,
            profile_n,
        }) = abort
        {
            Verdict::Absent(AbsentReason::HapticAbort {
                phase,
                excess_n: filtered_n - profile_n,
            })
        } else if let Some(frame) = lost {
            Verdict::Absent(AbsentReason::Unexplained { frame })
        } else if max_angle < self.config.min_bend_fraction * self.config.top_phase_rad {
            Verdict::Absent(AbsentReason::NotBent { max_angle })
        } else {
            let test_frames: Vec<TestFrame> = frames
                .iter()
                .zip(features)
                .filter(|(f, _)| f.state.angles[0].abs() >= self.config.refine_min_angle_rad)
                .map(|(_, features)| TestFrame {
                    features,
                    // The cup holds the root face still: its pose before
                    // the bend. (The planar tracker, given a misplaced
                    // hinge, slides the root to make up for it; eq. 6.15
                    // must not inherit that.)
                    camera_from_box: held_pose,
                    angles: vec![],
                })
                .collect();
            let started = std::time::Instant::now();
            let r = refine_hinge(
                &base,
                &self.colour,
                &self.config.fitness,
                &self.front_k,
                &test_frames,
                hinge,
                &self.config.refine,
            )?;
            let p = self.model.edge_points();
            let same = self.same_hinge((p[hinge.0], p[hinge.1]), r.axis_m);
            let verdict = if !(same && r.mean_boxfit >= self.config.refine.zeta_v) {
                Verdict::Absent(AbsentReason::Elsewhere { refined: r.hinge })
            } else if let Some((h, boxfit)) =
                self.explained_by_confirmed(&base, &test_frames, r.mean_boxfit)?
            {
                Verdict::Absent(AbsentReason::BentConfirmed { hinge: h, boxfit })
            } else {
                Verdict::Present {
                    hinge: r.hinge,
                    axis: r.axis_m,
                }
            };
            out.refine_s = started.elapsed().as_secs_f64();
            out.refined = Some(r);
            verdict
        };
        out.frames = frames;
        Ok(out)
    }

    /// Step 5: decides every proposal, best first (see the module docs).
    /// Each hinge found present joins the model; `on_outcome` sees each
    /// outcome as it is decided (e.g. to report progress).
    ///
    /// # Errors
    /// [`BoxExplorer::test_hinge`]'s.
    pub fn classify(
        &mut self,
        proposals: &[HingeProposal],
        profile: &EffortProfile,
        mut on_outcome: impl FnMut(&ProposalOutcome),
    ) -> Result<Vec<ProposalOutcome>, BoxModelError> {
        let mut order: Vec<usize> = (0..proposals.len()).collect();
        order.sort_by(|&i, &j| proposals[j].score.total_cmp(&proposals[i].score));
        let mut outcomes = Vec::with_capacity(proposals.len());
        let p = self.model.edge_points().to_vec();
        let line = |i: usize| (p[proposals[i].hinge.start], p[proposals[i].hinge.end]);
        // Proposals with crease evidence may be real hinges: keep the
        // finger off them until they are decided.
        let mut pending: Vec<usize> = order
            .iter()
            .copied()
            .filter(|&i| proposals[i].crease_coverage >= 0.5)
            .collect();
        for i in order {
            pending.retain(|&j| j != i);
            self.avoid = pending.iter().map(|&j| line(j)).collect();
            let h = proposals[i].hinge;
            let (test, verdict) = match self.decide_by_model((h.start, h.end)) {
                Some(verdict) => (None, verdict),
                None => {
                    let mut t = self.test_hinge((h.start, h.end), profile)?;
                    // Touch cannot reach it: sight alone says no hinge
                    // when the image shows no crease along it.
                    if matches!(t.verdict, Verdict::Untestable { .. })
                        && proposals[i].crease_coverage < self.config.untestable_max_crease
                    {
                        t.verdict = Verdict::Absent(AbsentReason::NoCrease {
                            coverage: proposals[i].crease_coverage,
                        });
                    }
                    if let Verdict::Present { hinge, axis } = t.verdict {
                        // The refined hinge may now duplicate or cross one
                        // confirmed since (it was decided as new).
                        match self.decide_by_model(hinge) {
                            Some(v) => {
                                let v = if matches!(v, Verdict::Duplicate { .. }) {
                                    v
                                } else {
                                    t.verdict.clone()
                                };
                                (Some(t), v)
                            }
                            None => {
                                let h = self.model.add_hinge(hinge.0, hinge.1)?;
                                self.model.set_hinge_axis(h, axis.0, axis.1)?;
                                let v = t.verdict.clone();
                                (Some(t), v)
                            }
                        }
                    } else {
                        let v = t.verdict.clone();
                        (Some(t), v)
                    }
                }
            };
            let outcome = ProposalOutcome {
                proposal: i,
                verdict,
                test,
            };
            on_outcome(&outcome);
            outcomes.push(outcome);
        }
        self.avoid.clear();
        outcomes.sort_by_key(|o| o.proposal);
        Ok(outcomes)
    }

    /// The confirmed hinge, if any, that explains the test's frames at
    /// least as well as `boxfit` (the refined potential hinge's mean), with
    /// its mean boxfit: then the finger bent that hinge, not a new one.
    fn explained_by_confirmed(
        &self,
        base: &BoxModel,
        frames: &[TestFrame],
        boxfit: f64,
    ) -> Result<Option<(usize, f64)>, BoxModelError> {
        let single = RefineConfig {
            max_candidates: 1,
            axis_iterations: 0,
            ..self.config.refine.clone()
        };
        let mut best: Option<(usize, f64)> = None;
        for (i, h) in self.model.hinges().iter().enumerate() {
            if base.clone().add_hinge(h.start, h.end).is_err() {
                continue;
            }
            let r = refine_hinge(
                base,
                &self.colour,
                &self.config.fitness,
                &self.front_k,
                frames,
                (h.start, h.end),
                &single,
            )?;
            if r.mean_boxfit >= boxfit - 0.005 && best.is_none_or(|(_, b)| r.mean_boxfit > b) {
                best = Some((i, r.mean_boxfit));
            }
        }
        Ok(best)
    }

    /// A verdict the model alone gives: the same hinge as a confirmed one,
    /// or crossing one.
    fn decide_by_model(&self, hinge: (usize, usize)) -> Option<Verdict> {
        let p = self.model.edge_points();
        let (j, k) = (hinge.0.min(hinge.1), hinge.0.max(hinge.1));
        for i in 0..self.model.hinges().len() {
            if let Ok(axis) = self.model.hinge_axis(i)
                && self.same_hinge((p[j], p[k]), axis)
            {
                return Some(Verdict::Duplicate { hinge: i });
            }
        }
        match self.model.clone().add_hinge(j, k) {
            Err(BoxModelError::HingesCross { other, .. }) => {
                Some(Verdict::Absent(AbsentReason::Crosses { hinge: other }))
            }
            Err(BoxModelError::DuplicateHinge { other, .. }) => {
                Some(Verdict::Duplicate { hinge: other })
            }
            _ => None,
        }
    }

    /// Whether two segments are the same hinge
    /// ([`ExploreConfig::same_hinge_m`], [`ExploreConfig::same_hinge_deg`]).
    pub fn same_hinge(&self, h1: (DVec2, DVec2), h2: (DVec2, DVec2)) -> bool {
        same_hinge(
            h1,
            h2,
            self.config.same_hinge_m,
            self.config.same_hinge_deg.to_radians(),
        )
    }

    /// Tracks the test motion on the front camera under the haptic
    /// monitor: the motion, the tracked frames and their features, the
    /// frame the track was lost on, and the most bent frame.
    #[allow(clippy::type_complexity)]
    fn watch_test(
        &mut self,
        tracked: &BoxModel,
        world_from_box: DAffine3,
        profile: &EffortProfile,
    ) -> Result<
        (
            TestMotion,
            Vec<TrackedFrame>,
            Vec<FrameFeatures>,
            Option<usize>,
            Option<(RgbImage, BoxState)>,
            f64,
            DAffine3,
        ),
        BoxModelError,
    > {
        self.rest_test_arm()?;
        let fitness = Fitness::new(tracked, self.colour.clone(), &self.config.fitness)?;
        let front_from_world = self.calibration.world_from_front.inverse();
        let mut tracker = BoxTracker::new(
            fitness,
            self.front_k,
            BoxState {
                camera_from_box: front_from_world * world_from_box,
                angles: vec![0.0],
            },
            self.config.tracker.clone(),
        )?;
        // 6.4.4.4: the pose from above, refined with a round of tracking.
        let first = self.devices.front.grab()?;
        let started = std::time::Instant::now();
        let features = tracker.features(&first.colour)?;
        for _ in 0..self.config.start_rounds {
            tracker.track(&features, &Motion::Free { hinges: vec![] })?;
        }
        let mut tracking_s = started.elapsed().as_secs_f64();
        let held_pose = tracker.state().camera_from_box;
        let mut monitor = HapticMonitor::new(profile.clone(), self.config.haptic.clone())?;
        let mut frames = Vec::new();
        let mut all_features = Vec::new();
        let mut lost = None;
        let mut peak: Option<(RgbImage, BoxState)> = None;
        let mut count = 0usize;
        let (mut highest, mut returning) = (f64::NEG_INFINITY, false);
        let every = self.config.track_every;
        let motion = play_test_motion(
            &mut self.devices.tester,
            &mut self.devices.front,
            &self.config.test_joint,
            self.config.top_phase_rad,
            self.config.test_speed,
            Some(&mut monitor),
            self.config.max_frames,
            |frame, phase| {
                count += 1;
                // The outgoing half only: the way back shows the same bends.
                returning |= phase < highest - 1e-3;
                highest = highest.max(phase);
                if lost.is_some() || returning || !count.is_multiple_of(every) {
                    return Ok(());
                }
                let started = std::time::Instant::now();
                let features = tracker.features(&frame.colour)?;
                let step = tracker.track(&features, &Motion::Planar { hinge: 0 })?;
                tracking_s += started.elapsed().as_secs_f64();
                if step.lost {
                    lost = Some(frames.len());
                    return Ok(());
                }
                let angle = step.state.angles[0].abs();
                if peak.as_ref().is_none_or(|(_, s)| s.angles[0].abs() < angle) {
                    peak = Some((frame.colour.clone(), step.state.clone()));
                }
                frames.push(TrackedFrame {
                    phase,
                    state: step.state,
                    boxfit: step.scores.boxfit,
                });
                all_features.push(features);
                Ok(())
            },
        )?;
        Ok((
            motion,
            frames,
            all_features,
            lost,
            peak,
            tracking_s,
            held_pose,
        ))
    }

    /// Grips the box at the plan's hold point and slides it to the plan's
    /// pose; returns the box's pose from the arm's encoders.
    fn bring_to_test(&mut self, plan: &TestPlan) -> Result<DAffine3, BoxModelError> {
        let c = self.config.joints.clone();
        let lift = self.config.travel_lift_m;
        let grip_at = self
            .world_from_box
            .transform_point3(plan.hold.extend(0.0))
            .truncate();
        self.settle(&[(&c.lift, lift)])?;
        self.settle(&[(&c.x, grip_at.x), (&c.y, grip_at.y), (&c.yaw, 0.0)])?;
        self.press_down()?;
        self.settle(&[(&c.vacuum, 1.0)])?;
        let gripped = self.cup_pose()?;
        let goal = cup_target(&self.world_from_box, &plan.world_from_box, &gripped);
        let yaw = goal.matrix3.x_axis.y.atan2(goal.matrix3.x_axis.x);
        self.settle(&[
            (&c.x, goal.translation.x),
            (&c.y, goal.translation.y),
            (&c.yaw, yaw),
        ])?;
        let now = self.cup_pose()?;
        // The box moved rigidly with the cup: where it is now, until the
        // top camera sees it again.
        self.world_from_box = now * gripped.inverse() * self.world_from_box;
        Ok(self.world_from_box)
    }

    /// Lets go of the box, parks the cup and finds the box from above,
    /// starting from where the cup's encoders say it is.
    fn release_and_locate(&mut self) -> Result<(), BoxModelError> {
        let c = self.config.joints.clone();
        self.settle(&[(&c.vacuum, 0.0)])?;
        self.settle(&[(&c.lift, self.config.travel_lift_m)])?;
        self.park()?;
        self.locate()
    }

    /// Finds the box from above, starting from the last known pose, and
    /// keeps it flat on the table.
    fn locate(&mut self) -> Result<(), BoxModelError> {
        let flat = strip_hinges(&self.model);
        let fitness = Fitness::new(&flat, self.colour.clone(), &self.config.fitness)?;
        let top_from_world = self.calibration.world_from_top.inverse();
        let mut tracker = BoxTracker::new(
            fitness,
            self.top_k,
            BoxState {
                camera_from_box: top_from_world * self.world_from_box,
                angles: vec![],
            },
            self.config.tracker.clone(),
        )?;
        let frame = self.devices.top.grab()?;
        let features = tracker.features(&frame.colour)?;
        let mut best = f64::NEG_INFINITY;
        for _ in 0..self.config.locate_rounds {
            let step = tracker.track(&features, &Motion::Free { hinges: vec![] })?;
            best = step.scores.boxfit;
        }
        if best < self.config.tracker.lost_below {
            return Err(BoxModelError::BoxLost { boxfit: best });
        }
        let seen = self.calibration.world_from_top * tracker.state().camera_from_box;
        // On the table: keep x, y and the turn about z.
        let x = seen.matrix3.x_axis;
        let yaw = x.y.atan2(x.x);
        self.world_from_box = DAffine3::from_rotation_translation(
            DQuat::from_rotation_z(yaw),
            DVec3::new(
                seen.translation.x,
                seen.translation.y,
                self.calibration.table_z,
            ),
        );
        Ok(())
    }

    /// The cup's pose in the world from the encoders (x, y, yaw; at the
    /// card plane).
    fn cup_pose(&mut self) -> Result<DAffine3, BoxModelError> {
        let c = &self.config.joints;
        let g = &mut self.devices.gripper;
        let (ix, iy, iyaw) = (
            g.joint_index(&c.x)?,
            g.joint_index(&c.y)?,
            g.joint_index(&c.yaw)?,
        );
        let q = g.read_positions()?.positions;
        Ok(DAffine3::from_rotation_translation(
            DQuat::from_rotation_z(q[iyaw]),
            DVec3::new(q[ix], q[iy], self.calibration.table_z),
        ))
    }

    /// Lowers the cup onto the card and checks the lift encoder: a joint
    /// settles at its target plus play, and a cup left a millimetre above
    /// the card holds it off the table, where the finger cannot test it.
    /// Re-commands up to four times until the lift reads within
    /// [`ExploreConfig::press_tolerance_m`].
    fn press_down(&mut self) -> Result<(), BoxModelError> {
        let lift = self.config.joints.lift.clone();
        let index = self.devices.gripper.joint_index(&lift)?;
        for _ in 0..5 {
            self.settle(&[(&lift, 0.0)])?;
            let q = self.devices.gripper.read_positions()?.positions[index];
            if q.abs() <= self.config.press_tolerance_m {
                return Ok(());
            }
        }
        Err(BoxModelError::ArmNotSettled {
            frames: self.config.settle_frames,
        })
    }

    /// Brings the test arm to its rest phase, 0, where the recorded motion
    /// starts (the finger under the card, touching nothing). Each motion
    /// returns to where it started, so without this the joints' play
    /// would add up from test to test.
    fn rest_test_arm(&mut self) -> Result<(), BoxModelError> {
        let joint = self.config.test_joint.clone();
        self.devices
            .tester
            .command(&[JointTarget::new(joint, 0.0, self.config.test_speed)])?;
        wait_settled(
            &mut self.devices.tester,
            &mut self.devices.front,
            self.config.settle_frames,
        )
    }

    /// Moves the cup up and out of the top camera's view.
    fn park(&mut self) -> Result<(), BoxModelError> {
        let c = self.config.joints.clone();
        let [x, y, lift] = self.config.park;
        self.settle(&[(&c.vacuum, 0.0)])?;
        self.settle(&[(&c.lift, lift)])?;
        self.settle(&[(&c.x, x), (&c.y, y)])
    }

    /// Commands the holding arm (full speed) and waits, a top-camera frame
    /// at a time, until it settles. Targets outside a joint's limits are
    /// refused here, before the arm is commanded.
    fn settle(&mut self, targets: &[(&String, f64)]) -> Result<(), BoxModelError> {
        let g = &mut self.devices.gripper;
        let mut commands = Vec::with_capacity(targets.len());
        for &(name, position) in targets {
            let i = g.joint_index(name)?;
            let limits = g.joints()[i].limits;
            if !limits.contains(position) {
                return Err(BoxModelError::Device(HwError::LimitViolation {
                    joint: name.clone(),
                    value: position,
                    lower: limits.lower,
                    upper: limits.upper,
                }));
            }
            commands.push(JointTarget::new(name.as_str(), position, 1.0));
        }
        g.command(&commands)?;
        wait_settled(
            &mut self.devices.gripper,
            &mut self.devices.top,
            self.config.settle_frames,
        )
    }

    /// Whether the plan's cup positions lie within the holding arm's
    /// limits (the grip and the test pose).
    fn reachable(&self, plan: &TestPlan) -> Result<(), String> {
        let c = &self.config.joints;
        let g = &self.devices.gripper;
        let limit = |name: &str| -> Option<amb_hw::JointLimits> {
            g.joint_index(name).ok().map(|i| g.joints()[i].limits)
        };
        let grip = self
            .world_from_box
            .transform_point3(plan.hold.extend(0.0))
            .truncate();
        let at_test = plan
            .world_from_box
            .transform_point3(plan.hold.extend(0.0))
            .truncate();
        let turn = {
            let x0 = self.world_from_box.matrix3.x_axis;
            let x1 = plan.world_from_box.matrix3.x_axis;
            let d = x1.y.atan2(x1.x) - x0.y.atan2(x0.x);
            (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
        };
        for (name, v) in [
            (&c.x, grip.x),
            (&c.y, grip.y),
            (&c.x, at_test.x),
            (&c.y, at_test.y),
            (&c.yaw, turn),
        ] {
            match limit(name) {
                Some(l) if l.contains(v) => {}
                Some(l) => {
                    return Err(format!(
                        "the cup would need {name} = {v:.3}, outside [{:.3}, {:.3}]",
                        l.lower, l.upper
                    ));
                }
                None => return Err(format!("the holding arm has no joint {name}")),
            }
        }
        Ok(())
    }
}

/// Waits, a frame of `clock` at a time (the robot's clock), until `arm`
/// settles; [`BoxModelError::ArmNotSettled`] after `frames`.
fn wait_settled(
    arm: &mut impl Actuators,
    clock: &mut impl DepthCamera,
    frames: usize,
) -> Result<(), BoxModelError> {
    for _ in 0..frames {
        if arm.is_settled()? {
            return Ok(());
        }
        clock.skip()?;
    }
    Err(BoxModelError::ArmNotSettled { frames })
}

/// The model's outline without its hinges (same edge points and root
/// point).
fn strip_hinges(model: &BoxModel) -> BoxModel {
    let mut m = model.clone();
    m.clear_hinges();
    m
}

/// Whether segments `h1` and `h2` (m) are the same hinge: their
/// directions differ by at most `angle_rad`, every end of either lies
/// within `distance_m` of the other's line, and they overlap along it by
/// at least 60% of the longer one's length.
pub fn same_hinge(h1: (DVec2, DVec2), h2: (DVec2, DVec2), distance_m: f64, angle_rad: f64) -> bool {
    let (l1, l2) = (h1.0.distance(h1.1), h2.0.distance(h2.1));
    if !(l1 > 0.0 && l2 > 0.0) {
        return false;
    }
    let (u, v) = ((h1.1 - h1.0) / l1, (h2.1 - h2.0) / l2);
    let angle = u.perp_dot(v).abs().atan2(u.dot(v).abs());
    let off = |p: DVec2, a: DVec2, d: DVec2| (p - a).perp_dot(d).abs();
    if angle > angle_rad
        || off(h2.0, h1.0, u) > distance_m
        || off(h2.1, h1.0, u) > distance_m
        || off(h1.0, h2.0, v) > distance_m
        || off(h1.1, h2.0, v) > distance_m
    {
        return false;
    }
    // Overlap along h1's direction.
    let (s0, s1) = ((h2.0 - h1.0).dot(u), (h2.1 - h1.0).dot(u));
    let overlap = s0.max(s1).min(l1) - s0.min(s1).max(0.0);
    overlap >= 0.6 * l1.max(l2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_hinge_needs_both_ends_close_and_the_directions_alike() {
        let h = (DVec2::new(0.0, 0.0), DVec2::new(0.1, 0.0));
        let d = 0.015;
        let a = 10f64.to_radians();
        assert!(same_hinge(h, (h.1, h.0), d, a));
        assert!(same_hinge(
            h,
            (DVec2::new(0.0, 0.01), DVec2::new(0.1, 0.004)),
            d,
            a
        ));
        // One end 2 cm off.
        assert!(!same_hinge(
            h,
            (DVec2::new(0.0, 0.0), DVec2::new(0.1, 0.02)),
            d,
            a
        ));
        // Two thirds of it: the same hinge (a test bends it).
        assert!(same_hinge(
            h,
            (DVec2::new(0.0, 0.0), DVec2::new(0.07, 0.0)),
            d,
            a
        ));
        // Two and a half times as long, on its line: not.
        assert!(!same_hinge(
            h,
            (DVec2::new(0.0, 0.0), DVec2::new(0.25, 0.0)),
            d,
            a
        ));
        // On its line but beyond its end: not.
        assert!(!same_hinge(
            h,
            (DVec2::new(0.12, 0.0), DVec2::new(0.2, 0.0)),
            d,
            a
        ));
        // Crossing at right angles.
        assert!(!same_hinge(
            h,
            (DVec2::new(0.05, -0.01), DVec2::new(0.05, 0.01)),
            d,
            a
        ));
    }

    #[test]
    fn a_bad_config_is_a_typed_error() {
        let mut c = ExploreConfig {
            min_hold_distance_m: 0.1,
            ..ExploreConfig::default()
        };
        assert!(matches!(
            c.validate(),
            Err(BoxModelError::InvalidExploreConfig {
                field: "min_hold_distance_m",
                ..
            })
        ));
        c = ExploreConfig {
            track_every: 0,
            ..ExploreConfig::default()
        };
        assert!(c.validate().is_err());
        assert!(ExploreConfig::default().validate().is_ok());
    }
}
