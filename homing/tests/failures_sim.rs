//! Bad luck on the simulator gives typed errors, never offsets: the board
//! never seen, the hand never seen, a wrist measurement that disagrees with
//! the commanded motion. And no fault: the guard keeps every command in the
//! exploratory space throughout.

use std::path::Path;

use amb_homing::home::{ArmHomingConfig, home_arm};
use amb_homing::measure::{HandReference, MeasureConfig, hand_crop, measure_wrist_frame};
use amb_homing::neck::{NeckConfig, NeckReference, home_neck};
use amb_homing::{ExploratorySpace, Guarded, HomingError};
use amb_hw::{Actuators, JointInfo};
use amb_kinid::robot::settle;
use amb_kinid::{WaveConfig, find_hand};
use amb_sim::{Injection, Rig, Sim};
use amb_surfel::{OrientedBox, SurfelModel};
use glam::{Affine3A, DAffine3, Vec3};

mod common;

fn alpha(name: &str) -> f64 {
    common::alpha_deg(name).to_radians()
}

fn guarded(sim: Sim) -> Guarded<Sim> {
    let joints: Vec<JointInfo> = sim.joints().to_vec();
    let a: Vec<f64> = joints.iter().map(|j| alpha(&j.name)).collect();
    Guarded::new(sim, ExploratorySpace::new(&joints, &a).unwrap()).unwrap()
}

#[test]
fn a_board_never_seen_is_board_not_found_after_the_whole_raster() {
    // The default rig has no marker board.
    let sim = Sim::new(Rig::default_rig(), Path::new(".")).unwrap();
    let clock = sim.clone();
    let mut robot = guarded(sim);
    let reference = NeckReference {
        angles: [0.0, -20f64.to_radians()],
        centre_px: [320.0, 240.0],
    };
    match home_neck(&mut robot, &reference, &NeckConfig::default()) {
        Err(HomingError::BoardNotFound { poses }) => assert!(poses > 10, "{poses} poses"),
        other => panic!("expected BoardNotFound, got {other:?}"),
    }
    assert_eq!(robot.refused(), 0);
    assert!(clock.faults().is_empty(), "{:?}", clock.faults());
}

#[test]
fn a_hand_never_seen_is_hand_not_seen() {
    let model = common::bert();
    let sim = Sim::new(Rig::default_rig(), Path::new(".")).unwrap();
    let clock = sim.clone();
    let mut robot = guarded(sim);
    // One exploratory pose that turns the camera away from the arm (pan to
    // the far left), no fallback poses: the wave finds nothing.
    let mut pose = model.zero_readings();
    pose[model.joint_index("neck_pan").unwrap()] = 75f64.to_radians();
    let known: Vec<Option<f64>> = model
        .joints
        .iter()
        .map(|j| j.name.starts_with("neck").then_some(0.0))
        .collect();
    let a: Vec<f64> = model.joints.iter().map(|j| alpha(&j.name)).collect();
    let hand = HandReference {
        model: SurfelModel::new(),
        crop_in_model: OrientedBox::new(Affine3A::IDENTITY, Vec3::splat(0.1)).unwrap(),
        model_from_hand: DAffine3::IDENTITY,
    };
    let config = ArmHomingConfig {
        fallback_poses: 0,
        wave: WaveConfig {
            max_episodes: 1,
            ..WaveConfig::default()
        },
        ..ArmHomingConfig::default()
    };
    match home_arm(&mut robot, &model, &hand, &[pose], &known, &a, &config) {
        Err(HomingError::HandNotSeen { poses }) => assert_eq!(poses, 1),
        other => panic!("expected HandNotSeen, got {other:?}"),
    }
    assert_eq!(robot.refused(), 0);
    assert!(clock.faults().is_empty(), "{:?}", clock.faults());
}

#[test]
fn a_frozen_camera_makes_the_wrist_measurement_inconsistent() {
    let sim = Sim::new(Rig::default_rig(), Path::new(".")).unwrap();
    let mut clock = sim.clone();
    let mut robot = guarded(sim);
    let detection = find_hand(&mut robot, &WaveConfig::default()).unwrap();
    let frame = settle(&mut robot, 300, "test").unwrap();
    let crop = hand_crop(&frame, &detection).unwrap();
    let (pitch, yaw) = (
        robot.joint_index("r_wrist_pitch").unwrap(),
        robot.joint_index("r_wrist_yaw").unwrap(),
    );
    // The camera repeats its last image: the hand seems not to move.
    clock
        .inject(Injection::FrozenCamera { frames: 100_000 })
        .unwrap();
    match measure_wrist_frame(&mut robot, pitch, yaw, &crop, &MeasureConfig::default()) {
        Err(HomingError::InconsistentWrist { joint, reason }) => {
            assert_eq!(joint, "r_wrist_pitch");
            assert!(reason.contains("3 attempts"), "{reason}");
        }
        other => panic!("expected InconsistentWrist, got {other:?}"),
    }
    assert!(clock.faults().is_empty(), "{:?}", clock.faults());
}
