//! The bootstrap on the simulator (noise and distractor on), reduced to
//! one joint to keep the tests short: the hand is found, centred, modelled,
//! and the joint's axis identified within 0.2° and 1 mm of the truth,
//! with no fault.

use amb_hw::{Actuators, DepthCamera};
use amb_kinid::{BootstrapConfig, Stage, bootstrap};
use amb_sim::Sim;

#[test]
fn the_elbow_axis_is_identified_on_the_default_rig() {
    let mut sim = Sim::default_rig().unwrap();
    let config = BootstrapConfig {
        joints: Some(vec!["r_elbow".into()]),
        ..BootstrapConfig::default()
    };
    let mut stages = Vec::new();
    let result = bootstrap(&mut sim, &config, &mut |s| stages.push(s.clone())).unwrap();
    assert_eq!(stages.first(), Some(&Stage::FindHand));
    assert_eq!(stages.last(), Some(&Stage::Model));
    assert_eq!(result.detection.episodes, 1);
    assert!(
        result.centring.final_error_px <= 5.0,
        "{}",
        result.centring.final_error_px
    );
    assert!(
        result.hand.model.len() > 5000,
        "{} surfels",
        result.hand.model.len()
    );

    // The scan placed its merged frames on the turned joint's fitted axis
    // (the model frame is the camera frame where the scan started, and
    // the camera did not move): it is the true axis.
    let turn = result.hand.turn_axis.as_ref().expect("the turn's axis");
    let (turn_dir, turn_point) = true_axis(&sim, &result.hand.joint);
    assert!(
        turn.axis.angle_between(turn_dir).to_degrees() < 0.1,
        "turn axis {}°",
        turn.axis.angle_between(turn_dir).to_degrees()
    );
    let r = turn_point - turn.point;
    assert!((r - turn.axis * r.dot(turn.axis)).length() < 1e-3);

    // The true elbow axis at the zero reference, in the camera.
    let truth = sim.ground_truth();
    let robot = truth.robot();
    let ji = robot.joint_index("r_elbow").unwrap();
    let joint = &robot.joints[ji];
    let camera_from_joint = truth.world_from_camera().inverse()
        * truth
            .world_from_link(&robot.links[joint.parent].name)
            .unwrap()
        * joint.parent_from_joint;
    let dir = camera_from_joint.transform_vector3(joint.axis).normalize();
    let point = camera_from_joint.translation;
    let fit = &result.fits[0];
    assert!(
        fit.axis.angle_between(dir).to_degrees() < 0.2,
        "{}°",
        fit.axis.angle_between(dir).to_degrees()
    );
    let r = point - fit.point;
    let dist = (r - fit.axis * r.dot(fit.axis)).length();
    assert!(dist < 1e-3, "{dist} m");
    // The model: one hand-side joint, and its FK at the zero reference is
    // the measured hand pose.
    let m = &result.model;
    assert_eq!(m.joints.len(), 1);
    assert_eq!(m.joints[0].side, amb_kinid::ChainSide::Hand);
    let q0 = vec![result.zero[sim.joint_index("r_elbow").unwrap()]];
    let hand = m.forward(&q0).unwrap();
    assert!((hand.translation - m.camera_from_hand_zero.translation).length() < 1e-12);
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
    // The robot is back where it started.
    let q = sim.read_positions().unwrap().positions;
    for (a, b) in q.iter().zip(&result.zero) {
        assert!((a - b).abs() < 1e-3);
    }
    let _ = sim.grab().unwrap();
}

/// The true axis (direction, a point) of `name` at the current pose, in
/// the camera frame.
fn true_axis(sim: &Sim, name: &str) -> (glam::DVec3, glam::DVec3) {
    let truth = sim.ground_truth();
    let robot = truth.robot();
    let joint = &robot.joints[robot.joint_index(name).unwrap()];
    let camera_from_joint = truth.world_from_camera().inverse()
        * truth
            .world_from_link(&robot.links[joint.parent].name)
            .unwrap()
        * joint.parent_from_joint;
    (
        camera_from_joint.transform_vector3(joint.axis).normalize(),
        camera_from_joint.translation,
    )
}

#[test]
fn a_sweep_stops_where_the_hand_passes_behind_a_link_and_the_axis_stays_good() {
    // On the 7-DOF arm, 8° into joint3's positive sweep the gripper passes
    // behind the arm's upright link; the frames after that are biased
    // (0.35° of axis error when they were used).
    let rig =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../hw/sim/assets/arm7/rig.toml");
    let mut sim = Sim::from_rig_file(&rig).unwrap();
    let config = BootstrapConfig {
        joints: Some(vec!["joint3".into()]),
        ..BootstrapConfig::default()
    };
    let result = bootstrap(&mut sim, &config, &mut |_| {}).unwrap();
    let sweep = &result.sweeps[0];
    assert!(sweep.hidden > 0, "no frame was seen as hidden");
    assert!(
        sweep.reached.0.to_degrees() < 12.0,
        "the sweep went on to {:.1}°",
        sweep.reached.0.to_degrees()
    );
    assert!(sweep.reached.1.to_degrees() < -14.0, "{:?}", sweep.reached);
    let (dir, point) = true_axis(&sim, "joint3");
    let fit = &result.fits[0];
    let err = fit.axis.angle_between(dir).to_degrees();
    assert!(err < 0.2, "{err}°");
    let r = point - fit.point;
    let dist = (r - fit.axis * r.dot(fit.axis)).length();
    assert!(dist < 1e-3, "{dist} m");
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
}
