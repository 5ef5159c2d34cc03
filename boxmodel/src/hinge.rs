//! # Testing a potential hinge by feel (thesis 6.4.4.2–6.4.4.3)
//!
//! The robot holds the box down with one arm and plays a recorded hinge-test
//! motion with the other, which lifts the card beyond the *ideal hinge
//! line*. Over a real hinge the card bends easily; where there is none the
//! arm meets the card's stiffness. The thesis compares the magnitude of the
//! arm's effort, filtered by a moving average of 50 samples (the 100 Hz
//! signal is very noisy), with the profile recorded once over a known
//! hinge, and aborts the motion as soon as it exceeds that profile by
//! ζ_h = 4 N, to avoid damaging the box (Fig. 6.7).
//!
//! - [`EffortProfile`]: the hinge-present profile, filtered effort against
//!   the motion's phase (the thesis's pre-recorded baseline; amb indexes it
//!   by phase rather than by time, so a motion played at another speed
//!   still compares like with like).
//! - [`HapticMonitor`]: the moving average and the ζ_h test, one reading at
//!   a time.
//! - [`TestLine`], [`aligning_pose`], [`cup_target`]: where the box must
//!   lie for a potential hinge to sit on the ideal hinge line of the test
//!   motion, and where the holding arm must take it (6.4.4.2, Fig. 6.6).
//! - [`play_test_motion`]: plays the motion on any [`Actuators`] +
//!   [`EffortSensor`] arm, paced by a camera (the visual test of 6.4.4.4
//!   tracks the box on the same frames), reading every effort sample, and
//!   reverses the motion at once when the monitor says abort.
//!
//! ```
//! use amb_boxmodel::hinge::{EffortProfile, HapticConfig, HapticMonitor, HapticVerdict};
//! let config = HapticConfig::default();
//! // A known hinge: the effort grows slowly to 1 N over 80°.
//! let run: Vec<(f64, f64)> = (0..800).map(|i| (i as f64 * 0.1f64.to_radians(), i as f64 / 800.0)).collect();
//! let profile = EffortProfile::from_run(&run, &config)?;
//! // No hinge: the effort climbs 40 N per radian.
//! let mut monitor = HapticMonitor::new(profile, config.clone())?;
//! let verdict = (0..800)
//!     .map(|i| { let phase = i as f64 * 0.1f64.to_radians(); monitor.push(phase, 40.0 * phase) })
//!     .find(|v| matches!(v, HapticVerdict::Abort { .. }));
//! assert!(matches!(verdict, Some(HapticVerdict::Abort { phase, .. }) if phase < 0.3));
//! # Ok::<(), amb_boxmodel::BoxModelError>(())
//! ```

use std::collections::VecDeque;

use amb_hw::{Actuators, DepthCamera, EffortSensor, JointTarget, RgbdFrame};
use glam::{DAffine3, DQuat, DVec2, DVec3};

use crate::BoxModelError;

/// Parameters of the haptic test (6.4.4.3).
#[derive(Debug, Clone, PartialEq)]
pub struct HapticConfig {
    /// Window of the moving-average filter (samples). Thesis: 50 (at
    /// 100 Hz).
    pub window: usize,
    /// ζ_h: the filtered effort may exceed the hinge-present profile by
    /// this much before the motion is aborted (N). Thesis: 4 N.
    pub zeta_h_n: f64,
    /// Width of the phase bins of an [`EffortProfile`] (rad).
    pub profile_bin_rad: f64,
}

impl Default for HapticConfig {
    fn default() -> Self {
        Self {
            window: 50,
            zeta_h_n: 4.0,
            profile_bin_rad: 1f64.to_radians(),
        }
    }
}

impl HapticConfig {
    fn validate(&self) -> Result<(), BoxModelError> {
        let bad = |field: &'static str, value: f64, reason: &'static str| {
            Err(BoxModelError::InvalidHapticConfig {
                field,
                value,
                reason,
            })
        };
        if self.window == 0 {
            return bad("window", 0.0, "must be ≥ 1");
        }
        if !(self.zeta_h_n.is_finite() && self.zeta_h_n > 0.0) {
            return bad("zeta_h_n", self.zeta_h_n, "must be finite and > 0");
        }
        if !(self.profile_bin_rad.is_finite() && self.profile_bin_rad > 0.0) {
            return bad(
                "profile_bin_rad",
                self.profile_bin_rad,
                "must be finite and > 0",
            );
        }
        Ok(())
    }
}

/// The filtered effort of the test motion over a known hinge, against the
/// motion's phase (6.4.4.3, Fig. 6.7's baseline).
#[derive(Debug, Clone, PartialEq)]
pub struct EffortProfile {
    /// Phase (rad) and filtered effort (N) of each bin, phase ascending.
    points: Vec<(f64, f64)>,
}

impl EffortProfile {
    /// The profile of a recorded run: `samples` are (phase (rad), effort
    /// magnitude (N)) in the order they were taken; each effort is
    /// filtered by the moving average of `config.window` samples (as the
    /// monitor will filter the runs compared with it) and the filtered
    /// values are averaged in phase bins of `config.profile_bin_rad`.
    ///
    /// # Errors
    /// [`BoxModelError::InvalidHapticConfig`];
    /// [`BoxModelError::InvalidEffortRun`] for no samples or a non-finite
    /// one.
    pub fn from_run(samples: &[(f64, f64)], config: &HapticConfig) -> Result<Self, BoxModelError> {
        config.validate()?;
        if samples.is_empty() {
            return Err(BoxModelError::InvalidEffortRun {
                reason: "no samples".into(),
            });
        }
        if let Some(i) = samples
            .iter()
            .position(|(p, f)| !(p.is_finite() && f.is_finite()))
        {
            return Err(BoxModelError::InvalidEffortRun {
                reason: format!("sample {i} is not finite"),
            });
        }
        let mut filter = MovingAverage::new(config.window);
        let mut bins: std::collections::BTreeMap<i64, (f64, f64, usize)> = Default::default();
        for &(phase, force) in samples {
            let filtered = filter.push(force);
            let b = (phase / config.profile_bin_rad).floor() as i64;
            let e = bins.entry(b).or_insert((0.0, 0.0, 0));
            e.0 += phase;
            e.1 += filtered;
            e.2 += 1;
        }
        Ok(Self {
            points: bins
                .values()
                .map(|(p, f, n)| (p / *n as f64, f / *n as f64))
                .collect(),
        })
    }

    /// The profile's filtered effort at `phase` (N): linear between bins,
    /// the end values beyond them.
    pub fn at(&self, phase: f64) -> f64 {
        let p = &self.points;
        let i = p.partition_point(|(x, _)| *x < phase);
        if i == 0 {
            return p[0].1;
        }
        if i == p.len() {
            return p[p.len() - 1].1;
        }
        let ((x0, y0), (x1, y1)) = (p[i - 1], p[i]);
        y0 + (y1 - y0) * (phase - x0) / (x1 - x0).max(1e-12)
    }

    /// The (phase (rad), filtered effort (N)) bins.
    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }
}

/// A moving average of the last `window` values.
#[derive(Debug, Clone)]
struct MovingAverage {
    window: usize,
    values: VecDeque<f64>,
    sum: f64,
}

impl MovingAverage {
    fn new(window: usize) -> Self {
        Self {
            window,
            values: VecDeque::with_capacity(window),
            sum: 0.0,
        }
    }

    fn push(&mut self, v: f64) -> f64 {
        self.values.push_back(v);
        self.sum += v;
        if self.values.len() > self.window {
            self.sum -= self.values.pop_front().unwrap_or(0.0);
        }
        self.sum / self.values.len() as f64
    }

    fn full(&self) -> bool {
        self.values.len() >= self.window
    }
}

/// What the monitor says after a reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HapticVerdict {
    /// Keep going.
    Continue,
    /// Stop: the filtered effort exceeded the profile by more than ζ_h.
    Abort {
        /// The phase of the reading that tripped it (rad).
        phase: f64,
        /// The filtered effort (N).
        filtered_n: f64,
        /// The profile's effort there (N).
        profile_n: f64,
    },
}

/// The haptic test of 6.4.4.3, one effort reading at a time.
#[derive(Debug, Clone)]
pub struct HapticMonitor {
    profile: EffortProfile,
    config: HapticConfig,
    filter: MovingAverage,
    worst_excess: f64,
}

impl HapticMonitor {
    /// A monitor comparing with `profile`.
    ///
    /// # Errors
    /// [`BoxModelError::InvalidHapticConfig`].
    pub fn new(profile: EffortProfile, config: HapticConfig) -> Result<Self, BoxModelError> {
        config.validate()?;
        Ok(Self {
            filter: MovingAverage::new(config.window),
            profile,
            config,
            worst_excess: f64::NEG_INFINITY,
        })
    }

    /// Feeds one reading: the effort magnitude `force_n` (N) taken at the
    /// motion's phase `phase` (rad). Until the window has filled, the
    /// average of the readings so far is compared (a card forced from the
    /// start must not wait half a second). A non-finite reading aborts.
    pub fn push(&mut self, phase: f64, force_n: f64) -> HapticVerdict {
        if !(phase.is_finite() && force_n.is_finite()) {
            return HapticVerdict::Abort {
                phase,
                filtered_n: force_n,
                profile_n: f64::NAN,
            };
        }
        let filtered = self.filter.push(force_n);
        let profile = self.profile.at(phase);
        self.worst_excess = self.worst_excess.max(filtered - profile);
        if filtered > profile + self.config.zeta_h_n {
            HapticVerdict::Abort {
                phase,
                filtered_n: filtered,
                profile_n: profile,
            }
        } else {
            HapticVerdict::Continue
        }
    }

    /// Whether the moving average has a full window.
    pub fn warmed_up(&self) -> bool {
        self.filter.full()
    }

    /// The largest excess of the filtered effort over the profile so far
    /// (N; −∞ before the first reading).
    pub fn worst_excess_n(&self) -> f64 {
        self.worst_excess
    }
}

/// One effort reading of a test motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EffortSample {
    /// The sensor's timestamp (s).
    pub time_s: f64,
    /// The motion's phase then (rad; the last encoder reading).
    pub phase: f64,
    /// Effort magnitude |F| (N).
    pub force_n: f64,
}

/// What [`play_test_motion`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct TestMotion {
    /// Every effort reading, in order.
    pub samples: Vec<EffortSample>,
    /// The abort, if the monitor called one.
    pub abort: Option<HapticVerdict>,
    /// The largest phase the motion reached (rad).
    pub max_phase: f64,
    /// Camera frames taken (the motion's clock).
    pub frames: usize,
}

/// Plays the hinge-test motion: drives joint `joint` of `arm` from where
/// it is to `max_phase` (rad) at `speed_fraction` of its top speed and back
/// to where it started, grabbing a frame of `camera` at each step (the
/// motion's clock; `on_frame` sees each frame with the phase, e.g. to
/// track the box, 6.4.4.4) and reading every effort sample since the last
/// frame ([`EffortSensor::readings`]). With a `monitor`, every reading is
/// tested while the motion goes out, and on an abort the arm is at once
/// commanded back. Gives up after `max_frames` frames.
///
/// # Errors
/// [`BoxModelError::Device`] for a robot error (an unknown joint, a limit);
/// [`BoxModelError::TestMotionTimeout`] after `max_frames`; errors from
/// `on_frame`.
#[allow(clippy::too_many_arguments)]
pub fn play_test_motion<A, C>(
    arm: &mut A,
    camera: &mut C,
    joint: &str,
    max_phase: f64,
    speed_fraction: f64,
    mut monitor: Option<&mut HapticMonitor>,
    max_frames: usize,
    mut on_frame: impl FnMut(&RgbdFrame, f64) -> Result<(), BoxModelError>,
) -> Result<TestMotion, BoxModelError>
where
    A: Actuators + EffortSensor + ?Sized,
    C: DepthCamera + ?Sized,
{
    let index = arm.joint_index(joint)?;
    let start = arm.read_positions()?.positions[index];
    arm.readings()?; // what came before the motion is not its effort
    arm.command(&[JointTarget::new(joint, max_phase, speed_fraction)])?;
    let mut out = TestMotion {
        samples: Vec::new(),
        abort: None,
        max_phase: start,
        frames: 0,
    };
    let mut going_out = true;
    for _ in 0..max_frames {
        let frame = camera.grab()?;
        out.frames += 1;
        let phase = arm.read_positions()?.positions[index];
        out.max_phase = out.max_phase.max(phase);
        for w in arm.readings()? {
            let force_n = w.force.length();
            out.samples.push(EffortSample {
                time_s: w.timestamp,
                phase,
                force_n,
            });
            if going_out
                && out.abort.is_none()
                && let Some(m) = monitor.as_deref_mut()
                && let v @ HapticVerdict::Abort { .. } = m.push(phase, force_n)
            {
                out.abort = Some(v);
            }
        }
        on_frame(&frame, phase)?;
        if going_out && (out.abort.is_some() || arm.is_settled()?) {
            going_out = false;
            arm.command(&[JointTarget::new(joint, start, speed_fraction)])?;
        } else if !going_out && arm.is_settled()? {
            return Ok(out);
        }
    }
    Err(BoxModelError::TestMotionTimeout { frames: max_frames })
}

/// The ideal hinge line of the test motion (6.4.4.2: "a line segment that
/// coincides with the axis of rotation induced by the test motion"), on the
/// table, in the world frame (m): set once when the motion is recorded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestLine {
    /// Its centre on the table (x, y).
    pub centre: DVec2,
    /// Unit direction along it.
    pub direction: DVec2,
    /// Unit vector across it, towards the side the motion lifts.
    pub lift_side: DVec2,
}

/// The pose `world_from_box` (planar: the box frame's z stays the world's)
/// that puts the potential hinge from `a` to `b` (box frame, m) on `line`,
/// centred on it, with `hold` (box frame: where the holding arm grips)
/// away from the lifted side (6.4.4.2, Fig. 6.6's blue pose). The box
/// frame's origin stays at the height it has in `world_from_box`.
///
/// # Errors
/// [`BoxModelError::DegenerateHinge`] if `a` and `b` coincide or `hold`
/// lies on the hinge's line.
pub fn aligning_pose(
    world_from_box: &DAffine3,
    a: DVec2,
    b: DVec2,
    hold: DVec2,
    line: &TestLine,
) -> Result<DAffine3, BoxModelError> {
    let d = b - a;
    if !(d.length() > 1e-6) {
        return Err(BoxModelError::DegenerateHinge {
            reason: "its end points coincide".into(),
        });
    }
    let d = d.normalize();
    // Which side of the hinge the hold is on, in the box frame.
    let side = d.perp_dot(hold - a);
    if side.abs() < 1e-6 {
        return Err(BoxModelError::DegenerateHinge {
            reason: "the holding point lies on the hinge's line".into(),
        });
    }
    // Turn the hinge onto the line, choosing the direction that puts the
    // hold opposite the lifted side: the box's perpendicular towards the
    // hold, d.perp() * sign(side), must map to −lift_side.
    let hold_dir = d.perp() * side.signum();
    let yaw = (-line.lift_side).to_angle() - hold_dir.to_angle();
    let rotation = DQuat::from_rotation_z(yaw);
    let mid = 0.5 * (a + b);
    let mid_turned = rotation * mid.extend(0.0);
    let translation = line.centre.extend(world_from_box.translation.z)
        - DVec3::new(mid_turned.x, mid_turned.y, 0.0);
    Ok(DAffine3::from_rotation_translation(rotation, translation))
}

/// Where the holding arm's cup must go (`world_from_cup`) to carry the box
/// rigidly from `world_from_box` to `target` while it holds it at
/// `world_from_cup` now: `target · world_from_box⁻¹ · world_from_cup`.
pub fn cup_target(
    world_from_box: &DAffine3,
    target: &DAffine3,
    world_from_cup: &DAffine3,
) -> DAffine3 {
    *target * world_from_box.inverse() * *world_from_cup
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_aligning_pose_puts_the_hinge_on_the_line_and_the_hold_away_from_the_lift() {
        let line = TestLine {
            centre: DVec2::new(0.75, -0.05),
            direction: DVec2::X,
            lift_side: DVec2::new(0.0, -1.0),
        };
        let now = DAffine3::from_rotation_translation(
            DQuat::from_rotation_z(0.7),
            DVec3::new(0.4, 0.2, 0.001),
        );
        for (a, b, hold) in [
            (DVec2::new(0.06, -0.05), DVec2::new(0.06, 0.05), DVec2::ZERO),
            (DVec2::new(0.06, 0.05), DVec2::new(0.06, -0.05), DVec2::ZERO),
            (
                DVec2::new(-0.1, 0.02),
                DVec2::new(0.1, 0.05),
                DVec2::new(0.0, 0.2),
            ),
        ] {
            let t = aligning_pose(&now, a, b, hold, &line).unwrap();
            let (wa, wb, wh) = (
                t.transform_point3(a.extend(0.0)),
                t.transform_point3(b.extend(0.0)),
                t.transform_point3(hold.extend(0.0)),
            );
            // On the line, centred, at the box's height.
            assert!((wa.y + 0.05).abs() < 1e-12 && (wb.y + 0.05).abs() < 1e-12);
            assert!((0.5 * (wa.x + wb.x) - 0.75).abs() < 1e-12);
            assert!((wa.z - 0.001).abs() < 1e-12);
            // The hold on the side away from the lift (y > −0.05).
            assert!(wh.y > -0.05, "{wh}");
            // The cup carries the box there rigidly.
            let cup = DAffine3::from_translation(now.transform_point3(hold.extend(0.0)));
            let moved = cup_target(&now, &t, &cup);
            assert!((moved.translation - wh).length() < 1e-12);
        }
        assert!(aligning_pose(&now, DVec2::ZERO, DVec2::ZERO, DVec2::X, &line).is_err());
        assert!(aligning_pose(&now, DVec2::ZERO, DVec2::X, DVec2::new(0.5, 0.0), &line).is_err());
    }
}
