//! The simulated robot: actuators, camera, scene and fault log behind one
//! shareable handle.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};

use amb_hw::image::RgbImage;
use amb_hw::{
    Actuators, DepthCamera, DepthImage, HwError, Intrinsics, JointInfo, JointKind, JointLimits,
    JointState, JointTarget, RgbdFrame,
};
use glam::{Affine3A, DAffine3, DQuat, DVec3, EulerRot, Vec3};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::SimError;
use crate::collision::{CollisionChecker, Obstacle};
use crate::kinect::KinectSensor;
use crate::mesh::TriMesh;
use crate::render::{DrawItem, Print, PrintedItem, Renderer};
use crate::rig::{DEFAULT_URDF, Rig};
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

    fn render(&mut self) -> (DepthImage, RgbImage) {
        let world_from_camera = self.world_from_camera();
        let camera_from_world = world_from_camera.inverse();
        // Mesh, camera_from_mesh, albedo, texture seed.
        type Item = (Arc<TriMesh>, DAffine3, Vec3, u32);
        let mut items: Vec<Item> = Vec::new();
        let mut printed: Vec<(Item, Arc<Print>)> = Vec::new();
        for (li, link) in self.robot.links.iter().enumerate() {
            for (vi, v) in link.visuals.iter().enumerate() {
                items.push((
                    v.mesh.clone(),
                    camera_from_world * self.poses[li] * v.link_from_mesh,
                    v.colour,
                    (li * 16 + vi) as u32,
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
                None => items.push(item),
                Some(p) => printed.push((item, p.clone())),
            }
        }
        let sc = &self.rig.scene;
        if sc.distractor {
            let phase = std::f64::consts::TAU * self.time / sc.distractor_period_s;
            let c = DVec3::from_array(sc.distractor_centre)
                + DVec3::Y * sc.distractor_amplitude * phase.sin();
            let pose = DAffine3::from_rotation_translation(DQuat::from_rotation_z(0.5 * phase), c);
            items.push((
                self.distractor_mesh.clone(),
                camera_from_world * pose,
                Vec3::new(0.3, 0.6, 0.35),
                2000,
            ));
        }
        if let Some(o) = &mut self.occluder {
            let s = o.elapsed as f64 / o.frames as f64;
            let half_width = o.distance * 0.7; // beyond the ±31° field of view
            let x = -half_width + 2.0 * half_width * s;
            items.push((
                self.occluder_mesh.clone(),
                DAffine3::from_translation(DVec3::new(x, 0.0, o.distance)),
                Vec3::new(0.5, 0.2, 0.2),
                3000,
            ));
        }
        self.advance_occluder();
        let draw: Vec<DrawItem<'_>> = items
            .iter()
            .map(|(m, pose, colour, seed)| DrawItem {
                mesh: m,
                camera_from_mesh: affine_f32(pose),
                albedo: *colour,
                texture_seed: *seed,
            })
            .collect();
        let printed: Vec<PrintedItem<'_>> = printed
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
        // Light from above, behind and to the left of the robot (it lights the wall).
        let light_world = DVec3::new(-0.5, 0.3, 1.0).normalize();
        let light_cam = camera_from_world.matrix3 * light_world;
        self.renderer
            .rasterise_printed(&draw, &printed, light_cam.as_vec3());
        let k = self.rig.camera.intrinsics;
        let (w, h) = (k.width, k.height);
        let (depth, colour) = self.sensor.capture(&self.renderer);
        // Sizes match by construction; fall back to blank images otherwise.
        let depth = DepthImage::from_vec(w, h, depth).unwrap_or_else(|_| DepthImage::new(w, h));
        let image = RgbImage::from_raw(w, h, colour).unwrap_or_else(|| RgbImage::new(w, h));
        (depth, image)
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

    /// Number of collision pairs tested each step.
    pub fn collision_pairs(&self) -> usize {
        self.sim.lock().checker.pair_count()
    }
}
