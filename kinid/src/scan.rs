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
//!
//! Beyond the thesis, the model is then fused again with every merged
//! frame placed where the turn's fitted axis says it was
//! ([`ScanConfig::refine`]). Each tracked pose has an error of a few
//! hundredths of a degree, and a merge puts the surfels it adds (the parts
//! first seen there) into the model with that error: the model becomes a
//! mosaic of patches, each slightly misplaced, and a pose tracked against
//! it later shifts as the view brings other patches into sight. On the
//! simulated 7-DOF arm that tilted a wrist axis fitted from a ±15° sweep by
//! up to 0.3°. The turn is a rotation of known angle (the encoder) about
//! one axis; the axis fitted to all of the scan's tracked poses
//! ([`crate::identify::fit_axis_weighted`]: a 180° turn pins it far better
//! than a ±15° sweep) predicts every merged frame's pose from its encoder
//! angle with the errors of the whole turn averaged out.

use std::time::Instant;

use amb_hw::{Actuators, DepthCamera};
use amb_icp::{Aligner, IcpConfig, Status, TrackerConfig};
use amb_screw::Screw;
use amb_surfel::{
    CloudConfig, FusionConfig, MergeConfig, MergeTrigger, OrganisedCloud, OrientedBox, SurfelModel,
    fuse,
};
use glam::{Affine3A, Vec3};

use crate::KinidError;
use crate::identify::{AxisFit, FitConfig, fit_axis_weighted};
use crate::robot::{checked_target, next_frame, settle};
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
    /// at `step × frame rate` (or its maximum speed, and then only every
    /// k-th frame is processed). Default 1°.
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
    /// Fuse the model again with each merged frame at the pose the turn's
    /// fitted axis predicts from its encoder angle (see the module docs).
    /// `false` keeps the thesis's model, fused at the tracked poses. The
    /// merged frames are kept until then (about 2 MB each at 640x480, 37
    /// for a 180° turn). Default `true`.
    pub refine: bool,
    /// The fit of the turn's axis for [`ScanConfig::refine`].
    pub fit: FitConfig,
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
            refine: true,
            fit: FitConfig::default(),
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
    /// The turned joint's axis fitted to the scan's tracked poses, in the
    /// model frame, when [`ScanConfig::refine`] placed the merged frames
    /// with it; `None` for the thesis's model (not asked for, a prismatic
    /// joint, the fit failed or found other than one radian of turn per
    /// encoder radian within 1%, or the refit failed: then the tracked
    /// poses were kept).
    pub turn_axis: Option<AxisFit>,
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
    if !(config.step > 0.0 && config.frame_rate_hz > 0.0 && info.limits.max_speed > 0.0) {
        return Err(KinidError::InvalidConfig {
            field: "ScanConfig::step/frame_rate_hz",
            value: format!(
                "step {}, rate {}, joint speed {}",
                config.step, config.frame_rate_hz, info.limits.max_speed
            ),
            reason: "must all be positive",
        });
    }
    let speed = config.step * config.frame_rate_hz;
    // The joint may be slower than asked: then only every `per_step`-th
    // frame is processed, so that processed frames stay `step` apart.
    let per_frame = speed.min(info.limits.max_speed) / config.frame_rate_hz;
    let per_step = ((config.step / per_frame).round() as usize).max(1);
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
    // For the refinement: every tracked pose with its encoder change and
    // information, and the merged frames with their encoder changes.
    let (mut samples, mut information) = (Vec::new(), Vec::new());
    let mut merged = Vec::new();
    if config.refine {
        merged.push((robot.read_positions()?.positions[index] - q0, frame.clone()));
    }
    compute += t_start.elapsed().as_secs_f64();

    // Out to lo and over to hi fusing, back to q0 tracking only. At most
    // twice the nominal number of frames per leg, in case a joint stops.
    let mut from = q0;
    for (target, fusing) in [(lo, true), (hi, true), (q0, false)] {
        robot.command(&[checked_target(&info, target, speed)?])?;
        let nominal = ((target - from).abs() / config.step).ceil() as usize;
        from = target;
        let mut count = 0usize;
        for _ in 0..per_step
            .saturating_mul(nominal)
            .saturating_mul(2)
            .saturating_add(60)
        {
            let settled = robot.is_settled()?;
            count += 1;
            let wanted = count.is_multiple_of(per_step) || settled;
            let Some(frame) = next_frame(robot, wanted)? else {
                continue;
            };
            // The encoder as close to the frame as it can be read: the joint
            // turns on while the frame is processed.
            let delta = robot.read_positions()?.positions[index] - q0;
            let t0 = Instant::now();
            frames += 1;
            let tracked = tracker.track(&frame)?;
            if let Some(r) = &tracked
                && config.refine
            {
                samples.push((delta, r.camera_from_model.as_daffine3()));
                information.push(r.information);
            }
            match tracked {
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
                if config.refine {
                    merged.push((delta, frame.clone()));
                }
            }
            compute += t0.elapsed().as_secs_f64();
            if settled {
                break;
            }
        }
    }
    let mut pose = tracker.camera_from_model();
    let t0 = Instant::now();
    let mut turn_axis = None;
    if config.refine {
        // The model's centroid, about which the fit measures its errors
        // (the model frame is the first frame's camera frame).
        let centre = model.centroid().unwrap_or(Vec3::ZERO).as_dvec3();
        // Only a turn of one radian per encoder radian (within 1%) places
        // frames by their encoder angles; otherwise the tracked model stays.
        if info.kind == amb_hw::JointKind::Revolute
            && let Ok(fit) = fit_axis_weighted(
                &info.name,
                info.kind,
                &samples,
                &information,
                centre,
                &config.fit,
            )
            && (fit.scale - 1.0).abs() < 0.01
        {
            // The frames again, each where the axis says it was. Anything
            // going wrong here (or a much smaller model) keeps the tracked
            // model: the refinement is optional.
            let at = |delta: f64| -> Result<Affine3A, KinidError> {
                let m = Screw::new(fit.axis, fit.point, delta, 0.0)?.to_transform();
                Ok(m.to_affine().as_affine3a())
            };
            let mut refine = || -> Result<SurfelModel, KinidError> {
                let mut refined = SurfelModel::new();
                for (delta, frame) in &merged {
                    let pose = at(*delta)?;
                    let placed = OrientedBox::new(
                        pose * crop_in_model.camera_from_box(),
                        crop_in_model.half_extents(),
                    )?;
                    fusion_cloud.update(frame, &config.fusion_cloud, Some(&placed))?;
                    fuse(&mut refined, &fusion_cloud, pose, &config.fusion)?;
                }
                Ok(refined)
            };
            if let Ok(refined) = refine()
                && 2 * refined.len() >= model.len()
            {
                model = refined;
                // Where the robot is now, on the same axis.
                let q = robot.read_positions()?.positions[index] - q0;
                pose = at(q)?;
                turn_axis = Some(fit);
            }
        }
        drop(merged);
    }
    // The zero-reference pose, measured against the finished model.
    let camera_from_model = align_at_rest(
        robot,
        (&model, &crop_in_model),
        pose,
        (&config.cloud, &config.icp),
        ("hand model", &info.name),
    )?;
    compute += t0.elapsed().as_secs_f64();
    Ok(HandModel {
        model,
        crop_in_model,
        camera_from_model,
        joint: info.name,
        turn: (lo, hi),
        frames,
        merges,
        unconverged,
        lost,
        turn_axis,
        compute_s: compute,
    })
}

/// Parameters of [`prune_static`].
#[derive(Clone, Debug, PartialEq)]
pub struct PruneConfig {
    /// The joint whose motion defines the hand: what does not move when it
    /// moves is not hand. Default `None`: the robot's last joint.
    pub joint: Option<String>,
    /// Test motion each way, rad (or m for a prismatic joint), shrunk to
    /// stay `limit_margin` inside the limits. Default 40°: surfels within
    /// r of the axis move by about r·δ, and must move more than `moved_m`.
    pub delta: f64,
    /// Distance kept from the joint's limits, rad or m. Default 2°.
    pub limit_margin: f64,
    /// A surfel whose pixel's depth stays within this of it after the
    /// motion did not move, metres. Default 2.5 mm (≈ 3σ of the depth
    /// noise at 0.7 m).
    pub static_m: f32,
    /// A surfel whose pixel's depth changed by more than this moved,
    /// metres. Default 4 mm.
    pub moved_m: f32,
    /// Speed of the test motions as a fraction of the joint's maximum.
    /// Default 1.
    pub speed_fraction: f64,
    /// Track every n-th frame of the test motions (the others are let go
    /// by); the last frame of each motion is always tracked. Default 2.
    pub track_every: usize,
}

impl Default for PruneConfig {
    fn default() -> Self {
        Self {
            joint: None,
            delta: 40f64.to_radians(),
            limit_margin: 2f64.to_radians(),
            static_m: 0.0025,
            moved_m: 0.004,
            speed_fraction: 1.0,
            track_every: 2,
        }
    }
}

/// What [`prune_static`] removed.
#[derive(Clone, Debug, PartialEq)]
pub struct PruneReport {
    /// The joint moved.
    pub joint: String,
    /// Surfels visible (and consistent) in the frame before the motion.
    pub tested: usize,
    /// Surfels removed as not moving with the joint.
    pub removed: usize,
    /// Surfels left.
    pub kept: usize,
}

/// Removes from the hand model what does not move with the hand: the
/// crop box of 4.2.3 also holds the wrist and forearm next to the hand,
/// which turn with a wrist roll but not with the joints after it, and would
/// bias the axes of those joints. The robot moves `config.joint` (the last
/// joint: everything after it is the hand) by `±delta`; each surfel seen
/// before the motion is tested against the depth at its pixel after it: if
/// the depth is still where the surfel is, the surfel did not move and is
/// dropped (when that happens in at least as many of the two motions as
/// the opposite). The model's pose is measured again at the end, where
/// the robot stands again.
///
/// # Errors
/// [`KinidError::UnknownJoint`], device errors, and
/// [`KinidError::TrackingLost`] if the pruned model no longer aligns.
pub fn prune_static<R: Actuators + DepthCamera + ?Sized>(
    robot: &mut R,
    hand: &mut HandModel,
    config: &PruneConfig,
) -> Result<PruneReport, KinidError> {
    let joints = robot.joints().to_vec();
    let index =
        match &config.joint {
            Some(name) => joints.iter().position(|j| &j.name == name).ok_or_else(|| {
                KinidError::UnknownJoint {
                    stage: "hand pruning",
                    joint: name.clone(),
                }
            })?,
            None => joints
                .len()
                .checked_sub(1)
                .ok_or(KinidError::InvalidInput {
                    stage: "hand pruning",
                    reason: "the robot has no joints".into(),
                })?,
        };
    let info = &joints[index];
    let q = robot.read_positions()?.positions;
    let before = settle(robot, 600, "hand pruning")?;
    let k = before.intrinsics;
    let pose = hand.camera_from_model;
    let w = k.width as usize;
    // Pixel index and camera-frame depth of each surfel at a pose, if it
    // faces the camera and projects into the image.
    let place = |pose: Affine3A, p: Vec3, n: Vec3| -> Option<(usize, f32)> {
        let pc = pose.transform_point3(p);
        if pose.transform_vector3(n).dot(-pc) <= 0.0 {
            return None;
        }
        let px = k.project(pc).filter(|px| k.contains(*px))?;
        let (u, v) = (px.x.round() as usize, px.y.round() as usize);
        (u < w && v < k.height as usize).then_some((v * w + u, pc.z))
    };
    let residual = |frame: &amb_hw::RgbdFrame, at: Option<(usize, f32)>| -> Option<f32> {
        let (i, z0) = at?;
        let z = *frame.depth.as_slice().get(i)?;
        amb_hw::is_valid_depth(z).then(|| (z - z0).abs())
    };
    let positions = hand.model.positions().to_vec();
    let normals = hand.model.normals().to_vec();
    let tested: Vec<bool> = positions
        .iter()
        .zip(&normals)
        .map(|(p, n)| residual(&before, place(pose, *p, *n)).is_some_and(|r| r < config.static_m))
        .collect();
    // The hand is tracked through each test motion with Tukey's kernel,
    // so that the surfels that do not follow it (a minority) do not pull
    // the pose.
    let tracker_config = TrackerConfig {
        icp: IcpConfig {
            kernel: amb_icp::Kernel::Tukey { c: 0.005 },
            ..IcpConfig::default()
        },
        ..TrackerConfig::default()
    };
    let mut tracker = HandTracker::new(
        hand.model.clone(),
        pose,
        Some(hand.crop_in_model),
        tracker_config,
    )?;
    let mut votes = vec![(0u32, 0u32); positions.len()];
    let every = config.track_every.max(1);
    for sign in [1.0, -1.0] {
        let range = crate::robot::inner_range(info, config.limit_margin)?;
        let target = (q[index] + sign * config.delta).clamp(range.0, range.1);
        if (target - q[index]).abs() < 0.25 * config.delta {
            continue;
        }
        let speed = config.speed_fraction * info.limits.max_speed;
        robot.command(&[checked_target(info, target, speed)?])?;
        let mut last = None;
        for count in 1..=2000usize {
            let settled = robot.is_settled()?;
            let wanted = settled || count.is_multiple_of(every);
            let Some(frame) = next_frame(robot, wanted)? else {
                continue;
            };
            tracker.track(&frame)?;
            last = Some(frame);
            if settled {
                break;
            }
        }
        let moved_pose = tracker.camera_from_model();
        if let (Some(after), 0) = (last, tracker.lost_in_row()) {
            for (i, v) in votes.iter_mut().enumerate() {
                if !tested[i] {
                    continue;
                }
                let still = residual(&after, place(pose, positions[i], normals[i]));
                let moved = residual(&after, place(moved_pose, positions[i], normals[i]));
                match (still, moved) {
                    (Some(s), Some(m)) if s < config.static_m && m > config.moved_m => v.0 += 1,
                    (Some(s), Some(m)) if m < config.static_m && s > config.moved_m => v.1 += 1,
                    (Some(s), None) if s < config.static_m => v.0 += 1,
                    _ => {}
                }
            }
        }
        robot.command(&[checked_target(info, q[index], speed)?])?;
        for count in 1..=2000usize {
            let settled = robot.is_settled()?;
            let wanted = settled || count.is_multiple_of(every);
            let Some(frame) = next_frame(robot, wanted)? else {
                continue;
            };
            tracker.track(&frame)?;
            if settled {
                break;
            }
        }
    }
    let seen = tested;
    let keep: Vec<bool> = votes
        .iter()
        .map(|&(st, mv)| !(st > 0 && st >= mv))
        .collect();
    let removed = keep.iter().filter(|k| !**k).count();
    let tested = seen.iter().filter(|s| **s).count();
    hand.model.retain(&keep)?;
    hand.camera_from_model = align_at_rest(
        robot,
        (&hand.model, &hand.crop_in_model),
        pose,
        (&CloudConfig::default(), &IcpConfig::default()),
        ("hand pruning", &info.name),
    )?;
    Ok(PruneReport {
        joint: info.name.clone(),
        tested,
        removed,
        kept: hand.model.len(),
    })
}

/// Frames averaged for a pose at rest. One frame's rotation is good to
/// about 0.1° (1σ) per axis; the zero reference is the origin of every
/// prediction of the kinematic model, so its error is in all of them (a
/// single-frame zero left a constant 0.17° about the optical axis between
/// BERT's model and its grid measurements).
const REST_FRAMES: usize = 10;

/// Measures the model's pose at rest by ICP from `pose`, inside the crop
/// box placed there, as the mean of [`REST_FRAMES`] frames (rotations
/// averaged as unit quaternions): the zero-reference pose after the scan
/// and after pruning.
///
/// # Errors
/// [`KinidError::TrackingLost`] naming `stage` and `joint` if ICP neither
/// converges nor runs to its cap in any frame; device, surfel and ICP
/// errors.
fn align_at_rest<R: Actuators + DepthCamera + ?Sized>(
    robot: &mut R,
    hand: (&SurfelModel, &OrientedBox),
    pose: Affine3A,
    (cloud, icp): (&CloudConfig, &IcpConfig),
    (stage, joint): (&'static str, &str),
) -> Result<Affine3A, KinidError> {
    let (model, crop_in_model) = hand;
    let placed = OrientedBox::new(
        pose * crop_in_model.camera_from_box(),
        crop_in_model.half_extents(),
    )?;
    let mut aligner = Aligner::new();
    let mut poses = Vec::with_capacity(REST_FRAMES);
    let mut last = None;
    settle(robot, 600, stage)?;
    for _ in 0..REST_FRAMES {
        let Some(frame) = crate::robot::grab(robot)? else {
            continue;
        };
        let cloud = OrganisedCloud::from_frame(&frame, cloud, Some(&placed))?;
        let result = aligner.align(model, &cloud, pose, icp)?;
        last = Some(result.status);
        if matches!(result.status, Status::Converged | Status::MaxIterations) {
            poses.push(result.camera_from_model);
        }
    }
    let Some(first) = poses.first().copied() else {
        return Err(KinidError::TrackingLost {
            stage,
            joint: joint.to_owned(),
            reason: format!("alignment at rest: {last:?} in all {REST_FRAMES} frames"),
        });
    };
    let q0 = glam::Quat::from_mat3a(&first.matrix3);
    let (mut q, mut t) = (glam::Vec4::ZERO, Vec3::ZERO);
    for p in &poses {
        let qi = glam::Quat::from_mat3a(&p.matrix3);
        // Same hemisphere as the first, so that the sum is a mean.
        let qi = if qi.dot(q0) < 0.0 { -qi } else { qi };
        q += glam::Vec4::from(qi);
        t += Vec3::from(p.translation);
    }
    let rotation = glam::Quat::from_vec4(q).normalize();
    Ok(Affine3A::from_rotation_translation(
        rotation,
        t / poses.len() as f32,
    ))
}
