//! Bad luck on the simulator gives typed errors naming the stage or the
//! joint, never a wrong model reported as good.

use amb_kinid::servo::{CentringConfig, centre_hand};
use amb_kinid::{Bootstrap, BootstrapConfig, KinidError, Stage, WaveConfig, bootstrap, find_hand};
use amb_sim::{Injection, Sim};

/// Bootstraps the default rig's elbow with `fault` injected when its sweep
/// starts (the simulator's handles share one world, so a clone injects
/// into the simulator being bootstrapped). Every test also checks that no
/// fault was recorded.
fn elbow_with_fault_at_its_sweep(fault: Injection) -> (Sim, Result<Bootstrap, KinidError>) {
    let mut sim = Sim::default_rig().unwrap();
    let mut handle = sim.clone();
    let config = BootstrapConfig {
        joints: Some(vec!["r_elbow".into()]),
        ..BootstrapConfig::default()
    };
    let mut fault = Some(fault);
    let result = bootstrap(&mut sim, &config, &mut |stage| {
        if matches!(stage, Stage::Sweep { .. })
            && let Some(f) = fault.take()
        {
            handle.inject(f).unwrap();
        }
    });
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
    (sim, result)
}

#[test]
fn a_camera_that_freezes_during_a_sweep_gives_an_ill_conditioned_axis_naming_the_joint() {
    // The frozen camera shows a hand that does not move while the encoder
    // says it turns, on the sweep and on its retry over half the range.
    let (_, result) = elbow_with_fault_at_its_sweep(Injection::FrozenCamera { frames: 100_000 });
    match result.unwrap_err() {
        KinidError::IllConditionedAxis { joint, reason } => {
            assert_eq!(joint, "r_elbow");
            // Both attempts are reported.
            assert!(reason.contains("full range"), "{reason}");
        }
        other => panic!("expected IllConditionedAxis, got {other}"),
    }
}

#[test]
fn a_depth_camera_gone_blind_during_a_sweep_gives_tracking_lost_naming_the_joint() {
    // The depth camera loses its returns when the elbow's sweep starts and
    // does not get them back: the hand is lost on the sweep, is not found
    // again at the zero reference, and the same happens over half the
    // range.
    let (_, result) = elbow_with_fault_at_its_sweep(Injection::BlindDepth { frames: 100_000 });
    match result.unwrap_err() {
        KinidError::TrackingLost {
            stage,
            joint,
            reason,
        } => {
            assert_eq!(stage, "sweep");
            assert_eq!(joint, "r_elbow");
            assert!(reason.contains("half the range"), "{reason}");
            assert!(reason.contains("full range"), "{reason}");
        }
        other => panic!("expected TrackingLost, got {other}"),
    }
}

#[test]
fn a_depth_camera_blind_for_a_while_costs_a_retry_not_the_axis() {
    // Blind from the start of the elbow's sweep for 16 frames: the first
    // sweep loses the hand (12 frames) and does not find it again at the
    // zero reference; the retry over half the range sees again and gives
    // the axis. (Blind for 20 frames, the retry also loses its first
    // frames, and its one-sided 8.8° sweep gives 0.28° with a 1-σ of
    // 0.13°: a larger error, and said.)
    let (sim, result) = elbow_with_fault_at_its_sweep(Injection::BlindDepth { frames: 16 });
    let result = result.unwrap();
    let span = result.sweeps[0].reached.0 - result.sweeps[0].reached.1;
    assert!(
        span.to_degrees() < 16.0,
        "the retry's half range: {:.1}°",
        span.to_degrees()
    );
    let truth = sim.ground_truth();
    let robot = truth.robot();
    let joint = &robot.joints[robot.joint_index("r_elbow").unwrap()];
    let camera_from_joint = truth.world_from_camera().inverse()
        * truth
            .world_from_link(&robot.links[joint.parent].name)
            .unwrap()
        * joint.parent_from_joint;
    let dir = camera_from_joint.transform_vector3(joint.axis).normalize();
    let err = result.fits[0].axis.angle_between(dir).to_degrees();
    assert!(err < 0.2, "{err}°");
}

#[test]
fn a_target_out_of_reach_in_the_allowed_steps_is_centring_failed() {
    let mut sim = Sim::default_rig().unwrap();
    let detection = find_hand(&mut sim, &WaveConfig::default()).unwrap();
    // A target in the image's corner, one step of at most 10° per joint:
    // the hand cannot get there, and the servo says so.
    let config = CentringConfig {
        target_px: Some([30.0, 30.0]),
        max_steps: 1,
        ..CentringConfig::default()
    };
    match centre_hand(&mut sim, detection.bbox, &config) {
        Err(KinidError::CentringFailed { steps, error_px }) => {
            assert_eq!(steps, 1);
            assert!(error_px > config.accept_px, "{error_px}");
        }
        other => panic!("expected CentringFailed, got {other:?}"),
    }
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
}
