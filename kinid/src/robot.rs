//! Commanding the robot safely through the `amb-hw` traits: every target is
//! checked against the joint's allowed range before it is sent.

use amb_hw::{Actuators, DepthCamera, JointInfo, JointTarget, RgbdFrame};

use crate::KinidError;

/// A target for `joint` at `position` (rad or m) and `speed` (rad/s or
/// m/s, capped at the joint's maximum), or [`KinidError::LimitViolation`]
/// if `position` is outside `[lower, upper]` or not finite. Nothing is
/// clamped silently: the caller decides what to do with a refused target.
pub fn checked_target(
    joint: &JointInfo,
    position: f64,
    speed: f64,
) -> Result<JointTarget, KinidError> {
    if !(position.is_finite() && joint.limits.contains(position)) {
        return Err(KinidError::LimitViolation {
            joint: joint.name.clone(),
            position,
            lower: joint.limits.lower,
            upper: joint.limits.upper,
        });
    }
    let speed = if speed.is_finite() && speed > 0.0 {
        speed.min(joint.limits.max_speed)
    } else {
        joint.limits.max_speed
    };
    Ok(JointTarget::new(&joint.name, position, speed))
}

/// `[lower + margin, upper − margin]` of `joint`, or
/// [`KinidError::InvalidInput`] naming the joint if its range is narrower
/// than twice the margin (`f64::clamp` would panic on it).
pub fn inner_range(joint: &JointInfo, margin: f64) -> Result<(f64, f64), KinidError> {
    let (lo, hi) = (joint.limits.lower + margin, joint.limits.upper - margin);
    if lo <= hi {
        Ok((lo, hi))
    } else {
        Err(KinidError::InvalidInput {
            stage: "joint range",
            reason: format!(
                "joint {:?}: range [{}, {}] is narrower than twice the margin {margin}",
                joint.name, joint.limits.lower, joint.limits.upper
            ),
        })
    }
}

/// Commands every joint to `positions` (the robot's joint order), each at
/// `speed_fraction` of its maximum speed, after checking all of them.
///
/// # Errors
/// [`KinidError::InvalidInput`] for a length mismatch,
/// [`KinidError::LimitViolation`] for a target outside its range (nothing
/// is sent then), or the device's error.
pub fn command_all<R: Actuators + ?Sized>(
    robot: &mut R,
    positions: &[f64],
    speed_fraction: f64,
) -> Result<(), KinidError> {
    let joints = robot.joints();
    if positions.len() != joints.len() {
        return Err(KinidError::InvalidInput {
            stage: "command",
            reason: format!("{} positions for {} joints", positions.len(), joints.len()),
        });
    }
    let targets = joints
        .iter()
        .zip(positions)
        .map(|(j, &p)| checked_target(j, p, speed_fraction * j.limits.max_speed))
        .collect::<Result<Vec<_>, _>>()?;
    robot.command(&targets)?;
    Ok(())
}

/// Grabs frames until the robot reports settled (then one more, so that the
/// returned frame shows the settled robot), at most `max_frames`.
///
/// # Errors
/// [`KinidError::NotSettled`] naming `stage` if it does not settle in time,
/// or the device's error. Dropped frames (timeouts) are skipped.
pub fn settle<R: Actuators + DepthCamera + ?Sized>(
    robot: &mut R,
    max_frames: usize,
    stage: &'static str,
) -> Result<RgbdFrame, KinidError> {
    for _ in 0..max_frames {
        let settled = robot.is_settled()?;
        if let Some(frame) = next_frame(robot, settled)?
            && settled
        {
            return Ok(frame);
        }
    }
    Err(KinidError::NotSettled {
        stage,
        frames: max_frames,
    })
}

/// The next frame, or `None` for a dropped one (a timeout).
///
/// # Errors
/// Device errors other than a timeout.
pub fn grab<R: DepthCamera + ?Sized>(robot: &mut R) -> Result<Option<RgbdFrame>, KinidError> {
    match robot.grab() {
        Ok(f) => Ok(Some(f)),
        Err(amb_hw::HwError::Timeout { .. }) => Ok(None),
        Err(e) => Err(e.into()),
    }
}

/// The next frame if it is `wanted`; otherwise the frame is let go by
/// ([`DepthCamera::skip`], which costs a simulator no rendering) and the
/// answer is `None`, as it is for a dropped frame.
///
/// # Errors
/// Device errors other than a timeout.
pub fn next_frame<R: DepthCamera + ?Sized>(
    robot: &mut R,
    wanted: bool,
) -> Result<Option<RgbdFrame>, KinidError> {
    if wanted {
        return grab(robot);
    }
    match robot.skip() {
        Ok(()) | Err(amb_hw::HwError::Timeout { .. }) => Ok(None),
        Err(e) => Err(e.into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use amb_hw::{JointKind, JointLimits};

    fn joint(lower: f64, upper: f64) -> JointInfo {
        JointInfo {
            name: "j".into(),
            kind: JointKind::Revolute,
            limits: JointLimits {
                lower,
                upper,
                max_speed: 1.0,
            },
        }
    }

    #[test]
    fn targets_outside_the_range_are_refused_and_nothing_is_clamped() {
        let j = joint(-1.0, 1.0);
        assert!(checked_target(&j, 1.0, 0.5).is_ok());
        assert!(matches!(
            checked_target(&j, 1.0 + 1e-9, 0.5),
            Err(KinidError::LimitViolation { .. })
        ));
        assert!(matches!(
            checked_target(&j, f64::NAN, 0.5),
            Err(KinidError::LimitViolation { .. })
        ));
        // Speeds are capped at the joint's maximum; a bad speed means the maximum.
        assert_eq!(checked_target(&j, 0.0, 5.0).unwrap().speed, 1.0);
        assert_eq!(checked_target(&j, 0.0, f64::NAN).unwrap().speed, 1.0);
    }

    /// A camera that counts grabs and skips and fails as told.
    struct Counting {
        grabs: usize,
        skips: usize,
        fail: Option<amb_hw::HwError>,
    }

    impl DepthCamera for Counting {
        fn intrinsics(&self) -> amb_hw::Intrinsics {
            amb_hw::Intrinsics::kinect_v1()
        }
        fn grab(&mut self) -> Result<RgbdFrame, amb_hw::HwError> {
            self.grabs += 1;
            if let Some(e) = self.fail.take() {
                return Err(e);
            }
            Ok(RgbdFrame {
                depth: amb_hw::DepthImage::new(4, 3),
                colour: amb_hw::image::RgbImage::new(4, 3),
                intrinsics: self.intrinsics(),
                timestamp: 0.0,
                sequence: self.grabs as u64,
            })
        }
        fn skip(&mut self) -> Result<(), amb_hw::HwError> {
            self.skips += 1;
            self.fail.take().map_or(Ok(()), Err)
        }
    }

    #[test]
    fn frames_not_wanted_are_skipped_and_timeouts_are_no_frame() {
        let mut cam = Counting {
            grabs: 0,
            skips: 0,
            fail: None,
        };
        assert!(next_frame(&mut cam, true).unwrap().is_some());
        assert!(next_frame(&mut cam, false).unwrap().is_none());
        assert_eq!((cam.grabs, cam.skips), (1, 1));
        for wanted in [true, false] {
            cam.fail = Some(amb_hw::HwError::Timeout {
                device: "cam".into(),
                after_s: 0.03,
            });
            assert!(next_frame(&mut cam, wanted).unwrap().is_none());
            cam.fail = Some(amb_hw::HwError::Disconnected {
                device: "cam".into(),
            });
            assert!(matches!(
                next_frame(&mut cam, wanted),
                Err(KinidError::Hw(amb_hw::HwError::Disconnected { .. }))
            ));
        }
    }

    #[test]
    fn a_range_narrower_than_twice_the_margin_is_an_error_not_a_panic() {
        assert_eq!(inner_range(&joint(-1.0, 1.0), 0.25).unwrap(), (-0.75, 0.75));
        let err = inner_range(&joint(0.0, 0.01), 0.035).unwrap_err();
        assert!(err.to_string().contains("narrower"), "{err}");
    }
}
