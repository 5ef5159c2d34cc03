//! The whole of Chapter 4 in one call: find the hand by waving (4.2.1),
//! centre it (4.2.2), build its model (4.2.3), sweep and identify every
//! joint (4.2.4) and assemble the zero-reference kinematic model
//! (4.2.4.3).
//!
//! The robot needs to know only its joints' order, ranges and gear ratios
//! (the [`amb_hw::Actuators`] joint list, in order from the base outwards
//! on each branch) and to start with its hand in view. Which joints move
//! the camera is found from the images ([`Sweep::moves_camera`]); the
//! chain from the camera to the hand then runs through the camera joints
//! in reverse order and the hand joints in order.

use amb_hw::{Actuators, DepthCamera};
use amb_icp::{IcpConfig, Kernel, TrackerConfig};
use amb_surfel::OrientedBox;
use glam::{DAffine3, DVec3, Vec3};

use crate::KinidError;
use crate::identify::{AxisFit, FitConfig, fit_axis_weighted};
use crate::model::{ChainSide, KinematicModel, ModelJoint};
use crate::robot::settle;
use crate::scan::{
    HandModel, PruneConfig, PruneReport, ScanConfig, build_hand_model, prune_static,
};
use crate::servo::{Centring, CentringConfig, centre_hand};
use crate::sweep::{Sweep, SweepConfig, sweep_joint};
use crate::track::HandTracker;
use crate::wave::{WaveConfig, WaveDetection, find_hand};

/// Parameters of every stage of [`bootstrap`].
#[derive(Clone, Debug)]
pub struct BootstrapConfig {
    /// Finding the hand (4.2.1).
    pub wave: WaveConfig,
    /// Centring it (4.2.2).
    pub centring: CentringConfig,
    /// Building its model (4.2.3).
    pub scan: ScanConfig,
    /// Removing what does not move with the hand from the model.
    pub prune: PruneConfig,
    /// Sweeping each joint (4.2.4).
    pub sweep: SweepConfig,
    /// Tracking during the sweeps: Tukey's kernel with c = 5 mm by
    /// default, so that what is left of the wrist in the model (which does
    /// not move with the last joints) cannot pull the pose.
    pub tracker: TrackerConfig,
    /// The joints to identify; default `None`: all of them.
    pub joints: Option<Vec<String>>,
    /// Margin added on every side of the hand's image box before it
    /// becomes the 3D box, pixels. The wave box is made of 8x8 blocks
    /// whose flow followed the wave: thin parts (fingertips) whose blocks
    /// did not can fall outside it, but a margin also takes in more of the
    /// wrist (on BERT 16 px made the wrist-pitch axis unidentifiable).
    /// Default 0.
    pub box_margin_px: u32,
    /// The 3D box reaches as deep as the returns in the image box stay
    /// connected, with gaps below this, metres
    /// ([`OrientedBox::from_image_box_connected`]): the thesis's rule (no
    /// deeper than the box's diagonal) cut off the fingers of BERT's hand,
    /// which points away from the camera. Default 0.03.
    pub box_depth_gap_m: f32,
}

impl Default for BootstrapConfig {
    fn default() -> Self {
        Self {
            wave: WaveConfig::default(),
            centring: CentringConfig::default(),
            scan: ScanConfig::default(),
            prune: PruneConfig::default(),
            sweep: SweepConfig::default(),
            tracker: TrackerConfig {
                icp: IcpConfig {
                    kernel: Kernel::Tukey { c: 0.005 },
                    ..IcpConfig::default()
                },
                ..TrackerConfig::default()
            },
            joints: None,
            box_margin_px: 0,
            box_depth_gap_m: 0.03,
        }
    }
}

/// A stage of [`bootstrap`], reported to the progress callback.
#[derive(Clone, Debug, PartialEq)]
pub enum Stage {
    /// Waving to find the hand.
    FindHand,
    /// Servoing the hand to the image centre.
    Centre,
    /// Turning the wrist to build the hand model.
    HandModel,
    /// Testing which surfels move with the hand.
    Prune,
    /// Sweeping joint `index` of `count`, named `joint`.
    Sweep {
        /// Joint name.
        joint: String,
        /// Its position in the sweep order.
        index: usize,
        /// Joints to sweep.
        count: usize,
    },
    /// Assembling the model.
    Model,
}

/// Everything [`bootstrap`] measured, and the model.
#[derive(Clone, Debug)]
pub struct Bootstrap {
    /// The wave detection that found the hand.
    pub detection: WaveDetection,
    /// The centring.
    pub centring: Centring,
    /// The hand model (pruned), with its pose at the zero reference.
    pub hand: HandModel,
    /// What pruning removed.
    pub prune: PruneReport,
    /// The hand's centre (centroid of the model) in the model frame.
    pub centre_in_model: Vec3,
    /// The sweeps, in the robot's joint order.
    pub sweeps: Vec<Sweep>,
    /// The fitted axes, in the robot's joint order.
    pub fits: Vec<AxisFit>,
    /// Encoder readings at the zero reference (the robot's joint order).
    pub zero: Vec<f64>,
    /// The kinematic model from the camera to the hand.
    pub model: KinematicModel,
}

/// Runs Chapter 4 on `robot` (see the module docs); `progress` is told
/// when each stage starts. The robot is left at the zero reference.
///
/// # Errors
/// The first stage that fails, by its typed error:
/// [`KinidError::HandNotFound`], [`KinidError::CentringFailed`],
/// [`KinidError::TrackingLost`] (naming the stage and joint),
/// [`KinidError::IllConditionedAxis`] (naming the joint), device errors.
pub fn bootstrap<R: Actuators + DepthCamera + ?Sized>(
    robot: &mut R,
    config: &BootstrapConfig,
    progress: &mut dyn FnMut(&Stage),
) -> Result<Bootstrap, KinidError> {
    progress(&Stage::FindHand);
    let detection = find_hand(robot, &config.wave)?;
    progress(&Stage::Centre);
    let centring = centre_hand(robot, detection.bbox, &config.centring)?;

    progress(&Stage::HandModel);
    let frame = settle(robot, 600, "hand model")?;
    let k = frame.intrinsics;
    let m = config.box_margin_px;
    let [u0, v0, u1, v1] = centring.bbox;
    let padded = [
        u0.saturating_sub(m),
        v0.saturating_sub(m),
        (u1 + m).min(k.width),
        (v1 + m).min(k.height),
    ];
    let crop =
        OrientedBox::from_image_box_connected(&frame.depth, &k, padded, config.box_depth_gap_m)?;
    let mut hand = build_hand_model(robot, &crop, &config.scan)?;
    progress(&Stage::Prune);
    let prune = prune_static(robot, &mut hand, &config.prune)?;
    let centre_in_model = hand.model.centroid().unwrap_or(Vec3::ZERO);

    let joints = robot.joints().to_vec();
    let selected: Vec<usize> = match &config.joints {
        None => (0..joints.len()).collect(),
        Some(names) => names
            .iter()
            .map(|name| {
                joints.iter().position(|j| &j.name == name).ok_or_else(|| {
                    KinidError::UnknownJoint {
                        stage: "bootstrap",
                        joint: name.clone(),
                    }
                })
            })
            .collect::<Result<_, _>>()?,
    };
    // The chain is assembled in the robot's joint order, whatever order
    // the names were given in; each joint once.
    let mut selected = selected;
    selected.sort_unstable();
    selected.dedup();
    let zero = robot.read_positions()?.positions;
    let mut tracker = HandTracker::new(
        hand.model.clone(),
        hand.camera_from_model,
        Some(hand.crop_in_model),
        config.tracker,
    )?;
    let centre_camera = hand
        .camera_from_model
        .transform_point3(centre_in_model)
        .as_dvec3();
    let mut sweeps = Vec::new();
    let mut fits = Vec::new();
    for (k, &j) in selected.iter().enumerate() {
        progress(&Stage::Sweep {
            joint: joints[j].name.clone(),
            index: k,
            count: selected.len(),
        });
        // Every sweep starts and ends at the zero reference, where the hand
        // is at its measured pose: a slip in one sweep cannot carry over.
        tracker.reset(hand.camera_from_model);
        let first = sweep_joint(
            robot,
            &mut tracker,
            j,
            &zero,
            centre_in_model,
            &config.sweep,
        );
        let (sweep, fit) = fit_with_retry(
            robot,
            &mut tracker,
            j,
            first,
            &zero,
            (centre_in_model, centre_camera),
            hand.camera_from_model,
            config,
        )?;
        sweeps.push(sweep);
        fits.push(fit);
    }

    progress(&Stage::Model);
    let model = assemble(
        &joints,
        &selected,
        &sweeps,
        &fits,
        &zero,
        &hand,
        centre_in_model,
    )?;
    Ok(Bootstrap {
        detection,
        centring,
        hand,
        prune,
        centre_in_model,
        sweeps,
        fits,
        zero,
        model,
    })
}

/// The axis fit of joint `index`'s sweep `first`; when the hand was lost
/// (not found again at the zero reference) or the fit fails, the joint is
/// swept again over half the range, from the zero-reference pose
/// `hand_pose`, before giving up ("retry over a smaller range, then
/// fail"): the error then reports both attempts. `centre` is the hand's
/// centre in the model and in the camera.
#[allow(clippy::too_many_arguments)]
fn fit_with_retry<R: Actuators + DepthCamera + ?Sized>(
    robot: &mut R,
    tracker: &mut HandTracker,
    index: usize,
    first: Result<Sweep, KinidError>,
    zero: &[f64],
    (centre_in_model, centre_camera): (Vec3, DVec3),
    hand_pose: glam::Affine3A,
    config: &BootstrapConfig,
) -> Result<(Sweep, AxisFit), KinidError> {
    let kind = robot.joints()[index].kind;
    let fit = |s: &Sweep, c: &FitConfig| {
        fit_axis_weighted(&s.joint, kind, &s.samples, &s.information, centre_camera, c)
    };
    // What went wrong the first time, and the first sweep if there was one.
    let (e, sweep) = match first {
        Ok(sweep) => match fit(&sweep, &config.sweep.fit) {
            Ok(f) => return Ok((sweep, f)),
            // Lost frames or a slip of the tracker (a motion that is not
            // one rotation per encoder unit).
            Err(e @ KinidError::IllConditionedAxis { .. }) => (e, Some(sweep)),
            Err(e) => return Err(e),
        },
        // The hand was not found again at the zero reference (hidden, or
        // the camera went blind): maybe for a while only.
        Err(e @ KinidError::TrackingLost { .. }) => (e, None),
        Err(e) => return Err(e),
    };
    // Again, from the zero-reference pose.
    tracker.reset(hand_pose);
    let smaller = SweepConfig {
        max_angle: 0.5 * config.sweep.max_angle,
        max_travel: 0.5 * config.sweep.max_travel,
        ..config.sweep
    };
    let both = |e2: KinidError| match e2 {
        KinidError::IllConditionedAxis { joint, reason } => KinidError::IllConditionedAxis {
            joint,
            reason: format!("{reason} (and before, over the full range: {e})"),
        },
        KinidError::TrackingLost {
            stage,
            joint,
            reason,
        } => KinidError::TrackingLost {
            stage,
            joint,
            reason: format!("{reason}, over half the range (and before, over the full range: {e})"),
        },
        other => other,
    };
    let mut again =
        sweep_joint(robot, tracker, index, zero, centre_in_model, &smaller).map_err(both)?;
    // The wider sweep says more about whether the scene moved.
    if let Some(sweep) = sweep
        && sweep.changed_fraction > again.changed_fraction
    {
        again.changed_fraction = sweep.changed_fraction;
        again.moves_camera = sweep.moves_camera;
    }
    let f = fit(&again, &config.sweep.fit).map_err(both)?;
    Ok((again, f))
}

/// The zero-reference model from the fits: camera joints (which move the
/// whole scene) first, from the camera outwards (reverse joint order), then
/// the hand joints in order; the hand frame at the model's centroid, with
/// the model frame's orientation.
fn assemble(
    joints: &[amb_hw::JointInfo],
    selected: &[usize],
    sweeps: &[Sweep],
    fits: &[AxisFit],
    zero: &[f64],
    hand: &HandModel,
    centre_in_model: Vec3,
) -> Result<KinematicModel, KinidError> {
    let make = |k: usize| {
        let j = selected[k];
        let f = &fits[k];
        ModelJoint {
            name: joints[j].name.clone(),
            kind: f.kind,
            axis: f.axis,
            point: f.point,
            side: if sweeps[k].moves_camera {
                ChainSide::Camera
            } else {
                ChainSide::Hand
            },
            zero: zero[j],
            limits: joints[j].limits,
            axis_std_rad: f.axis_std_rad,
            point_std_m: f.point_std_m,
        }
    };
    let mut chain: Vec<ModelJoint> = (0..selected.len())
        .rev()
        .filter(|&k| sweeps[k].moves_camera)
        .map(make)
        .collect();
    chain.extend(
        (0..selected.len())
            .filter(|&k| !sweeps[k].moves_camera)
            .map(make),
    );
    let camera_from_hand = hand.camera_from_model.as_daffine3()
        * DAffine3::from_translation(centre_in_model.as_dvec3());
    KinematicModel::new(chain, camera_from_hand)
}
