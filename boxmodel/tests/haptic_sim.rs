//! The haptic hinge test (6.4.4.3) on the cardboard simulator, noise on:
//! the profile recorded over one of Box B's hinges, then the same motion
//! over another true hinge (no abort) and over card with no hinge (an
//! abort, before the simulator records any damage).
//!
//! Setting the box down at a pose (which hinge lies on the ideal hinge
//! line) is the experimenter's job here and reads the simulator's ground
//! truth; the haptic test itself sees only the arm's encoder and effort.

use amb_boxmodel::hinge::{
    EffortProfile, HapticConfig, HapticMonitor, HapticVerdict, play_test_motion,
};
use amb_hw::{Actuators, JointTarget};
use amb_sim::FaultKind;
use amb_sim::cardboard::{BoxSpec, CardboardConfig, CardboardSim, TEST_JOINT};
use glam::{DAffine3, DQuat, DVec2, DVec3};

fn settle(sim: &CardboardSim, targets: &[(&str, f64)]) {
    let mut arm = sim.suction_arm();
    let t: Vec<JointTarget> = targets
        .iter()
        .map(|&(j, p)| JointTarget::new(j, p, 1.0))
        .collect();
    arm.command(&t).unwrap();
    while !arm.is_settled().unwrap() {
        sim.step();
    }
}

/// Grips the card at card point `grip` and slides it to card pose (x, y,
/// yaw), holding it there.
fn hold_at(sim: &CardboardSim, grip: DVec2, target: [f64; 3]) {
    settle(sim, &[("suction_vacuum", 0.0)]);
    settle(sim, &[("suction_lift", 0.1)]);
    let start = sim.ground_truth().world_from_card();
    let at = start.transform_point3(grip.extend(0.0));
    settle(
        sim,
        &[
            ("suction_x", at.x),
            ("suction_y", at.y),
            ("suction_yaw", 0.0),
        ],
    );
    settle(sim, &[("suction_lift", 0.0)]);
    settle(sim, &[("suction_vacuum", 1.0)]);
    let start_yaw = start.matrix3.x_axis.y.atan2(start.matrix3.x_axis.x);
    // The cup turns the shorter way (its yaw joint spans ±180°).
    let turn = (target[2] - start_yaw + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    let goal = DAffine3::from_rotation_translation(
        DQuat::from_rotation_z(target[2]),
        DVec3::new(target[0], target[1], 0.0),
    )
    .transform_point3(grip.extend(0.0));
    settle(
        sim,
        &[
            ("suction_x", goal.x),
            ("suction_y", goal.y),
            ("suction_yaw", turn),
        ],
    );
}

#[test]
fn a_true_hinge_passes_and_card_without_one_aborts_before_any_damage() {
    let sim = CardboardSim::new(BoxSpec::box_b(), CardboardConfig::default()).unwrap();
    let config = HapticConfig::default();
    let half_pi = std::f64::consts::FRAC_PI_2;
    let mut arm = sim.test_arm();
    let mut camera = sim.front_camera();
    let top = 0.9;
    let speed = 0.2;

    // The baseline: Box B's +x hinge on the ideal hinge line.
    hold_at(&sim, DVec2::ZERO, [0.75, 0.01, -half_pi]);
    let known = play_test_motion(
        &mut arm,
        &mut camera,
        TEST_JOINT,
        top,
        speed,
        None,
        5000,
        |_, _| Ok(()),
    )
    .unwrap();
    assert!(known.abort.is_none() && known.max_phase > top - 0.01);
    let run: Vec<(f64, f64)> = known
        .samples
        .iter()
        .take_while(|s| s.phase < known.max_phase - 1e-3)
        .map(|s| (s.phase, s.force_n))
        .collect();
    let profile = EffortProfile::from_run(&run, &config).unwrap();
    assert!(profile.points().len() > 40);

    // Another true hinge (the −x arm's): no abort, the whole motion.
    hold_at(&sim, DVec2::ZERO, [0.75, 0.01, half_pi]);
    let mut monitor = HapticMonitor::new(profile.clone(), config.clone()).unwrap();
    let other = play_test_motion(
        &mut arm,
        &mut camera,
        TEST_JOINT,
        top,
        speed,
        Some(&mut monitor),
        5000,
        |_, _| Ok(()),
    )
    .unwrap();
    assert!(
        other.abort.is_none(),
        "a true hinge was called absent: {:?}",
        other.abort
    );
    assert!(other.max_phase > top - 0.01);
    assert!(
        monitor.worst_excess_n() < 2.0,
        "{}",
        monitor.worst_excess_n()
    );

    // No hinge: the −y arm is solid card.
    hold_at(&sim, DVec2::new(0.0, 0.02), [0.75, 0.0, 0.0]);
    let mut monitor = HapticMonitor::new(profile, config).unwrap();
    let solid = play_test_motion(
        &mut arm,
        &mut camera,
        TEST_JOINT,
        top,
        speed,
        Some(&mut monitor),
        5000,
        |_, _| Ok(()),
    )
    .unwrap();
    let Some(HapticVerdict::Abort { phase, .. }) = solid.abort else {
        panic!(
            "no abort over solid card: worst excess {}",
            monitor.worst_excess_n()
        );
    };
    assert!(phase < 0.35, "aborted late, at {:.1}°", phase.to_degrees());
    let damage: Vec<_> = sim
        .faults()
        .into_iter()
        .filter(|f| !matches!(f.kind, FaultKind::JointLimit { .. }))
        .collect();
    assert!(damage.is_empty(), "{damage:?}");
    assert!(sim.faults().is_empty(), "{:?}", sim.faults());
}
