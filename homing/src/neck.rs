//! # Homing the neck on a marker board (thesis 5.1.2)
//!
//! A board of AprilTags is fixed to the robot's base. Once, with the robot
//! homed (e.g. right after `bootstrap`), [`record_reference`] notes where
//! the board's centre appears, `(x_b, y_b)`, at known neck angles. At
//! power-on, [`home_neck`] searches the neck's exploratory space left to
//! right and top to bottom until the board is seen, then servoes the neck
//! until the centre is back at `(x_b, y_b)`: the neck then stands at the
//! recorded angles, and its offsets follow. The servo uses an image
//! Jacobian measured by two small test motions and refined by Broyden's
//! update; the last sub-pixel residual is converted to angle through it
//! rather than chased.

use amb_hw::{Actuators, DepthCamera};
use amb_kinid::robot::{command_all, settle};
use glam::DVec2;
use nalgebra::{Matrix2, Vector2};

use crate::board::{BoardConfig, BoardDetector, BoardLayout};
use crate::explore::clamped_readings;
use crate::{Guarded, HomingError};

/// Parameters of neck homing.
#[derive(Clone, Debug)]
pub struct NeckConfig {
    /// The pan and tilt joints, by name.
    pub joints: [String; 2],
    /// The board's layout.
    pub layout: BoardLayout,
    /// Its detector.
    pub board: BoardConfig,
    /// Step of the raster search, pan and tilt (rad).
    pub raster_step_rad: [f64; 2],
    /// Test motion of each joint for the image Jacobian (rad).
    pub probe_rad: f64,
    /// The servo stops within this distance of `(x_b, y_b)` (px).
    pub tolerance_px: f64,
    /// Servo steps at most; a centre still more than ten times
    /// [`tolerance_px`](Self::tolerance_px) (at least 10 px) from
    /// `(x_b, y_b)` after them is [`HomingError::NeckServoFailed`], a
    /// smaller residual is converted to angle through the Jacobian.
    pub max_steps: usize,
    /// Frames whose board centres are averaged per measurement.
    pub frames: usize,
    /// Fraction of the joints' maximum speed.
    pub speed_fraction: f64,
    /// Frames a move may take to settle.
    pub settle_frames: usize,
    /// Margin kept inside the exploratory ranges when planning (rad).
    pub planning_margin_rad: f64,
}

impl Default for NeckConfig {
    fn default() -> Self {
        Self {
            joints: ["neck_pan".into(), "neck_tilt".into()],
            layout: BoardLayout::bert(),
            board: BoardConfig::default(),
            raster_step_rad: [20f64.to_radians(), 15f64.to_radians()],
            probe_rad: 3f64.to_radians(),
            tolerance_px: 0.5,
            max_steps: 8,
            frames: 3,
            speed_fraction: 1.0,
            settle_frames: 600,
            planning_margin_rad: 0.5f64.to_radians(),
        }
    }
}

/// Where the board centre appears at known neck angles (5.1.2's
/// `(x_b, y_b)` for `θ_pan`, `θ_tilt`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NeckReference {
    /// True pan and tilt angles of the recording (rad).
    pub angles: [f64; 2],
    /// The board centre's image position there (px).
    pub centre_px: [f64; 2],
}

/// What [`home_neck`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct NeckHoming {
    /// Offsets of pan and tilt (rad): true = encoder + offset.
    pub offsets: [f64; 2],
    /// Raster poses visited until the board was seen.
    pub search_poses: usize,
    /// Servo steps.
    pub steps: usize,
    /// Distance of the board centre from `(x_b, y_b)` at the end (px),
    /// before the residual correction.
    pub final_error_px: f64,
    /// Tags seen in the last measurement.
    pub tags: usize,
}

/// The board centre averaged over `frames` settled frames, and the tag
/// count of the last; `None` if the board is not seen in all of them.
fn measure<R: Actuators + DepthCamera + ?Sized>(
    robot: &mut R,
    detector: &mut BoardDetector,
    config: &NeckConfig,
) -> Result<Option<(DVec2, usize)>, HomingError> {
    let mut sum = DVec2::ZERO;
    let mut tags = 0;
    settle(robot, config.settle_frames, "neck homing")?;
    for _ in 0..config.frames.max(1) {
        let frame = settle(robot, config.settle_frames, "neck homing")?;
        let Some(d) = detector.detect(&frame.colour)? else {
            return Ok(None);
        };
        sum += d.centre_px;
        tags = d.tags.len();
    }
    Ok(Some((sum / config.frames.max(1) as f64, tags)))
}

fn joint_indices<R: Actuators + ?Sized>(
    robot: &R,
    config: &NeckConfig,
) -> Result<[usize; 2], HomingError> {
    let find = |name: &str| {
        robot
            .joint_index(name)
            .map_err(|_| HomingError::InvalidInput {
                stage: "neck homing",
                reason: format!("the robot has no joint {name:?}"),
            })
    };
    Ok([find(&config.joints[0])?, find(&config.joints[1])?])
}

/// Records the reference on a homed robot: the neck is commanded to
/// `angles` (true = encoder there) and the board centre measured.
///
/// # Errors
/// [`HomingError::BoardNotFound`] if the board is not seen there; device
/// errors.
pub fn record_reference<R: Actuators + DepthCamera + ?Sized>(
    robot: &mut R,
    angles: [f64; 2],
    config: &NeckConfig,
) -> Result<NeckReference, HomingError> {
    let [p, t] = joint_indices(robot, config)?;
    let mut target = clamped_readings(robot)?;
    target[p] = angles[0];
    target[t] = angles[1];
    command_all(robot, &target, config.speed_fraction)?;
    let mut detector = BoardDetector::new(&config.layout, &config.board)?;
    let (centre, _) =
        measure(robot, &mut detector, config)?.ok_or(HomingError::BoardNotFound { poses: 1 })?;
    Ok(NeckReference {
        angles,
        centre_px: [centre.x, centre.y],
    })
}

/// Homes the neck (see the module docs). The other joints stay where they
/// are.
///
/// # Errors
/// [`HomingError::BoardNotFound`] if the raster search never sees the
/// board; [`HomingError::NeckServoFailed`] if the test motions or the servo
/// lose it, the image Jacobian is singular, or the servo does not converge;
/// device errors.
pub fn home_neck<R: Actuators + DepthCamera>(
    robot: &mut Guarded<R>,
    reference: &NeckReference,
    config: &NeckConfig,
) -> Result<NeckHoming, HomingError> {
    let [p, t] = joint_indices(robot, config)?;
    let mut detector = BoardDetector::new(&config.layout, &config.board)?;
    let range = |robot: &Guarded<R>, i: usize| {
        let (lo, hi) = robot.space().range(i);
        let m = config.planning_margin_rad.min(0.5 * (hi - lo));
        (lo + m, hi - m)
    };
    let (pr, tr) = (range(robot, p), range(robot, t));
    let mut base = clamped_readings(robot)?;

    // Raster search: where the neck stands first, then top to bottom, left
    // to right (pan rows at each tilt).
    let steps_of = |(lo, hi): (f64, f64), step: f64| {
        let n = ((hi - lo) / step).ceil().max(0.0) as usize;
        (0..=n).map(move |i| lo + (hi - lo) * i as f64 / n.max(1) as f64)
    };
    let mut grid = vec![(base[p], base[t])];
    for tilt in steps_of(tr, config.raster_step_rad[1])
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
    {
        for pan in steps_of(pr, config.raster_step_rad[0]) {
            grid.push((pan, tilt));
        }
    }
    let mut found = None;
    let mut search_poses = 0;
    for (pan, tilt) in grid {
        search_poses += 1;
        base[p] = pan;
        base[t] = tilt;
        command_all(robot, &base, config.speed_fraction)?;
        if let Some(m) = measure(robot, &mut detector, config)? {
            found = Some(m);
            break;
        }
    }
    let Some((mut centre, mut tags)) = found else {
        return Err(HomingError::BoardNotFound {
            poses: search_poses,
        });
    };
    let target = DVec2::new(reference.centre_px[0], reference.centre_px[1]);

    // Image Jacobian by two test motions (towards the middle of the range).
    let mut jac = Matrix2::zeros();
    // A test motion that takes the board out of view is tried the other
    // way (the board may have been found at the image border).
    let start = robot.read_positions()?.positions;
    for (col, (i, (lo, hi))) in [(p, pr), (t, tr)].into_iter().enumerate() {
        let here = base[i];
        let first = if here + config.probe_rad <= hi {
            1.0
        } else {
            -1.0
        };
        let mut column = None;
        for sign in [first, -first] {
            let mut q = base.clone();
            q[i] = (here + sign * config.probe_rad).clamp(lo, hi);
            if q[i] == here {
                continue;
            }
            command_all(robot, &q, config.speed_fraction)?;
            // Measured on the settled frames; the reading after them.
            let seen = measure(robot, &mut detector, config)?;
            let moved = robot.read_positions()?.positions[i] - start[i];
            if let Some((c, _)) = seen {
                column = Some((c - centre) / moved);
                break;
            }
        }
        let Some(d) = column else {
            return Err(HomingError::NeckServoFailed {
                reason: format!("the board left the view on both test motions of joint {i}"),
            });
        };
        jac[(0, col)] = d.x;
        jac[(1, col)] = d.y;
    }
    command_all(robot, &base, config.speed_fraction)?;
    centre = measure(robot, &mut detector, config)?.map(|m| m.0).ok_or(
        HomingError::NeckServoFailed {
            reason: "the board was not seen again after the test motions".into(),
        },
    )?;

    // Servo to (x_b, y_b) with Broyden updates of the Jacobian.
    let mut steps = 0;
    let mut readings = robot.read_positions()?.positions;
    loop {
        let err = target - centre;
        if err.length() <= config.tolerance_px || steps >= config.max_steps {
            break;
        }
        let inv = jac.try_inverse().ok_or(HomingError::NeckServoFailed {
            reason: format!("singular image Jacobian {jac:?}"),
        })?;
        let dq = inv * Vector2::new(err.x, err.y);
        let mut q = base.clone();
        q[p] = (readings[p] + dq[0]).clamp(pr.0, pr.1);
        q[t] = (readings[t] + dq[1]).clamp(tr.0, tr.1);
        command_all(robot, &q, config.speed_fraction)?;
        base = q;
        steps += 1;
        let Some((c, n)) = measure(robot, &mut detector, config)? else {
            return Err(HomingError::NeckServoFailed {
                reason: format!("the board left the view at servo step {steps}"),
            });
        };
        let now = robot.read_positions()?.positions;
        let dx = Vector2::new(now[p] - readings[p], now[t] - readings[t]);
        let dy = Vector2::new(c.x - centre.x, c.y - centre.y);
        if dx.norm_squared() > 1e-12 {
            jac += (dy - jac * dx) * dx.transpose() / dx.norm_squared();
        }
        readings = now;
        centre = c;
        tags = n;
    }
    let err = target - centre;
    if err.length() > 10.0 * config.tolerance_px.max(1.0) {
        return Err(HomingError::NeckServoFailed {
            reason: format!(
                "the board centre is still {:.1} px from its reference after {steps} steps",
                err.length()
            ),
        });
    }
    // The residual, converted to angle through the Jacobian.
    let rest = jac
        .try_inverse()
        .map(|inv| inv * Vector2::new(err.x, err.y))
        .unwrap_or_else(Vector2::zeros);
    let at = [readings[p] + rest[0], readings[t] + rest[1]];
    Ok(NeckHoming {
        offsets: [reference.angles[0] - at[0], reference.angles[1] - at[1]],
        search_poses,
        steps,
        final_error_px: err.length(),
        tags,
    })
}
