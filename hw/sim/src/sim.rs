//! The simulated robot: actuators, camera, scene and fault log behind one
//! shareable handle.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};

use amb_hw::image::RgbImage;
use amb_hw::{
    Actuators, ColourFrame, DepthCamera, DepthImage, HwError, Intrinsics, JointInfo, JointKind,
    JointLimits, JointState, JointTarget, RgbdFrame, ZoomCamera,
};
use glam::{Affine3A, DAffine3, DQuat, DVec3, EulerRot, Vec3};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::SimError;
use crate::collision::{CollisionChecker, Obstacle};
use crate::kinect::{KinectSensor, add_colour_noise};
use crate::mesh::TriMesh;
use crate::printed::{ObjectSpec, PrintedObject};
use crate::render::{DrawItem, Print, PrintedItem, Renderer, TexturedItem};
use crate::rig::{DEFAULT_URDF, Rig, ZoomMount};
use crate::robot::{JointType, MeshPaths, RobotModel};

/// A fault the simulated robot suffered: the run can be scored for damage.
#[derive(Clone, Debug, PartialEq)]
pub struct Fault {
    /// Simulated time, seconds.
    pub time: f64,
    /// What happened.
    pub kind: FaultKind,
}

/// Kinds of [`Fault`].
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum FaultKind {
    /// A joint was driven into its true limit; it stopped there.
    JointLimit {
        /// Joint name.
        joint: String,
        /// Where the motion was heading, true joint coordinates (rad or m).
        target: f64,
        /// The limit it stopped at (rad or m).
        limit: f64,
    },
    /// Two bodies would have collided; the motion stopped before contact.
    Collision {
        /// First body (a link).
        a: String,
        /// Second body (a link or a scene obstacle).
        b: String,
    },
    /// The hinge-test finger forced the card beyond the damage limits
    /// ([`crate::cardboard::DamageLimits`]): more force than allowed, or
    /// bending where there is no hinge. The test arm stopped there.
    CardDamage {
        /// Finger force when the limit was crossed, newtons.
        force: f64,
        /// Card deflection where it has no hinge, metres (0 at a hinge).
        bend: f64,
    },
    /// The hinge-test finger touched a card the suction cup was not holding
    /// (thesis 6.4.4.2 holds the box with the left arm during a test).
    UnheldHingeTest,
}

/// Faults to inject on demand, to test how algorithms cope.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Injection {
    /// The next `frames` grabs time out ([`HwError::Timeout`]); time still
    /// advances one frame each.
    DroppedFrames {
        /// How many grabs fail.
        frames: u32,
    },
    /// The camera stalls: the next grab delivers a frame and the `frames`
    /// grabs after it repeat its images (with new timestamps and sequence
    /// numbers), as a stalled driver does.
    FrozenCamera {
        /// How many grabs repeat.
        frames: u32,
    },
    /// The joint's encoder jumps by `jump` (rad or m) and keeps the error, as
    /// after missed counts.
    EncoderGlitch {
        /// Joint name.
        joint: String,
        /// Size of the jump (rad or m).
        jump: f64,
    },
    /// The depth camera returns no depth (every pixel invalid) for the
    /// next `frames` frames it delivers or skips (a dropped frame does not
    /// count), as when its projector fails or sunlight drowns its pattern;
    /// the colour image is unchanged.
    BlindDepth {
        /// How many frames have no depth.
        frames: u32,
    },
    /// A box passes in front of the camera, left to right, over `frames`
    /// frames at `distance` metres.
    Occluder {
        /// Duration of the pass, frames.
        frames: u32,
        /// Distance from the camera, metres.
        distance: f64,
    },
}

struct Servo {
    /// Encoder offset = true position at power-on.
    offset: f64,
    /// True-coordinate target (commanded + offset + play).
    target: f64,
    /// Current speed, rad/s or m/s.
    speed: f64,
    max_speed: f64,
    /// Accumulated encoder glitches.
    glitch: f64,
}

struct Occluder {
    frames: u32,
    elapsed: u32,
    distance: f64,
}

struct SceneItem {
    mesh: Arc<TriMesh>,
    world_from_mesh: DAffine3,
    colour: Vec3,
    /// What is printed on the mesh's +z face (the marker board).
    print: Option<Arc<Print>>,
}

/// The zoom camera's mount, lens state and buffers.
struct ZoomState {
    mount: ZoomMount,
    link: Option<usize>,
    link_from_camera: DAffine3,
    level: usize,
    renderer: Renderer,
    rng: Xoshiro256PlusPlus,
    noise_bytes: Vec<u8>,
    blur_scratch: Vec<u8>,
}

/// How the object in front of the robot is held.
#[derive(Clone, Copy, Debug)]
enum Hold {
    /// A person holds it at this pose (plus sway with these phases).
    Presented {
        world_from_object: DAffine3,
        phase: [f64; 4],
    },
    /// The robot's hand holds it.
    Grasped { hand_from_object: DAffine3 },
}

struct HeldObject {
    object: Arc<PrintedObject>,
    hold: Hold,
}

/// Who holds the object in front of the robot ([`Sim::hold_state`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum HoldState {
    /// No object.
    Nothing,
    /// A person holds an object in front of the robot
    /// ([`Sim::present_object`]).
    Presented,
    /// The robot's hand holds it ([`Sim::grasp_presented`]).
    Grasped,
}

/// Largest distance a presented object may move into the robot's grasp,
/// metres ([`Sim::grasp_presented`]).
pub const GRASP_REACH_M: f64 = 0.15;

/// Largest distance from the hand link's origin to a grasped object's
/// bounding sphere, metres ([`Sim::grasp_presented`]).
pub const GRASP_CLEARANCE_M: f64 = 0.05;

/// Which camera a frame is drawn for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum CameraKind {
    Depth,
    Zoom,
}

/// A mesh, its camera_from_mesh, albedo and texture seed.
type SceneMesh = (Arc<TriMesh>, DAffine3, Vec3, u32);

/// Everything one camera draws this frame: meshes with their
/// camera_from_mesh, albedo and texture seed; printed boards; textured
/// objects.
struct SceneDraw {
    items: Vec<SceneMesh>,
    printed: Vec<(SceneMesh, Arc<Print>)>,
    textured: Vec<(Arc<PrintedObject>, DAffine3)>,
}

/// The texture seed the Sim draws visual `visual` of link `link` with (the
/// hand stage draws the robot's visuals with the same).
pub(crate) fn visual_texture_seed(link: usize, visual: usize) -> u32 {
    (link * 16 + visual) as u32
}

/// The Sim's light direction (unit, towards the light) in the frame of a
/// camera at `world_from_camera`: from above, behind and to the left of the
/// robot (it lights the wall). The light is fixed in the world.
pub(crate) fn light_in_camera(world_from_camera: &DAffine3) -> Vec3 {
    let light_world = DVec3::new(-0.5, 0.3, 1.0).normalize();
    (world_from_camera.inverse().matrix3 * light_world).as_vec3()
}

impl SceneDraw {
    /// Rasterises everything into `renderer`.
    fn rasterise(&self, renderer: &mut Renderer, light_in_camera: Vec3) {
        let draw: Vec<DrawItem<'_>> = self
            .items
            .iter()
            .map(|(m, pose, colour, seed)| DrawItem {
                mesh: m,
                camera_from_mesh: affine_f32(pose),
                albedo: *colour,
                texture_seed: *seed,
            })
            .collect();
        let printed: Vec<PrintedItem<'_>> = self
            .printed
            .iter()
            .map(|((m, pose, colour, seed), print)| PrintedItem {
                item: DrawItem {
                    mesh: m,
                    camera_from_mesh: affine_f32(pose),
                    albedo: *colour,
                    texture_seed: *seed,
                },
                print,
            })
            .collect();
        let textured: Vec<TexturedItem<'_>> = self
            .textured
            .iter()
            .flat_map(|(o, pose)| {
                let pose = affine_f32(pose);
                let gloss = o.spec().gloss;
                o.parts().iter().map(move |mesh| TexturedItem {
                    mesh,
                    camera_from_mesh: pose,
                    gloss,
                })
            })
            .collect();
        if textured.is_empty() {
            renderer.rasterise_printed(&draw, &printed, light_in_camera);
        } else {
            renderer.rasterise_textured(&draw, &printed, &[], &textured, light_in_camera);
        }
    }
}

struct World {
    rig: Rig,
    robot: RobotModel,
    /// Index in `robot.joints` of each actuated joint.
    actuated: Vec<usize>,
    hand_link: usize,
    camera_link: Option<usize>,
    link_from_camera: DAffine3,
    /// True positions of every URDF joint.
    q: Vec<f64>,
    servos: Vec<Servo>,
    poses: Vec<DAffine3>,
    checker: CollisionChecker,
    scene: Vec<SceneItem>,
    distractor_mesh: Arc<TriMesh>,
    occluder_mesh: Arc<TriMesh>,
    time: f64,
    sequence: u64,
    renderer: Renderer,
    sensor: KinectSensor,
    rng_play: Xoshiro256PlusPlus,
    faults: Vec<Fault>,
    drop_frames: u32,
    freeze_frames: u32,
    blind_frames: u32,
    last_frame: Option<(DepthImage, RgbImage)>,
    occluder: Option<Occluder>,
    zoom: Option<ZoomState>,
    held: Option<HeldObject>,
    rng_sway: Xoshiro256PlusPlus,
}

/// A simulated robot with an RGB-D camera, implementing [`Actuators`] and
/// [`DepthCamera`].
///
/// `Sim` is a cheap handle: clones share one simulated world, so an
/// algorithm can take the robot's arm and camera as two `&mut` trait objects.
/// Simulated time advances only when a frame is grabbed (or [`Sim::step`] is
/// called): joints move in lock-step with the camera at the rig's frame rate.
///
/// Ground truth is deliberately behind [`Sim::ground_truth`], for evaluation
/// code only.
///
/// ```
/// use amb_hw::{Actuators, DepthCamera, JointTarget};
/// let mut sim = amb_sim::Sim::default_rig()?;
/// let frame = sim.grab()?;
/// assert_eq!((frame.depth.width(), frame.depth.height()), (640, 480));
/// sim.command(&[JointTarget::new("r_elbow", 0.1, 0.2)])?;
/// while !sim.is_settled()? {
///     sim.step();
/// }
/// assert!((sim.read_positions()?.positions[5] - 0.1).abs() < 1e-3);
/// assert!(sim.faults().is_empty());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone)]
pub struct Sim {
    world: Arc<Mutex<World>>,
    joint_info: Arc<[JointInfo]>,
    intrinsics: Intrinsics,
}

impl std::fmt::Debug for Sim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sim")
            .field("joints", &self.joint_info.len())
            .field("intrinsics", &self.intrinsics)
            .finish()
    }
}

fn rpy_deg(rpy: [f64; 3]) -> DQuat {
    let [r, p, y] = rpy.map(f64::to_radians);
    DQuat::from_euler(EulerRot::ZYX, y, p, r)
}

fn affine_f32(a: &DAffine3) -> Affine3A {
    Affine3A::from_cols_array(&a.to_cols_array().map(|v| v as f32))
}

/// Per-unit scale of rig degrees: radians for revolute joints, metres (from
/// millimetres) for prismatic ones.
fn rig_unit(kind: JointType) -> f64 {
    if kind == JointType::Prismatic {
        1e-3
    } else {
        1f64.to_radians()
    }
}

impl Sim {
    /// The built-in BERT-like rig (Chapter 3) with default noise.
    pub fn default_rig() -> Result<Self, SimError> {
        Self::new(Rig::default_rig(), Path::new("."))
    }

    /// Reads a rig file and builds its simulator.
    pub fn from_rig_file(path: &Path) -> Result<Self, SimError> {
        let (rig, dir) = Rig::from_file(path)?;
        Self::build(rig, &dir, path)
    }

    /// Builds a simulator for `rig`, resolving relative paths against
    /// `base_dir` (the rig file's folder). Fails with a typed error naming
    /// the file and field when the rig and its URDF disagree.
    pub fn new(rig: Rig, base_dir: &Path) -> Result<Self, SimError> {
        let source = PathBuf::from(format!("<rig {:?}>", rig.name));
        Self::build(rig, base_dir, &source)
    }

    /// [`Sim::new`], naming `rig_file` in errors.
    fn build(rig: Rig, base_dir: &Path, rig_file: &Path) -> Result<Self, SimError> {
        let rig_err = |field: String, reason: String| SimError::Rig {
            file: rig_file.to_owned(),
            field,
            reason,
        };
        let package_dirs: Vec<PathBuf> =
            rig.package_paths.iter().map(|p| base_dir.join(p)).collect();
        let robot = if rig.urdf == Path::new("<built-in>") {
            RobotModel::from_urdf_str(
                DEFAULT_URDF,
                Path::new("<built-in bert.urdf>"),
                &MeshPaths {
                    base_dir: base_dir.to_owned(),
                    package_dirs,
                },
            )?
        } else {
            RobotModel::from_urdf_file(&base_dir.join(&rig.urdf), &package_dirs)?
        };
        let hand_link = robot.link_index(&rig.hand_link).ok_or_else(|| {
            rig_err(
                "hand_link".into(),
                format!("no link {:?} in the URDF", rig.hand_link),
            )
        })?;
        let camera_link = if rig.camera.link == "world" {
            None
        } else {
            Some(robot.link_index(&rig.camera.link).ok_or_else(|| {
                rig_err(
                    "camera.link".into(),
                    format!("no link {:?} in the URDF", rig.camera.link),
                )
            })?)
        };
        let link_from_camera = DAffine3::from_rotation_translation(
            rpy_deg(rig.camera.rpy_deg),
            DVec3::from_array(rig.camera.xyz),
        );

        let mut q = vec![0.0; robot.joints.len()];
        // Passive movable joints rest at zero, or at the limit nearest zero.
        for (i, j) in robot.joints.iter().enumerate() {
            if j.is_movable() {
                q[i] = 0.0f64.clamp(j.lower, j.upper);
            }
        }
        let mut actuated = Vec::new();
        let mut servos = Vec::new();
        let mut joint_info = Vec::new();
        for (i, rj) in rig.joints.iter().enumerate() {
            let ji = robot.joint_index(&rj.name).ok_or_else(|| {
                rig_err(
                    format!("joints[{i}].name"),
                    format!("no joint {:?} in the URDF", rj.name),
                )
            })?;
            let j = &robot.joints[ji];
            if !j.is_movable() {
                return Err(rig_err(
                    format!("joints[{i}].name"),
                    format!("{:?} is a fixed joint", rj.name),
                ));
            }
            let unit = rig_unit(j.kind);
            let power_on = rj.power_on_deg * unit;
            if power_on < j.lower || power_on > j.upper {
                return Err(rig_err(
                    format!("joints[{i}].power_on_deg"),
                    format!(
                        "{} is outside the URDF limits [{:.3}, {:.3}]",
                        rj.power_on_deg,
                        j.lower / unit,
                        j.upper / unit
                    ),
                ));
            }
            q[ji] = power_on;
            let max_speed = (rj.max_speed_deg_s * unit).min(j.max_velocity);
            actuated.push(ji);
            servos.push(Servo {
                offset: power_on,
                target: power_on,
                speed: 0.0,
                max_speed,
                glitch: 0.0,
            });
            joint_info.push(JointInfo {
                name: rj.name.clone(),
                kind: if j.kind == JointType::Prismatic {
                    JointKind::Prismatic
                } else {
                    JointKind::Revolute
                },
                limits: JointLimits {
                    lower: j.lower,
                    upper: j.upper,
                    max_speed,
                },
            });
        }

        // Scene: wall, floor, static objects (also collision obstacles).
        let mut scene = Vec::new();
        let mut obstacles = Vec::new();
        let mut add_box =
            |name: String, size: DVec3, pose: DAffine3, colour: Vec3, print: Option<Arc<Print>>| {
                let mesh = Arc::new(TriMesh::cuboid(size.as_vec3()));
                if let Some(hull) =
                    parry3d::shape::ConvexPolyhedron::from_convex_hull(&mesh.positions)
                {
                    obstacles.push(Obstacle::new(name, pose, Arc::new(hull)));
                }
                scene.push(SceneItem {
                    mesh,
                    world_from_mesh: pose,
                    colour,
                    print,
                });
            };
        let s = &rig.scene;
        // Wall and floor meet without hidden overlap (hidden geometry still
        // costs rasterisation): the wall stands on the floor, the floor ends
        // at the wall.
        let (wall_bottom, wall_top) = (s.floor_height.unwrap_or(-1.5), 2.5);
        if let Some(d) = s.wall_distance {
            add_box(
                "wall".into(),
                DVec3::new(0.05, 6.0, wall_top - wall_bottom),
                DAffine3::from_translation(DVec3::new(
                    d + 0.025,
                    0.0,
                    0.5 * (wall_top + wall_bottom),
                )),
                Vec3::new(0.78, 0.76, 0.70),
                None,
            );
        }
        if let Some(h) = s.floor_height {
            let (near, far) = (-2.0, s.wall_distance.unwrap_or(4.0));
            add_box(
                "floor".into(),
                DVec3::new(far - near, 6.0, 0.05),
                DAffine3::from_translation(DVec3::new(0.5 * (near + far), 0.0, h - 0.025)),
                Vec3::new(0.42, 0.40, 0.38),
                None,
            );
        }
        for (i, o) in s.objects.iter().enumerate() {
            add_box(
                format!("object {i}"),
                DVec3::from_array(o.size),
                DAffine3::from_rotation_translation(rpy_deg(o.rpy_deg), DVec3::from_array(o.xyz)),
                Vec3::from_array(o.colour),
                None,
            );
        }
        // The marker board sits beyond the arm's reach on the built-in rig
        // (MarkerBoard::bert), so as an obstacle it only guards against
        // rigs that put it in the way.
        if let Some(b) = &s.marker_board {
            let (size, pose) = b.box_pose();
            add_box(
                "marker board".into(),
                size,
                pose,
                Vec3::new(0.90, 0.90, 0.88),
                Some(Arc::new(b.print())),
            );
            if let Some((size, pose)) = b.post_pose() {
                add_box(
                    "marker board post".into(),
                    size,
                    pose,
                    Vec3::new(0.30, 0.30, 0.32),
                    None,
                );
            }
        }
        let poses = robot.link_poses(&q);
        let checker = CollisionChecker::new(&robot, obstacles, &poses);

        let seed = rig.noise.seed;
        let intrinsics = rig.camera.intrinsics;
        let zoom = match &rig.zoom_camera {
            None => None,
            Some(m) => {
                let link = if m.link == "world" {
                    None
                } else {
                    Some(robot.link_index(&m.link).ok_or_else(|| {
                        rig_err(
                            "zoom_camera.link".into(),
                            format!("no link {:?} in the URDF", m.link),
                        )
                    })?)
                };
                Some(ZoomState {
                    link,
                    link_from_camera: DAffine3::from_rotation_translation(
                        rpy_deg(m.rpy_deg),
                        DVec3::from_array(m.xyz),
                    ),
                    level: 0,
                    // Sized on the first photo: a rig that never takes one
                    // does not hold 25 MB of buffers.
                    renderer: Renderer::new(Intrinsics {
                        width: 1,
                        height: 1,
                        ..m.base_intrinsics()
                    }),
                    rng: Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x200e_0004),
                    noise_bytes: Vec::new(),
                    blur_scratch: Vec::new(),
                    mount: m.clone(),
                })
            }
        };
        let world = World {
            renderer: Renderer::new(intrinsics),
            sensor: KinectSensor::new(rig.noise.depth.clone(), rig.noise.colour_sigma, seed),
            rng_play: Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x91a7_0003),
            distractor_mesh: Arc::new(TriMesh::cuboid(Vec3::new(0.14, 0.14, 0.14))),
            occluder_mesh: Arc::new(TriMesh::cuboid(Vec3::new(0.12, 0.5, 0.02))),
            rig,
            robot,
            actuated,
            hand_link,
            camera_link,
            link_from_camera,
            q,
            servos,
            poses,
            checker,
            scene,
            time: 0.0,
            sequence: 0,
            faults: Vec::new(),
            drop_frames: 0,
            freeze_frames: 0,
            blind_frames: 0,
            last_frame: None,
            occluder: None,
            zoom,
            held: None,
            rng_sway: Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x5a7a_0005),
        };
        Ok(Self {
            world: Arc::new(Mutex::new(world)),
            joint_info: joint_info.into(),
            intrinsics,
        })
    }

    fn lock(&self) -> MutexGuard<'_, World> {
        // A panic while holding the lock is a bug in this crate; the state is
        // still consistent (every update is applied at once), so keep going.
        self.world.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Advances simulated time by one frame without rendering.
    pub fn step(&mut self) {
        self.lock().step();
    }

    /// Simulated time, seconds since power-on.
    pub fn time(&self) -> f64 {
        self.lock().time
    }

    /// Faults recorded so far (limit hits and collisions).
    pub fn faults(&self) -> Vec<Fault> {
        self.lock().faults.clone()
    }

    /// Injects a fault; see [`Injection`].
    pub fn inject(&mut self, injection: Injection) -> Result<(), SimError> {
        let mut w = self.lock();
        match injection {
            Injection::DroppedFrames { frames } => w.drop_frames += frames,
            Injection::FrozenCamera { frames } => w.freeze_frames += frames,
            Injection::BlindDepth { frames } => {
                w.blind_frames = w.blind_frames.saturating_add(frames);
            }
            Injection::EncoderGlitch { joint, jump } => {
                let i = self
                    .joint_info
                    .iter()
                    .position(|j| j.name == joint)
                    .ok_or(HwError::UnknownJoint { name: joint })?;
                if !jump.is_finite() {
                    return Err(SimError::InvalidArgument(format!(
                        "encoder glitch {jump} is not finite"
                    )));
                }
                w.servos[i].glitch += jump;
            }
            Injection::Occluder { frames, distance } => {
                if frames == 0 || !(distance > 0.0) {
                    return Err(SimError::InvalidArgument(
                        "occluder needs frames > 0 and distance > 0".into(),
                    ));
                }
                w.occluder = Some(Occluder {
                    frames,
                    elapsed: 0,
                    distance,
                });
            }
        }
        Ok(())
    }

    /// The rig this simulator was built from.
    pub fn rig(&self) -> Rig {
        self.lock().rig.clone()
    }

    /// Ground truth, for evaluation code only: algorithm crates must never
    /// call this (it is what they are scored against).
    pub fn ground_truth(&self) -> GroundTruth {
        GroundTruth { sim: self.clone() }
    }

    /// A handle to the robot's high-resolution zoom camera (the rig's
    /// `[zoom_camera]`), sharing this simulated world like a clone of the
    /// `Sim`: its photos show the robot, the scene and any presented or
    /// held object.
    ///
    /// # Errors
    /// [`SimError::NoZoomCamera`] if the rig has none.
    pub fn zoom_camera(&self) -> Result<SimZoomCamera, SimError> {
        let w = self.lock();
        match &w.zoom {
            Some(z) => Ok(SimZoomCamera {
                sim: self.clone(),
                levels: z.mount.zoom_levels.clone().into(),
            }),
            None => Err(SimError::NoZoomCamera {
                rig: w.rig.name.clone(),
            }),
        }
    }

    /// A person holds the object `spec` describes in front of the robot at
    /// `world_from_object` (URDF root frame): the cameras see it from the
    /// next frame on. It sways slowly about that pose, by
    /// [`Noise::hand_sway_m`](crate::Noise::hand_sway_m) (a sum of slow
    /// sines with seeded phases: about 0.2–0.4 Hz). It is not a collision
    /// obstacle. An object already presented is replaced.
    ///
    /// ```
    /// use amb_hw::{DepthCamera, ZoomCamera};
    /// use amb_sim::{HoldState, Sim, printed};
    /// use glam::{DAffine3, DMat3, DVec3};
    ///
    /// let mut sim = Sim::default_rig()?;
    /// let gt = sim.ground_truth(); // for placing and scoring only
    /// let spec = &printed::example_objects()?[4]; // ibuprofen
    /// // A person holds the box beside the hand, its front (−y) facing the
    /// // depth camera and its top (+z) up in the image.
    /// let world_from_camera = gt.world_from_camera();
    /// let world_from_hand = gt.world_from_link("r_hand").unwrap();
    /// let hand_in_camera = (world_from_camera.inverse() * world_from_hand).translation;
    /// let camera_from_object = DAffine3::from_mat3_translation(
    ///     DMat3::from_cols(DVec3::X, DVec3::Z, DVec3::NEG_Y),
    ///     hand_in_camera + DVec3::new(-0.07, -0.02, 0.0),
    /// );
    /// let world_from_object = world_from_camera * camera_from_object;
    /// sim.present_object(spec, world_from_object)?;
    /// // (Play the reach motion here.) The hand closes on it where it is.
    /// let hand_from_object = world_from_hand.inverse() * world_from_object;
    /// sim.grasp_presented(hand_from_object)?;
    /// assert_eq!(sim.hold_state(), HoldState::Grasped);
    ///
    /// let depth_frame = sim.grab()?; // the Kinect sees it
    /// let mut zoom = sim.zoom_camera()?;
    /// zoom.set_zoom(1)?;
    /// let photo = zoom.grab()?; // 2048x1536 at 1.7x
    /// assert!(gt.zoom_camera_from_object().is_some());
    /// let truth = gt.object_spec().unwrap().ground_truth_text();
    /// assert!(truth.contains(&"Ibuprofen".to_string()));
    /// sim.release_object()?;
    /// # let _ = (depth_frame, photo);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// [`SimError::ObjectSpec`] if the spec is invalid,
    /// [`SimError::HeldObject`] if the hand holds an object or the pose is
    /// not finite.
    pub fn present_object(
        &mut self,
        spec: &ObjectSpec,
        world_from_object: DAffine3,
    ) -> Result<(), SimError> {
        let object = Arc::new(spec.build()?);
        self.present_built(object, world_from_object)
    }

    /// [`Sim::present_object`] with an object already built (its textures
    /// are shared, not copied).
    ///
    /// # Errors
    /// As [`Sim::present_object`].
    pub fn present_built(
        &mut self,
        object: Arc<PrintedObject>,
        world_from_object: DAffine3,
    ) -> Result<(), SimError> {
        if !world_from_object.is_finite() {
            return Err(SimError::HeldObject {
                reason: "the presented pose is not finite".into(),
            });
        }
        let mut w = self.lock();
        if let Some(HeldObject {
            hold: Hold::Grasped { .. },
            object: held,
        }) = &w.held
        {
            return Err(SimError::HeldObject {
                reason: format!("the hand holds {:?}: release it first", held.spec().name),
            });
        }
        let phase = std::array::from_fn(|_| {
            let u: f64 = StandardNormal.sample(&mut w.rng_sway);
            u * std::f64::consts::PI
        });
        w.held = Some(HeldObject {
            object,
            hold: Hold::Presented {
                world_from_object,
                phase,
            },
        });
        Ok(())
    }

    /// Closes the hand on the presented object: from now on it is fixed to
    /// the hand link at `hand_from_object` and moves with it (the thesis's
    /// robot reaches out, the person places the object in its hand, the hand
    /// closes: 7.3.1). Play the reach motion first: the object moves from
    /// where the person holds it to where the grasp puts it, and that
    /// distance must be at most [`GRASP_REACH_M`]; and the grasp must hold
    /// it: the hand link's origin within [`GRASP_CLEARANCE_M`] of the
    /// object's bounding sphere (about its origin).
    ///
    /// # Errors
    /// [`SimError::HeldObject`] if nothing is presented, the hand already
    /// holds it, the grasp is not finite or does not touch the object, or
    /// the hand is too far from where the person holds it.
    pub fn grasp_presented(&mut self, hand_from_object: DAffine3) -> Result<(), SimError> {
        if !hand_from_object.is_finite() {
            return Err(SimError::HeldObject {
                reason: "the grasp pose is not finite".into(),
            });
        }
        let mut w = self.lock();
        let world_from_hand = w.poses[w.hand_link];
        let time = w.time;
        let sway = w.rig.noise.hand_sway_m;
        let Some(held) = &mut w.held else {
            return Err(SimError::HeldObject {
                reason: "nothing is presented to grasp".into(),
            });
        };
        let Hold::Presented {
            world_from_object,
            phase,
        } = held.hold
        else {
            return Err(SimError::HeldObject {
                reason: "the hand already holds the object".into(),
            });
        };
        // The hand must be at the object: its origin within
        // GRASP_CLEARANCE_M of the object's bounding sphere.
        let radius = held.object.bounding_radius() as f64;
        let reach = hand_from_object.translation.length();
        if reach > radius + GRASP_CLEARANCE_M {
            return Err(SimError::HeldObject {
                reason: format!(
                    "the grasp puts {:?}'s centre {reach:.3} m from the hand, more than its \
                     radius {radius:.3} m + {GRASP_CLEARANCE_M} m",
                    held.object.spec().name
                ),
            });
        }
        let now = swayed(world_from_object, phase, sway, time);
        let target = world_from_hand * hand_from_object;
        let gap = (now.translation - target.translation).length();
        if gap > GRASP_REACH_M {
            return Err(SimError::HeldObject {
                reason: format!(
                    "the grasp would move {:?} by {:.3} m, more than {GRASP_REACH_M} m: bring the hand closer",
                    held.object.spec().name,
                    gap
                ),
            });
        }
        held.hold = Hold::Grasped { hand_from_object };
        Ok(())
    }

    /// The person takes the object back (presented or held): it leaves the
    /// scene.
    ///
    /// # Errors
    /// [`SimError::HeldObject`] if there is none.
    pub fn release_object(&mut self) -> Result<(), SimError> {
        match self.lock().held.take() {
            Some(_) => Ok(()),
            None => Err(SimError::HeldObject {
                reason: "there is no object to release".into(),
            }),
        }
    }

    /// Whether an object is in front of the robot and who holds it (what the
    /// robot knows from its own gripper).
    pub fn hold_state(&self) -> HoldState {
        match self.lock().held.as_ref().map(|h| h.hold) {
            None => HoldState::Nothing,
            Some(Hold::Presented { .. }) => HoldState::Presented,
            Some(Hold::Grasped { .. }) => HoldState::Grasped,
        }
    }
}

/// `world_from_object` displaced by a person's sway of amplitude `amp`
/// (metres; `amp / 0.1 m` radians) at `time`.
fn swayed(world_from_object: DAffine3, phase: [f64; 4], amp: f64, time: f64) -> DAffine3 {
    if amp <= 0.0 {
        return world_from_object;
    }
    let tau = std::f64::consts::TAU;
    let s = |f: f64, p: f64| (tau * f * time + p).sin();
    let offset = DVec3::new(s(0.23, phase[0]), s(0.31, phase[1]), s(0.37, phase[2])) * amp;
    let turn = DQuat::from_rotation_z(amp / 0.1 * s(0.19, phase[3]));
    let mut out = world_from_object;
    out.translation += offset;
    out.matrix3 = glam::DMat3::from_quat(turn) * out.matrix3;
    out
}

impl World {
    fn dt(&self) -> f64 {
        1.0 / self.rig.frame_rate_hz
    }

    /// Moves every joint one frame towards its target, stopping everything
    /// at a joint limit or before a collision (both recorded as faults).
    fn step(&mut self) {
        let dt = self.dt();
        self.time += dt;
        let mut proposed = self.q.clone();
        let mut moved = false;
        let mut limit_fault = None;
        for (k, s) in self.servos.iter().enumerate() {
            let ji = self.actuated[k];
            let cur = self.q[ji];
            let err = s.target - cur;
            if err == 0.0 {
                continue;
            }
            moved = true;
            let stepsize = s.speed * dt;
            let mut next = if err.abs() <= stepsize {
                s.target
            } else {
                cur + stepsize * err.signum()
            };
            let j = &self.robot.joints[ji];
            if next > j.upper || next < j.lower {
                let limit = next.clamp(j.lower, j.upper);
                limit_fault.get_or_insert(FaultKind::JointLimit {
                    joint: j.name.clone(),
                    target: s.target,
                    limit,
                });
                next = limit;
            }
            proposed[ji] = next;
        }
        if !moved {
            return;
        }
        let poses = self.robot.link_poses(&proposed);
        if let Some((a, b)) = self.checker.first_collision(&self.robot, &poses) {
            self.faults.push(Fault {
                time: self.time,
                kind: FaultKind::Collision { a, b },
            });
            self.halt();
            return;
        }
        self.q = proposed;
        self.poses = poses;
        if let Some(kind) = limit_fault {
            self.faults.push(Fault {
                time: self.time,
                kind,
            });
            self.halt();
        }
    }

    /// Stops every joint where it is.
    fn halt(&mut self) {
        for (k, s) in self.servos.iter_mut().enumerate() {
            s.target = self.q[self.actuated[k]];
        }
    }

    fn world_from_camera(&self) -> DAffine3 {
        match self.camera_link {
            Some(l) => self.poses[l] * self.link_from_camera,
            None => self.link_from_camera,
        }
    }

    /// Advances one frame; a pending dropped frame is consumed and is a
    /// timeout (time still advances).
    fn next_frame(&mut self) -> Result<(), HwError> {
        self.step();
        if self.drop_frames > 0 {
            self.drop_frames -= 1;
            return Err(HwError::Timeout {
                device: "simulated depth camera".into(),
                after_s: self.dt(),
            });
        }
        Ok(())
    }

    /// Moves the injected occluder on by one frame, rendered or not.
    fn advance_occluder(&mut self) {
        if let Some(o) = &mut self.occluder {
            o.elapsed += 1;
            if o.elapsed > o.frames {
                self.occluder = None;
            }
        }
    }

    /// Where the object in front of the robot is now, if there is one.
    fn world_from_object(&self) -> Option<DAffine3> {
        let h = self.held.as_ref()?;
        Some(match h.hold {
            Hold::Presented {
                world_from_object,
                phase,
            } => swayed(
                world_from_object,
                phase,
                self.rig.noise.hand_sway_m,
                self.time,
            ),
            Hold::Grasped { hand_from_object } => self.poses[self.hand_link] * hand_from_object,
        })
    }

    fn world_from_zoom_camera(&self) -> Option<DAffine3> {
        let z = self.zoom.as_ref()?;
        Some(match z.link {
            Some(l) => self.poses[l] * z.link_from_camera,
            None => z.link_from_camera,
        })
    }

    /// Everything a camera at `world_from_camera` sees now: robot, scene,
    /// distractor, the occluder (which passes in front of the depth camera)
    /// and the presented or held object.
    fn scene_draw(&self, world_from_camera: DAffine3, camera: CameraKind) -> SceneDraw {
        let camera_from_world = world_from_camera.inverse();
        let mut draw = SceneDraw {
            items: Vec::new(),
            printed: Vec::new(),
            textured: Vec::new(),
        };
        for (li, link) in self.robot.links.iter().enumerate() {
            for (vi, v) in link.visuals.iter().enumerate() {
                draw.items.push((
                    v.mesh.clone(),
                    camera_from_world * self.poses[li] * v.link_from_mesh,
                    v.colour,
                    visual_texture_seed(li, vi),
                ));
            }
        }
        for (i, s) in self.scene.iter().enumerate() {
            let item = (
                s.mesh.clone(),
                camera_from_world * s.world_from_mesh,
                s.colour,
                1000 + i as u32,
            );
            match &s.print {
                None => draw.items.push(item),
                Some(p) => draw.printed.push((item, p.clone())),
            }
        }
        let sc = &self.rig.scene;
        if sc.distractor {
            let phase = std::f64::consts::TAU * self.time / sc.distractor_period_s;
            let c = DVec3::from_array(sc.distractor_centre)
                + DVec3::Y * sc.distractor_amplitude * phase.sin();
            let pose = DAffine3::from_rotation_translation(DQuat::from_rotation_z(0.5 * phase), c);
            draw.items.push((
                self.distractor_mesh.clone(),
                camera_from_world * pose,
                Vec3::new(0.3, 0.6, 0.35),
                2000,
            ));
        }
        if let Some(o) = &self.occluder {
            let s = o.elapsed as f64 / o.frames as f64;
            let half_width = o.distance * 0.7; // beyond the ±31° field of view
            let x = -half_width + 2.0 * half_width * s;
            // It passes in front of the depth camera.
            let kinect_from_occluder = DAffine3::from_translation(DVec3::new(x, 0.0, o.distance));
            let camera_from_occluder = match camera {
                CameraKind::Depth => kinect_from_occluder,
                CameraKind::Zoom => {
                    camera_from_world * self.world_from_camera() * kinect_from_occluder
                }
            };
            draw.items.push((
                self.occluder_mesh.clone(),
                camera_from_occluder,
                Vec3::new(0.5, 0.2, 0.2),
                3000,
            ));
        }
        if let (Some(h), Some(pose)) = (&self.held, self.world_from_object()) {
            draw.textured
                .push((h.object.clone(), camera_from_world * pose));
        }
        draw
    }

    /// Light direction (unit, towards the light) in a camera's frame, see
    /// [`light_in_camera`].
    fn light_in(world_from_camera: &DAffine3) -> Vec3 {
        light_in_camera(world_from_camera)
    }

    fn render(&mut self) -> (DepthImage, RgbImage) {
        let world_from_camera = self.world_from_camera();
        let draw = self.scene_draw(world_from_camera, CameraKind::Depth);
        self.advance_occluder();
        draw.rasterise(&mut self.renderer, Self::light_in(&world_from_camera));
        let k = self.rig.camera.intrinsics;
        let (w, h) = (k.width, k.height);
        let (depth, colour) = self.sensor.capture(&self.renderer);
        // Sizes match by construction; fall back to blank images otherwise.
        let depth = DepthImage::from_vec(w, h, depth).unwrap_or_else(|_| DepthImage::new(w, h));
        let image = RgbImage::from_raw(w, h, colour).unwrap_or_else(|| RgbImage::new(w, h));
        (depth, image)
    }

    /// Takes a zoom-camera photo: waits the capture delay (the joints move
    /// on), renders at the current zoom, blurs, adds noise. `None` without
    /// a zoom camera.
    fn zoom_photo(&mut self) -> Option<ColourFrame> {
        let mut z = self.zoom.take()?;
        let frames = (z.mount.capture_delay_s * self.rig.frame_rate_hz)
            .round()
            .max(1.0) as u32;
        for _ in 0..frames {
            self.step();
        }
        let k = z
            .mount
            .intrinsics(z.level)
            .unwrap_or_else(|| z.mount.base_intrinsics());
        if *z.renderer.intrinsics() != k {
            z.renderer.set_intrinsics(k);
        }
        self.zoom = Some(z);
        let world_from_camera = self.world_from_zoom_camera()?;
        let draw = self.scene_draw(world_from_camera, CameraKind::Zoom);
        let mut z = self.zoom.take()?;
        draw.rasterise(&mut z.renderer, Self::light_in(&world_from_camera));
        let mut colour = shade_parallel(&z.renderer);
        let (w, h) = (k.width as usize, k.height as usize);
        gaussian_blur_rgb(
            &mut colour,
            &mut z.blur_scratch,
            w,
            h,
            z.mount.blur_sigma_px,
        );
        add_colour_noise(
            self.rig.noise.zoom_colour_sigma,
            &mut z.rng,
            &mut z.noise_bytes,
            &mut colour,
        );
        self.zoom = Some(z);
        let image = RgbImage::from_raw(k.width, k.height, colour)
            .unwrap_or_else(|| RgbImage::new(k.width, k.height));
        Some(ColourFrame {
            image,
            intrinsics: k,
            timestamp: self.time,
        })
    }
}

/// Shades every row of a rasterised frame into RGB8, on up to two threads
/// (rows are independent).
fn shade_parallel(renderer: &Renderer) -> Vec<u8> {
    let k = renderer.intrinsics();
    let (w, h) = (k.width as usize, k.height as usize);
    let mut colour = vec![0u8; 3 * w * h];
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, 2);
    let rows_per = h.div_ceil(threads).max(1);
    std::thread::scope(|scope| {
        for (chunk, rgb) in colour.chunks_mut(3 * w * rows_per).enumerate() {
            scope.spawn(move || {
                let (mut iz, mut c2) = (vec![0.0f32; w], vec![0.0f32; w]);
                for (i, row) in rgb.chunks_exact_mut(3 * w).enumerate() {
                    renderer.shade_row(chunk * rows_per + i, &mut iz, &mut c2, row);
                }
            });
        }
    });
    colour
}

/// Separable Gaussian blur of an RGB8 image (standard deviation `sigma`
/// pixels, kernel radius ⌈3σ⌉, edges clamped), on up to two threads;
/// nothing for `sigma <= 0`. Weights are fixed point summing to exactly 256,
/// so that 16-bit accumulators cannot overflow (255 · 256 < 2^16), flat
/// regions stay flat and the loops vectorise 8 or 16 lanes wide.
pub(crate) fn gaussian_blur_rgb(
    rgb: &mut [u8],
    scratch: &mut Vec<u8>,
    w: usize,
    h: usize,
    sigma: f32,
) {
    if !(sigma > 0.0) || w == 0 || h == 0 || rgb.len() != 3 * w * h {
        return;
    }
    let weights = blur_weights(sigma);
    let r = weights.len() / 2;
    let stride = 3 * w;
    scratch.resize(rgb.len(), 0);
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, 2);
    let rows_per = h.div_ceil(threads).max(1);
    // Horizontal: rgb -> scratch, each row through a copy padded with its
    // edge pixels.
    std::thread::scope(|scope| {
        for (src, dst) in rgb
            .chunks(stride * rows_per)
            .zip(scratch.chunks_mut(stride * rows_per))
        {
            let weights = &weights;
            scope.spawn(move || {
                let mut padded = vec![0u8; stride + 6 * r];
                let mut acc = vec![0u16; stride];
                for (s, d) in src.chunks_exact(stride).zip(dst.chunks_exact_mut(stride)) {
                    padded[3 * r..3 * r + stride].copy_from_slice(s);
                    for i in 0..r {
                        padded[3 * i..3 * i + 3].copy_from_slice(&s[..3]);
                        let at = 3 * (r + w + i);
                        padded[at..at + 3].copy_from_slice(&s[stride - 3..]);
                    }
                    acc.fill(128); // rounding
                    for (i, &wt) in weights.iter().enumerate() {
                        for (a, &p) in acc.iter_mut().zip(&padded[3 * i..3 * i + stride]) {
                            *a += wt * p as u16;
                        }
                    }
                    for (o, &a) in d.iter_mut().zip(&acc) {
                        *o = (a >> 8) as u8;
                    }
                }
            });
        }
    });
    // Vertical: scratch -> rgb, whole rows at a time.
    let scratch: &[u8] = scratch;
    std::thread::scope(|scope| {
        for (chunk, out) in rgb.chunks_mut(stride * rows_per).enumerate() {
            let weights = &weights;
            scope.spawn(move || {
                let mut acc = vec![0u16; stride];
                for (j, o) in out.chunks_exact_mut(stride).enumerate() {
                    let y = chunk * rows_per + j;
                    acc.fill(128);
                    for (i, &wt) in weights.iter().enumerate() {
                        let sy = (y + i).saturating_sub(r).min(h - 1);
                        let src = &scratch[sy * stride..(sy + 1) * stride];
                        for (a, &p) in acc.iter_mut().zip(src) {
                            *a += wt * p as u16;
                        }
                    }
                    for (o, &a) in o.iter_mut().zip(&acc) {
                        *o = (a >> 8) as u8;
                    }
                }
            });
        }
    });
}

/// Gaussian weights of standard deviation `sigma` pixels over radius
/// ⌈3σ⌉, in 1/256 units summing to exactly 256 (the centre takes the
/// rounding remainder).
fn blur_weights(sigma: f32) -> Vec<u16> {
    let radius = (3.0 * sigma).ceil() as usize;
    let raw: Vec<f32> = (0..=2 * radius)
        .map(|i| {
            let d = i as f32 - radius as f32;
            (-0.5 * d * d / (sigma * sigma)).exp()
        })
        .collect();
    let total: f32 = raw.iter().sum();
    let mut weights: Vec<u16> = raw
        .iter()
        .map(|v| (v / total * 256.0).round() as u16)
        .collect();
    let sum: u16 = weights.iter().sum();
    weights[radius] = (weights[radius] + 256).saturating_sub(sum);
    weights
}

#[cfg(test)]
mod blur_tests {
    use super::*;

    #[test]
    fn blur_keeps_flat_regions_and_spreads_an_edge_symmetrically() {
        let (w, h) = (32, 8);
        let mut img = vec![0u8; 3 * w * h];
        for y in 0..h {
            for x in w / 2..w {
                img[3 * (y * w + x)..3 * (y * w + x) + 3].fill(200);
            }
        }
        let mut scratch = Vec::new();
        gaussian_blur_rgb(&mut img, &mut scratch, w, h, 0.6);
        let at = |x: usize| img[3 * (4 * w + x)] as i32;
        assert_eq!((at(0), at(5), at(w - 1)), (0, 0, 200)); // flat stays flat
        // Symmetric about the edge between x = 15 and 16.
        assert!((at(15) + at(16) - 200).abs() <= 1, "{} {}", at(15), at(16));
        assert!(at(15) > 10 && at(16) < 190, "{} {}", at(15), at(16));
        assert_eq!(at(13), 0);
        assert_eq!(blur_weights(0.6).iter().sum::<u16>(), 256);
        assert_eq!(blur_weights(2.0).len(), 13);
    }
}

/// The robot's high-resolution zoom camera (thesis 7.2), from
/// [`Sim::zoom_camera`]: a handle on the shared simulated world.
///
/// [`ZoomCamera::grab`] takes a still photo: simulated time advances by the
/// rig's `zoom_camera.capture_delay_s` (0.2 s on the built-in rig, rounded
/// to whole frames, at least one; the joints move on meanwhile, the depth
/// camera's frames in that time are not delivered), then the whole scene —
/// robot, background, the presented or held object — is rendered from the
/// camera's pose at the current zoom's intrinsics
/// ([`Intrinsics::zoomed`]), blurred by the lens (`blur_sigma_px`, 0.6 px),
/// given seeded colour noise ([`Noise::zoom_colour_sigma`](crate::Noise),
/// 1.5 levels; off with [`crate::Noise::off`]) and quantised to 8 bits,
/// highlights saturating at 255. The zoom level is a property of the
/// camera, shared by every handle.
///
/// ```
/// use amb_hw::ZoomCamera;
/// let sim = amb_sim::Sim::default_rig()?;
/// let mut camera = sim.zoom_camera()?;
/// assert_eq!(camera.zoom_levels(), [1.0, 1.7, 2.9, 5.0]);
/// camera.set_zoom(3)?;
/// let photo = camera.grab()?;
/// assert_eq!((photo.image.width(), photo.image.height()), (2048, 1536));
/// assert!((photo.intrinsics.fx - 5.0 * 2196.0).abs() < 1e-2);
/// assert!(camera.set_zoom(4).is_err());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone)]
pub struct SimZoomCamera {
    sim: Sim,
    levels: Arc<[f32]>,
}

impl std::fmt::Debug for SimZoomCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimZoomCamera")
            .field("levels", &self.levels)
            .field("zoom", &self.zoom())
            .finish()
    }
}

impl SimZoomCamera {
    /// Intrinsics at the current zoom level.
    pub fn intrinsics(&self) -> Intrinsics {
        let w = self.sim.lock();
        w.zoom
            .as_ref()
            .and_then(|z| z.mount.intrinsics(z.level))
            .unwrap_or_else(Intrinsics::kinect_v1)
    }

    /// Intrinsics at zoom level `level`, `None` out of range.
    pub fn intrinsics_at(&self, level: usize) -> Option<Intrinsics> {
        let w = self.sim.lock();
        w.zoom.as_ref().and_then(|z| z.mount.intrinsics(level))
    }

    /// The zoom camera's fixed pose in the depth camera's optical frame
    /// when both are on the same link (or both fixed in the world): the
    /// extrinsic calibration a stereo calibration would give, known to the
    /// robot like the cameras' intrinsics. `None` if they are on different
    /// links.
    pub fn depth_camera_from_zoom_camera(&self) -> Option<DAffine3> {
        let w = self.sim.lock();
        let z = w.zoom.as_ref()?;
        (z.link == w.camera_link).then(|| w.link_from_camera.inverse() * z.link_from_camera)
    }
}

impl ZoomCamera for SimZoomCamera {
    fn zoom_levels(&self) -> &[f32] {
        &self.levels
    }

    fn set_zoom(&mut self, level: usize) -> Result<(), HwError> {
        if level >= self.levels.len() {
            return Err(HwError::InvalidArgument {
                what: format!(
                    "zoom level {level}: this camera has levels 0 to {}",
                    self.levels.len() - 1
                ),
            });
        }
        if let Some(z) = &mut self.sim.lock().zoom {
            z.level = level;
        }
        Ok(())
    }

    fn zoom(&self) -> usize {
        self.sim.lock().zoom.as_ref().map_or(0, |z| z.level)
    }

    fn grab(&mut self) -> Result<ColourFrame, HwError> {
        self.sim
            .lock()
            .zoom_photo()
            .ok_or_else(|| HwError::InvalidArgument {
                what: "the rig has no zoom camera".into(),
            })
    }
}

impl Actuators for Sim {
    fn joints(&self) -> &[JointInfo] {
        &self.joint_info
    }

    fn command(&mut self, targets: &[JointTarget]) -> Result<(), HwError> {
        // Validate everything first: on any error, nothing moves.
        let mut indexed = Vec::with_capacity(targets.len());
        for t in targets {
            let i = self.joint_index(&t.joint)?;
            t.validate()?;
            indexed.push((i, t));
        }
        let mut w = self.lock();
        let sigma = w.rig.noise.joint_play_deg;
        for (i, t) in indexed {
            let ji = w.actuated[i];
            let kind = w.robot.joints[ji].kind;
            let (lower, upper) = (w.robot.joints[ji].lower, w.robot.joints[ji].upper);
            let s = &w.servos[i];
            let mut target = t.position + s.offset - s.glitch;
            let max_speed = s.max_speed;
            if sigma > 0.0 {
                let g: f64 = StandardNormal.sample(&mut w.rng_play);
                let played = target + g * sigma * rig_unit(kind);
                // Play never pushes a reachable target past a limit.
                target = if (lower..=upper).contains(&target) {
                    played.clamp(lower, upper)
                } else {
                    played
                };
            }
            let s = &mut w.servos[i];
            s.target = target;
            s.speed = t.speed.min(max_speed);
        }
        Ok(())
    }

    fn read_positions(&mut self) -> Result<JointState, HwError> {
        let w = self.lock();
        let positions = w
            .servos
            .iter()
            .zip(&w.actuated)
            .map(|(s, &ji)| w.q[ji] - s.offset + s.glitch)
            .collect();
        Ok(JointState {
            positions,
            timestamp: w.time,
        })
    }

    fn is_settled(&mut self) -> Result<bool, HwError> {
        let w = self.lock();
        Ok(w.servos
            .iter()
            .zip(&w.actuated)
            .all(|(s, &ji)| w.q[ji] == s.target))
    }
}

impl DepthCamera for Sim {
    fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }

    fn grab(&mut self) -> Result<RgbdFrame, HwError> {
        let mut w = self.lock();
        w.next_frame()?;
        // A frozen camera repeats the last frame it delivered; frames are
        // only kept while a freeze is pending (a copy costs ~0.3 ms).
        let frozen = if w.freeze_frames > 0 {
            w.last_frame.clone()
        } else {
            None
        };
        let (mut depth, colour) = match frozen {
            Some(last) => {
                w.freeze_frames -= 1;
                last
            }
            None => {
                let f = w.render();
                w.last_frame = (w.freeze_frames > 0).then(|| f.clone());
                f
            }
        };
        if w.blind_frames > 0 {
            w.blind_frames -= 1;
            depth = DepthImage::new(depth.width(), depth.height());
        }
        w.sequence += 1;
        Ok(RgbdFrame {
            depth,
            colour,
            intrinsics: self.intrinsics,
            timestamp: w.time,
            sequence: w.sequence,
        })
    }

    /// Advances one frame without rendering it: time, motion, the occluder,
    /// the sequence number, a blind depth camera and a pending dropped
    /// frame behave as for
    /// [`DepthCamera::grab`]. A pending freeze takes the grab path, so that
    /// the frame it repeats is the one a grab would have kept.
    fn skip(&mut self) -> Result<(), HwError> {
        let mut w = self.lock();
        if w.freeze_frames > 0 {
            drop(w);
            return self.grab().map(drop);
        }
        w.next_frame()?;
        w.advance_occluder();
        w.blind_frames = w.blind_frames.saturating_sub(1);
        w.sequence += 1;
        Ok(())
    }
}

/// Ground truth of a [`Sim`], for evaluation code only.
///
/// Everything an estimator could be scored against: true joint angles,
/// encoder offsets, link and camera poses, the hand's mesh. Algorithm code
/// must not use it; examples use it to score their results.
#[derive(Clone, Debug)]
pub struct GroundTruth {
    sim: Sim,
}

impl GroundTruth {
    /// True positions of the actuated joints (rad or m), in command order.
    pub fn joint_positions(&self) -> Vec<f64> {
        let w = self.sim.lock();
        w.actuated.iter().map(|&ji| w.q[ji]).collect()
    }

    /// Encoder offsets (true position at power-on) of the actuated joints.
    pub fn encoder_offsets(&self) -> Vec<f64> {
        self.sim.lock().servos.iter().map(|s| s.offset).collect()
    }

    /// Pose of a link in the world (URDF root) frame.
    pub fn world_from_link(&self, link: &str) -> Option<DAffine3> {
        let w = self.sim.lock();
        w.robot.link_index(link).map(|i| w.poses[i])
    }

    /// Pose of the camera's optical frame in the world frame.
    pub fn world_from_camera(&self) -> DAffine3 {
        self.sim.lock().world_from_camera()
    }

    /// Pose of the hand link in the camera frame.
    pub fn camera_from_hand(&self) -> DAffine3 {
        let w = self.sim.lock();
        w.world_from_camera().inverse() * w.poses[w.hand_link]
    }

    /// The hand's visual geometry as one mesh in the hand link's frame.
    pub fn hand_mesh(&self) -> TriMesh {
        let w = self.sim.lock();
        let mut out = TriMesh {
            closed: true,
            ..Default::default()
        };
        for v in &w.robot.links[w.hand_link].visuals {
            let f = v.link_from_mesh;
            out.append_transformed(&v.mesh, |p| f.transform_point3(p.as_dvec3()).as_vec3());
        }
        out
    }

    /// The robot model (links, joints, geometry) as loaded from the URDF.
    pub fn robot(&self) -> RobotModel {
        self.sim.lock().robot.clone()
    }

    /// Pose of the zoom camera's optical frame in the world frame (`None`
    /// without a zoom camera).
    pub fn world_from_zoom_camera(&self) -> Option<DAffine3> {
        self.sim.lock().world_from_zoom_camera()
    }

    /// Pose of the presented or held object in the world frame, sway
    /// included (`None` if there is none).
    pub fn world_from_object(&self) -> Option<DAffine3> {
        self.sim.lock().world_from_object()
    }

    /// Pose of the presented or held object in the depth camera's frame.
    pub fn camera_from_object(&self) -> Option<DAffine3> {
        let w = self.sim.lock();
        Some(w.world_from_camera().inverse() * w.world_from_object()?)
    }

    /// Pose of the presented or held object in the zoom camera's frame.
    pub fn zoom_camera_from_object(&self) -> Option<DAffine3> {
        let w = self.sim.lock();
        Some(w.world_from_zoom_camera()?.inverse() * w.world_from_object()?)
    }

    /// The presented or held object's description (its
    /// [`ObjectSpec::ground_truth_text`] is what reading is scored
    /// against).
    pub fn object_spec(&self) -> Option<ObjectSpec> {
        let w = self.sim.lock();
        w.held.as_ref().map(|h| h.object.spec().clone())
    }

    /// Number of collision pairs tested each step.
    pub fn collision_pairs(&self) -> usize {
        self.sim.lock().checker.pair_count()
    }
}
