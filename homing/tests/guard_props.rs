//! Property tests of the exploratory joint space (5.1.1): whatever the
//! power-on offsets within ±α and whatever a planner asks for, no command
//! the guard lets through can take a joint outside its true range.

use amb_homing::{ExploratorySpace, Guarded, Homed};
use amb_hw::{Actuators, HwError, JointInfo, JointKind, JointLimits, JointState, JointTarget};
use proptest::prelude::*;

/// A robot that records what it is sent and where its joints truly are
/// (encoder + offset).
struct Recorder {
    joints: Vec<JointInfo>,
    offsets: Vec<f64>,
    sent: Vec<JointTarget>,
}

impl Actuators for Recorder {
    fn joints(&self) -> &[JointInfo] {
        &self.joints
    }
    fn command(&mut self, targets: &[JointTarget]) -> Result<(), HwError> {
        self.sent.extend_from_slice(targets);
        Ok(())
    }
    fn read_positions(&mut self) -> Result<JointState, HwError> {
        Ok(JointState {
            positions: vec![0.0; self.joints.len()],
            timestamp: 0.0,
        })
    }
    fn is_settled(&mut self) -> Result<bool, HwError> {
        Ok(true)
    }
}

fn joints_strategy() -> impl Strategy<Value = Vec<(f64, f64, f64)>> {
    // (lower ≤ 0, upper ≥ 0, α ≥ 0) per joint, radians.
    prop::collection::vec((-3.0f64..0.0, 0.0f64..3.0, 0.0f64..0.6), 1..8)
}

proptest! {
    #[test]
    fn accepted_commands_stay_in_the_true_range_for_every_offset(
        spec in joints_strategy(),
        offset_fractions in prop::collection::vec(-1.0f64..=1.0, 8),
        steps in prop::collection::vec(prop::collection::vec(-4.0f64..4.0, 8), 1..20),
    ) {
        let joints: Vec<JointInfo> = spec
            .iter()
            .enumerate()
            .map(|(i, &(lo, hi, _))| JointInfo {
                name: format!("j{i}"),
                kind: JointKind::Revolute,
                limits: JointLimits { lower: lo, upper: hi, max_speed: 1.0 },
            })
            .collect();
        let alpha: Vec<f64> = spec.iter().map(|s| s.2).collect();
        // The robot is truly powered on within ±α of zero, inside its range.
        let offsets: Vec<f64> = spec
            .iter()
            .zip(&offset_fractions)
            .map(|(&(lo, hi, a), f)| (f * a).clamp(lo, hi))
            .collect();
        let space = ExploratorySpace::new(&joints, &alpha).unwrap();
        let recorder = Recorder { joints: joints.clone(), offsets: offsets.clone(), sent: vec![] };
        let mut robot = Guarded::new(recorder, space.clone()).unwrap();
        // The guard reports the exploratory ranges, each containing 0.
        for (i, j) in robot.joints().iter().enumerate() {
            prop_assert!(j.limits.lower <= 0.0 && j.limits.upper >= 0.0);
            prop_assert_eq!((j.limits.lower, j.limits.upper), space.range(i));
        }
        let mut accepted = 0;
        for step in &steps {
            let targets: Vec<JointTarget> = joints
                .iter()
                .zip(step)
                .map(|(j, &x)| JointTarget::new(&j.name, x, 0.5))
                .collect();
            let inside = targets.iter().zip(robot.joints()).all(|(t, j)| j.limits.contains(t.position));
            let result = robot.command(&targets);
            prop_assert_eq!(result.is_ok(), inside, "{:?}", result);
            if inside {
                accepted += 1;
            }
        }
        let recorder = robot.into_inner();
        prop_assert_eq!(recorder.sent.len(), accepted * joints.len());
        // Every command that reached the robot keeps the true angle
        // (encoder + offset) inside the joint's true range.
        for t in &recorder.sent {
            let i: usize = t.joint[1..].parse().unwrap();
            let truth = t.position + recorder.offsets[i];
            let l = joints[i].limits;
            prop_assert!(truth >= l.lower - 1e-12 && truth <= l.upper + 1e-12,
                "{} at {truth} outside [{}, {}]", t.joint, l.lower, l.upper);
        }
    }
}

#[test]
fn a_homed_robot_commands_true_angles_within_the_full_range() {
    let joints = vec![JointInfo {
        name: "j0".into(),
        kind: JointKind::Revolute,
        limits: JointLimits {
            lower: -1.0,
            upper: 1.0,
            max_speed: 1.0,
        },
    }];
    let recorder = Recorder {
        joints,
        offsets: vec![0.2],
        sent: vec![],
    };
    let mut homed = Homed::new(recorder, vec![0.2]).unwrap();
    homed.command(&[JointTarget::new("j0", 0.9, 0.5)]).unwrap();
    assert!(matches!(
        homed.command(&[JointTarget::new("j0", 1.1, 0.5)]),
        Err(HwError::LimitViolation { .. })
    ));
    // Sent as encoder = true − offset.
    let recorder = homed.into_inner();
    assert_eq!(recorder.sent.len(), 1);
    assert!((recorder.sent[0].position - 0.7).abs() < 1e-12);
    assert!(Homed::new(recorder, vec![f64::NAN]).is_err());
}

#[test]
fn the_space_refuses_bad_input() {
    let j = JointInfo {
        name: "j".into(),
        kind: JointKind::Revolute,
        limits: JointLimits {
            lower: 0.2,
            upper: 1.0,
            max_speed: 1.0,
        },
    };
    // A range that does not contain its zero.
    assert!(ExploratorySpace::new(std::slice::from_ref(&j), &[0.1]).is_err());
    let ok = JointInfo {
        limits: JointLimits {
            lower: -1.0,
            ..j.limits
        },
        ..j
    };
    assert!(ExploratorySpace::new(std::slice::from_ref(&ok), &[-0.1]).is_err());
    assert!(ExploratorySpace::new(std::slice::from_ref(&ok), &[0.1, 0.2]).is_err());
    // α larger than the range: the joint may only stay at 0.
    let s = ExploratorySpace::new(&[ok], &[2.0]).unwrap();
    assert_eq!(s.range(0), (0.0, 0.0));
}
