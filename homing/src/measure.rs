//! # Measuring the hand: wrist axes by motion, then the hand model by ICP
//! (thesis 5.1.5, and beyond it)
//!
//! The thesis measures two intersecting wrist axes by moving each by a
//! small angle φ while ICP tracks the hand, and decomposes each tracked
//! motion `T_φ` into a screw (Chasles): axis ŝ through s₀ and angle φ̂. If
//! φ̂ ≈ −φ the axis is flipped; if |φ̂| is far from φ the measurement is
//! redone. The two axes and their cross product give the wrist frame in
//! camera space ([`measure_wrist_frame`]).
//!
//! Neither those axes nor any relative motion of the hand can show the
//! *last* joint's offset: turning the last joint moves neither axis, and a
//! relative motion only sees differences of its angle. amb therefore goes
//! one step further. The wrist frame pins the hand's pose down up to the
//! last joint's angle, because `W(q)⁻¹ · camera_from_hand(q)` depends on it
//! alone (`W` is the wrist frame the model predicts). [`locate_hand`] tries
//! that angle over its power-on uncertainty in steps, aligns the hand
//! surfel model that `bootstrap` built (a [`HandReference`]) by ICP from
//! each candidate, and keeps the best fit: a full 6-DOF measurement of the
//! hand frame, which eq. 5.3 compares with the model's forward kinematics.
//! The hand is not symmetric about any joint axis, so the best fit is
//! unique.

use amb_hw::{Actuators, DepthCamera, JointKind, RgbdFrame};
use amb_icp::TrackerConfig;
use amb_icp::{Aligner, IcpConfig, IcpResult, Kernel, Status};
use amb_kinid::KinematicModel;
use amb_kinid::KinidError;
use amb_kinid::WaveDetection;
use amb_kinid::robot::{command_all, grab, settle};
use amb_kinid::track::HandTracker;
use amb_screw::{RigidTransform, Screw, ScrewMotion};
use amb_surfel::{
    CloudConfig, FusionConfig, OrganisedCloud, OrientedBox, PlyEncoding, SurfelModel, fuse,
};
use glam::{Affine3A, DAffine3, DMat3, DVec3, Vec2, Vec3};
use std::path::Path;

use crate::HomingError;
use crate::explore::clamped_readings;

/// The hand model from Chapter 4 and where the model's hand frame sits in
/// it.
#[derive(Clone, Debug)]
pub struct HandReference {
    /// The surfel model of the hand, model frame.
    pub model: SurfelModel,
    /// Its crop box, model frame.
    pub crop_in_model: OrientedBox,
    /// The kinematic model's hand frame in the surfel model's frame
    /// (`model_from_hand`, m).
    pub model_from_hand: DAffine3,
}

impl HandReference {
    /// From the result of `amb_kinid::bootstrap`: its hand model and, since
    /// both were measured at the zero reference,
    /// `model_from_hand = camera_from_model⁻¹ · camera_from_hand_zero`.
    pub fn from_bootstrap(b: &amb_kinid::Bootstrap) -> Self {
        let camera_from_model = b.hand.camera_from_model.as_daffine3();
        Self {
            model: b.hand.model.clone(),
            crop_in_model: b.hand.crop_in_model,
            model_from_hand: camera_from_model.inverse() * b.model.camera_from_hand_zero,
        }
    }

    /// Writes the reference to `dir` (created if missing) as
    /// [`HAND_PLY`] (the surfel model, binary PLY in the model frame,
    /// loadable by MeshLab, CloudCompare and Open3D) and [`HAND_JSON`]
    /// (the crop box and `model_from_hand`, metres), so that a robot
    /// bootstraps once and homes at every power-on from the saved result.
    ///
    /// # Errors
    /// [`HomingError::Persist`] if a file cannot be written.
    pub fn save(&self, dir: &Path) -> Result<(), HomingError> {
        let persist = |path: &Path, reason: String| HomingError::Persist {
            path: path.display().to_string(),
            reason,
        };
        std::fs::create_dir_all(dir).map_err(|e| persist(dir, e.to_string()))?;
        let ply = dir.join(HAND_PLY);
        amb_surfel::save_model(&ply, &self.model, PlyEncoding::BinaryLittleEndian)
            .map_err(|e| persist(&ply, e.to_string()))?;
        let file = HandReferenceFile {
            model_from_hand: self.model_from_hand,
            crop_model_from_box: self.crop_in_model.camera_from_box(),
            crop_half_extents: self.crop_in_model.half_extents(),
        };
        let json = dir.join(HAND_JSON);
        let text =
            serde_json::to_string_pretty(&file).map_err(|e| persist(&json, e.to_string()))?;
        std::fs::write(&json, text).map_err(|e| persist(&json, e.to_string()))
    }

    /// Reads a reference written by [`save`](Self::save) from `dir`.
    ///
    /// # Errors
    /// [`HomingError::Persist`] if a file is missing or malformed, its
    /// crop box is degenerate, its `model_from_hand` is not a rigid
    /// transform, or the model has fewer than 100 surfels.
    pub fn load(dir: &Path) -> Result<Self, HomingError> {
        let persist = |path: &Path, reason: String| HomingError::Persist {
            path: path.display().to_string(),
            reason,
        };
        let ply = dir.join(HAND_PLY);
        let model = amb_surfel::load_model(&ply).map_err(|e| persist(&ply, e.to_string()))?;
        if model.len() < 100 {
            return Err(persist(
                &ply,
                format!("{} surfels, too few for a hand model", model.len()),
            ));
        }
        let json = dir.join(HAND_JSON);
        let text = std::fs::read_to_string(&json).map_err(|e| persist(&json, e.to_string()))?;
        let file: HandReferenceFile =
            serde_json::from_str(&text).map_err(|e| persist(&json, e.to_string()))?;
        let crop_in_model = OrientedBox::new(file.crop_model_from_box, file.crop_half_extents)
            .map_err(|e| persist(&json, format!("crop box: {e}")))?;
        RigidTransform::from_affine_with_tolerance(file.model_from_hand, 1e-6)
            .map_err(|e| persist(&json, format!("model_from_hand: {e}")))?;
        Ok(Self {
            model,
            crop_in_model,
            model_from_hand: file.model_from_hand,
        })
    }
}

/// File name of a saved [`HandReference`]'s surfel model.
pub const HAND_PLY: &str = "hand_reference.ply";
/// File name of a saved [`HandReference`]'s frames.
pub const HAND_JSON: &str = "hand_reference.json";

/// The JSON half of a saved [`HandReference`].
#[derive(serde::Serialize, serde::Deserialize)]
struct HandReferenceFile {
    /// The kinematic model's hand frame in the surfel model's frame (m).
    model_from_hand: DAffine3,
    /// The crop box's pose in the model frame (m).
    crop_model_from_box: Affine3A,
    /// The crop box's half extents (m).
    crop_half_extents: Vec3,
}

/// Parameters of the hand measurements.
#[derive(Clone, Debug, PartialEq)]
pub struct MeasureConfig {
    /// φ, the test motion of each wrist axis (rad). Thesis: "a small angle".
    pub phi_rad: f64,
    /// A measured |φ̂| further than this fraction of |φ| from it is a
    /// failed measurement, redone (thesis: "differs too much").
    pub angle_tolerance: f64,
    /// Redos per axis before [`HomingError::InconsistentWrist`].
    pub retries: usize,
    /// Step of the last joint's angle in [`locate_hand`]'s search (rad).
    pub search_step_rad: f64,
    /// Fraction of the frame's returns inside the placed crop box that ICP
    /// must match for a placement to count.
    pub min_matched_fraction: f64,
    /// Fraction of the joints' maximum speed for the test motions.
    pub speed_fraction: f64,
    /// Frames to wait for the robot to settle.
    pub settle_frames: usize,
    /// ICP for the test motions and the hand model.
    pub icp: IcpConfig,
}

impl Default for MeasureConfig {
    fn default() -> Self {
        Self {
            phi_rad: 10f64.to_radians(),
            angle_tolerance: 0.2,
            retries: 2,
            search_step_rad: 7.5f64.to_radians(),
            min_matched_fraction: 0.5,
            speed_fraction: 0.6,
            settle_frames: 300,
            icp: IcpConfig {
                kernel: Kernel::Tukey { c: 0.005 },
                max_iterations: 60,
                ..IcpConfig::default()
            },
        }
    }
}

/// One wrist axis measured by motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeasuredAxis {
    /// Unit direction, camera frame, signed so that a positive encoder
    /// change turns the hand right-handedly about it.
    pub axis: DVec3,
    /// Point on the axis closest to the camera origin (m).
    pub point: DVec3,
    /// The commanded encoder change φ (rad), as read back.
    pub phi_rad: f64,
    /// The measured screw angle φ̂ (rad), signed as `axis`.
    pub measured_rad: f64,
    /// Attempts made.
    pub attempts: usize,
}

/// The wrist frame from two measured axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WristFrame {
    /// The earlier axis of the chain (joint n − 1).
    pub first: MeasuredAxis,
    /// The last joint's axis (joint n).
    pub last: MeasuredAxis,
    /// The frame of [`wrist_frame_from_axes`], camera frame.
    pub camera_from_wrist: DAffine3,
}

/// The frame two (nearly) intersecting axes span: origin at the midpoint of
/// their common perpendicular, x along `a`, z along `a × b`, y = z × x.
///
/// # Errors
/// [`HomingError::InvalidInput`] if the axes are within 10° of parallel
/// (their cross product does not define a frame).
pub fn wrist_frame_from_axes(
    a: (DVec3, DVec3),
    b: (DVec3, DVec3),
) -> Result<DAffine3, HomingError> {
    let (da, pa) = (a.0.normalize_or_zero(), a.1);
    let (db, pb) = (b.0.normalize_or_zero(), b.1);
    let n = da.cross(db);
    if !(n.length() > 10f64.to_radians().sin()) {
        return Err(HomingError::InvalidInput {
            stage: "wrist frame",
            reason: format!(
                "the wrist axes are {:.1}° from parallel",
                n.length().asin().to_degrees()
            ),
        });
    }
    // Closest points pa + s·da and pb + t·db.
    let w = pa - pb;
    let (b_, d, e) = (da.dot(db), da.dot(w), db.dot(w));
    let denom = 1.0 - b_ * b_;
    let s = (b_ * e - d) / denom;
    let t = (e - b_ * d) / denom;
    let origin = 0.5 * ((pa + da * s) + (pb + db * t));
    let z = n.normalize();
    let y = z.cross(da);
    Ok(DAffine3::from_mat3_translation(
        DMat3::from_cols(da, y, z),
        origin,
    ))
}

/// The wrist frame the model predicts at the zero reference, from its
/// joints `first` and `last` (model indices).
///
/// # Errors
/// [`HomingError::InvalidInput`] for a bad index, a prismatic joint or
/// parallel axes.
pub fn model_wrist_frame(
    model: &KinematicModel,
    first: usize,
    last: usize,
) -> Result<DAffine3, HomingError> {
    let joint = |i: usize| {
        model
            .joints
            .get(i)
            .filter(|j| j.kind == JointKind::Revolute)
            .ok_or_else(|| HomingError::InvalidInput {
                stage: "wrist frame",
                reason: format!("model joint {i} is not a revolute joint of the model"),
            })
    };
    let (a, b) = (joint(first)?, joint(last)?);
    wrist_frame_from_axes((a.axis, a.point), (b.axis, b.point))
}

/// The hand's crop box in `frame` from the blocks whose motion matched the
/// wave (`detection`): the returns of those blocks within
/// [`HAND_DEPTH_BAND_M`] of their median depth, boxed with
/// [`HAND_PAD_M`] to spare. Returns of other surfaces inside the
/// detection's rectangle (a nearer forearm, the wall behind) are left out,
/// which a rectangle's nearest connected surface would not do.
pub fn hand_crop(frame: &RgbdFrame, detection: &WaveDetection) -> Option<OrientedBox> {
    let k = frame.intrinsics;
    let b = detection.block;
    let mut points = Vec::new();
    for &(bx, by) in &detection.blocks {
        for v in by * b..((by + 1) * b).min(k.height) {
            for u in bx * b..((bx + 1) * b).min(k.width) {
                if let Some(z) = frame.depth.get(u, v).filter(|z| amb_hw::is_valid_depth(*z)) {
                    points.push(k.unproject(Vec2::new(u as f32 + 0.5, v as f32 + 0.5), z));
                }
            }
        }
    }
    if points.len() < 50 {
        return None;
    }
    let mut zs: Vec<f32> = points.iter().map(|p| p.z).collect();
    let mid = zs.len() / 2;
    let median = *zs.select_nth_unstable_by(mid, f32::total_cmp).1;
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for p in points
        .iter()
        .filter(|p| (p.z - median).abs() <= HAND_DEPTH_BAND_M)
    {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let pad = Vec3::splat(HAND_PAD_M);
    OrientedBox::new(
        Affine3A::from_translation(0.5 * (lo + hi)),
        0.5 * (hi - lo) + pad,
    )
    .ok()
}

/// Half-width of the depth band around the wave blocks' median depth that
/// [`hand_crop`] keeps (m): a hand is about 10 cm deep.
pub const HAND_DEPTH_BAND_M: f32 = 0.06;
/// Padding of [`hand_crop`]'s box (m).
pub const HAND_PAD_M: f32 = 0.015;

/// The hand's patch in `frame` (inside `crop`) as a surfel model in the
/// frame's camera frame.
fn patch(frame: &RgbdFrame, crop: &OrientedBox) -> Option<SurfelModel> {
    let cloud = OrganisedCloud::from_frame(frame, &CloudConfig::default(), Some(crop)).ok()?;
    let mut model = SurfelModel::new();
    fuse(
        &mut model,
        &cloud,
        Affine3A::IDENTITY,
        &FusionConfig::default(),
    )
    .ok()?;
    (model.len() >= 200).then_some(model)
}

/// ICP of `model` (crop box `crop_in_model`) in `frame` from
/// `camera_from_model`; the result if it converged and matched at least
/// `min_fraction` of the frame's returns inside the placed crop box (a
/// model seen from one side matches far fewer of its own surfels).
pub fn place(
    frame: &RgbdFrame,
    model: &SurfelModel,
    crop_in_model: &OrientedBox,
    camera_from_model: Affine3A,
    icp: &IcpConfig,
    min_fraction: f64,
) -> Option<IcpResult> {
    let crop = OrientedBox::new(
        camera_from_model * crop_in_model.camera_from_box(),
        crop_in_model.half_extents(),
    )
    .ok()?;
    let cloud = OrganisedCloud::from_frame(frame, &CloudConfig::default(), Some(&crop)).ok()?;
    let r = Aligner::new()
        .align(model, &cloud, camera_from_model, icp)
        .ok()?;
    let ok = matches!(r.status, Status::Converged | Status::MaxIterations)
        && r.inliers as f64 >= min_fraction * cloud.valid_count() as f64;
    ok.then_some(r)
}

/// Measures the axis of joint `joint` (robot index) by moving it by φ
/// (−φ if +φ would leave its range) from where it stands and tracking the
/// hand's patch inside `crop` (camera frame, e.g. [`hand_crop`]) (5.1.5); the robot is brought back. Redone up to
/// [`MeasureConfig::retries`] times while |φ̂| is off by more than
/// [`MeasureConfig::angle_tolerance`].
///
/// # Errors
/// [`HomingError::InconsistentWrist`] after the retries, or if the hand
/// patch cannot be tracked; device errors.
pub fn measure_axis<R: Actuators + DepthCamera + ?Sized>(
    robot: &mut R,
    joint: usize,
    crop: &OrientedBox,
    config: &MeasureConfig,
) -> Result<MeasuredAxis, HomingError> {
    let info = robot
        .joints()
        .get(joint)
        .cloned()
        .ok_or_else(|| HomingError::InvalidInput {
            stage: "wrist axis",
            reason: format!("joint index {joint} out of range"),
        })?;
    let inconsistent = |reason: String| HomingError::InconsistentWrist {
        joint: info.name.clone(),
        reason,
    };
    let start = clamped_readings(robot)?;
    let here = start[joint];
    let phi = if info.limits.contains(here + config.phi_rad) {
        config.phi_rad
    } else if info.limits.contains(here - config.phi_rad) {
        -config.phi_rad
    } else {
        return Err(inconsistent(format!(
            "no room for a test motion of {:.1}° at {:.1}°",
            config.phi_rad.to_degrees(),
            here.to_degrees()
        )));
    };
    let mut last_reason = String::new();
    for attempt in 1..=config.retries + 1 {
        let before = settle(robot, config.settle_frames, "wrist axis")?;
        let e0 = robot.read_positions()?.positions[joint];
        let Some(model) = patch(&before, crop) else {
            return Err(inconsistent(
                "the hand patch has too few depth returns".into(),
            ));
        };
        let mut target = start.clone();
        target[joint] = here + phi;
        command_all(robot, &target, config.speed_fraction)?;
        // Track the patch through the motion, frame by frame (5.1.5).
        let mut tracker = HandTracker::new(
            model.clone(),
            Affine3A::IDENTITY,
            Some(*crop),
            TrackerConfig::default(),
        )?;
        let mut after = None;
        for _ in 0..config.settle_frames {
            let settled = robot.is_settled()?;
            let Some(frame) = grab(robot)? else { continue };
            tracker.track(&frame)?;
            if settled {
                after = Some(frame);
                break;
            }
        }
        let e1 = robot.read_positions()?.positions[joint];
        command_all(robot, &start, config.speed_fraction)?;
        let Some(after) = after else {
            return Err(KinidError::NotSettled {
                stage: "wrist axis",
                frames: config.settle_frames,
            }
            .into());
        };
        let moved = e1 - e0;
        // A last ICP on the settled frame refines the tracked pose; if it is
        // refused (the turned hand shows other surfaces than the patch), the
        // tracked pose stands unless tracking was lost at the end.
        let refined = place(
            &after,
            &model,
            crop,
            tracker.camera_from_model(),
            &config.icp,
            config.min_matched_fraction,
        )
        .map(|r| r.camera_from_model);
        let Some(pose) =
            refined.or((tracker.lost_in_row() == 0).then(|| tracker.camera_from_model()))
        else {
            last_reason = "tracking of the hand patch was lost at the end of the motion".into();
            continue;
        };
        let t = RigidTransform::from_affine_with_tolerance(pose.as_daffine3(), 1e-4)
            .map_err(|e| inconsistent(format!("tracked motion is not rigid: {e}")))?;
        let ScrewMotion::Screw(s) = Screw::decompose(&t) else {
            last_reason = "the tracked motion has no rotation".into();
            continue;
        };
        // The screw turns by θ ∈ (0, π] about ŝ, which is a turn by −θ about
        // −ŝ: sign the axis so that the measured angle φ̂ has the sign of the
        // encoder change (the thesis's flip when φ̂ ≈ −φ).
        let sign = if moved < 0.0 { -1.0 } else { 1.0 };
        let (axis, measured) = (s.axis() * sign, s.angle() * sign);
        if (measured.abs() - moved.abs()).abs() > config.angle_tolerance * moved.abs() {
            last_reason = format!(
                "measured {:.2}° for a motion of {:.2}°",
                measured.to_degrees(),
                moved.to_degrees()
            );
            continue;
        }
        let point = s.point() - axis * axis.dot(s.point());
        return Ok(MeasuredAxis {
            axis,
            point,
            phi_rad: moved,
            measured_rad: measured,
            attempts: attempt,
        });
    }
    Err(inconsistent(format!(
        "{} attempts failed; last: {last_reason}",
        config.retries + 1
    )))
}

/// Measures the wrist frame from joints `first` and `last` (robot indices,
/// in chain order) with the hand inside `crop` (5.1.5).
///
/// # Errors
/// As [`measure_axis`]; [`HomingError::InconsistentWrist`] if the two
/// measured axes are nearly parallel.
pub fn measure_wrist_frame<R: Actuators + DepthCamera + ?Sized>(
    robot: &mut R,
    first: usize,
    last: usize,
    crop: &OrientedBox,
    config: &MeasureConfig,
) -> Result<WristFrame, HomingError> {
    let a = measure_axis(robot, first, crop, config)?;
    let b = measure_axis(robot, last, crop, config)?;
    let frame = wrist_frame_from_axes((a.axis, a.point), (b.axis, b.point)).map_err(|e| {
        HomingError::InconsistentWrist {
            joint: robot.joints()[last].name.clone(),
            reason: e.to_string(),
        }
    })?;
    Ok(WristFrame {
        first: a,
        last: b,
        camera_from_wrist: frame,
    })
}

/// A located hand: its pose and the fit that gave it.
#[derive(Clone, Debug)]
pub struct LocatedHand {
    /// Measured camera_from_hand (the kinematic model's hand frame).
    pub camera_from_hand: DAffine3,
    /// The ICP run that placed the hand model.
    pub icp: IcpResult,
    /// The last joint's angle offset (from the zero reference, rad) whose
    /// start led to the fit.
    pub start_angle_rad: f64,
    /// Candidate starts tried.
    pub candidates: usize,
}

/// Places the hand model in `frame` (see the module docs): the wrist frame
/// `wrist` measured at encoder readings `readings` (model order) gives the
/// hand's pose up to the last joint's angle, which is searched over
/// `readings[last] ± alpha_last` in [`MeasureConfig::search_step_rad`]
/// steps, starting ICP of `hand` from each; the fit with the most matched
/// surfels (then the lowest residual) wins.
///
/// # Errors
/// [`HomingError::HandNotSeen`] (with `poses: 1`, this pose) if no start
/// leads to an accepted fit;
/// [`HomingError::InvalidInput`] for bad indices.
#[allow(clippy::too_many_arguments)]
pub fn locate_hand(
    frame: &RgbdFrame,
    hand: &HandReference,
    model: &KinematicModel,
    readings: &[f64],
    first: usize,
    last: usize,
    wrist: &DAffine3,
    alpha_last: f64,
    config: &MeasureConfig,
) -> Result<LocatedHand, HomingError> {
    let w0 = model_wrist_frame(model, first, last)?;
    if readings.len() != model.len() || last >= model.len() {
        return Err(HomingError::InvalidInput {
            stage: "locate hand",
            reason: format!(
                "{} readings for {} joints, last joint {last}",
                readings.len(),
                model.len()
            ),
        });
    }
    let twist = model.twist(last);
    let delta0 = readings[last] - model.joints[last].zero;
    let steps = (alpha_last / config.search_step_rad).ceil().max(0.0) as i64;
    let mut best: Option<LocatedHand> = None;
    let mut candidates = 0;
    for i in -steps..=steps {
        let delta = delta0 + i as f64 * config.search_step_rad;
        let Ok(turn) = twist.scaled(delta).exp() else {
            continue;
        };
        let camera_from_hand =
            *wrist * w0.inverse() * turn.to_affine() * model.camera_from_hand_zero;
        let guess = (camera_from_hand * hand.model_from_hand.inverse()).as_affine3a();
        candidates += 1;
        let r = place(
            frame,
            &hand.model,
            &hand.crop_in_model,
            guess,
            &config.icp,
            config.min_matched_fraction,
        );
        let Some(r) = r else {
            continue;
        };
        // Most matched surfels, then the lowest residual.
        let better = best
            .as_ref()
            .is_none_or(|b| (r.inliers, -r.rms_residual) > (b.icp.inliers, -b.icp.rms_residual));
        if better {
            best = Some(LocatedHand {
                camera_from_hand: r.camera_from_model.as_daffine3() * hand.model_from_hand,
                icp: r,
                start_angle_rad: delta,
                candidates: 0,
            });
        }
    }
    best.map(|mut b| {
        b.candidates = candidates;
        b
    })
    .ok_or(HomingError::HandNotSeen { poses: 1 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wrist_frame_sits_where_the_axes_meet() {
        let a = (DVec3::X, DVec3::new(0.0, 0.1, 0.5));
        let b = (DVec3::Y, DVec3::new(0.2, 0.0, 0.52));
        let f = wrist_frame_from_axes(a, b).unwrap();
        assert!((f.translation - DVec3::new(0.2, 0.1, 0.51)).length() < 1e-12);
        assert!((f.matrix3.x_axis - DVec3::X).length() < 1e-12);
        assert!((f.matrix3.z_axis - DVec3::Z).length() < 1e-12);
        // A rigid motion of both axes moves the frame with them.
        let m =
            DAffine3::from_rotation_z(0.4) * DAffine3::from_translation(DVec3::new(0.1, 0.0, 0.0));
        let moved = wrist_frame_from_axes(
            (m.transform_vector3(a.0), m.transform_point3(a.1)),
            (m.transform_vector3(b.0), m.transform_point3(b.1)),
        )
        .unwrap();
        assert!((moved.translation - (m * f).translation).length() < 1e-12);
        assert!(
            (moved.matrix3 - (m * f).matrix3)
                .abs()
                .to_cols_array()
                .iter()
                .all(|v| *v < 1e-12)
        );
        assert!(matches!(
            wrist_frame_from_axes(a, (DVec3::X, DVec3::ZERO)),
            Err(HomingError::InvalidInput { .. })
        ));
    }

    #[test]
    fn a_saved_hand_reference_loads_back_and_bad_files_are_typed_errors() {
        let mut model = SurfelModel::new();
        for i in 0..150 {
            let t = i as f32 * 0.01;
            model
                .try_push(amb_surfel::Surfel {
                    position: Vec3::new(t.cos() * 0.05, t.sin() * 0.05, 0.6 + 0.001 * t),
                    normal: Vec3::new(0.0, 0.0, -1.0),
                    radius: 0.002,
                    colour: [200, 150, 120],
                    observations: 3,
                    view_cos: 1.0,
                })
                .unwrap();
        }
        let reference = HandReference {
            model,
            crop_in_model: OrientedBox::new(
                Affine3A::from_translation(Vec3::new(0.0, 0.0, 0.6)),
                Vec3::new(0.08, 0.08, 0.05),
            )
            .unwrap(),
            model_from_hand: DAffine3::from_rotation_y(0.3)
                * DAffine3::from_translation(DVec3::new(0.01, -0.02, 0.6)),
        };
        let dir = std::env::temp_dir().join(format!("amb-hand-ref-{}", std::process::id()));
        reference.save(&dir).unwrap();
        let back = HandReference::load(&dir).unwrap();
        assert_eq!(back.model.positions(), reference.model.positions());
        assert_eq!(back.model.normals(), reference.model.normals());
        assert_eq!(back.crop_in_model, reference.crop_in_model);
        assert_eq!(back.model_from_hand, reference.model_from_hand);

        // A hand frame that is not rigid is refused, as is a missing file.
        let json = std::fs::read_to_string(dir.join(HAND_JSON)).unwrap();
        let bent = json.replacen("0.955336", "1.955336", 1);
        assert_ne!(bent, json, "the test edits the rotation's first entry");
        std::fs::write(dir.join(HAND_JSON), bent).unwrap();
        assert!(matches!(
            HandReference::load(&dir),
            Err(HomingError::Persist { .. })
        ));
        std::fs::remove_file(dir.join(HAND_PLY)).unwrap();
        assert!(matches!(
            HandReference::load(&dir),
            Err(HomingError::Persist { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
