//! # Homing the arm end to end (thesis 5.1.3–5.1.6)
//!
//! [`home_arm`] runs, on a robot confined to its exploratory space
//! ([`Guarded`]): the exploratory poses in order until a wave finds the
//! hand (5.1.3, 5.1.4), then random poses; the wrist frame by two test
//! motions and the hand model placed by ICP (5.1.5, [`crate::measure`]);
//! K − 1 further measurements at nearby poses, each chosen among random
//! candidates that keep the predicted hand in view as the one adding the
//! most information about the offsets (D-optimal, beyond the thesis's
//! random choice), reached while ICP tracks the hand; and the calibration
//! of eq. 5.3 ([`crate::calib`]). It answers with offsets only when the
//! calibration trusts them.

use amb_hw::{Actuators, DepthCamera, Intrinsics};
use amb_icp::TrackerConfig;
use amb_kinid::robot::{command_all, next_frame, settle};
use amb_kinid::track::HandTracker;
use amb_kinid::{KinematicModel, KinidError, WaveConfig, find_hand};
use glam::DAffine3;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::calib::{
    CalibConfig, Calibration, HandMeasurement, Trust, calibrate, find_outliers, log_det_information,
};
use crate::explore::clamped_readings;
use crate::measure::{
    HandReference, LocatedHand, MeasureConfig, WristFrame, hand_crop, locate_hand,
    measure_wrist_frame, place,
};
use crate::poseset::Visibility;
use crate::support::Clearance;
use crate::{Guarded, HomingError};

/// Parameters of [`home_arm`].
#[derive(Clone, Debug)]
pub struct ArmHomingConfig {
    /// Wrist joints whose axes give the wrist frame (5.1.5), in chain
    /// order; the second must be the model's last joint.
    pub wrist: [String; 2],
    /// K, hand measurements for the calibration (thesis: 5).
    pub measurements: usize,
    /// Most measurements taken while an offset's 1-σ exceeds
    /// [`target_std_rad`](Self::target_std_rad).
    pub max_measurements: usize,
    /// Measurements continue past K until every free offset's Gauss–Newton
    /// 1-σ is below this (rad), up to
    /// [`max_measurements`](Self::max_measurements).
    pub target_std_rad: f64,
    /// Fewest measurements left after dropping outliers; a fit that is
    /// still poor then is refused.
    pub min_measurements: usize,
    /// Largest change of an arm joint between the first pose and a further
    /// measurement pose (rad).
    pub spread_rad: f64,
    /// Random candidates per further measurement pose.
    pub candidates: usize,
    /// Margin from the image border that a candidate keeps the predicted
    /// hand centre within (px); wider than the visibility margin because
    /// the offsets are not yet known.
    pub view_margin_px: f64,
    /// Random fallback poses tried after the exploratory set (5.1.3).
    pub fallback_poses: usize,
    /// Wave detection (4.2.1); its `joint` is ignored (the last wrist joint
    /// waves).
    pub wave: WaveConfig,
    /// Wrist and hand measurement.
    pub measure: MeasureConfig,
    /// Calibration (eq. 5.3).
    pub calib: CalibConfig,
    /// Fraction of the joints' maximum speed for moves between poses.
    pub speed_fraction: f64,
    /// Frames a move may take before [`KinidError::NotSettled`].
    pub settle_frames: usize,
    /// While moving between measurement poses, every this-many-th frame is
    /// tracked (at 10°/s, 1° between tracked frames).
    pub track_stride: usize,
    /// Half-width of the box around the model's zero reference (where
    /// `bootstrap` held the hand in view, clear of the robot and the table)
    /// inside which fallback and measurement poses are planned (rad).
    /// amb-homing has no model of the robot's surroundings: this box is
    /// what keeps its own choices clear of them.
    pub safe_box_rad: f64,
    /// Keep the predicted hand this far from the table at every planned
    /// pose ([`crate::support`]); `None` trusts the safe box alone.
    pub clearance: Option<Clearance>,
    /// Margin kept inside the exploratory ranges when planning (rad):
    /// readings carry joint play, and stages that command back what they
    /// read must stay inside.
    pub planning_margin_rad: f64,
    /// Seed of the fallback poses and the candidates.
    pub seed: u64,
}

impl Default for ArmHomingConfig {
    fn default() -> Self {
        Self {
            wrist: ["r_wrist_pitch".into(), "r_wrist_yaw".into()],
            measurements: 5,
            max_measurements: 10,
            target_std_rad: 0.15f64.to_radians(),
            min_measurements: 4,
            spread_rad: 20f64.to_radians(),
            candidates: 40,
            view_margin_px: 90.0,
            fallback_poses: 6,
            wave: WaveConfig::default(),
            measure: MeasureConfig::default(),
            // ICP of the full hand model: about 0.5 mm and 0.1° (measured on
            // the simulator, docs/CHAPTER5.md).
            calib: CalibConfig {
                position_sigma_m: 0.0005,
                rotation_sigma_rad: 0.1f64.to_radians(),
                ..CalibConfig::default()
            },
            speed_fraction: 1.0,
            settle_frames: 1200,
            track_stride: 3,
            planning_margin_rad: 0.5f64.to_radians(),
            safe_box_rad: 35f64.to_radians(),
            clearance: None,
            seed: 0,
        }
    }
}

/// What [`home_arm`] did and found.
#[derive(Clone, Debug)]
pub struct ArmHoming {
    /// Offsets (rad or m, robot joint order): true = encoder + offset.
    pub offsets: Vec<f64>,
    /// The calibration (model joint order).
    pub calibration: Calibration,
    /// The hand measurements (model order readings).
    pub measurements: Vec<HandMeasurement>,
    /// The wrist frame measured at the first pose.
    pub wrist: WristFrame,
    /// The hand placement at the first pose.
    pub first: LocatedHand,
    /// Poses visited before the hand was found (1 = the first pose).
    pub poses_tried: usize,
    /// Moves to a measurement pose on which the hand was lost (each was
    /// undone and another pose chosen).
    pub failed_moves: usize,
    /// Measurements dropped as outliers by the calibration.
    pub dropped: usize,
}

/// Model joint index → robot joint index, by name.
///
/// # Errors
/// [`HomingError::InvalidInput`] naming a model joint the robot lacks.
pub fn robot_indices<R: Actuators + ?Sized>(
    robot: &R,
    model: &KinematicModel,
) -> Result<Vec<usize>, HomingError> {
    model
        .joints
        .iter()
        .map(|j| {
            robot
                .joint_index(&j.name)
                .map_err(|_| HomingError::InvalidInput {
                    stage: "arm homing",
                    reason: format!("the robot has no joint {:?} of the model", j.name),
                })
        })
        .collect()
}

/// Homes the arm (see the module docs). `poses` are the exploratory poses
/// (model order, true readings for homed joints: `known` offsets are
/// subtracted before commanding); `known[i]` is model joint `i`'s offset if
/// already homed (the neck); `alpha` the power-on uncertainty per model
/// joint. The robot is left at the last measurement pose.
///
/// # Errors
/// [`HomingError::HandNotSeen`] if no pose shows the hand;
/// [`HomingError::InconsistentWrist`]; [`HomingError::NotUnique`] when the
/// calibration does not trust its answer (with its verdict); device errors.
#[allow(clippy::too_many_arguments)]
pub fn home_arm<R: Actuators + DepthCamera>(
    robot: &mut Guarded<R>,
    model: &KinematicModel,
    hand: &HandReference,
    poses: &[Vec<f64>],
    known: &[Option<f64>],
    alpha: &[f64],
    config: &ArmHomingConfig,
) -> Result<ArmHoming, HomingError> {
    let n = model.len();
    if known.len() != n || alpha.len() != n || poses.iter().any(|p| p.len() != n) {
        return Err(HomingError::InvalidInput {
            stage: "arm homing",
            reason: format!("poses, known offsets and α need {n} entries (model order)"),
        });
    }
    let index = robot_indices(robot, model)?;
    let wrist_model: Vec<usize> = config
        .wrist
        .iter()
        .map(|w| {
            model
                .joint_index(w)
                .ok_or_else(|| HomingError::InvalidInput {
                    stage: "arm homing",
                    reason: format!("wrist joint {w:?} is not in the model"),
                })
        })
        .collect::<Result<_, _>>()?;
    let (first_m, last_m) = (wrist_model[0], wrist_model[1]);
    if last_m != n - 1 {
        return Err(HomingError::InvalidInput {
            stage: "arm homing",
            reason: format!(
                "wrist joint {:?} is not the model's last joint",
                config.wrist[1]
            ),
        });
    }
    let (first_r, last_r) = (index[first_m], index[last_m]);
    let known_offset: Vec<f64> = known.iter().map(|k| k.unwrap_or(0.0)).collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(config.seed);
    let intrinsics = robot.intrinsics();

    // Encoder targets (robot order) for a pose of true readings of the
    // homed joints; the others stay as planned (their offsets are what we
    // look for). Clamped into the exploratory space: a planning choice,
    // the guard still checks every command.
    let to_robot = |robot: &Guarded<R>, pose: &[f64]| -> Vec<f64> {
        let mut q = vec![0.0; robot.joints().len()];
        for (m, &r) in index.iter().enumerate() {
            q[r] = pose[m] - known_offset[m];
        }
        for (r, x) in q.iter_mut().enumerate() {
            let (lo, hi) = inner(robot, r, config.planning_margin_rad);
            *x = x.clamp(lo, hi);
        }
        q
    };

    // 5.1.3–5.1.4: visit the exploratory poses, then random ones, until a
    // wave finds the hand.
    let mut wave = config.wave.clone();
    wave.joint = Some(config.wrist[1].clone());
    // Random fallback poses (5.1.3), drawn where the model would show the
    // hand were the offsets zero, inside the safe box.
    let vis = Visibility::new(model, intrinsics, config.view_margin_px, (0.5, 2.0))
        .with_view_limit(Some(45f64.to_radians()))
        .with_clearance(config.clearance);
    let mut fallback = Vec::new();
    for _ in 0..200 * config.fallback_poses {
        if fallback.len() == config.fallback_poses {
            break;
        }
        let p: Vec<f64> = (0..n)
            .map(|m| match (known[m], poses.first()) {
                // The homed joints (the neck) look where the first pose looks.
                (Some(_), Some(first)) => first[m],
                _ => {
                    let (lo, hi) = planning_range(robot, model, index[m], m, config);
                    if hi > lo {
                        rng.random_range(lo..=hi)
                    } else {
                        lo
                    }
                }
            })
            .collect();
        if vis.visible(&p) {
            fallback.push(p);
        }
    }
    // At each pose in turn: wave, and if the hand is found, measure the
    // wrist frame and place the hand model; a pose where any of these fails
    // is given up for the next one (a hand half out of view, seen edge-on,
    // or occluded by the arm).
    let mut tried = 0;
    let mut located = None;
    let mut last_failure = None;
    for pose in poses.iter().chain(&fallback) {
        tried += 1;
        let target = to_robot(robot, pose);
        command_all(robot, &target, config.speed_fraction)?;
        settle(robot, config.settle_frames, "arm homing")?;
        let detection = match find_hand(robot, &wave) {
            Ok(d) => d,
            Err(KinidError::HandNotFound { .. }) => continue,
            Err(e) => return Err(e.into()),
        };
        // 5.1.5: the wrist frame, then the hand model placed.
        let frame = settle(robot, config.settle_frames, "arm homing")?;
        let Some(crop) = hand_crop(&frame, &detection) else {
            continue;
        };
        let wrist = match measure_wrist_frame(robot, first_r, last_r, &crop, &config.measure) {
            Ok(w) => w,
            Err(e @ HomingError::InconsistentWrist { .. }) => {
                last_failure = Some(e);
                continue;
            }
            Err(e) => return Err(e),
        };
        let frame = settle(robot, config.settle_frames, "arm homing")?;
        let readings = model_readings(robot, &index)?;
        match locate_hand(
            &frame,
            hand,
            model,
            &readings,
            first_m,
            last_m,
            &wrist.camera_from_wrist,
            alpha[last_m],
            &config.measure,
        ) {
            Ok(first) => {
                located = Some((wrist, first, readings));
                break;
            }
            Err(HomingError::HandNotSeen { .. }) => continue,
            Err(e) => return Err(e),
        }
    }
    let Some((wrist, first, readings)) = located else {
        return Err(last_failure.unwrap_or(HomingError::HandNotSeen { poses: tried }));
    };
    let mut measurements = vec![HandMeasurement {
        readings: readings.clone(),
        camera_from_hand: first.camera_from_hand,
    }];

    // 5.1.6: further measurements at nearby poses.
    let mut tracker = HandTracker::new(
        hand.model.clone(),
        (first.camera_from_hand * hand.model_from_hand.inverse()).as_affine3a(),
        Some(hand.crop_in_model),
        TrackerConfig::default(),
    )?;
    let (mut estimate, mut worst_std) = estimate_of(
        &quick_fit(model, &measurements, known, alpha, &config.calib),
        known,
    );
    let mut attempts = 0;
    let mut failed_moves = 0;
    let mut spread = config.spread_rad;
    // Where the robot last stood with the hand's pose known: the lost-track
    // recovery goes back there.
    let mut last_target = clamped_readings(robot)?;
    let mut last_pose = first.camera_from_hand;
    let mut dropped = 0;
    // K measurements, and more (up to the maximum) while some offset is
    // still less certain than the target.
    let wanted = |len: usize, worst: f64| {
        len < config.measurements
            || (len < config.max_measurements && worst > config.target_std_rad)
    };
    while wanted(measurements.len(), worst_std) && attempts < 3 * config.max_measurements {
        attempts += 1;
        let Some(next) = choose_pose(
            robot,
            model,
            &index,
            &readings,
            &measurements,
            &estimate,
            known,
            &vis,
            intrinsics,
            spread,
            config,
            &mut rng,
        )?
        else {
            // No candidate keeps the hand in view: look closer.
            spread = (0.5 * spread).max(2f64.to_radians());
            continue;
        };
        let Some(pose) = move_tracking(robot, &next, &mut tracker, hand, config)? else {
            // Lost on the way: go back to the last measurement's pose, where
            // the hand's pose is known, and find it again there.
            failed_moves += 1;
            command_all(robot, &last_target, config.speed_fraction)?;
            let frame = settle(robot, config.settle_frames, "arm homing")?;
            let guess = (last_pose * hand.model_from_hand.inverse()).as_affine3a();
            match place(
                &frame,
                &hand.model,
                &hand.crop_in_model,
                guess,
                &config.measure.icp,
                config.measure.min_matched_fraction,
            ) {
                Some(r) => tracker.reset(r.camera_from_model),
                None => tracker.reset(guess),
            }
            continue;
        };
        last_target = next.clone();
        last_pose = pose;
        let readings_now = model_readings(robot, &index)?;
        measurements.push(HandMeasurement {
            readings: readings_now.clone(),
            camera_from_hand: pose,
        });
        // A tracker that slipped on the way carries its error into this
        // measurement and the next ones: screen them now, and if this one
        // is an outlier, place the hand model again where the others
        // predict it.
        let fit = quick_fit(model, &measurements, known, alpha, &config.calib);
        let (screened_out, robust) = screen(model, &mut measurements, known, alpha, config, &fit);
        dropped += screened_out;
        if let Some(robust) = robust {
            let predicted = model.forward(
                &readings_now
                    .iter()
                    .zip(&robust)
                    .map(|(e, o)| e + o)
                    .collect::<Vec<_>>(),
            )?;
            let guess = (predicted * hand.model_from_hand.inverse()).as_affine3a();
            let frame = settle(robot, config.settle_frames, "arm homing")?;
            let placed = place(
                &frame,
                &hand.model,
                &hand.crop_in_model,
                guess,
                &config.measure.icp,
                config.measure.min_matched_fraction,
            )
            .map_or(guess, |r| r.camera_from_model);
            tracker.reset(placed);
            last_pose = placed.as_daffine3() * hand.model_from_hand;
        }
        // The quick fit stands unless screening changed the measurements.
        let fit = if screened_out > 0 {
            quick_fit(model, &measurements, known, alpha, &config.calib)
        } else {
            fit
        };
        (estimate, worst_std) = estimate_of(&fit, known);
    }

    let (calibration, dropped_last) =
        robust_calibrate(model, &mut measurements, known, alpha, config)?;
    let dropped = dropped + dropped_last;
    if calibration.trust != Trust::Trusted {
        return Err(HomingError::NotUnique {
            reason: format!(
                "{:?} after {} measurements ({dropped} dropped as outliers; cost {:.1}, expected {:.0})",
                calibration.trust,
                measurements.len(),
                calibration.cost,
                calibration.expected_cost
            ),
        });
    }
    let mut offsets = vec![0.0; robot.joints().len()];
    for (m, &r) in index.iter().enumerate() {
        offsets[r] = calibration.offsets[m];
    }
    Ok(ArmHoming {
        offsets,
        calibration,
        measurements,
        wrist,
        first,
        poses_tried: tried,
        failed_moves,
        dropped,
    })
}

/// Where planned poses of model joint `m` (robot joint `r`) may go: its
/// exploratory range shrunk by the planning margin, intersected with the
/// safe box around the zero reference.
fn planning_range<R: Actuators>(
    robot: &Guarded<R>,
    model: &KinematicModel,
    r: usize,
    m: usize,
    config: &ArmHomingConfig,
) -> (f64, f64) {
    let (lo, hi) = inner(robot, r, config.planning_margin_rad);
    let zero = model.joints[m].zero;
    let (a, b) = (
        lo.max(zero - config.safe_box_rad),
        hi.min(zero + config.safe_box_rad),
    );
    if a <= b { (a, b) } else { (lo, hi) }
}

/// The exploratory range of robot joint `r` shrunk by `margin` (the
/// midpoint if narrower than twice the margin).
fn inner<R: Actuators>(robot: &Guarded<R>, r: usize, margin: f64) -> (f64, f64) {
    let (lo, hi) = robot.space().range(r);
    if hi - lo > 2.0 * margin {
        (lo + margin, hi - margin)
    } else {
        let mid = 0.5 * (lo + hi);
        (mid, mid)
    }
}

/// Encoder readings in model order.
fn model_readings<R: Actuators + ?Sized>(
    robot: &mut R,
    index: &[usize],
) -> Result<Vec<f64>, HomingError> {
    let p = robot.read_positions()?.positions;
    Ok(index.iter().map(|&r| p[r]).collect())
}

/// Eq. 5.3 on all measurements; if the fit is poor (or no minimum lies in
/// the offset box) and more than [`ArmHomingConfig::min_measurements`]
/// remain, the measurement whose removal lowers the cost most is dropped
/// (a wrong ICP placement), and the fit redone. Returns the calibration
/// and how many measurements were dropped.
/// Screens the measurements for gross outliers once there are enough to
/// outvote one (4): if their quick least-squares `fit` is poor, the robust
/// fit's outliers are dropped (while at least 3 remain). Returns how many
/// were dropped, and the robust offsets if the newest measurement was one.
fn screen(
    model: &KinematicModel,
    measurements: &mut Vec<HandMeasurement>,
    known: &[Option<f64>],
    alpha: &[f64],
    config: &ArmHomingConfig,
    fit: &Result<Calibration, HomingError>,
) -> (usize, Option<Vec<f64>>) {
    let poor = match fit {
        Ok(c) => matches!(c.trust, Trust::PoorFit { .. }),
        Err(HomingError::NotUnique { .. }) => true,
        Err(_) => false,
    };
    if measurements.len() < 4 || !poor {
        return (0, None);
    }
    let quick = CalibConfig {
        restarts: 4,
        ..config.calib.clone()
    };
    let Ok(found) = find_outliers(model, measurements, known, alpha, &quick) else {
        return (0, None);
    };
    if found.outliers.is_empty() || measurements.len() - found.outliers.len() < 3 {
        return (0, None);
    }
    let newest = measurements.len() - 1;
    for &k in found.outliers.iter().rev() {
        measurements.remove(k);
    }
    (
        found.outliers.len(),
        found.outliers.contains(&newest).then_some(found.offsets),
    )
}

/// The calibration of the measurements, with outliers dropped while the
/// fit is poor: first those of the robust fit ([`find_outliers`]), then one
/// at a time the one whose removal lowers the cost most, down to
/// [`ArmHomingConfig::min_measurements`].
fn robust_calibrate(
    model: &KinematicModel,
    measurements: &mut Vec<HandMeasurement>,
    known: &[Option<f64>],
    alpha: &[f64],
    config: &ArmHomingConfig,
) -> Result<(Calibration, usize), HomingError> {
    let mut dropped = 0;
    loop {
        let fit = calibrate(model, measurements, known, alpha, &config.calib);
        let poor = match &fit {
            Ok(c) => matches!(c.trust, Trust::PoorFit { .. }),
            Err(HomingError::NotUnique { .. }) => true,
            Err(_) => false,
        };
        if !poor || measurements.len() <= config.min_measurements {
            return fit.map(|c| (c, dropped));
        }
        if let Ok(found) = find_outliers(model, measurements, known, alpha, &config.calib)
            && !found.outliers.is_empty()
            && measurements.len() - found.outliers.len() >= config.min_measurements
        {
            for &k in found.outliers.iter().rev() {
                measurements.remove(k);
                dropped += 1;
            }
            continue;
        }
        let mut best: Option<(f64, usize)> = None;
        for k in 0..measurements.len() {
            let mut rest = measurements.clone();
            rest.remove(k);
            if let Ok(c) = calibrate(model, &rest, known, alpha, &config.calib)
                && best.is_none_or(|(cost, _)| c.cost < cost)
            {
                best = Some((c.cost, k));
            }
        }
        let Some((_, k)) = best else {
            return fit.map(|c| (c, dropped));
        };
        measurements.remove(k);
        dropped += 1;
    }
}

/// The best offsets the measurements so far support (trusted or not), for
/// planning only, and the largest 1-σ of a free offset (infinite when the
/// fit failed).
/// The calibration of the measurements so far, with 4 restarts: the
/// running estimate that plans the next pose and screens for outliers.
fn quick_fit(
    model: &KinematicModel,
    measurements: &[HandMeasurement],
    known: &[Option<f64>],
    alpha: &[f64],
    config: &CalibConfig,
) -> Result<Calibration, HomingError> {
    let quick = CalibConfig {
        restarts: 4,
        ..config.clone()
    };
    calibrate(model, measurements, known, alpha, &quick)
}

/// The offsets of a quick fit and its largest 1-σ (zero offsets and an
/// infinite 1-σ when it failed).
fn estimate_of(fit: &Result<Calibration, HomingError>, known: &[Option<f64>]) -> (Vec<f64>, f64) {
    match fit {
        Ok(c) => (c.offsets.clone(), c.std.iter().copied().fold(0.0, f64::max)),
        Err(_) => (
            known.iter().map(|k| k.unwrap_or(0.0)).collect(),
            f64::INFINITY,
        ),
    }
}

/// The next measurement pose (robot order encoder targets), or `None` if
/// no candidate keeps the hand in view.
#[allow(clippy::too_many_arguments)]
fn choose_pose<R: Actuators + DepthCamera>(
    robot: &Guarded<R>,
    model: &KinematicModel,
    index: &[usize],
    first: &[f64],
    measurements: &[HandMeasurement],
    estimate: &[f64],
    known: &[Option<f64>],
    vis: &Visibility,
    intrinsics: Intrinsics,
    spread: f64,
    config: &ArmHomingConfig,
    rng: &mut Xoshiro256PlusPlus,
) -> Result<Option<Vec<f64>>, HomingError> {
    let mut readings: Vec<Vec<f64>> = measurements.iter().map(|m| m.readings.clone()).collect();
    let mut best: Option<(f64, Vec<f64>)> = None;
    for _ in 0..config.candidates {
        let candidate: Vec<f64> = (0..model.len())
            .map(|m| {
                if known[m].is_some() {
                    first[m]
                } else {
                    let (lo, hi) = planning_range(robot, model, index[m], m, config);
                    let a = (first[m] - spread).max(lo);
                    let b = (first[m] + spread).min(hi);
                    if b > a {
                        rng.random_range(a..=b)
                    } else {
                        first[m]
                    }
                }
            })
            .collect();
        let q: Vec<f64> = candidate.iter().zip(estimate).map(|(e, o)| e + o).collect();
        // Clear of the table under the estimate; in view as predicted from
        // the last measured hand pose by the model's relative motion (which
        // the estimate's errors, large while the offsets are still barely
        // observed, hardly affect over ±20°).
        if !vis.assess(&q).1
            || !predicted_in_view(model, measurements, estimate, &q, intrinsics, config)?
        {
            continue;
        }
        readings.push(candidate.clone());
        let score = log_det_information(model, &readings, estimate, known, &config.calib)?;
        readings.pop();
        if best.as_ref().is_none_or(|(s, _)| score > *s) {
            best = Some((score, candidate));
        }
    }
    Ok(best.map(|(_, c)| {
        let mut q = vec![0.0; robot.joints().len()];
        for (m, &r) in index.iter().enumerate() {
            q[r] = c[m];
        }
        q
    }))
}

/// Whether the hand, moved from the last measurement to true readings `q`
/// by the model's relative motion `FK(q) · FK(θ_last + ô)⁻¹`, is 0.5–2 m
/// away, at least [`ArmHomingConfig::view_margin_px`] inside the image and
/// facing the camera within 45° of how it was modelled, or, where the hand
/// stands now falls short of those, no more than 15 px nearer the border
/// and 5° further turned than now (at least 20 px inside).
fn predicted_in_view(
    model: &KinematicModel,
    measurements: &[HandMeasurement],
    estimate: &[f64],
    q: &[f64],
    k: Intrinsics,
    config: &ArmHomingConfig,
) -> Result<bool, HomingError> {
    let Some(last) = measurements.last() else {
        return Ok(false);
    };
    let zero = model.camera_from_hand_zero;
    let facing_in_hand = zero.matrix3.transpose() * (-zero.translation).normalize_or_zero();
    // Border margin (px) and facing angle (rad) of a hand pose.
    let view = |pose: &DAffine3| -> Option<(f64, f64)> {
        let p = pose.translation;
        if !(0.5..=2.0).contains(&p.z) {
            return None;
        }
        let u = f64::from(k.fx) * p.x / p.z + f64::from(k.cx);
        let v = f64::from(k.fy) * p.y / p.z + f64::from(k.cy);
        let margin = u
            .min(f64::from(k.width) - u)
            .min(v)
            .min(f64::from(k.height) - v);
        let facing = (pose.matrix3 * facing_in_hand).angle_between(-p);
        Some((margin, facing))
    };
    let q_last: Vec<f64> = last
        .readings
        .iter()
        .zip(estimate)
        .map(|(e, o)| e + o)
        .collect();
    let moved = model.forward(q)? * model.forward(&q_last)?.inverse() * last.camera_from_hand;
    let Some((margin, facing)) = view(&moved) else {
        return Ok(false);
    };
    // The limits, relaxed to where the hand is now (it was measured there).
    let (margin_now, facing_now) = view(&last.camera_from_hand).unwrap_or((0.0, 0.0));
    let min_margin = config.view_margin_px.min(margin_now - 15.0).max(20.0);
    let max_facing = 45f64.to_radians().max(facing_now + 5f64.to_radians());
    Ok(margin >= min_margin && facing <= max_facing)
}

/// Moves to `target` (robot order) while tracking the hand; the hand pose
/// placed on the settled frame, or `None` if tracking was lost.
fn move_tracking<R: Actuators + DepthCamera>(
    robot: &mut Guarded<R>,
    target: &[f64],
    tracker: &mut HandTracker,
    hand: &HandReference,
    config: &ArmHomingConfig,
) -> Result<Option<DAffine3>, HomingError> {
    command_all(robot, target, config.speed_fraction)?;
    let mut settled_frame = None;
    for i in 0..config.settle_frames {
        let settled = robot.is_settled()?;
        // Every `track_stride`-th frame is tracked while moving; the others
        // are let go by (no rendering on a simulator, no ICP).
        let wanted = settled || i % config.track_stride.max(1) == 0;
        let Some(frame) = next_frame(robot, wanted)? else {
            continue;
        };
        tracker.track(&frame)?;
        if tracker.lost_in_row() > 10 {
            return Ok(None);
        }
        if settled {
            settled_frame = Some(frame);
            break;
        }
    }
    let Some(frame) = settled_frame else {
        return Err(KinidError::NotSettled {
            stage: "arm homing",
            frames: config.settle_frames,
        }
        .into());
    };
    let r = place(
        &frame,
        &hand.model,
        &hand.crop_in_model,
        tracker.camera_from_model(),
        &config.measure.icp,
        config.measure.min_matched_fraction,
    );
    Ok(r.map(|r| {
        tracker.reset(r.camera_from_model);
        r.camera_from_model.as_daffine3() * hand.model_from_hand
    }))
}
