//! Building the hand model (thesis 4.2.3): the hand's image box becomes a
//! 3D box, the wrist turns while `amb-icp` tracks the hand and `amb-surfel`
//! fuses a frame every φ_model of rotation; the box moves with the model.
//!
//! The turn starts and ends where the robot stands (the zero reference of
//! the kinematic model): from there to `−half_turn`, over to `+half_turn`
//! and back, 4 × `half_turn` of rotation in all, fusing on the way out and
//! over, tracking only on the way back. The model frame is the camera frame
//! of the first frame, and the pose of the model at the zero reference is
//! measured again at the end by ICP against the finished model.

use std::time::Instant;

use amb_hw::{Actuators, DepthCamera};
use amb_icp::{Aligner, IcpConfig, Status, TrackerConfig};
use amb_surfel::{
    CloudConfig, FusionConfig, MergeConfig, MergeTrigger, OrganisedCloud, OrientedBox, SurfelModel,
    fuse,
};
use glam::Affine3A;

use crate::KinidError;
use crate::robot::{checked_target, grab, settle};
use crate::track::HandTracker;

/// Parameters of [`build_hand_model`].
#[derive(Clone, Debug)]
pub struct ScanConfig {
    /// The joint that turns the hand; default `None`: of the last three
    /// joints, the revolute one with the widest range (a wrist roll).
    pub joint: Option<String>,
    /// Half of the turn, radians (thesis: the wrist turns 180°, so 90°).
    /// Shrunk, never exceeded, where the joint's range is shorter.
    pub half_turn: f64,
    /// Distance kept from the joint's limits, radians. Default 2°.
    pub limit_margin: f64,
    /// Rotation between processed frames, radians; the joint is commanded
    /// at `step × frame rate`. Default 1°.
    pub step: f64,
    /// Camera frame rate assumed for the speed above, Hz. Default 30.
    pub frame_rate_hz: f64,
    /// Cloud parameters for tracking.
    pub cloud: CloudConfig,
    /// Cloud parameters for fusion (erosion radius 1: the model needs the
    /// pixels next to depth edges that ICP is better without).
    pub fusion_cloud: CloudConfig,
    /// ICP parameters.
    pub icp: IcpConfig,
    /// Fusion rules (thesis 4.2.3.2).
    pub fusion: FusionConfig,
    /// Merge schedule (φ_model = 5°).
    pub merge: MergeConfig,
    /// Consecutive lost frames after which the scan fails. Default 10.
    pub max_lost_in_row: usize,
}

impl Default for ScanConfig {
    fn default() -> Self {
        Self {
            joint: None,
            half_turn: 90f64.to_radians(),
            limit_margin: 2f64.to_radians(),
            step: 1f64.to_radians(),
            frame_rate_hz: 30.0,
            cloud: CloudConfig::default(),
            fusion_cloud: CloudConfig {
                erosion_radius: 1,
                ..CloudConfig::default()
            },
            icp: IcpConfig::default(),
            fusion: FusionConfig::default(),
            merge: MergeConfig::default(),
            max_lost_in_row: 10,
        }
    }
}

/// What [`build_hand_model`] produced.
#[derive(Clone, Debug)]
pub struct HandModel {
    /// The surfel model, in the model frame.
    pub model: SurfelModel,
    /// The crop box in the model frame.
    pub crop_in_model: OrientedBox,
    /// Pose of the model in the camera at the zero reference (where the
    /// robot stood when the scan started and stands again now).
    pub camera_from_model: Affine3A,
    /// The turned joint.
    pub joint: String,
    /// Encoder range of the turn, rad.
    pub turn: (f64, f64),
    /// Processed frames, fused frames, frames whose ICP did not converge
    /// and lost frames.
    pub frames: usize,
    /// Fusions (including the first frame).
    pub merges: usize,
    /// Frames that hit the ICP iteration cap (their pose was used).
    pub unconverged: usize,
    /// Frames lost by the tracker.
    pub lost: usize,
    /// Compute time of the scan (clouds, ICP, fusion), seconds.
    pub compute_s: f64,
}

/// The joint [`ScanConfig::joint`] names, or the default choice.
pub(crate) fn turn_joint<R: Actuators + ?Sized>(
    robot: &R,
    name: Option<&str>,
) -> Result<usize, KinidError> {
    let joints = robot.joints();
    if let Some(name) = name {
        return joints.iter().position(|j| j.name == name).ok_or_else(|| {
            KinidError::UnknownJoint {
                stage: "hand model",
                joint: name.to_owned(),
            }
        });
    }
    let first = joints.len().saturating_sub(3);
    (first..joints.len())
        .filter(|&i| joints[i].kind == amb_hw::JointKind::Revolute)
        .max_by(|&a, &b| joints[a].limits.span().total_cmp(&joints[b].limits.span()))
        .ok_or(KinidError::InvalidInput {
            stage: "hand model",
            reason: "none of the last three joints is revolute".into(),
        })
}

/// Builds the hand model (see the module docs); `crop` is the hand's box
/// in the camera frame where the robot stands (e.g.
/// [`OrientedBox::from_image_box`] of the wave detection's rectangle).
/// The robot is left where it started, settled.
///
/// # Errors
/// [`KinidError::TrackingLost`] if more than `max_lost_in_row` frames in
/// a row are lost, [`KinidError::LimitViolation`] never (targets are
/// kept inside the range), device and surfel errors.
pub fn build_hand_model<R: Actuators + DepthCamera + ?Sized>(
    robot: &mut R,
    crop: &OrientedBox,
    config: &ScanConfig,
) -> Result<HandModel, KinidError> {
    let index = turn_joint(robot, config.joint.as_deref())?;
    let info = robot.joints()[index].clone();
    let q0 = robot.read_positions()?.positions[index];
    let lo = (q0 - config.half_turn).max(info.limits.lower + config.limit_margin);
    let hi = (q0 + config.half_turn).min(info.limits.upper - config.limit_margin);
    if !(lo <= q0 && q0 <= hi) {
        return Err(KinidError::InvalidInput {
            stage: "hand model",
            reason: format!(
                "joint {} at {q0:.3} rad is within {:.1}° of its limits",
                info.name,
                config.limit_margin.to_degrees()
            ),
        });
    }
    let speed = config.step * config.frame_rate_hz;
    let frame = settle(robot, 600, "hand model")?;
    let t_start = Instant::now();
    let mut compute = 0.0;

    let mut fusion_cloud = OrganisedCloud::from_frame(&frame, &config.fusion_cloud, Some(crop))?;
    let mut model = SurfelModel::new();
    fuse(
        &mut model,
        &fusion_cloud,
        Affine3A::IDENTITY,
        &config.fusion,
    )?;
    let crop_in_model = *crop;
    let tracker_config = TrackerConfig {
        icp: config.icp,
        cloud: config.cloud,
        ..TrackerConfig::default()
    };
    let mut trigger = MergeTrigger::new(config.merge, Affine3A::IDENTITY)?;
    let mut tracker = HandTracker::new(
        model.clone(),
        Affine3A::IDENTITY,
        Some(crop_in_model),
        tracker_config,
    )?;
    let (mut frames, mut merges, mut unconverged, mut lost) = (1, 1, 0, 0);
    compute += t_start.elapsed().as_secs_f64();

    // Out to lo and over to hi fusing, back to q0 tracking only. At most
    // twice the nominal number of frames per leg, in case a joint stops.
    let mut from = q0;
    for (target, fusing) in [(lo, true), (hi, true), (q0, false)] {
        robot.command(&[checked_target(&info, target, speed)?])?;
        let nominal = ((target - from).abs() / config.step).ceil() as usize;
        from = target;
        for _ in 0..2 * nominal + 60 {
            let settled = robot.is_settled()?;
            let Some(frame) = grab(robot)? else { continue };
            let t0 = Instant::now();
            frames += 1;
            match tracker.track(&frame)? {
                Some(r) if r.status != Status::Converged => unconverged += 1,
                Some(_) => {}
                None => {
                    lost += 1;
                    if tracker.lost_in_row() > config.max_lost_in_row {
                        return Err(KinidError::TrackingLost {
                            stage: "hand model",
                            joint: info.name.clone(),
                            reason: format!(
                                "{} frames in a row lost at encoder {:.1}°",
                                tracker.lost_in_row(),
                                robot.read_positions()?.positions[index].to_degrees()
                            ),
                        });
                    }
                }
            }
            let pose = tracker.camera_from_model();
            if fusing && tracker.lost_in_row() == 0 && trigger.should_merge(pose)? {
                let placed = OrientedBox::new(
                    pose * crop_in_model.camera_from_box(),
                    crop_in_model.half_extents(),
                )?;
                fusion_cloud.update(&frame, &config.fusion_cloud, Some(&placed))?;
                fuse(&mut model, &fusion_cloud, pose, &config.fusion)?;
                tracker.replace_model(model.clone())?;
                merges += 1;
            }
            compute += t0.elapsed().as_secs_f64();
            if settled {
                break;
            }
        }
    }
    let pose = tracker.camera_from_model();
    // The zero-reference pose, measured against the finished model.
    let frame = settle(robot, 600, "hand model")?;
    let t0 = Instant::now();
    let placed = OrientedBox::new(
        pose * crop_in_model.camera_from_box(),
        crop_in_model.half_extents(),
    )?;
    let cloud = OrganisedCloud::from_frame(&frame, &config.cloud, Some(&placed))?;
    let result = Aligner::new().align(&model, &cloud, pose, &config.icp)?;
    if !matches!(result.status, Status::Converged | Status::MaxIterations) {
        return Err(KinidError::TrackingLost {
            stage: "hand model",
            joint: info.name.clone(),
            reason: format!("final alignment: {:?}", result.status),
        });
    }
    compute += t0.elapsed().as_secs_f64();
    Ok(HandModel {
        model,
        crop_in_model,
        camera_from_model: result.camera_from_model,
        joint: info.name,
        turn: (lo, hi),
        frames,
        merges,
        unconverged,
        lost,
        compute_s: compute,
    })
}
