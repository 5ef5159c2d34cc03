//! Sweeping one joint while tracking the hand (thesis 4.2.4): the joint
//! moves from the zero reference towards `+max_angle`, back through it to
//! `−max_angle` and back again, every frame tracked, until the range,
//! the joint's limits (less a margin), the image border, a loss of
//! tracking or a partly hidden hand stops it in that direction. Every
//! tracked frame of a well-seen hand is a sample for
//! [`fit_axis`](crate::identify::fit_axis).
//!
//! A *partly hidden hand* is one whose ICP conditioning (the ratio of the
//! smallest to the largest eigenvalue of the normalised `JᵀWJ`,
//! [`amb_icp::IcpResult::conditioning`]) falls below
//! [`SweepConfig::min_conditioning_ratio`] of its value at the zero
//! reference: another link passing in front of the hand, or the hand
//! turning edge-on. Such frames are not noisier so much as biased: on the
//! simulated 7-DOF arm, where the hand passes behind the arm's upright link
//! 8° into a sweep of `joint3`, the conditioning drops to 0.3 of its zero
//! value and the tracked pose slides by 0.5° and 1 mm along the weak
//! direction for the rest of the sweep, against 0.05° before; the axis
//! fitted with those frames was 0.35° off, without them it is within the
//! target. The hand coming close to another link is also where a sweep
//! should stop for safety.
//!
//! Whether the joint moves the camera (a neck) or the hand is read from
//! the image: a camera joint changes the depth of most of the scene, a
//! hand joint only of the arm.

use amb_hw::{Actuators, DepthCamera, DepthImage, JointKind, is_valid_depth};
use glam::{DAffine3, Vec3};
use nalgebra::Matrix6;

use crate::KinidError;
use crate::identify::FitConfig;
use crate::robot::{checked_target, next_frame, settle};
use crate::track::HandTracker;

/// Parameters of [`sweep_joint`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepConfig {
    /// Largest excursion from the zero reference of a revolute joint,
    /// radians. Default 15°.
    pub max_angle: f64,
    /// Largest excursion of a prismatic joint, metres. Default 0.05 m.
    pub max_travel: f64,
    /// Distance kept from a revolute joint's limits, radians. Default 2°.
    pub limit_margin_rad: f64,
    /// Distance kept from a prismatic joint's limits, metres. Default 5 mm.
    pub limit_margin_m: f64,
    /// Motion per frame of a revolute joint, radians (the commanded speed
    /// is this times the frame rate). Default 1/3° (10°/s at 30 Hz).
    pub step_rad: f64,
    /// Motion per frame of a prismatic joint, metres. Default 1 mm.
    pub step_m: f64,
    /// Camera frame rate, Hz. Default 30.
    pub frame_rate_hz: f64,
    /// A direction stops when the hand's centre comes this close to the
    /// image border, pixels. Default 40.
    pub image_margin_px: f32,
    /// A direction stops after this many frames lost in a row. Default 3.
    pub max_lost_in_row: usize,
    /// Depth change that counts a pixel as changed, metres. Default 0.05.
    pub depth_change_m: f32,
    /// Fraction of changed pixels beyond which the joint moves the camera.
    /// Default 0.5.
    pub camera_motion_fraction: f64,
    /// Only every k-th frame is tracked and sampled (the joint moves
    /// `k × step` between samples). Default 2.
    pub track_every: usize,
    /// A direction stops when the tracker's conditioning falls below this
    /// fraction of its value at the zero reference (the hand partly
    /// hidden, see the module docs); such frames are not sampled, on the
    /// way out or back. `0` disables. Default 0.6.
    pub min_conditioning_ratio: f64,
    /// The axis fit.
    pub fit: FitConfig,
}

impl Default for SweepConfig {
    fn default() -> Self {
        Self {
            max_angle: 15f64.to_radians(),
            max_travel: 0.05,
            limit_margin_rad: 2f64.to_radians(),
            limit_margin_m: 0.005,
            step_rad: (1.0f64 / 3.0).to_radians(),
            step_m: 0.001,
            frame_rate_hz: 30.0,
            image_margin_px: 40.0,
            max_lost_in_row: 3,
            depth_change_m: 0.05,
            camera_motion_fraction: 0.5,
            track_every: 2,
            min_conditioning_ratio: 0.6,
            fit: FitConfig::default(),
        }
    }
}

/// The samples of one sweep.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The swept joint.
    pub joint: String,
    /// Its index in the robot's joint order.
    pub index: usize,
    /// (encoder change from the zero reference, tracked
    /// `camera_from_model`) of every tracked frame.
    pub samples: Vec<(f64, DAffine3)>,
    /// The tracker's information matrix of each sample's pose, in the
    /// order of `samples` ([`amb_icp::IcpResult::information`]: rotation
    /// first, about the camera origin).
    pub information: Vec<Matrix6<f64>>,
    /// Encoder changes reached in each direction (rad or m).
    pub reached: (f64, f64),
    /// Frames lost by the tracker.
    pub lost: usize,
    /// Tracked frames not sampled because the hand was partly hidden
    /// ([`SweepConfig::min_conditioning_ratio`]).
    pub hidden: usize,
    /// Largest fraction of the scene (valid pixels in both frames) whose
    /// depth changed by more than `depth_change_m` between the zero
    /// reference and an end of the sweep.
    pub changed_fraction: f64,
    /// Whether the joint moves the camera (`changed_fraction` above the
    /// threshold).
    pub moves_camera: bool,
    /// Frames grabbed.
    pub frames: usize,
}

fn changed_fraction(a: &DepthImage, b: &DepthImage, threshold: f32) -> f64 {
    let (mut both, mut changed) = (0usize, 0usize);
    for (&x, &y) in a.as_slice().iter().zip(b.as_slice()) {
        if is_valid_depth(x) && is_valid_depth(y) {
            both += 1;
            if (x - y).abs() > threshold {
                changed += 1;
            }
        }
    }
    // No pixel with depth in both frames says nothing about the scene.
    if both == 0 {
        0.0
    } else {
        changed as f64 / both as f64
    }
}

/// Sweeps joint `index` (see the module docs) from the zero reference `q0`
/// (the robot's joint order, encoder units), tracking the hand with
/// `tracker`; `centre_in_model` is the hand's centre in the model frame
/// (for the image-border test). The robot is left at `q0`, settled, and
/// the tracker at the hand's pose there.
///
/// # Errors
/// [`KinidError::UnknownJoint`] for a bad index,
/// [`KinidError::TrackingLost`] if the hand is lost and not found again
/// back at `q0`, device errors. A short sweep is not an error here; the
/// axis fit decides whether it is enough.
pub fn sweep_joint<R: Actuators + DepthCamera + ?Sized>(
    robot: &mut R,
    tracker: &mut HandTracker,
    index: usize,
    q0: &[f64],
    centre_in_model: Vec3,
    config: &SweepConfig,
) -> Result<Sweep, KinidError> {
    let Some(info) = robot.joints().get(index).cloned() else {
        return Err(KinidError::UnknownJoint {
            stage: "sweep",
            joint: format!("#{index}"),
        });
    };
    let (max, margin, step) = match info.kind {
        JointKind::Revolute => (config.max_angle, config.limit_margin_rad, config.step_rad),
        JointKind::Prismatic => (config.max_travel, config.limit_margin_m, config.step_m),
    };
    if q0.len() != robot.joints().len() {
        return Err(KinidError::InvalidInput {
            stage: "sweep",
            reason: format!(
                "{} zero-reference positions for {} joints",
                q0.len(),
                robot.joints().len()
            ),
        });
    }
    if !(step > 0.0 && config.frame_rate_hz > 0.0 && info.limits.max_speed > 0.0) {
        return Err(KinidError::InvalidConfig {
            field: "SweepConfig::step_rad/step_m/frame_rate_hz",
            value: format!(
                "step {step}, rate {}, joint speed {}",
                config.frame_rate_hz, info.limits.max_speed
            ),
            reason: "must all be positive",
        });
    }
    let range = crate::robot::inner_range(&info, margin)?;
    let speed = step * config.frame_rate_hz;
    let every = config.track_every.max(1);
    let start = q0[index];
    let zero_frame = settle(robot, 600, "sweep")?;
    let intrinsics = zero_frame.intrinsics;
    let mut samples = Vec::new();
    let mut information = Vec::new();
    let (mut lost, mut frames, mut changed, mut reached) = (0, 0usize, 0.0f64, (0.0, 0.0));
    let mut hidden = 0usize;
    // Conditioning below this: the hand is partly hidden.
    let mut min_conditioning = 0.0;
    if let Some(r) = tracker.track(&zero_frame)? {
        samples.push((0.0, r.camera_from_model.as_daffine3()));
        information.push(r.information);
        min_conditioning = config.min_conditioning_ratio * r.conditioning;
    }
    for sign in [1.0, -1.0] {
        let target = (start + sign * max).clamp(range.0, range.1);
        robot.command(&[checked_target(&info, target, speed)?])?;
        let nominal = ((target - start).abs() / step).ceil() as usize;
        let mut last_frame = None;
        for _ in 0..nominal.saturating_mul(2).saturating_add(60) {
            let settled = robot.is_settled()?;
            frames += 1;
            let wanted = frames.is_multiple_of(every) || settled;
            let Some(frame) = next_frame(robot, wanted)? else {
                continue;
            };
            let q = robot.read_positions()?.positions[index];
            let stop = match tracker.track(&frame)? {
                Some(r) if r.conditioning < min_conditioning => {
                    hidden += 1;
                    true
                }
                Some(r) => {
                    let centre = r.camera_from_model.transform_point3(centre_in_model);
                    let inside = intrinsics.project(centre).is_some_and(|px| {
                        let m = config.image_margin_px;
                        px.x > m
                            && px.y > m
                            && px.x < intrinsics.width as f32 - m
                            && px.y < intrinsics.height as f32 - m
                    });
                    samples.push((q - start, r.camera_from_model.as_daffine3()));
                    information.push(r.information);
                    !inside
                }
                None => {
                    lost += 1;
                    tracker.lost_in_row() >= config.max_lost_in_row
                }
            };
            let reached_here = q - start;
            if sign > 0.0 {
                reached.0 = f64::max(reached.0, reached_here);
            } else {
                reached.1 = f64::min(reached.1, reached_here);
            }
            last_frame = Some(frame);
            if stop {
                // Stop where the joint is (inside its limits by
                // construction) and go back.
                let here = q.clamp(info.limits.lower, info.limits.upper);
                robot.command(&[checked_target(&info, here, speed)?])?;
                break;
            }
            if settled {
                break;
            }
        }
        if let Some(f) = &last_frame {
            changed = changed.max(changed_fraction(
                &zero_frame.depth,
                &f.depth,
                config.depth_change_m,
            ));
        }
        // Back to the zero reference, tracking (and sampling) on the way.
        robot.command(&[checked_target(&info, start, speed)?])?;
        for _ in 0..nominal.saturating_mul(2).saturating_add(60) {
            let settled = robot.is_settled()?;
            frames += 1;
            let wanted = frames.is_multiple_of(every) || settled;
            let Some(frame) = next_frame(robot, wanted)? else {
                continue;
            };
            let q = robot.read_positions()?.positions[index];
            match tracker.track(&frame)? {
                Some(r) if r.conditioning < min_conditioning => hidden += 1,
                Some(r) => {
                    samples.push((q - start, r.camera_from_model.as_daffine3()));
                    information.push(r.information);
                }
                None => lost += 1,
            }
            if settled {
                break;
            }
        }
    }
    // Back at the zero reference, settled; the hand is where it was.
    let frame = settle(robot, 600, "sweep")?;
    if tracker.lost_in_row() > 0 && tracker.track(&frame)?.is_none() {
        return Err(KinidError::TrackingLost {
            stage: "sweep",
            joint: info.name.clone(),
            reason: "the hand was not found again back at the zero reference".into(),
        });
    }
    Ok(Sweep {
        joint: info.name,
        index,
        samples,
        information,
        reached,
        lost,
        hidden,
        changed_fraction: changed,
        moves_camera: changed > config.camera_motion_fraction,
        frames,
    })
}
