//! Bad luck on the simulator gives typed errors naming the stage or the
//! joint, never a wrong model reported as good.

use amb_kinid::servo::{CentringConfig, centre_hand};
use amb_kinid::{BootstrapConfig, KinidError, Stage, WaveConfig, bootstrap, find_hand};
use amb_sim::{Injection, Sim};

#[test]
fn a_camera_that_freezes_during_a_sweep_gives_an_ill_conditioned_axis_naming_the_joint() {
    let mut sim = Sim::default_rig().unwrap();
    // The simulator's handles share one world: this one injects the
    // fault when the elbow's sweep starts. The frozen camera shows a hand
    // that does not move while the encoder says it turns, on the sweep and
    // on its retry over half the range.
    let mut handle = sim.clone();
    let config = BootstrapConfig {
        joints: Some(vec!["r_elbow".into()]),
        ..BootstrapConfig::default()
    };
    let err = bootstrap(&mut sim, &config, &mut |stage| {
        if matches!(stage, Stage::Sweep { .. }) {
            handle
                .inject(Injection::FrozenCamera { frames: 100_000 })
                .unwrap();
        }
    })
    .unwrap_err();
    match err {
        KinidError::IllConditionedAxis { joint, reason } => {
            assert_eq!(joint, "r_elbow");
            // Both attempts are reported.
            assert!(reason.contains("full range"), "{reason}");
        }
        other => panic!("expected IllConditionedAxis, got {other}"),
    }
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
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
