//! The two-arm cardboard world of thesis 6.3–6.5 behind one shareable
//! handle, [`CardboardSim`], and the device handles an algorithm drives:
//! two [`BoxCamera`]s, the [`SuctionArm`] and the [`TestArm`] (which is
//! also the [`EffortSensor`]).
//!
//! # Frames and layout
//!
//! World frame: the robot's base on the table, x forward, y to the robot's
//! left, z up; the table top is `z = 0`. The card lies with its plane at
//! [`CARD_Z`]. Defaults put the ideal hinge along +x through
//! (0.75, −0.05) m, the top camera 0.80 m above (0.75, 0.05) looking
//! straight down, and the front (chest) camera at (0.20, −0.02, 0.50) m
//! looking at (0.75, −0.10, 0) m.
//!
//! # Time
//!
//! Simulated time advances only when a camera frame is grabbed or skipped,
//! or [`CardboardSim::step`] / [`CardboardSim::advance`] is called. Physics
//! runs at 300 Hz, the effort sensor samples at 100 Hz (every third tick)
//! and both cameras at 30 Hz (every tenth), all from one integer tick
//! counter, so timestamps are exact multiples of 1/100 s and 1/30 s. A
//! grab returns that camera's next frame: grabbing the top camera and then
//! the front camera gives two views of the same instant; grabbing the same
//! camera twice moves on by 1/30 s. Between two frames the effort sensor
//! takes 3 or 4 samples; [`TestArm::effort_samples`] returns all of them.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard};

use amb_hw::image::RgbImage;
use amb_hw::{
    Actuators, ColourFrame, DepthCamera, DepthImage, EffortSensor, HwError, Intrinsics, JointInfo,
    JointKind, JointLimits, JointState, JointTarget, RgbdFrame, Wrench, ZoomCamera,
};
use glam::{Affine3A, DAffine3, DMat3, DQuat, DVec2, DVec3, Vec3};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use super::geometry::CardGeometry;
use super::physics::{
    Contact, EffortNoise, EffortNoiseState, IdealHinge, TestResolution, TestRig, fold_about,
    resolve,
};
use super::spec::BoxSpec;
use crate::kinect::{DepthNoise, KinectSensor};
use crate::mesh::TriMesh;
use crate::render::{ArtLine, DecoratedItem, DrawItem, LineArt, Renderer};
use crate::{Fault, FaultKind, SimError};

/// Height of the card's plane above the table top when it lies flat,
/// metres (half of a 2 mm board; the card is drawn as a two-sided sheet).
pub const CARD_Z: f64 = 0.001;
/// Physics ticks per second.
pub const PHYSICS_RATE_HZ: u64 = 300;
/// Effort samples per second (Baxter's effort rate, thesis 6.4.4.3).
pub const EFFORT_RATE_HZ: u64 = 100;
/// Camera frames per second.
pub const FRAME_RATE_HZ: u64 = 30;
const TICKS_PER_EFFORT: u64 = PHYSICS_RATE_HZ / EFFORT_RATE_HZ;
const TICKS_PER_FRAME: u64 = PHYSICS_RATE_HZ / FRAME_RATE_HZ;
/// Effort samples kept for [`TestArm::effort_samples`] (10 minutes at
/// 100 Hz); older ones are dropped.
pub const EFFORT_BUFFER: usize = 60_000;
/// Cup height above the card (metres) at or below which the vacuum grips.
pub const GRIP_HEIGHT: f64 = 0.002;

/// Names of the suction arm's joints, in [`Actuators::joints`] order:
/// cup x and y on the table (m, world), cup yaw (rad), cup height above
/// the top of a card lying on the table (m), and the vacuum valve
/// (a prismatic pseudo-joint 0..1: at or above 0.5 the vacuum is on).
pub const SUCTION_JOINTS: [&str; 5] = [
    "suction_x",
    "suction_y",
    "suction_yaw",
    "suction_lift",
    "suction_vacuum",
];
/// Name of the test arm's joint: the phase of the recorded hinge-test
/// motion, rad (0 = finger under the card at the table).
pub const TEST_JOINT: &str = "test_phase";

/// Where a camera is and where it looks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraPlacement {
    /// Optical centre, world, metres.
    pub position: [f64; 3],
    /// A point on the optical axis, world, metres.
    pub look_at: [f64; 3],
    /// A world direction that appears up in the image (not along the axis).
    pub image_up: [f64; 3],
    /// Intrinsics (default: 640x480, f = 525 px).
    pub intrinsics: Intrinsics,
}

impl CameraPlacement {
    /// The top camera (the wrist camera of thesis 6.4.4 raised over the
    /// table): 0.80 m above (0.75, 0.05), image plane parallel to the table,
    /// the far side of the table up in the image. It sees about
    /// 0.98 x 0.73 m of table at 1.5 mm per pixel.
    pub fn top() -> Self {
        Self {
            position: [0.75, 0.05, 0.80],
            look_at: [0.75, 0.05, 0.0],
            image_up: [1.0, 0.0, 0.0],
            intrinsics: Intrinsics::kinect_v1(),
        }
    }

    /// The front camera mounted on the robot's chest (thesis Fig. 6.1),
    /// looking obliquely down at the hinge-test area from 0.75 m, about 42°
    /// below the horizon, along the ideal hinge.
    pub fn front() -> Self {
        Self {
            position: [0.20, -0.02, 0.50],
            look_at: [0.75, -0.10, 0.0],
            image_up: [0.0, 0.0, 1.0],
            intrinsics: Intrinsics::kinect_v1(),
        }
    }

    /// Pose of the camera's optical frame (x right, y down, z forward) in
    /// the world.
    pub fn world_from_camera(&self) -> Result<DAffine3, SimError> {
        let bad = |what: &str| SimError::InvalidArgument(format!("camera placement: {what}"));
        let p = DVec3::from_array(self.position);
        let z = (DVec3::from_array(self.look_at) - p)
            .try_normalize()
            .ok_or_else(|| bad("look_at equals position"))?;
        let up = DVec3::from_array(self.image_up);
        let y = -(up - up.dot(z) * z)
            .try_normalize()
            .ok_or_else(|| bad("image_up is along the optical axis"))?;
        let x = y.cross(z);
        self.intrinsics.validate()?;
        Ok(DAffine3::from_mat3_translation(
            DMat3::from_cols(x, y, z),
            p,
        ))
    }
}

/// Noise of the cardboard world; every source seeded and switchable off.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CardboardNoise {
    /// Seed of every random stream.
    pub seed: u64,
    /// Colour noise per channel, σ in 8-bit levels (default 2).
    pub colour_sigma: f32,
    /// Depth model of the cameras' depth channel (default Kinect v1).
    pub depth: DepthNoise,
    /// Effort sensor noise.
    pub effort: EffortNoise,
    /// Play of the suction arm's linear joints: each command settles at
    /// target + N(0, σ²), metres (default 0.3 mm).
    pub play_m: f64,
    /// Play of the suction arm's yaw and of the test phase, rad (default
    /// 0.002 rad = 0.11°).
    pub play_rad: f64,
}

impl Default for CardboardNoise {
    fn default() -> Self {
        Self {
            seed: 0,
            colour_sigma: 2.0,
            depth: DepthNoise::default(),
            effort: EffortNoise::default(),
            play_m: 0.0003,
            play_rad: 0.002,
        }
    }
}

impl CardboardNoise {
    /// Every noise source off: exact colour, depth, effort and joints.
    pub fn off() -> Self {
        Self {
            seed: 0,
            colour_sigma: 0.0,
            depth: DepthNoise::exact(),
            effort: EffortNoise::off(),
            play_m: 0.0,
            play_rad: 0.0,
        }
    }
}

/// The test arm and its recorded motion (thesis 6.4.4.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TestArmConfig {
    /// Radius of the finger's circle about the ideal hinge, metres
    /// (default 0.05).
    pub lever: f64,
    /// Upper limit of the phase, rad (default 1.40 = 80°; the lower is 0).
    pub max_phase: f64,
    /// Largest phase speed, rad/s (default 0.35).
    pub max_speed: f64,
    /// Stiffness of the arm's series-elastic spring at the finger, N/m
    /// (default 2400; with the default card stiffness the finger meets
    /// 800 N/m where there is no hinge).
    pub arm_stiffness: f64,
}

impl Default for TestArmConfig {
    fn default() -> Self {
        Self {
            lever: 0.05,
            max_phase: 1.40,
            max_speed: 0.35,
            arm_stiffness: 2400.0,
        }
    }
}

/// The suction arm's joint limits, speeds and power-on pose.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SuctionArmConfig {
    /// Range of the cup's x, world, metres (default 0.40–1.10).
    pub x: [f64; 2],
    /// Range of the cup's y, world, metres (default −0.35–0.45).
    pub y: [f64; 2],
    /// Range of the cup's yaw, rad (default ±π).
    pub yaw: [f64; 2],
    /// Largest cup height above the card, metres (default 0.30).
    pub lift_max: f64,
    /// Largest linear speed, m/s (default 0.10).
    pub max_speed: f64,
    /// Largest yaw speed, rad/s (default 0.6).
    pub max_yaw_speed: f64,
    /// Power-on pose: x, y (m), yaw (rad), lift (m); vacuum off (default
    /// parked at (0.55, 0.40) m, 0.15 m up).
    pub start: [f64; 4],
}

impl Default for SuctionArmConfig {
    fn default() -> Self {
        Self {
            x: [0.40, 1.10],
            y: [-0.35, 0.45],
            yaw: [-std::f64::consts::PI, std::f64::consts::PI],
            lift_max: 0.30,
            max_speed: 0.10,
            max_yaw_speed: 0.6,
            start: [0.55, 0.40, 0.0, 0.15],
        }
    }
}

/// When forcing the card counts as damage (recorded as
/// [`FaultKind::CardDamage`]); the haptic abort of thesis 6.4.4.3 must act
/// before either is reached.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DamageLimits {
    /// Largest finger force, N (default 15).
    pub max_force: f64,
    /// Largest card deflection where it has no hinge, metres (default
    /// 0.010).
    pub max_bend: f64,
}

impl Default for DamageLimits {
    fn default() -> Self {
        Self {
            max_force: 15.0,
            max_bend: 0.010,
        }
    }
}

/// Everything about the cardboard world except the box.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CardboardConfig {
    /// Noise.
    pub noise: CardboardNoise,
    /// The top camera.
    pub top_camera: CameraPlacement,
    /// The front camera.
    pub front_camera: CameraPlacement,
    /// The ideal hinge of the recorded test motion.
    pub ideal_hinge: IdealHinge,
    /// The test arm.
    pub test_arm: TestArmConfig,
    /// The suction arm.
    pub suction_arm: SuctionArmConfig,
    /// Damage thresholds.
    pub damage: DamageLimits,
    /// Where the card's frame starts on the table: x, y (m), yaw (rad)
    /// (default (0.75, 0.12), 0: the presets' centres, left of the ideal
    /// hinge and in the top camera's view).
    pub box_pose: [f64; 3],
    /// Linear RGB albedo of the table (default dark grey-green).
    pub table_colour: [f32; 3],
}

impl Default for CardboardConfig {
    fn default() -> Self {
        Self {
            noise: CardboardNoise::default(),
            top_camera: CameraPlacement::top(),
            front_camera: CameraPlacement::front(),
            ideal_hinge: IdealHinge::default(),
            test_arm: TestArmConfig::default(),
            suction_arm: SuctionArmConfig::default(),
            damage: DamageLimits::default(),
            box_pose: [0.75, 0.12, 0.0],
            table_colour: [0.10, 0.17, 0.12],
        }
    }
}

/// Which camera.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CameraId {
    /// Looks straight down at the work area.
    Top,
    /// Looks obliquely at the hinge-test area.
    Front,
}

struct Servo {
    info: JointInfo,
    pos: f64,
    target: f64,
    speed: f64,
}

impl Servo {
    fn new(name: &str, kind: JointKind, lower: f64, upper: f64, max_speed: f64, pos: f64) -> Self {
        Self {
            info: JointInfo {
                name: name.into(),
                kind,
                limits: JointLimits {
                    lower,
                    upper,
                    max_speed,
                },
            },
            pos,
            target: pos,
            speed: 0.0,
        }
    }

    fn step(&mut self, dt: f64) {
        let err = self.target - self.pos;
        let step = self.speed * dt;
        self.pos = if err.abs() <= step {
            self.target
        } else {
            self.pos + step * err.signum()
        };
    }
}

struct CameraState {
    placement: CameraPlacement,
    world_from_camera: DAffine3,
    renderer: Renderer,
    sensor: KinectSensor,
    /// Index of the last frame delivered or skipped (frame k is at tick
    /// 10k); 0 before the first.
    last_frame: u64,
    sequence: u64,
}

struct Grasp {
    cup_from_card: DAffine3,
    face: usize,
}

struct Meshes {
    table: Arc<TriMesh>,
    cup: Arc<TriMesh>,
    wrist: Arc<TriMesh>,
    forearm: Arc<TriMesh>,
    rod: Arc<TriMesh>,
    finger_arm: Arc<TriMesh>,
    faces: Vec<(Arc<TriMesh>, Arc<TriMesh>)>,
    front_art: Arc<LineArt>,
    back_art: Arc<LineArt>,
}

const FOREARM_LENGTH: f64 = 0.40;
const FINGER_ARM_LENGTH: f64 = 0.35;
const ROD_RADIUS: f64 = 0.006;

struct World {
    spec: BoxSpec,
    geometry: CardGeometry,
    config: CardboardConfig,
    tick: u64,
    suction: Vec<Servo>,
    test: Servo,
    /// Pose of the flat card frame (plane at z = CARD_Z + lift).
    world_from_card: DAffine3,
    grasp: Option<Grasp>,
    root: usize,
    resolution: TestResolution,
    unheld_reported: bool,
    damage_active: bool,
    effort_noise: EffortNoiseState,
    rng_effort: Xoshiro256PlusPlus,
    rng_play: Xoshiro256PlusPlus,
    effort_buffer: VecDeque<Wrench>,
    last_wrench: Wrench,
    faults: Vec<Fault>,
    cameras: [CameraState; 2],
    meshes: Meshes,
}

fn planar(x: f64, y: f64, yaw: f64, z: f64) -> DAffine3 {
    DAffine3::from_rotation_translation(DQuat::from_rotation_z(yaw), DVec3::new(x, y, z))
}

fn affine_f32(a: &DAffine3) -> Affine3A {
    Affine3A::from_cols_array(&a.to_cols_array().map(|v| v as f32))
}

/// Pose of a z-axis mesh (cylinder) of length `length` from `start` along
/// unit `dir`.
fn along(start: DVec3, dir: DVec3, length: f64) -> DAffine3 {
    DAffine3::from_rotation_translation(
        DQuat::from_rotation_arc(DVec3::Z, dir),
        start + dir * (0.5 * length),
    )
}

/// A simulated Baxter-like two-arm setup with a flat-pack box on a table
/// (thesis 6.3–6.5). A cheap handle: clones share one world.
///
/// ```
/// use amb_hw::{Actuators, DepthCamera, JointTarget};
/// use amb_sim::cardboard::{BoxSpec, CardboardConfig, CardboardSim};
/// let sim = CardboardSim::new(BoxSpec::box_b(), CardboardConfig::default())?;
/// let mut top = sim.top_camera();
/// let frame = top.grab()?; // 640x480, t = 1/30 s
/// assert_eq!(frame.colour.width(), 640);
/// let mut arm = sim.suction_arm();
/// arm.command(&[JointTarget::new("suction_lift", 0.10, 0.05)])?;
/// while !arm.is_settled()? {
///     sim.step();
/// }
/// assert!(sim.faults().is_empty());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone)]
pub struct CardboardSim {
    world: Arc<Mutex<World>>,
    suction_info: Arc<[JointInfo]>,
    test_info: Arc<[JointInfo]>,
}

impl std::fmt::Debug for CardboardSim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CardboardSim")
            .field("box", &self.lock().spec.name)
            .finish()
    }
}

impl CardboardSim {
    /// Builds the world with `spec` lying flat at `config.box_pose`.
    ///
    /// # Errors
    /// [`SimError::BoxSpec`] for an invalid box, [`SimError::InvalidArgument`]
    /// for an unusable configuration (camera placement, non-finite or
    /// non-positive constants, a start pose outside the limits).
    pub fn new(spec: BoxSpec, config: CardboardConfig) -> Result<Self, SimError> {
        let geometry = CardGeometry::new(&spec)?;
        let bad = |what: String| SimError::InvalidArgument(format!("cardboard config: {what}"));
        let t = &config.test_arm;
        for (name, v) in [
            ("test_arm.lever", t.lever),
            ("test_arm.max_phase", t.max_phase),
            ("test_arm.max_speed", t.max_speed),
            ("test_arm.arm_stiffness", t.arm_stiffness),
            ("suction_arm.max_speed", config.suction_arm.max_speed),
            (
                "suction_arm.max_yaw_speed",
                config.suction_arm.max_yaw_speed,
            ),
            ("suction_arm.lift_max", config.suction_arm.lift_max),
            ("damage.max_force", config.damage.max_force),
            ("damage.max_bend", config.damage.max_bend),
            ("ideal_hinge.half_length", config.ideal_hinge.half_length),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(bad(format!("{name} = {v} must be finite and positive")));
            }
        }
        if !config
            .box_pose
            .iter()
            .chain(&config.ideal_hinge.centre)
            .chain([&config.ideal_hinge.yaw])
            .all(|v| v.is_finite())
        {
            return Err(bad("box_pose and ideal_hinge must be finite".into()));
        }
        let s = &config.suction_arm;
        let suction = vec![
            Servo::new(
                SUCTION_JOINTS[0],
                JointKind::Prismatic,
                s.x[0],
                s.x[1],
                s.max_speed,
                s.start[0],
            ),
            Servo::new(
                SUCTION_JOINTS[1],
                JointKind::Prismatic,
                s.y[0],
                s.y[1],
                s.max_speed,
                s.start[1],
            ),
            Servo::new(
                SUCTION_JOINTS[2],
                JointKind::Revolute,
                s.yaw[0],
                s.yaw[1],
                s.max_yaw_speed,
                s.start[2],
            ),
            Servo::new(
                SUCTION_JOINTS[3],
                JointKind::Prismatic,
                0.0,
                s.lift_max,
                s.max_speed,
                s.start[3],
            ),
            Servo::new(SUCTION_JOINTS[4], JointKind::Prismatic, 0.0, 1.0, 10.0, 0.0),
        ];
        for sv in &suction {
            let l = &sv.info.limits;
            if !(l.lower < l.upper) || !l.contains(sv.pos) {
                return Err(bad(format!(
                    "{} starts at {} outside [{}, {}]",
                    sv.info.name, sv.pos, l.lower, l.upper
                )));
            }
        }
        let test = Servo::new(
            TEST_JOINT,
            JointKind::Revolute,
            0.0,
            t.max_phase,
            t.max_speed,
            0.0,
        );
        let camera = |p: &CameraPlacement, salt: u64| -> Result<CameraState, SimError> {
            Ok(CameraState {
                world_from_camera: p.world_from_camera()?,
                renderer: {
                    let mut r = Renderer::new(p.intrinsics);
                    r.ambient = 0.40;
                    r
                },
                sensor: KinectSensor::new(
                    config.noise.depth.clone(),
                    config.noise.colour_sigma,
                    config.noise.seed ^ salt,
                ),
                placement: p.clone(),
                last_frame: 0,
                sequence: 0,
            })
        };
        let cameras = [
            camera(&config.top_camera, 0x7090_0001)?,
            camera(&config.front_camera, 0xf207_0002)?,
        ];
        let meshes = Meshes {
            table: Arc::new(TriMesh::cuboid(Vec3::new(1.6, 1.6, 0.05))),
            cup: Arc::new(TriMesh::cylinder(0.02, 0.03)),
            wrist: Arc::new(TriMesh::cuboid(Vec3::new(0.07, 0.04, 0.10))),
            forearm: Arc::new(TriMesh::cylinder(0.035, FOREARM_LENGTH as f32)),
            rod: Arc::new(TriMesh::cylinder(ROD_RADIUS as f32, 0.05)),
            finger_arm: Arc::new(TriMesh::cylinder(0.025, FINGER_ARM_LENGTH as f32)),
            faces: (0..geometry.faces.len())
                .map(|f| {
                    let (a, b) = geometry.face_meshes(f);
                    (Arc::new(a), Arc::new(b))
                })
                .collect(),
            front_art: Arc::new(line_art(&spec, true)),
            back_art: Arc::new(line_art(&spec, false)),
        };
        let [bx, by, byaw] = config.box_pose;
        let mut rng_effort = Xoshiro256PlusPlus::seed_from_u64(config.noise.seed ^ 0xeff0_0003);
        let effort_noise = EffortNoiseState::new(config.noise.effort.clone(), &mut rng_effort);
        let world = World {
            root: geometry.largest_face(),
            world_from_card: planar(bx, by, byaw, CARD_Z),
            grasp: None,
            resolution: TestResolution {
                contact: Contact::Free,
                force: DVec3::ZERO,
            },
            unheld_reported: false,
            damage_active: false,
            effort_noise,
            rng_effort,
            rng_play: Xoshiro256PlusPlus::seed_from_u64(config.noise.seed ^ 0x91a7_0004),
            effort_buffer: VecDeque::new(),
            last_wrench: Wrench {
                force: DVec3::ZERO,
                torque: DVec3::ZERO,
                frame: "base".into(),
                timestamp: 0.0,
            },
            faults: Vec::new(),
            cameras,
            meshes,
            tick: 0,
            spec,
            geometry,
            config,
            suction,
            test,
        };
        let suction_info: Arc<[JointInfo]> = world.suction.iter().map(|s| s.info.clone()).collect();
        let test_info: Arc<[JointInfo]> = Arc::from(vec![world.test.info.clone()]);
        Ok(Self {
            world: Arc::new(Mutex::new(world)),
            suction_info,
            test_info,
        })
    }

    fn lock(&self) -> MutexGuard<'_, World> {
        // A panic while holding the lock leaves the world as consistent as
        // the last completed step; keep using it.
        self.world.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The top camera (thesis 6.4.4: image plane parallel to the table).
    pub fn top_camera(&self) -> BoxCamera {
        BoxCamera {
            sim: self.clone(),
            id: CameraId::Top,
        }
    }

    /// The front (chest) camera that watches the hinge test (Fig. 6.1).
    pub fn front_camera(&self) -> BoxCamera {
        BoxCamera {
            sim: self.clone(),
            id: CameraId::Front,
        }
    }

    /// The left arm with the vacuum gripper.
    pub fn suction_arm(&self) -> SuctionArm {
        SuctionArm { sim: self.clone() }
    }

    /// The right arm playing the recorded hinge-test motion, with its
    /// effort sensor.
    pub fn test_arm(&self) -> TestArm {
        TestArm { sim: self.clone() }
    }

    /// Advances simulated time by one camera frame (1/30 s) without
    /// rendering.
    pub fn step(&self) {
        self.lock().advance_ticks(TICKS_PER_FRAME);
    }

    /// Advances simulated time by `seconds` (rounded to the 1/300 s physics
    /// tick; negative or NaN does nothing).
    pub fn advance(&self, seconds: f64) {
        if seconds > 0.0 {
            let ticks = (seconds * PHYSICS_RATE_HZ as f64).round() as u64;
            self.lock().advance_ticks(ticks);
        }
    }

    /// Simulated time, seconds since power-on.
    pub fn time(&self) -> f64 {
        self.lock().time()
    }

    /// Faults so far: commands beyond joint limits, card damage, hinge
    /// tests on an unheld card.
    pub fn faults(&self) -> Vec<Fault> {
        self.lock().faults.clone()
    }

    /// The ideal hinge of the recorded test motion (known to the robot).
    pub fn ideal_hinge(&self) -> IdealHinge {
        self.lock().config.ideal_hinge.clone()
    }

    /// The configuration the world was built with (camera placements, arm
    /// limits: calibration the robot knows).
    pub fn config(&self) -> CardboardConfig {
        self.lock().config.clone()
    }

    /// Puts the box down flat at card-frame pose (x, y, yaw) on the table,
    /// as an experimenter would between runs.
    ///
    /// # Errors
    /// [`SimError::InvalidArgument`] while the cup holds the box or for a
    /// non-finite pose.
    pub fn place_box(&self, x: f64, y: f64, yaw: f64) -> Result<(), SimError> {
        let mut w = self.lock();
        if w.grasp.is_some() {
            return Err(SimError::InvalidArgument(
                "place_box: the suction cup is holding the box".into(),
            ));
        }
        if !(x.is_finite() && y.is_finite() && yaw.is_finite()) {
            return Err(SimError::InvalidArgument(
                "place_box: pose not finite".into(),
            ));
        }
        w.world_from_card = planar(x, y, yaw, CARD_Z);
        Ok(())
    }

    /// Ground truth, for scoring only: algorithm code must never call it.
    pub fn ground_truth(&self) -> BoxTruth {
        BoxTruth { sim: self.clone() }
    }
}

/// The straight lines of a card side: creases on both sides, decoys on the
/// printed side only.
fn line_art(spec: &BoxSpec, front: bool) -> LineArt {
    let f = |p: [f64; 2]| [p[0] as f32, p[1] as f32];
    let crease = if front {
        spec.crease.front_reflectance
    } else {
        spec.crease.back_reflectance
    };
    let mut lines: Vec<ArtLine> = spec
        .hinges
        .iter()
        .map(|h| ArtLine {
            a: f(h.a),
            b: f(h.b),
            width: spec.crease.width as f32,
            reflectance: crease as f32,
        })
        .collect();
    if front {
        lines.extend(spec.decoys.iter().map(|d| ArtLine {
            a: f(d.a),
            b: f(d.b),
            width: d.width_or_default() as f32,
            reflectance: d.reflectance_or_default() as f32,
        }));
    }
    LineArt { face_z: 0.0, lines }
}

impl World {
    fn time(&self) -> f64 {
        self.tick as f64 / PHYSICS_RATE_HZ as f64
    }

    fn cup_pose(&self) -> (DAffine3, f64, bool) {
        let p: Vec<f64> = self.suction.iter().map(|s| s.pos).collect();
        (planar(p[0], p[1], p[2], CARD_Z + p[3]), p[3], p[4] >= 0.5)
    }

    fn advance_ticks(&mut self, n: u64) {
        for _ in 0..n {
            self.tick += 1;
            self.physics_tick();
            if self.tick.is_multiple_of(TICKS_PER_EFFORT) {
                self.sample_effort();
            }
        }
    }

    fn physics_tick(&mut self) {
        let dt = 1.0 / PHYSICS_RATE_HZ as f64;
        for s in &mut self.suction {
            s.step(dt);
        }
        self.test.step(dt);
        // Vacuum: grip when on and the cup touches the card, release when
        // off (the card drops flat onto the table).
        let (world_from_cup, lift, vacuum) = self.cup_pose();
        match &self.grasp {
            Some(_) if vacuum => {}
            Some(_) => {
                self.grasp = None;
                self.world_from_card.translation.z = CARD_Z;
            }
            None if vacuum
                && lift <= GRIP_HEIGHT
                && self.world_from_card.translation.z <= CARD_Z + 1e-9 =>
            {
                let cup_in_card = self
                    .world_from_card
                    .inverse()
                    .transform_point3(world_from_cup.translation)
                    .truncate();
                if let Some(face) = self.geometry.face_at(cup_in_card) {
                    // The cup seals at card height wherever it is pressed.
                    let cup_at_card = planar(
                        world_from_cup.translation.x,
                        world_from_cup.translation.y,
                        yaw_of(&world_from_cup),
                        CARD_Z,
                    );
                    self.grasp = Some(Grasp {
                        cup_from_card: cup_at_card.inverse() * self.world_from_card,
                        face,
                    });
                }
            }
            None => {}
        }
        if let Some(g) = &self.grasp {
            // Held: the card follows the cup (rigidly, lifted with it).
            let flat = planar(
                world_from_cup.translation.x,
                world_from_cup.translation.y,
                yaw_of(&world_from_cup),
                CARD_Z + lift,
            );
            self.world_from_card = flat * g.cup_from_card;
            self.root = g.face;
        } else {
            self.root = self.geometry.largest_face();
        }
        let resting = self.world_from_card.translation.z <= CARD_Z + 1e-3;
        let t = &self.config.test_arm;
        let rig = TestRig {
            spec: &self.spec,
            geometry: &self.geometry,
            ideal: &self.config.ideal_hinge,
            lever: t.lever,
            arm_stiffness: t.arm_stiffness,
        };
        self.resolution = if resting {
            resolve(
                &rig,
                &self.world_from_card,
                CARD_Z,
                self.root,
                self.test.pos,
            )
        } else {
            TestResolution {
                contact: Contact::Free,
                force: DVec3::ZERO,
            }
        };
        let touching = self.resolution.contact != Contact::Free;
        if touching && self.grasp.is_none() && !self.unheld_reported {
            self.unheld_reported = true;
            self.faults.push(Fault {
                time: self.time(),
                kind: FaultKind::UnheldHingeTest,
            });
        }
        if !touching {
            self.unheld_reported = false;
        }
        let force = self.resolution.force.length();
        let bend = match self.resolution.contact {
            Contact::Blocked { bend } => bend,
            _ => 0.0,
        };
        let d = &self.config.damage;
        if force > d.max_force || bend > d.max_bend {
            if !self.damage_active {
                self.damage_active = true;
                self.faults.push(Fault {
                    time: self.time(),
                    kind: FaultKind::CardDamage { force, bend },
                });
                // The safety controller stops the test arm where it is.
                self.test.target = self.test.pos;
            }
        } else {
            self.damage_active = false;
        }
    }

    fn sample_effort(&mut self) {
        let dt = 1.0 / EFFORT_RATE_HZ as f64;
        let force = self.effort_noise.sample(
            self.resolution.force,
            self.test.pos,
            dt,
            &mut self.rng_effort,
        );
        let w = Wrench {
            force,
            torque: DVec3::ZERO,
            frame: "base".into(),
            timestamp: self.time(),
        };
        if self.effort_buffer.len() >= EFFORT_BUFFER {
            self.effort_buffer.pop_front();
        }
        self.effort_buffer.push_back(w.clone());
        self.last_wrench = w;
    }

    /// Motion of each face's card-frame points into the world.
    fn world_from_faces(&self) -> Vec<DAffine3> {
        let mut poses = vec![self.world_from_card; self.geometry.faces.len()];
        if let Contact::Hinge {
            hinge,
            angle,
            ref faces,
            ..
        } = self.resolution.contact
        {
            let h = &self.geometry.hinges[hinge];
            let left = (h.b - h.a).normalize().perp();
            let u = if faces.contains(&h.faces[0]) {
                left
            } else {
                -left
            };
            let fold = self.world_from_card * fold_about(h.a, h.b, u, angle);
            for &f in faces {
                poses[f] = fold;
            }
        }
        poses
    }

    fn hinge_angles(&self) -> Vec<f64> {
        let mut a = vec![0.0; self.geometry.hinges.len()];
        if let Contact::Hinge { hinge, angle, .. } = self.resolution.contact {
            a[hinge] = angle;
        }
        a
    }

    /// The finger rod's centre, world: on the card where it touches,
    /// stopped under the card where it is blocked, on its circle otherwise.
    fn finger_centre(&self) -> DVec3 {
        let ideal = &self.config.ideal_hinge;
        let lever = self.config.test_arm.lever;
        let c = DVec3::new(ideal.centre[0], ideal.centre[1], CARD_Z);
        let s = ideal.lift_side();
        let phase = match self.resolution.contact {
            Contact::Blocked { .. } => 0.0,
            _ => self.test.pos,
        };
        let tip = c + lever * (phase.cos() * s + phase.sin() * DVec3::Z);
        let normal = match self.resolution.contact {
            Contact::Hinge { .. } => self.resolution.force.try_normalize().unwrap_or(DVec3::Z),
            _ => DVec3::Z,
        };
        tip - normal * ROD_RADIUS
    }

    /// Renders camera `id` at the current instant.
    fn render(&mut self, id: CameraId) -> RgbdFrame {
        let ci = id as usize;
        let camera_from_world = self.cameras[ci].world_from_camera.inverse();
        let m = &self.meshes;
        type Item = (Arc<TriMesh>, DAffine3, Vec3, u32);
        let mut items: Vec<Item> = Vec::with_capacity(8);
        let tc = self.config.table_colour;
        items.push((
            m.table.clone(),
            camera_from_world * DAffine3::from_translation(DVec3::new(0.75, 0.0, -0.025)),
            Vec3::from_array(tc),
            4001,
        ));
        let (world_from_cup, _, _) = self.cup_pose();
        let cup = world_from_cup.translation;
        let yaw = yaw_of(&world_from_cup);
        items.push((
            m.cup.clone(),
            camera_from_world * DAffine3::from_translation(cup + DVec3::Z * 0.015),
            Vec3::new(0.12, 0.12, 0.13),
            4002,
        ));
        items.push((
            m.wrist.clone(),
            camera_from_world * planar(cup.x, cup.y, yaw, cup.z + 0.08),
            Vec3::new(0.50, 0.07, 0.07),
            4003,
        ));
        let fore_dir = DVec3::new(-0.3, 0.5, 0.8).normalize();
        items.push((
            m.forearm.clone(),
            camera_from_world * along(cup + DVec3::Z * 0.13, fore_dir, FOREARM_LENGTH),
            Vec3::new(0.50, 0.07, 0.07),
            4004,
        ));
        let rod = self.finger_centre();
        let d = self.config.ideal_hinge.direction();
        items.push((
            m.rod.clone(),
            camera_from_world * along(rod - d * 0.025, d, 0.05),
            Vec3::new(0.70, 0.70, 0.72),
            4005,
        ));
        // The finger's arm reaches in from the robot's right, across the
        // line, behind the card it lifts (on its underside).
        let n = match self.resolution.contact {
            Contact::Hinge { .. } => self.resolution.force.try_normalize().unwrap_or(DVec3::Z),
            _ => DVec3::Z,
        };
        let side = self.config.ideal_hinge.lift_side();
        let arm_dir = (side - 0.5 * n + 0.5 * DVec3::Z).normalize();
        items.push((
            m.finger_arm.clone(),
            camera_from_world * along(rod + side * 0.01, arm_dir, FINGER_ARM_LENGTH),
            Vec3::new(0.22, 0.22, 0.24),
            4006,
        ));
        let poses = self.world_from_faces();
        let front_colour = Vec3::from_array(self.spec.front_colour.map(|v| v as f32));
        let back_colour = Vec3::from_array(self.spec.back_colour.map(|v| v as f32));
        let seed = self.spec.texture_seed;
        let faces: Vec<(Item, Arc<LineArt>)> = m
            .faces
            .iter()
            .zip(&poses)
            .flat_map(|((front, back), pose)| {
                [
                    (
                        (front.clone(), camera_from_world * *pose, front_colour, seed),
                        m.front_art.clone(),
                    ),
                    (
                        (
                            back.clone(),
                            camera_from_world * *pose,
                            back_colour,
                            seed ^ 0x55,
                        ),
                        m.back_art.clone(),
                    ),
                ]
            })
            .collect();
        let draw: Vec<DrawItem<'_>> = items
            .iter()
            .map(|(mesh, pose, albedo, seed)| DrawItem {
                mesh,
                camera_from_mesh: affine_f32(pose),
                albedo: *albedo,
                texture_seed: *seed,
            })
            .collect();
        let decorated: Vec<DecoratedItem<'_>> = faces
            .iter()
            .map(|((mesh, pose, albedo, seed), art)| DecoratedItem {
                item: DrawItem {
                    mesh,
                    camera_from_mesh: affine_f32(pose),
                    albedo: *albedo,
                    texture_seed: *seed,
                },
                art,
            })
            .collect();
        // Light from above, a little in front of and to the left of the robot.
        let light_world = DVec3::new(0.3, 0.3, 1.0).normalize();
        let light = (camera_from_world.matrix3 * light_world).as_vec3();
        let timestamp = self.time();
        let cam = &mut self.cameras[ci];
        cam.renderer
            .rasterise_decorated(&draw, &[], &decorated, light);
        let k = cam.placement.intrinsics;
        let (depth, colour) = cam.sensor.capture(&cam.renderer);
        let (w, h) = (k.width, k.height);
        cam.sequence += 1;
        RgbdFrame {
            depth: DepthImage::from_vec(w, h, depth).unwrap_or_else(|_| DepthImage::new(w, h)),
            colour: RgbImage::from_raw(w, h, colour).unwrap_or_else(|| RgbImage::new(w, h)),
            intrinsics: k,
            timestamp,
            sequence: cam.sequence,
        }
    }

    /// Moves time on to camera `id`'s next frame.
    fn next_frame(&mut self, id: CameraId) {
        let cam = &self.cameras[id as usize];
        let now_frame = self.tick.div_ceil(TICKS_PER_FRAME);
        let k = (cam.last_frame + 1).max(now_frame);
        let target = k * TICKS_PER_FRAME;
        if target > self.tick {
            self.advance_ticks(target - self.tick);
        }
        self.cameras[id as usize].last_frame = k;
    }

    /// Validates and applies joint commands to `servos` (the suction arm's
    /// or the test arm's): unknown joints and bad numbers are errors; a
    /// target outside the limits is an error *and* a recorded fault. On any
    /// error nothing moves.
    fn command(&mut self, test_arm: bool, targets: &[JointTarget]) -> Result<(), HwError> {
        let time = self.time();
        let servos: &[Servo] = if test_arm {
            std::slice::from_ref(&self.test)
        } else {
            &self.suction
        };
        let mut indexed = Vec::with_capacity(targets.len());
        for t in targets {
            let i = servos
                .iter()
                .position(|s| s.info.name == t.joint)
                .ok_or_else(|| HwError::UnknownJoint {
                    name: t.joint.clone(),
                })?;
            t.validate()?;
            let l = servos[i].info.limits;
            if !l.contains(t.position) {
                let limit = t.position.clamp(l.lower, l.upper);
                self.faults.push(Fault {
                    time,
                    kind: FaultKind::JointLimit {
                        joint: t.joint.clone(),
                        target: t.position,
                        limit,
                    },
                });
                return Err(HwError::LimitViolation {
                    joint: t.joint.clone(),
                    value: t.position,
                    lower: l.lower,
                    upper: l.upper,
                });
            }
            indexed.push((i, t));
        }
        let noise = &self.config.noise;
        let (play_m, play_rad) = (noise.play_m, noise.play_rad);
        for (i, t) in indexed {
            let servo = if test_arm {
                &mut self.test
            } else {
                &mut self.suction[i]
            };
            let sigma = match (servo.info.kind, servo.info.name.as_str()) {
                (_, "suction_vacuum") => 0.0,
                (JointKind::Prismatic, _) => play_m,
                (JointKind::Revolute, _) => play_rad,
            };
            let mut target = t.position;
            if sigma > 0.0 {
                let g: f64 = StandardNormal.sample(&mut self.rng_play);
                let l = servo.info.limits;
                target = (target + g * sigma).clamp(l.lower, l.upper);
            }
            servo.target = target;
            servo.speed = t.speed.min(servo.info.limits.max_speed);
        }
        Ok(())
    }
}

fn yaw_of(a: &DAffine3) -> f64 {
    a.matrix3.x_axis.y.atan2(a.matrix3.x_axis.x)
}

/// One of the two cameras: [`DepthCamera`] (registered colour and depth,
/// the depth through the Kinect-like model of [`crate::kinect`]) and a
/// colour-only [`ZoomCamera`] with the single zoom level 1.0, for code
/// that needs only colour (the thesis' Baxter cameras are colour cameras).
#[derive(Clone, Debug)]
pub struct BoxCamera {
    sim: CardboardSim,
    id: CameraId,
}

impl BoxCamera {
    /// Which camera this is.
    pub fn id(&self) -> CameraId {
        self.id
    }

    /// The camera's calibrated pose in the world (optical frame: x right,
    /// y down, z forward). Calibration the robot knows, not ground truth.
    pub fn world_from_camera(&self) -> DAffine3 {
        self.sim.lock().cameras[self.id as usize].world_from_camera
    }
}

const ZOOM_LEVELS: [f32; 1] = [1.0];

impl DepthCamera for BoxCamera {
    fn intrinsics(&self) -> Intrinsics {
        self.sim.lock().cameras[self.id as usize]
            .placement
            .intrinsics
    }

    /// The camera's next frame (see the module docs on time).
    fn grab(&mut self) -> Result<RgbdFrame, HwError> {
        let mut w = self.sim.lock();
        w.next_frame(self.id);
        Ok(w.render(self.id))
    }

    /// Moves time on to the camera's next frame without rendering it.
    fn skip(&mut self) -> Result<(), HwError> {
        let mut w = self.sim.lock();
        w.next_frame(self.id);
        w.cameras[self.id as usize].sequence += 1;
        Ok(())
    }
}

impl ZoomCamera for BoxCamera {
    fn zoom_levels(&self) -> &[f32] {
        &ZOOM_LEVELS
    }

    fn set_zoom(&mut self, level: usize) -> Result<(), HwError> {
        if level == 0 {
            Ok(())
        } else {
            Err(HwError::InvalidArgument {
                what: format!("zoom level {level}: this camera has only level 0"),
            })
        }
    }

    fn zoom(&self) -> usize {
        0
    }

    fn grab(&mut self) -> Result<ColourFrame, HwError> {
        let f = DepthCamera::grab(self)?;
        Ok(ColourFrame {
            image: f.colour,
            intrinsics: f.intrinsics,
            timestamp: f.timestamp,
        })
    }
}

/// The left arm with the vacuum gripper (thesis 6.3, 6.4.4.2): it slides
/// and turns the box in the table plane.
///
/// Joints ([`SUCTION_JOINTS`]): `suction_x`, `suction_y` (m, the cup's
/// position on the table, world), `suction_yaw` (rad), `suction_lift` (m,
/// cup height above the top of a card lying on the table) and
/// `suction_vacuum`, a prismatic pseudo-joint 0..1 for the vacuum valve
/// (on at or above 0.5; it switches in 0.1 s at full speed), so that the
/// gripper is commanded through [`Actuators`] like any joint.
///
/// With the vacuum on and the cup within [`GRIP_HEIGHT`] of a card lying
/// on the table, over the card, the cup grips: the card then moves rigidly
/// with the cup (sliding on the table, or lifted), and the face under the
/// cup is the root of the face tree. Vacuum off releases it and it drops
/// flat. Encoders are absolute (Baxter's are); each command settles at its
/// target plus seeded joint play. A target outside the limits is refused
/// with [`HwError::LimitViolation`] and recorded as a
/// [`FaultKind::JointLimit`].
#[derive(Clone, Debug)]
pub struct SuctionArm {
    sim: CardboardSim,
}

impl SuctionArm {
    /// Whether the cup is holding the card.
    pub fn is_holding(&self) -> bool {
        self.sim.lock().grasp.is_some()
    }
}

impl Actuators for SuctionArm {
    fn joints(&self) -> &[JointInfo] {
        &self.sim.suction_info
    }

    fn command(&mut self, targets: &[JointTarget]) -> Result<(), HwError> {
        self.sim.lock().command(false, targets)
    }

    fn read_positions(&mut self) -> Result<JointState, HwError> {
        let w = self.sim.lock();
        Ok(JointState {
            positions: w.suction.iter().map(|s| s.pos).collect(),
            timestamp: w.time(),
        })
    }

    fn is_settled(&mut self) -> Result<bool, HwError> {
        Ok(self.sim.lock().suction.iter().all(|s| s.pos == s.target))
    }
}

/// The right arm playing the recorded hinge-test motion (thesis 6.4.4.2),
/// and the effort sensor at its finger (6.4.4.3).
///
/// One joint, [`TEST_JOINT`]: the phase φ of the motion, 0 to
/// `max_phase` rad; the finger's tip is at
/// `c + lever·(cos φ·s + sin φ·z)` about the ideal hinge (see
/// [`super::physics`]). Commanding φ up plays the motion; commanding the
/// current phase (or 0) stops or reverses it, which is how a haptic abort
/// is done. The encoder reads the motor side of the series-elastic
/// actuator: where the card stops the finger, it still reads the commanded
/// motion and only the effort tells. Card damage stops the arm (a
/// [`FaultKind::CardDamage`] fault).
///
/// [`EffortSensor::wrench`] gives the latest 100 Hz sample (force the
/// finger exerts, world frame `"base"`, newtons; torque zero: a point
/// contact at the finger tip); [`TestArm::effort_samples`] gives every
/// sample since the previous call.
#[derive(Clone, Debug)]
pub struct TestArm {
    sim: CardboardSim,
}

impl TestArm {
    /// Every effort sample (100 Hz of simulated time, oldest first) taken
    /// since the previous call, at most [`EFFORT_BUFFER`] of them.
    pub fn effort_samples(&mut self) -> Vec<Wrench> {
        self.sim.lock().effort_buffer.drain(..).collect()
    }

    /// Where the finger's tip is at phase `phase` (rad) on its circle,
    /// world, metres (the recorded motion, known to the robot).
    pub fn finger_tip(&self, phase: f64) -> DVec3 {
        let w = self.sim.lock();
        let i = &w.config.ideal_hinge;
        let c = DVec3::new(i.centre[0], i.centre[1], CARD_Z);
        c + w.config.test_arm.lever * (phase.cos() * i.lift_side() + phase.sin() * DVec3::Z)
    }
}

impl Actuators for TestArm {
    fn joints(&self) -> &[JointInfo] {
        &self.sim.test_info
    }

    fn command(&mut self, targets: &[JointTarget]) -> Result<(), HwError> {
        self.sim.lock().command(true, targets)
    }

    fn read_positions(&mut self) -> Result<JointState, HwError> {
        let w = self.sim.lock();
        Ok(JointState {
            positions: vec![w.test.pos],
            timestamp: w.time(),
        })
    }

    fn is_settled(&mut self) -> Result<bool, HwError> {
        let w = self.sim.lock();
        Ok(w.test.pos == w.test.target)
    }
}

impl EffortSensor for TestArm {
    fn wrench(&mut self) -> Result<Wrench, HwError> {
        Ok(self.sim.lock().last_wrench.clone())
    }

    /// [`TestArm::effort_samples`].
    fn readings(&mut self) -> Result<Vec<Wrench>, HwError> {
        Ok(self.effort_samples())
    }
}

/// Ground truth of a [`CardboardSim`], for scoring only.
///
/// Card-frame coordinates are the [`BoxSpec`]'s. Algorithm code must not
/// use any of this.
#[derive(Clone, Debug)]
pub struct BoxTruth {
    sim: CardboardSim,
}

impl BoxTruth {
    /// True hinge angles, rad, in the spec's hinge order (positive: the
    /// faces fold up, towards the printed side).
    pub fn hinge_angles(&self) -> Vec<f64> {
        self.sim.lock().hinge_angles()
    }

    /// Pose of the card frame of the faces that lie flat (all but those
    /// lifted by the test), world: the box pose.
    pub fn world_from_card(&self) -> DAffine3 {
        self.sim.lock().world_from_card
    }

    /// For each face, the motion of its card-frame points into the world.
    pub fn world_from_faces(&self) -> Vec<DAffine3> {
        self.sim.lock().world_from_faces()
    }

    /// The face under the suction cup, if it holds the card.
    pub fn held_face(&self) -> Option<usize> {
        self.sim.lock().grasp.as_ref().map(|g| g.face)
    }

    /// What the finger is doing.
    pub fn contact(&self) -> Contact {
        self.sim.lock().resolution.contact.clone()
    }

    /// The noise-free force the finger exerts, world, newtons.
    pub fn finger_force(&self) -> DVec3 {
        self.sim.lock().resolution.force
    }

    /// The card cut into its true faces.
    pub fn geometry(&self) -> CardGeometry {
        self.sim.lock().geometry.clone()
    }

    /// The box.
    pub fn spec(&self) -> BoxSpec {
        self.sim.lock().spec.clone()
    }

    /// The true phase of the test arm and the true suction-arm joints
    /// (equal to the encoders: they are absolute).
    pub fn joints(&self) -> (Vec<f64>, f64) {
        let w = self.sim.lock();
        (w.suction.iter().map(|s| s.pos).collect(), w.test.pos)
    }

    /// The card outline in the world, at the box pose (metres).
    pub fn outline_in_world(&self) -> Vec<DVec3> {
        let w = self.sim.lock();
        w.geometry
            .outline
            .iter()
            .map(|p| w.world_from_card.transform_point3(p.extend(0.0)))
            .collect()
    }

    /// The card point under card-frame point `p` of face `face`, world.
    pub fn face_point(&self, face: usize, p: DVec2) -> Option<DVec3> {
        let poses = self.world_from_faces();
        poses.get(face).map(|t| t.transform_point3(p.extend(0.0)))
    }
}
