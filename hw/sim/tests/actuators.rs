//! Actuators: bounded speed, incremental encoders, faults that stop motion,
//! commands that are rejected whole.

mod common;

use amb_hw::{Actuators, DepthCamera, HwError, JointTarget};
use amb_sim::{FaultKind, Rig, Sim};
use std::path::Path;

fn deg(x: f64) -> f64 {
    x.to_radians()
}

#[test]
fn encoders_read_true_angle_minus_power_on_offset() {
    let mut rig = Rig::default_rig();
    rig.noise = amb_sim::Noise::off();
    let offsets_deg = [4.0, -3.0, 6.0, -5.0, 2.0, 7.0, -8.0, 3.0, -2.0];
    for (j, o) in rig.joints.iter_mut().zip(offsets_deg) {
        j.power_on_deg = o;
    }
    let mut sim = Sim::new(rig, Path::new(".")).unwrap();
    let gt = sim.ground_truth();
    // At power-on every encoder reads zero, wherever the joint truly is.
    assert!(
        sim.read_positions()
            .unwrap()
            .positions
            .iter()
            .all(|&p| p == 0.0)
    );
    for (t, o) in gt.joint_positions().iter().zip(offsets_deg) {
        assert!((t - deg(o)).abs() < 1e-12);
    }
    sim.command(&[JointTarget::new("r_elbow", deg(5.0), deg(10.0))])
        .unwrap();
    common::settle(&mut sim, 1000);
    let enc = sim.read_positions().unwrap().positions;
    let truth = gt.joint_positions();
    for ((e, t), o) in enc.iter().zip(&truth).zip(gt.encoder_offsets()) {
        assert!(
            (e - (t - o)).abs() < 1e-12,
            "encoder {e} vs true {t} - offset {o}"
        );
    }
    assert!((enc[5] - deg(5.0)).abs() < 1e-12);
    assert!((truth[5] - deg(12.0)).abs() < 1e-12);
}

#[test]
fn joints_move_at_bounded_speed_in_lock_step_with_frames() {
    let mut sim = common::quiet_default();
    let speed = deg(10.0);
    sim.command(&[JointTarget::new("r_shoulder_yaw", deg(3.0), 100.0)])
        .unwrap();
    let before = sim.ground_truth().joint_positions()[4];
    sim.grab().unwrap();
    let after = sim.ground_truth().joint_positions()[4];
    // The rig's 10°/s limit holds even though 100 rad/s was asked for.
    assert!(
        ((after - before) - speed / 30.0).abs() < 1e-12,
        "moved {}",
        after - before
    );
    assert!(!sim.is_settled().unwrap());
    let frames = common::settle(&mut sim, 1000);
    assert_eq!(frames, 8, "3° at 10°/s and 30 Hz takes 9 frames in all");
    assert!((sim.time() - 9.0 / 30.0).abs() < 1e-9);
}

#[test]
fn joint_limit_is_a_fault_and_the_motion_stops_there() {
    let mut sim = common::quiet_default();
    // r_wrist_yaw's true upper limit is 60°.
    sim.command(&[JointTarget::new("r_wrist_yaw", deg(75.0), deg(20.0))])
        .unwrap();
    common::settle(&mut sim, 10_000);
    let faults = sim.faults();
    assert_eq!(faults.len(), 1, "{faults:?}");
    match &faults[0].kind {
        FaultKind::JointLimit { joint, limit, .. } => {
            assert_eq!(joint, "r_wrist_yaw");
            assert!((limit - deg(60.0)).abs() < 1e-5); // URDF gives 5 decimals
        }
        other => panic!("expected a limit fault, got {other:?}"),
    }
    let q = sim.ground_truth().joint_positions()[8];
    assert!(
        (q - deg(60.0)).abs() < 1e-5,
        "stopped at {}°",
        q.to_degrees()
    );
    // Nothing moves any more until the next command.
    sim.step();
    assert_eq!(sim.ground_truth().joint_positions()[8], q);
    assert!(sim.is_settled().unwrap());
}

#[test]
fn collision_is_a_fault_and_the_motion_stops_before_contact() {
    let mut sim = common::quiet_default();
    // Lowering the upper arm swings the forearm and hand down onto the table.
    sim.command(&[JointTarget::new("r_shoulder_pitch", deg(-80.0), deg(20.0))])
        .unwrap();
    common::settle(&mut sim, 10_000);
    let faults = sim.faults();
    assert_eq!(faults.len(), 1, "{faults:?}");
    let FaultKind::Collision { a, b } = &faults[0].kind else {
        panic!("expected a collision, got {faults:?}");
    };
    assert!(
        [a.as_str(), b.as_str()].contains(&"table"),
        "collision between {a} and {b}"
    );
    let q = sim.ground_truth().joint_positions()[2];
    assert!(
        q < deg(-5.0) && q > deg(-80.0),
        "stopped at {}°",
        q.to_degrees()
    );
    sim.step();
    assert_eq!(sim.ground_truth().joint_positions()[2], q);
    // Moving back out is allowed and records nothing new.
    sim.command(&[JointTarget::new("r_shoulder_pitch", 0.0, deg(20.0))])
        .unwrap();
    common::settle(&mut sim, 10_000);
    assert_eq!(sim.faults().len(), 1);
    assert!(sim.ground_truth().joint_positions()[2].abs() < 1e-12);
}

#[test]
fn bad_commands_are_rejected_whole_and_nothing_moves() {
    let mut sim = common::quiet_default();
    let before = sim.ground_truth().joint_positions();
    let nan = sim.command(&[
        JointTarget::new("r_elbow", deg(10.0), 0.2),
        JointTarget::new("r_wrist_roll", f64::NAN, 0.2),
    ]);
    assert!(
        matches!(&nan, Err(HwError::InvalidCommand { joint, .. }) if joint == "r_wrist_roll"),
        "{nan:?}"
    );
    let unknown = sim.command(&[
        JointTarget::new("r_elbow", deg(10.0), 0.2),
        JointTarget::new("l_elbow", deg(10.0), 0.2),
    ]);
    assert!(
        matches!(&unknown, Err(HwError::UnknownJoint { name }) if name == "l_elbow"),
        "{unknown:?}"
    );
    let bad_speed = sim.command(&[JointTarget::new("r_elbow", 0.1, 0.0)]);
    assert!(matches!(bad_speed, Err(HwError::InvalidCommand { .. })));
    for _ in 0..30 {
        sim.grab().unwrap();
    }
    assert_eq!(sim.ground_truth().joint_positions(), before);
    assert!(sim.is_settled().unwrap());
}

#[test]
fn joint_play_perturbs_where_a_joint_settles() {
    let mut rig = Rig::default_rig();
    rig.noise.joint_play_deg = 0.05;
    let mut sim = Sim::new(rig, Path::new(".")).unwrap();
    let mut ends = Vec::new();
    for _ in 0..20 {
        sim.command(&[JointTarget::new("r_elbow", deg(3.0), 1.0)])
            .unwrap();
        common::settle(&mut sim, 1000);
        ends.push(sim.read_positions().unwrap().positions[5] - deg(3.0));
        sim.command(&[JointTarget::new("r_elbow", 0.0, 1.0)])
            .unwrap();
        common::settle(&mut sim, 1000);
    }
    let mean = ends.iter().sum::<f64>() / ends.len() as f64;
    let sd = (ends.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / 19.0).sqrt();
    assert!(
        sd > deg(0.025) && sd < deg(0.09),
        "settling error σ = {}°",
        sd.to_degrees()
    );
}
