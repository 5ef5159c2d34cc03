//! A hand on a stage: the rig's hand mesh alone in front of a wall, rendered
//! at any pose through the same Kinect model as [`crate::Sim`]. For tests,
//! benchmarks and examples that need a known rigid motion of the hand
//! (ICP accuracy and timing) without moving the arm.
//!
//! The hand looks as it does in the [`Sim`]: each visual element is drawn
//! in its own mesh frame with the Sim's albedo and texture seed, under the
//! Sim's light as the depth camera sees it. So a model built from the Sim's
//! frames (its colours included) matches the stage's frames, as a real
//! hand matches itself.
//!
//! ```
//! use amb_sim::stage::HandStage;
//! use glam::Vec3;
//! let mut stage = HandStage::default_rig(0)?;
//! // The hand's centre on the optical axis, 0.7 m away, as the rig holds it.
//! let pose = stage.pose_with_centre_at(Vec3::new(0.0, 0.0, 0.7));
//! let frame = stage.render(pose, 0)?;
//! assert!(frame.depth.valid_count() > 200_000); // hand + wall
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use amb_hw::image::RgbImage;
use amb_hw::{DepthImage, Intrinsics, RgbdFrame};
use glam::{Affine3A, DAffine3, DMat4, Mat4, Vec3};

use crate::kinect::KinectSensor;
use crate::render::{DrawItem, Renderer};
use crate::robot::Visual;
use crate::{DepthNoise, Sim, SimError, TriMesh};

/// One visual element drawn on the stage, as the [`Sim`] draws it.
#[derive(Clone, Debug)]
struct StageVisual {
    /// The mesh in its own frame (the texture is projected in it).
    mesh: TriMesh,
    /// Pose of the mesh in the hand frame.
    hand_from_mesh: Affine3A,
    /// Linear RGB albedo.
    albedo: Vec3,
    /// The Sim's texture seed for this element.
    texture_seed: u32,
}

/// The rig's hand mesh and a wall, rendered at chosen hand poses.
#[derive(Clone, Debug)]
pub struct HandStage {
    hand: TriMesh,
    /// Everything drawn: the hand's visuals, and with
    /// [`HandStage::with_links_from`] those of the links it carries.
    drawn: Vec<StageVisual>,
    wall: TriMesh,
    intrinsics: Intrinsics,
    renderer: Renderer,
    sensor: KinectSensor,
    /// Distance of the wall from the camera, metres.
    wall_distance: f32,
    /// Centre of the hand mesh's bounding box, hand frame, metres.
    centre_in_hand: Vec3,
    /// Rotation of the hand in the camera in the rig's power-on pose.
    rig_rotation: glam::Mat3A,
    /// Unit vector towards the light, camera frame.
    light: Vec3,
}

impl HandStage {
    /// The default rig's hand with the default Kinect noise (noise seed
    /// `seed`) and a wall 1.2 m from the camera.
    ///
    /// # Errors
    /// [`SimError`] if the default rig does not load or has an empty hand.
    pub fn default_rig(seed: u64) -> Result<Self, SimError> {
        Self::from_sim(&Sim::default_rig()?, DepthNoise::default(), seed)
    }

    /// The hand of `sim`'s rig, its camera's intrinsics and colour noise,
    /// with depth noise `noise` (use [`DepthNoise::exact`] for exact depth).
    ///
    /// # Errors
    /// [`SimError::InvalidArgument`] if the rig's hand link has no visual
    /// geometry.
    pub fn from_sim(sim: &Sim, noise: DepthNoise, seed: u64) -> Result<Self, SimError> {
        let rig = sim.rig();
        let truth = sim.ground_truth();
        let hand = truth.hand_mesh();
        let Some((lo, hi)) = hand.bounds() else {
            return Err(SimError::InvalidArgument(
                "the rig's hand link has no visual geometry to render".into(),
            ));
        };
        let k = rig.camera.intrinsics;
        let camera_from_hand = affine_f32(&truth.camera_from_hand());
        let robot = truth.robot();
        let hand_link = robot
            .link_index(&rig.hand_link)
            .ok_or_else(|| SimError::InvalidArgument(format!("no link {:?}", rig.hand_link)))?;
        let drawn = robot.links[hand_link]
            .visuals
            .iter()
            .enumerate()
            .map(|(vi, v)| StageVisual {
                mesh: (*v.mesh).clone(),
                hand_from_mesh: affine_f32(&v.link_from_mesh),
                albedo: v.colour,
                texture_seed: crate::sim::visual_texture_seed(hand_link, vi),
            })
            .collect();
        Ok(Self {
            drawn,
            hand,
            wall: TriMesh::cuboid(Vec3::new(4.0, 4.0, 0.02)),
            intrinsics: k,
            renderer: Renderer::new(k),
            sensor: KinectSensor::new(noise, rig.noise.colour_sigma, seed),
            wall_distance: 1.2,
            centre_in_hand: 0.5 * (lo + hi),
            rig_rotation: camera_from_hand.matrix3,
            light: crate::sim::light_in_camera(&truth.world_from_camera()),
        })
    }

    /// Also draws every link moved by joint `joint` (the subtree of its
    /// child link, which should hold the hand), rigidly attached to the
    /// hand as in the rig's power-on pose: e.g. with the wrist roll, the
    /// forearm and wrist that turn with the hand, as a model built by
    /// turning that joint sees them.
    ///
    /// # Errors
    /// [`SimError::InvalidArgument`] if `sim`'s robot has no such joint.
    pub fn with_links_from(mut self, sim: &Sim, joint: &str) -> Result<Self, SimError> {
        let truth = sim.ground_truth();
        let robot = truth.robot();
        let Some(j) = robot.joints.iter().position(|x| x.name == joint) else {
            return Err(SimError::InvalidArgument(format!(
                "the robot has no joint named {joint:?}"
            )));
        };
        // Links whose chain of parent joints passes through `j`.
        let moved_by = |mut link: usize| loop {
            match robot.links[link].parent_joint {
                None => return false,
                Some(pj) if pj == j => return true,
                Some(pj) => link = robot.joints[pj].parent,
            }
        };
        let mut drawn = Vec::new();
        for_each_visual_in_frame(sim, &sim.rig().hand_link, |li, vi, hand_from_mesh, v| {
            if moved_by(li) {
                drawn.push(StageVisual {
                    mesh: (*v.mesh).clone(),
                    hand_from_mesh: affine_f32(&hand_from_mesh),
                    albedo: v.colour,
                    texture_seed: crate::sim::visual_texture_seed(li, vi),
                });
            }
        })?;
        self.drawn = drawn;
        Ok(self)
    }

    /// Moves the wall to `distance` metres from the camera (default 1.2 m).
    pub fn set_wall_distance(&mut self, distance: f32) {
        self.wall_distance = distance;
    }

    /// Sets the standard deviation of the colour noise, 8-bit levels per
    /// channel (default the rig's `noise.colour_sigma`; 0 turns it off,
    /// for diagnosis: figures keep the default).
    pub fn set_colour_sigma(&mut self, sigma: f32) {
        self.sensor.colour_sigma = sigma.max(0.0);
    }

    /// The camera's intrinsics.
    pub fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }

    /// The hand mesh, hand frame (metres), without the links drawn by
    /// [`HandStage::with_links_from`].
    pub fn hand_mesh(&self) -> &TriMesh {
        &self.hand
    }

    /// Centre of the hand mesh's bounding box, hand frame, metres.
    pub fn centre_in_hand(&self) -> Vec3 {
        self.centre_in_hand
    }

    /// The hand pose (`camera_from_hand`) with the rig's power-on
    /// orientation and the hand's centre at `centre` (camera frame,
    /// metres).
    pub fn pose_with_centre_at(&self, centre: Vec3) -> Affine3A {
        Affine3A {
            matrix3: self.rig_rotation,
            translation: (centre - self.rig_rotation * self.centre_in_hand).into(),
        }
    }

    /// Renders the hand at `camera_from_hand` in front of the wall, with
    /// fresh sensor noise.
    ///
    /// # Errors
    /// [`SimError::InvalidArgument`] if the rendered buffers do not match
    /// the camera size (cannot happen with a valid rig).
    pub fn render(
        &mut self,
        camera_from_hand: Affine3A,
        sequence: u64,
    ) -> Result<RgbdFrame, SimError> {
        let k = self.intrinsics;
        let mut items: Vec<DrawItem<'_>> = self
            .drawn
            .iter()
            .map(|v| DrawItem {
                mesh: &v.mesh,
                camera_from_mesh: camera_from_hand * v.hand_from_mesh,
                albedo: v.albedo,
                texture_seed: v.texture_seed,
            })
            .collect();
        items.push(DrawItem {
            mesh: &self.wall,
            camera_from_mesh: Affine3A::from_translation(Vec3::new(0.0, 0.0, self.wall_distance)),
            albedo: Vec3::new(0.6, 0.55, 0.5),
            texture_seed: 2,
        });
        self.renderer.rasterise(&items, self.light);
        let (depth, colour) = self.sensor.capture(&self.renderer);
        let size_error = |what: &str| {
            SimError::InvalidArgument(format!("rendered {what} does not match the camera size"))
        };
        Ok(RgbdFrame {
            depth: DepthImage::from_vec(k.width, k.height, depth)
                .map_err(|_| size_error("depth"))?,
            colour: RgbImage::from_raw(k.width, k.height, colour)
                .ok_or_else(|| size_error("colour"))?,
            intrinsics: k,
            timestamp: sequence as f64 / 30.0,
            sequence,
        })
    }
}

/// One visual element of a robot placed in some link's frame.
#[derive(Clone, Debug)]
pub struct PlacedVisual {
    /// Index of the link the visual belongs to (in `RobotModel::links`).
    pub link: usize,
    /// The visual's mesh in the chosen frame, metres.
    pub mesh: TriMesh,
}

/// Every visual element of `sim`'s robot, at its current pose, in the
/// frame of link `frame_link` (ground truth: for rendering and scoring).
///
/// # Errors
/// [`SimError::InvalidArgument`] if the robot has no link `frame_link`.
pub fn visuals_in_link_frame(sim: &Sim, frame_link: &str) -> Result<Vec<PlacedVisual>, SimError> {
    let mut out = Vec::new();
    for_each_visual_in_frame(sim, frame_link, |li, _, f, v| {
        let mut mesh = TriMesh {
            closed: v.mesh.closed,
            ..Default::default()
        };
        mesh.append_transformed(&v.mesh, |p| f.transform_point3(p.as_dvec3()).as_vec3());
        out.push(PlacedVisual { link: li, mesh });
    })?;
    Ok(out)
}

/// Calls `f(link, visual, frame_from_mesh, visual)` for every visual
/// element of `sim`'s robot at its current pose, with its mesh's pose in
/// the frame of link `frame_link`.
///
/// # Errors
/// [`SimError::InvalidArgument`] if the robot has no link `frame_link`.
fn for_each_visual_in_frame(
    sim: &Sim,
    frame_link: &str,
    mut f: impl FnMut(usize, usize, DAffine3, &Visual),
) -> Result<(), SimError> {
    let truth = sim.ground_truth();
    let robot = truth.robot();
    let frame_from_world = truth
        .world_from_link(frame_link)
        .map(|p| p.inverse())
        .ok_or_else(|| SimError::InvalidArgument(format!("no link {frame_link:?}")))?;
    for (li, link) in robot.links.iter().enumerate() {
        let Some(world_from_link) = truth.world_from_link(&link.name) else {
            continue;
        };
        for (vi, v) in link.visuals.iter().enumerate() {
            f(
                li,
                vi,
                frame_from_world * world_from_link * v.link_from_mesh,
                v,
            );
        }
    }
    Ok(())
}

/// `Affine3A` of a `DAffine3` (for callers mixing the ground truth's `f64`
/// poses with `f32` ones).
pub fn affine_f32(a: &glam::DAffine3) -> Affine3A {
    Affine3A::from_mat4(DMat4::from(*a).as_mat4())
}

/// `DAffine3` of an `Affine3A`.
pub fn affine_f64(a: &Affine3A) -> glam::DAffine3 {
    glam::DAffine3::from_mat4(Mat4::from(*a).as_dmat4())
}
